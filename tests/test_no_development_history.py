"""A notebook is a lesson and a docstring is documentation: neither is a development log.

Phrases that tell the story of how the course was made ("an earlier version", "as this notebook
used to do", "issue 11 measured") mean nothing to a student and go stale at once. This scans
every notebook cell and every Python file of the package, the benchmarks and the tests.
"""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

HISTORY = re.compile(
    r"earlier versions?\b|previous versions?\b|\bused to (say|do|be|report|show|use)\b"
    r"|\ban earlier (run|single|session|notebook|read)|\bas this notebook (did|used)"
    r"|\bissues? #?\d+|\bthe issue'?s\b|\bcorrections? to (an )?earlier",
    re.IGNORECASE,
)


def _notebook_text(path: Path):
    for i, cell in enumerate(json.loads(path.read_text(encoding="utf-8"))["cells"]):
        yield f"cell {i}", "".join(cell["source"])


def _python_text(path: Path):
    yield "file", path.read_text(encoding="utf-8")


SOURCES = sorted((ROOT / "notebooks").glob("*.ipynb")) + sorted(
    p for folder in ("ilcourse", "benchmarks", "tests", "grading", "book", "tools")
    for p in (ROOT / folder).rglob("*.py") if p.name != Path(__file__).name
)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_development_history(path):
    read = _notebook_text if path.suffix == ".ipynb" else _python_text
    found = [f"{where}: ...{text[max(0, m.start() - 40): m.end() + 40]!r}..."
             for where, text in read(path) for m in HISTORY.finditer(text)]
    assert not found, f"{path.name} tells its development history:\n" + "\n".join(found)


def test_the_pattern_catches_what_it_is_for():
    for phrase in ["as this notebook used to do", "an earlier single-seed run suggested",
                   "issue 11 measured", "(issue 18, point 2)", "Two corrections to earlier versions",
                   "the issue's bar"]:
        assert HISTORY.search(phrase), phrase
    for phrase in ["a few points cost as many demonstrations as all the earlier ones",
                   "the policy is worse than an earlier one", "every earlier reply was"]:
        assert not HISTORY.search(phrase), phrase
