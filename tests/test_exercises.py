"""Every notebook's "Your turn" exercises, checked in-process by grading/harness.py.

For each notebook in notebooks/ with `# BEGIN QUESTION` cells, one fresh interpreter runs the
notebook's set-up cell once, then per question the solution cell and each test cell (visible and
hidden), each answer from a fresh copy of the set-up's namespace (grading/README.md: an exercise
runs after only the set-up cell). Checked: (a) the instructor solution passes every test, (b) the
unanswered stub (otter's release of the solution cell) fails every test, (c) each wrong answer in
grading/wrong_answers/<notebook stem>.py fails at least one test, (d) every question has at least
three wrong answers listed. No notebook is executed: nbval does that once in `make test`.
"""

import functools
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import load_grading_module, skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
WRONG_ANSWERS = ROOT / "grading" / "wrong_answers"
FIXTURES = ROOT / "tests" / "fixtures" / "grading"
MIN_WRONG_ANSWERS = 3

# Starts fresh interpreters (conftest.py: integration tests run in make test, not test-fast).
pytestmark = pytest.mark.integration

if importlib.util.find_spec("otter") is None:
    skip_or_fail("otter-grader is not installed (pip install -e '.[grading]')")


release_py = load_grading_module("release")
EXERCISE_NOTEBOOKS = release_py.find_exercise_notebooks(NOTEBOOKS)


def run_harness(notebook: Path, wrong_answers: Path = WRONG_ANSWERS) -> dict:
    """grading/harness.py in a fresh interpreter (one notebook's set-up cannot leak into another)."""
    env = os.environ | {"MPLBACKEND": "Agg", "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "harness.py"), str(notebook),
                          "--wrong-answers", str(wrong_answers)], capture_output=True, text=True,
                         env=env, cwd=notebook.parent, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["setup_error"] is None, (
        f"{notebook.name}: the set-up cell (first code cell) failed: {report['setup_error']}")
    return report


@functools.cache
def report_of(stem: str) -> dict:
    return run_harness(NOTEBOOKS / f"{stem}.ipynb")


def _failures(question, key):
    return "\n".join(m[-800:] for m in question["messages"][key] if m)


STEMS = [path.stem for path in EXERCISE_NOTEBOOKS]


@pytest.mark.parametrize("stem", STEMS)
def test_exercise_cells_follow_the_format(stem):
    release_py.check_format(nbformat.read(NOTEBOOKS / f"{stem}.ipynb", as_version=4), stem)


@pytest.mark.parametrize("stem", STEMS)
def test_instructor_solution_passes_every_test(stem):
    for question in report_of(stem)["questions"]:
        assert question["tests"], f"{stem}:{question['name']} has no test"
        assert all(question["solution"]), (
            f"{stem}:{question['name']}: the solution fails tests {question['solution']} after only "
            f"the set-up cell:\n{_failures(question, 'solution')}")


@pytest.mark.parametrize("stem", STEMS)
def test_unanswered_stub_fails_every_test(stem):
    for question in report_of(stem)["questions"]:
        assert not any(question["stub"]), (
            f"{stem}:{question['name']}: the released stub passes tests {question['stub']} "
            "(a test that passes without an answer gives free points)")


@pytest.mark.parametrize("stem", STEMS)
def test_each_wrong_answer_loses_points(stem):
    report = report_of(stem)
    assert not report["unknown_questions"], (
        f"{report['wrong_answers_file']} lists questions the notebook does not have: "
        f"{report['unknown_questions']}")
    passing = [f"{stem}:{q['name']}: {label!r}" for q in report["questions"]
               for label, passed in q["wrong"].items() if all(passed)]
    assert not passing, "wrong answers that pass every test (add a test they fail):\n" + "\n".join(
        passing)


def test_every_question_has_three_wrong_answers():
    missing = [f"{stem}:{q['name']} has {len(q['wrong'])}" for stem in STEMS
               for q in report_of(stem)["questions"] if len(q["wrong"]) < MIN_WRONG_ANSWERS]
    assert not missing, (f"questions with fewer than {MIN_WRONG_ANSWERS} wrong answers in "
                         f"grading/wrong_answers/<notebook stem>.py:\n" + "\n".join(missing))


# --- the harness itself, on the grading fixture --------------------------------------------------


@pytest.fixture(scope="module")
def fixture_report():
    return run_harness(FIXTURES / "grading_fixture.ipynb", FIXTURES / "wrong_answers")


def test_harness_on_the_fixture(fixture_report):
    questions = {q["name"]: q for q in fixture_report["questions"]}
    assert list(questions) == ["discounted_return", "squared_error"]
    assert [t["hidden"] for t in questions["discounted_return"]["tests"]] == [False, True, True]
    for question in questions.values():
        assert all(question["solution"]) and not any(question["stub"])
        assert len(question["wrong"]) == 3
        assert all(not all(passed) for passed in question["wrong"].values())
    # the visible test's message reaches the report
    assert "expected 5.5, got 11.0" in "".join(
        questions["squared_error"]["messages"]["wrong:sum instead of mean"])


def test_harness_reports_a_right_answer_listed_as_wrong(tmp_path):
    """The control: answers that are right, written differently, pass every test."""
    from runpy import run_path

    also_right = run_path(str(FIXTURES / "wrong_answers" / "grading_fixture.py"))["ALSO_RIGHT"]
    (tmp_path / "grading_fixture.py").write_text(
        "WRONG_ANSWERS = " + repr({q: {"right": source} for q, source in also_right.items()})
        + "\nWRONG_ANSWERS['no_such_question'] = {}\n")
    report = run_harness(FIXTURES / "grading_fixture.ipynb", tmp_path)
    assert report["unknown_questions"] == ["no_such_question"]
    assert all(all(q["wrong"]["right"]) for q in report["questions"])


def test_harness_fails_a_test_that_prints_and_a_solution_that_needs_later_cells(tmp_path):
    nb = nbformat.read(FIXTURES / "grading_fixture.ipynb", as_version=4)
    for cell in nb.cells:
        if cell.source.startswith("# visible: three rewards"):
            cell.source += "\nprint(value)"  # otter's doctest expects no output
        if cell.source.startswith("def squared_error"):
            cell.source = cell.source.replace("return float(per_sample.mean())",
                                              "return float(per_sample.mean()) + 0 * means.sum()")
    nbformat.write(nb, tmp_path / "broken.ipynb")
    questions = {q["name"]: q for q in run_harness(tmp_path / "broken.ipynb", tmp_path)["questions"]}
    assert questions["discounted_return"]["solution"] == [False, True, True]
    assert questions["squared_error"]["solution"] == [False, False]  # `means` is not set-up
    assert "NameError" in "".join(questions["squared_error"]["messages"]["solution"])
