"""The graded-exercise pipeline (grading/, otter-grader): release, then grade submissions.

One release of every exercise notebook and one grading run over a folder of submissions (in
parallel, as `make grade` runs it) are shared by the tests, which then read the CSV.
"""

import ast
import csv
import importlib.util
import json
import re
import shutil
import subprocess
import sys
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat
import psutil
import pytest
from conftest import skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"

if importlib.util.find_spec("otter") is None:
    skip_or_fail("otter-grader is not installed (pip install -e '.[grading]')")


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "grading" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


release_py, grade_py = _load("release"), _load("grade")

# Answers to notebook 00's exercise, each a body for `bc_loss(pred, target)`, with its points.
RIGHT_BC_LOSS = "return ((target - pred) ** 2).sum(dim=-1).mean()"
BC_LOSS_ANSWERS = {
    "right": (RIGHT_BC_LOSS, 2),
    "wrong_sign": ("return -((target - pred) ** 2).sum(dim=-1).mean()", 0),
    "missing_mean": ("return ((target - pred) ** 2).sum()", 0),
    "mean_over_dims": ("return ((target - pred) ** 2).mean()", 0),  # torch's mse_loss: / act_dim
    "raises": ("raise NotImplementedError('not done yet')", 0),
}


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    out = tmp_path_factory.mktemp("release")
    start = time.time()
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks",
                          str(NOTEBOOKS), "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    print(f"release took {time.time() - start:.1f} s")
    return out


def exercise_notebooks():
    return release_py.find_exercise_notebooks(NOTEBOOKS)


def _answered(student_nb, body: str):
    """The released notebook 00, trimmed to set-up + exercise (fast), with bc_loss = ``body``."""
    nb = nbformat.from_dict(student_nb)
    keep = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        if "def bc_loss" in cell.source:
            assert "    ..." in cell.source, "the release must blank the solution with '...'"
            cell.source = cell.source.replace("    ...", "    " + body)
        if any(key in cell.source for key in ("otter.Notebook", "import torch", "bc_loss")):
            keep.append(cell)
    nb.cells = keep
    return nb


@pytest.fixture(scope="module")
def graded(release, tmp_path_factory):
    """Grade instructor and unanswered notebooks of every exercise notebook, plus wrong answers."""
    subs = tmp_path_factory.mktemp("submissions")
    for path in exercise_notebooks():
        for kind, source in [("instructor", release / "otter" / path.stem / "autograder"),
                             ("unanswered", release / "student")]:
            (subs / kind).mkdir(exist_ok=True)
            shutil.copy(source / path.name, subs / kind / path.name)
    # Notebook 00 trimmed to set-up + exercise, to grade in seconds: a crash elsewhere in the
    # notebook costs no points; a wrong answer gets the visible test's message as feedback.
    student_00 = nbformat.read(release / "student" / "00_welcome.ipynb", as_version=4)
    for name, body, extra_cell in [("crash_elsewhere", RIGHT_BC_LOSS, "1 / 0"),
                                   ("missing_mean", BC_LOSS_ANSWERS["missing_mean"][0], None),
                                   ("loops", RIGHT_BC_LOSS, "while True:\n    time.sleep(0.1)")]:
        nb = _answered(student_00, body)
        if extra_cell:
            nb.cells.insert(2, nbformat.v4.new_code_cell("import time\n" + extra_cell))
        # The looping one is graded on its own, below, with a short timeout.
        path = subs.parent / "loops.ipynb" if name == "loops" else subs / name / "00_welcome.ipynb"
        path.parent.mkdir(exist_ok=True)
        nbformat.write(nb, path)

    out = tmp_path_factory.mktemp("grades")
    cli = [sys.executable, str(ROOT / "grading" / "grade.py"), str(subs), "--autograders",
           str(release / "autograder"), "--out", str(out), "--timeout", "600", "--workers", "2"]

    def grade_loop():
        start = time.time()
        result = grade_py.grade_submission(subs.parent / "loops.ipynb",
                                           release / "autograder" / "00_welcome.zip", timeout=15)
        return result, time.time() - start

    with ThreadPoolExecutor(max_workers=1) as pool:  # alongside the folder, as a third job
        looping = pool.submit(grade_loop)
        run = subprocess.run(cli, capture_output=True, text=True)
        assert run.returncode == 0, run.stdout + run.stderr
        loop_result, loop_seconds = looping.result()
    print(run.stdout)
    with open(out / "scores.csv") as f:
        rows = {row["submission"]: row for row in csv.DictReader(f)}
    return {"rows": rows, "out": out, "loop": loop_result, "loop_seconds": loop_seconds}


