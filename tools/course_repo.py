"""One setting for the course's repository: ``[project.urls] Repository`` in pyproject.toml.

Every notebook's first code cell installs the package on Colab from ``COURSE_REPO`` (a notebook
running on Colab cannot see the address it was opened from). Instead of editing that line in every
notebook, an instructor sets ``Repository`` once and runs::

    make course-repo            # writes it into every notebook's first code cell
    python tools/course_repo.py --check   # exit 1 if a notebook disagrees (tests/test_course_repo.py)

Only the ``COURSE_REPO = "..."`` line of the first code cell is rewritten; outputs stay cleared.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINE = re.compile(r'^(\s*COURSE_REPO = )"[^"]*"', re.M)


def repository(pyproject: Path = ROOT / "pyproject.toml") -> str:
    """The course repository's URL from pyproject.toml's ``[project.urls] Repository``."""
    # A regular expression, not tomllib: the course supports Python 3.10, which has no tomllib.
    text = pyproject.read_text(encoding="utf-8")
    section = re.search(r"^\[project\.urls\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    match = section and re.search(r'^Repository\s*=\s*"([^"]+)"', section.group(1), re.M)
    if not match:
        raise ValueError(f"{pyproject}: [project.urls] has no Repository entry (the course's git URL)")
    return match.group(1)


def first_code_cell(nb):
    for cell in nb.cells:
        if cell.cell_type == "code":
            return cell
    return None


def course_repo_of(path: Path) -> str | None:
    """The URL a notebook's first code cell installs from on Colab (None if it has no such line)."""
    import nbformat

    cell = first_code_cell(nbformat.read(path, as_version=4))
    match = cell is not None and re.search(r'^\s*COURSE_REPO = "([^"]*)"', cell.source, re.M)
    return match.group(1) if match else None


def sync(paths, url: str) -> list[Path]:
    """Write ``url`` into each notebook's COURSE_REPO line; return the notebooks that changed."""
    import nbformat

    changed = []
    for path in map(Path, paths):
        nb = nbformat.read(path, as_version=4)
        cell = first_code_cell(nb)
        if cell is None or not LINE.search(cell.source):
            raise ValueError(f"{path}: its first code cell has no `COURSE_REPO = \"...\"` line")
        new = LINE.sub(lambda m: f'{m.group(1)}"{url}"', cell.source, count=1)
        if new != cell.source:
            cell.source = new
            nbformat.write(nb, path)
            changed.append(path)
    return changed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", help="default: notebooks/*.ipynb")
    parser.add_argument("--check", action="store_true", help="only report notebooks that disagree")
    args = parser.parse_args(argv)
    url = repository()
    paths = [Path(p) for p in args.notebooks] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    if args.check:
        wrong = [f"{p.name}: {course_repo_of(p)!r}" for p in paths if course_repo_of(p) != url]
        for line in wrong:
            print(f"COURSE_REPO differs from pyproject's Repository ({url}): {line}")
        return 1 if wrong else 0
    for path in sync(paths, url):
        print(f"{path.name}: COURSE_REPO = {url}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
