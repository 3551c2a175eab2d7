"""The Colab set-up cell of every notebook installs from the ONE repository setting in pyproject."""

import importlib.util
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("course_repo", ROOT / "tools" / "course_repo.py")
course_repo = importlib.util.module_from_spec(spec)
spec.loader.exec_module(course_repo)
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_notebook_installs_from_pyprojects_repository(path):
    assert NOTEBOOKS, "no notebooks found"
    assert course_repo.course_repo_of(path) == course_repo.repository(), (
        f"{path.name}: run `make course-repo` after changing [project.urls] Repository")


def test_sync_rewrites_only_the_course_repo_line(tmp_path):
    copy = tmp_path / NOTEBOOKS[0].name
    shutil.copy(NOTEBOOKS[0], copy)
    before = copy.read_text(encoding="utf-8")
    assert course_repo.sync([copy], "https://example.org/our-course.git") == [copy]
    assert course_repo.course_repo_of(copy) == "https://example.org/our-course.git"
    after = copy.read_text(encoding="utf-8")
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(changed) == 1 and "COURSE_REPO" in changed[0][1]
    assert course_repo.sync([copy], "https://example.org/our-course.git") == []  # idempotent


def test_a_notebook_without_the_line_is_an_error(tmp_path):
    import nbformat

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import numpy")])
    path = tmp_path / "x.ipynb"
    nbformat.write(nb, path)
    with pytest.raises(ValueError, match="COURSE_REPO"):
        course_repo.sync([path], "https://example.org/c")