def test_release_holds_every_exercise_notebook(release):
    notebooks = exercise_notebooks()
    assert "00_welcome.ipynb" in [path.name for path in notebooks]
    for path in notebooks:
        assert (release / "student" / path.name).is_file()
        assert (release / "autograder" / f"{path.stem}.zip").is_file()
    assert sorted(p.name for p in (release / "student").iterdir()) == [p.name for p in notebooks]


def _solution_lines(cell_source: str) -> list[str]:
    lines, inside = [], False
    for line in cell_source.splitlines():
        if line.strip().startswith("# END SOLUTION"):
            inside = False
        if inside or line.rstrip().endswith("# SOLUTION"):
            lines.append(line.split("# SOLUTION")[0].strip())
        if line.strip().startswith("# BEGIN SOLUTION"):
            inside = True
    return [line for line in lines if len(line) > 3 and not line.startswith("#")]


def _statements(source: str) -> list[str]:
    """Each top-level statement as ast.unparse writes it (IPython's ! and % lines left out)."""
    python = "\n".join(line for line in source.splitlines()
                       if not line.lstrip().startswith(("!", "%")))
    return [ast.unparse(node) for node in ast.parse(python).body]


@pytest.mark.parametrize("path", exercise_notebooks(), ids=lambda p: p.stem)
def test_release_contains_no_solution_and_no_hidden_test(release, path):
    master = nbformat.read(path, as_version=4)
    student = nbformat.read(release / "student" / path.name, as_version=4)
    sources = "\n".join(cell.source for cell in student.cells)
    visible_cases = [case["code"] for test in student.metadata["otter"]["tests"].values()
                     for suite in test["suites"] for case in suite["cases"]]
    assert all(not case["hidden"] for test in student.metadata["otter"]["tests"].values()
               for suite in test["suites"] for case in suite["cases"])
    # Statements as otter writes them into the metadata (unparsed, prefixed by '>>> ').
    student_statements = {s for c in student.cells if c.cell_type == "code"
                          for s in _statements(c.source)} | {
        line[4:] for case in visible_cases for line in case.splitlines() if line.startswith(">>> ")}
    hidden = [c for c in master.cells if c.cell_type == "code" and c.source.startswith("# HIDDEN")]
    shown = [c for c in master.cells if c.cell_type == "code" and c not in hidden]
    shown_statements = {s for c in shown for s in _statements(c.source)}
    assert "# HIDDEN" not in sources and "BEGIN SOLUTION" not in sources
    for cell in hidden:
        for statement in set(_statements(cell.source)) - shown_statements:
            assert statement not in student_statements, f"hidden test leaked: {statement}"
    solutions = [line for c in master.cells if c.cell_type == "code" for line in _solution_lines(
        c.source)]
    assert solutions, f"{path.name} has exercises but no solution lines"
    for line in solutions:
        assert line not in sources, f"solution leaked into the release: {line}"


@pytest.mark.parametrize("path", exercise_notebooks(), ids=lambda p: p.stem)
def test_instructor_notebook_scores_full_marks_and_release_zero(graded, path):
    rows = graded["rows"]
    full, blank = rows[f"instructor/{path.name}"], rows[f"unanswered/{path.name}"]
    assert full["status"] == "ok" and blank["status"] == "ok"
    assert float(full["max_score"]) > 0
    assert float(full["score"]) == float(full["max_score"])
    questions = [c for c in full if c.startswith(f"{path.stem}:") and full[c] != ""]
    assert questions, f"no exercise columns for {path.stem}"
    for column in questions:
        assert float(blank[column]) == 0, f"unanswered {column} scored {blank[column]}"
    assert float(blank["score"]) == 0


def test_bc_loss_exercise_is_worth_two_points(release):
    assert grade_py.exercises_of(release / "autograder" / "00_welcome.zip")["bc_loss"] == 2


