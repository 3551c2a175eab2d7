"""The notebook template (templates/notebook_template.ipynb) follows every rule it shows.

It lives outside notebooks/ so that it is not run, released or published as a lesson. A
contributor copies it; this test keeps it honest: it executes top to bottom, its going-further
part collapses (book/core_path.py), its core path is within the word budget, its self-check is
well formed (test_self_check's rules), it is committed without outputs, and otter's release of
it hides the solution.
"""

import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import load_grading_module
from test_self_check import check_self_check

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "templates" / "notebook_template.ipynb"
sys.path.insert(0, str(ROOT / "book"))
import core_path  # noqa: E402 - book/ is not a package


@pytest.fixture(scope="module")
def template():
    return nbformat.read(TEMPLATE, as_version=4)


def test_structure(template):
    assert core_path.going_further_problems(template) == []
    assert core_path.going_further_runs(template), "the template shows a going-further run"
    assert core_path.core_words(template) <= core_path.WORD_BUDGET
    self_check = next(c.source for c in template.cells if c.source.startswith("## Self-check"))
    assert check_self_check(self_check) == []
    first = template.cells[0].source
    for part in ("**After this notebook you can**", "**Prerequisites:**", "**Runtime:**"):
        assert part in first, f"the title cell lacks {part}"
    assert not any(c.get("outputs") or c.get("execution_count") for c in template.cells
                   if c.cell_type == "code"), "commit the template without outputs"
    _, questions = load_grading_module("harness").parse(template)
    assert [q["name"] for q in questions] == ["batch_mse"]
    assert questions[0]["tests"][0].startswith("# visible")


@pytest.mark.integration
def test_it_runs_and_releases(template, tmp_path):
    from nbclient import NotebookClient

    NotebookClient(template, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    notebooks = tmp_path / "notebooks"
    notebooks.mkdir()
    nbformat.write(nbformat.read(TEMPLATE, as_version=4), notebooks / TEMPLATE.name)
    done = subprocess.run([sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks",
                           str(notebooks), "--out", str(tmp_path / "release")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    student = (tmp_path / "release" / "student" / TEMPLATE.name).read_text()
    assert "diff ** 2" not in student, "the student release shows the solution"