@pytest.mark.parametrize("answer", sorted(BC_LOSS_ANSWERS))
def test_bc_loss_answers_score_by_the_autograders_tests(release, tmp_path, answer):
    """Run the autograder's own test file (visible + hidden) on each answer, in this process."""
    import torch
    from otter.test_files import OKTestFile

    body, points = BC_LOSS_ANSWERS[answer]
    with zipfile.ZipFile(release / "autograder" / "00_welcome.zip") as archive:
        archive.extract("tests/bc_loss.py", tmp_path)
    namespace = {"torch": torch}
    exec(f"def bc_loss(pred, target):\n    {body}", namespace)
    test = OKTestFile.from_file(str(tmp_path / "tests" / "bc_loss.py"))
    test.run(namespace)
    assert test.possible == 2
    assert test.score == points, f"{answer} scored {test.score}, expected {points}"


def test_a_crash_elsewhere_costs_no_points_and_a_wrong_answer_all(graded):
    crash, wrong = graded["rows"]["crash_elsewhere/00_welcome.ipynb"], graded["rows"][
        "missing_mean/00_welcome.ipynb"]
    assert crash["status"] == "ok" and float(crash["00_welcome:bc_loss"]) == 2
    assert wrong["status"] == "ok" and float(wrong["00_welcome:bc_loss"]) == 0


def test_looping_submission_is_stopped_at_the_timeout(graded):
    loop = graded["loop"]
    assert loop["status"] == "timeout"
    assert loop["score"] == 0 and loop["questions"] == {"bc_loss": 0.0} and loop["max_score"] == 2
    assert graded["loop_seconds"] < 15 + 30, "the grader hung after the timeout"
    assert loop["killed"] and not any(psutil.pid_exists(pid) for pid in loop["killed"])


def test_feedback_shows_visible_tests_but_not_hidden_ones(graded):
    text = (graded["out"] / "feedback" / "missing_mean" / "00_welcome.txt").read_text()
    assert re.search(r"bc_loss: 0 / 2", text)
    assert "expected 5.5, got 11.0" in text  # the visible test's message, sum instead of mean
    assert "manual_seed" not in text and "pred.grad" not in text  # hidden tests' code
    full = json.loads((graded["out"] / "feedback" / "missing_mean" / "00_welcome.json").read_text())
    assert any("manual_seed" in t.get("output", "") for t in full["tests"])  # instructors see all


def _exercise(*test_cells: str, points="2"):
    raw, code = nbformat.v4.new_raw_cell, nbformat.v4.new_code_cell
    cells = [raw(f"# BEGIN QUESTION\nname: q\npoints: {points}"), raw("# BEGIN SOLUTION"),
             code("def f():\n    # BEGIN SOLUTION\n    return 1\n    # END SOLUTION"),
             raw("# END SOLUTION"), raw("# BEGIN TESTS"), *map(code, test_cells),
             raw("# END TESTS"), raw("# END QUESTION")]
    return nbformat.v4.new_notebook(cells=cells)


def test_check_format_accepts_a_well_formed_exercise():
    silent = ("# HIDDEN\nrows = []\nfor i in range(2):\n    rows.append(f())\n    _ = f()\n"
              "assert rows")
    nb = _exercise("assert f() == 1", silent)
    assert release_py.check_format(nb, "ok.ipynb") == ["q"]


@pytest.mark.parametrize("cells, message", [
    (["print(f())", "# HIDDEN\nassert f() == 1"], r"cell 5: test cells must not print.*print"),
    (["assert f() == 1", "# HIDDEN\nf() == 1"], r"cell 6: .*show a value.*'f\(\) == 1'"),
    (["assert f() == 1", "# HIDDEN\nfor i in range(2):\n    env.reset(seed=i)"],
     r"cell 6: .*line 3: 'env.reset\(seed=i\)'; assign it"),
    (["assert f() == 1"], r"needs at least one visible and one hidden test, got 1 visible and 0"),
    (["# not hidden\nassert f() == 1", "# HIDDEN\nassert f()"], r"first line must be exactly"),
])
def test_check_format_names_the_cell_and_the_rule(cells, message):
    with pytest.raises(ValueError, match=message):
        release_py.check_format(_exercise(*cells), "bad.ipynb")


def test_check_format_rejects_a_hand_written_assignment_config():
    nb = _exercise("assert f() == 1", "# HIDDEN\nassert f()")
    nb.cells.insert(0, nbformat.v4.new_raw_cell("# ASSIGNMENT CONFIG\nname: x"))
    with pytest.raises(ValueError, match="cell 0: do not write '# ASSIGNMENT CONFIG'"):
        release_py.check_format(nb, "bad.ipynb")
