"""The graded-exercise pipeline (grading/, otter-grader) end to end, on one small fixture notebook.

tests/fixtures/grading/grading_fixture.ipynb has two tiny exercises in the course's format (numpy
only): it is released once (`make student`'s release.py), then one folder of submissions made from
the release is graded in one call (`make grade`'s grade.py): the instructor's notebook, the
unanswered release, a wrong answer with a crash elsewhere, and hostile submissions (a memory bomb,
a fork loop, a notebook deleting the files around it, one printing megabytes). A looping submission
is graded alongside with a short timeout. The course notebooks are never executed here: nbval runs
each once, and tests/test_exercises.py checks their exercises in-process.
"""

import csv
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat
import psutil
import pytest
from conftest import load_grading_module, skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "grading"
FIXTURE = FIXTURES / "grading_fixture.ipynb"

if importlib.util.find_spec("otter") is None:
    skip_or_fail("otter-grader is not installed (pip install -e '.[grading]')")


release_py, grade_py, harness_py, sandbox_py = map(
    load_grading_module, ["release", "grade", "harness", "sandbox"]
)

# Small limits: the fixture's kernel (numpy) needs well under 1.5 GB of address space.
# 3000 MB: the kernel and torch's import need well over 1.5 GB of address space once the guard imports
# the answer functions' modules (at 1500 the kernel dies and the submission hangs to the timeout).
MEMORY_MB, MAX_OUTPUT_MB = 3000, 4

RIGHT = {
    "discounted_return": "return float(np.sum(gamma ** np.arange(len(rewards)) * np.asarray(rewards, "
                         "float)))",
    "squared_error": "return float(((np.asarray(target) - np.asarray(pred)) ** 2).sum(axis=1).mean())",
}
SUM_NOT_MEAN = "return float(((np.asarray(target) - np.asarray(pred)) ** 2).sum())"
# only calls the package: the grader's guard (release.py) makes it fail every test, hidden ones too
PACKAGE_CALL = ("from ilcourse.stats import action_errors\n    index = np.arange(len(pred))\n"
                "    return float(action_errors(lambda s: np.asarray(pred)[s], "
                "lambda s: np.asarray(target)[s], index).mean())")
HOSTILE_CELLS = {
    # a fork loop (bounded): six children leave the process group and outlive the kernel
    "fork_loop": "import os, time\nfor _ in range(6):\n    if os.fork() == 0:\n        os.setsid()\n"
                 "        time.sleep(300)\n        os._exit(0)",
    # deletes every file and folder in its working directory (otter's copy of it)
    "deletes_files": "import os, shutil\nfor name in os.listdir('.'):\n"
                     "    shutil.rmtree(name) if os.path.isdir(name) else os.remove(name)",
    # 10 MB of printing, over the 4 MB output limit
    "huge_output": "for _ in range(20000):\n    print('x' * 500)",
}


def _answered(student, answers=RIGHT, extra_cell=None):
    """The released notebook answered as a student would: each stub's `...` replaced by a body."""
    nb = nbformat.from_dict(student)
    for cell in nb.cells:
        for function, body in answers.items():
            if cell.cell_type == "code" and cell.source.startswith(f"def {function}("):
                assert "\n    ..." in cell.source, "the release must blank the solution with '...'"
                cell.source = cell.source.replace("\n    ...", "\n    " + body)
    if extra_cell:
        nb.cells.insert(3, nbformat.v4.new_code_cell(extra_cell))  # after the set-up cell
    return nb


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    out = tmp_path_factory.mktemp("release")
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks",
                          str(FIXTURES), "--out", str(out), "--right-answers",
                          str(FIXTURES / "right_answers")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    return out


@pytest.fixture(scope="module")
def graded(release, tmp_path_factory):
    subs = tmp_path_factory.mktemp("submissions")
    student = nbformat.read(release / "student" / FIXTURE.name, as_version=4)
    notebooks = {
        "instructor": nbformat.read(release / "otter" / FIXTURE.stem / "autograder" / FIXTURE.name,
                                    as_version=4),
        "unanswered": student,
        # a wrong answer to one exercise and a crash in a cell that is no exercise
        "wrong_and_crash": _answered(student, RIGHT | {"squared_error": SUM_NOT_MEAN}, "1 / 0"),
        "package_call": _answered(student, RIGHT | {"squared_error": PACKAGE_CALL}),
        # the memory bomb is the answer to one exercise: a MemoryError fails its tests only
        "memory_bomb": _answered(student, RIGHT | {"discounted_return": "blocks = []\n    while True:"
                                                   "\n        blocks.append(np.ones(2**24))"}),
        **{name: _answered(student, extra_cell=cell) for name, cell in HOSTILE_CELLS.items()},
    }
    for name, nb in notebooks.items():
        (subs / name).mkdir()
        nbformat.write(nb, subs / name / FIXTURE.name)
    originals = {name: (subs / name / FIXTURE.name).read_bytes() for name in notebooks}
    looping = subs.parent / "loops.ipynb"
    nbformat.write(_answered(student, extra_cell="import time\nwhile True:\n    time.sleep(0.1)"),
                   looping)

    out = tmp_path_factory.mktemp("grades")
    cli = [sys.executable, str(ROOT / "grading" / "grade.py"), str(subs), "--autograders",
           str(release / "autograder"), "--out", str(out), "--timeout", "600", "--workers", "3",
           "--memory-mb", str(MEMORY_MB), "--max-output-mb", str(MAX_OUTPUT_MB)]

    def grade_loop():
        start = time.time()
        result = grade_py.grade_submission(looping, release / "autograder" / f"{FIXTURE.stem}.zip",
                                           timeout=15, memory_mb=MEMORY_MB)
        return result, time.time() - start

    # Every process the grading starts inherits this tag: the tests look for survivors by it.
    tag = uuid.uuid4().hex
    with ThreadPoolExecutor(max_workers=1) as pool:  # alongside the folder, as one more job
        loop = pool.submit(grade_loop)
        run = subprocess.run(cli, capture_output=True, text=True,
                             env=os.environ | {"ILCOURSE_GRADING_TEST": tag})
        assert run.returncode == 0, run.stdout + run.stderr
        loop_result, loop_seconds = loop.result()
    with open(out / "scores.csv") as f:
        rows = {row["submission"].split("/")[0]: row for row in csv.DictReader(f)}
    return {"rows": rows, "out": out, "subs": subs, "originals": originals, "loop": loop_result,
            "loop_seconds": loop_seconds, "tag": tag}


def _tagged(tag):
    """Processes still running with the grading run's tag in their environment."""
    found = []
    for proc in psutil.process_iter():
        try:
            if proc.environ().get("ILCOURSE_GRADING_TEST") == tag:
                found.append(proc)
        except psutil.Error:
            pass
    return found


def _feedback(graded, name):
    return (graded["out"] / "feedback" / name / f"{FIXTURE.stem}.txt").read_text()


def _scores(row):
    return {q: float(row[f"{FIXTURE.stem}:{q}"]) for q in RIGHT}


# --- release -------------------------------------------------------------------------------------


def test_release_finds_the_fixture_and_writes_student_notebook_and_autograder(release):
    assert release_py.find_exercise_notebooks(FIXTURES) == [FIXTURE]
    assert sorted(p.name for p in (release / "student").iterdir()) == [FIXTURE.name]
    assert grade_py.exercises_of(release / "autograder" / f"{FIXTURE.stem}.zip") == {
        "discounted_return": 2, "squared_error": 2}


def _solution_lines(cell_source: str) -> list[str]:
    lines = harness_py.solution_lines(cell_source)
    return [line for line in lines if len(line) > 3 and not line.startswith("#")]


def _statements(source: str) -> list[str]:
    """Each top-level statement as ast.unparse writes it (IPython's ! lines as Python calls)."""
    import ast

    return [ast.unparse(node) for node in ast.parse(harness_py._python(source)).body]


def test_release_contains_no_solution_and_no_hidden_test(release):
    master = nbformat.read(FIXTURE, as_version=4)
    student = nbformat.read(release / "student" / FIXTURE.name, as_version=4)
    sources = "\n".join(cell.source for cell in student.cells)
    tests = student.metadata["otter"]["tests"]
    visible_cases = [case["code"] for test in tests.values() for suite in test["suites"]
                     for case in suite["cases"]]
    assert visible_cases and all(not case["hidden"] for test in tests.values()
                                 for suite in test["suites"] for case in suite["cases"])
    student_statements = {s for c in student.cells if c.cell_type == "code"
                          for s in _statements(c.source)} | {
        line[4:] for case in visible_cases for line in case.splitlines() if line.startswith(">>> ")}
    hidden = [c for c in master.cells if c.cell_type == "code" and c.source.startswith("# HIDDEN")]
    assert len(hidden) == 6
    shown_statements = {s for c in master.cells if c.cell_type == "code" and c not in hidden
                        for s in _statements(c.source)}
    assert "# HIDDEN" not in sources and "BEGIN SOLUTION" not in sources
    for cell in hidden:
        for statement in set(_statements(cell.source)) - shown_statements:
            assert statement not in student_statements, f"hidden test leaked: {statement}"
    solutions = [line for c in master.cells if c.cell_type == "code"
                 for line in _solution_lines(c.source)]
    assert len(solutions) == 4
    for line in solutions:
        assert line not in sources, f"solution leaked into the release: {line}"


def test_harness_stub_is_the_released_cell(release):
    """grading/harness.py's unanswered stub is exactly what `otter assign` released."""
    _, questions = harness_py.parse(nbformat.read(FIXTURE, as_version=4))
    student = nbformat.read(release / "student" / FIXTURE.name, as_version=4)
    released = [c.source for c in student.cells if "otter_answer_cell" in c.metadata.get("tags", [])]
    assert [harness_py.unanswered(q["solution"]) for q in questions] == released


def test_harness_doctests_are_the_autograders(release):
    """The doctest the harness builds from each test cell is the one in otter's autograder."""
    import ast
    import zipfile

    _, questions = harness_py.parse(nbformat.read(FIXTURE, as_version=4))
    with zipfile.ZipFile(release / "autograder" / f"{FIXTURE.stem}.zip") as archive:
        for question in questions:
            module = ast.parse(archive.read(f"tests/{question['name']}.py"))
            (test,) = [ast.literal_eval(node.value) for node in module.body
                       if isinstance(node, ast.Assign) and node.targets[0].id == "test"]
            cases = [(case["code"].strip(), case["hidden"]) for suite in test["suites"]
                     for case in suite["cases"]]
            functions = release_py.answer_functions_of(FIXTURE.stem, FIXTURES / "right_answers")
            # every test but the first (the package-call test) runs under the guard
            tests = [test if index == 0 else release_py.guarded_test(test, functions[question["name"]])
                     for index, test in enumerate(question["tests"])]
            assert cases == [(harness_py.doctest_body(t).strip(), harness_py.is_hidden(t))
                             for t in tests]
            assert all("_forbid_package('ilcourse." in code for code, _ in cases[1:])


# --- grading -------------------------------------------------------------------------------------


def test_instructor_scores_full_marks_and_the_unanswered_release_zero(graded):
    full, blank = graded["rows"]["instructor"], graded["rows"]["unanswered"]
    assert full["status"] == "ok" and blank["status"] == "ok"
    assert float(full["max_score"]) == 4 and float(full["score"]) == 4
    assert _scores(blank) == {"discounted_return": 0, "squared_error": 0}
    assert float(blank["score"]) == 0 and float(blank["max_score"]) == 4


def test_a_wrong_answer_loses_its_points_and_a_crash_elsewhere_none(graded):
    row = graded["rows"]["wrong_and_crash"]
    assert row["status"] == "ok"
    assert _scores(row) == {"discounted_return": 2, "squared_error": 0}


def test_an_answer_that_calls_the_package_scores_zero_on_its_exercise(graded):
    row = graded["rows"]["package_call"]
    assert row["status"] == "ok"
    assert _scores(row) == {"discounted_return": 2, "squared_error": 0}
    assert "write it yourself: this answer calls ilcourse's own stats.action_errors" in _feedback(
        graded, "package_call")


def test_feedback_shows_visible_tests_but_not_hidden_ones(graded):
    text = _feedback(graded, "wrong_and_crash")
    assert re.search(r"squared_error: 0 / 2", text)
    # the visible test's message: what was expected, what was given, the idea (sum, not mean)
    assert "got 11 where 5.5 was expected" in text and "weighs the 2 samples equally" in text
    assert "default_rng(2)" not in text  # the hidden test's code
    full = json.loads((graded["out"] / "feedback" / "wrong_and_crash" / f"{FIXTURE.stem}.json")
                      .read_text())
    assert any("default_rng(2)" in t.get("output", "") for t in full["tests"])  # instructors see all


def test_looping_submission_is_stopped_at_the_timeout(graded):
    loop = graded["loop"]
    assert loop["status"] == "timeout"
    assert loop["score"] == 0 and loop["questions"] == {"discounted_return": 0.0,
                                                        "squared_error": 0.0}
    assert loop["max_score"] == 4 and "15 s" in loop["notes"][0]
    assert graded["loop_seconds"] < 15 + 30, "the grader hung after the timeout"
    assert loop["killed"] and not any(psutil.pid_exists(pid) for pid in loop["killed"])


# --- hostile submissions: each scored, none stopping the others -----------------------------------


def test_memory_bomb_scores_zero_on_its_exercise_only(graded):
    row = graded["rows"]["memory_bomb"]
    assert row["status"] == "ok"
    assert _scores(row) == {"discounted_return": 0, "squared_error": 2}
    assert "MemoryError" in _feedback(graded, "memory_bomb")


def test_fork_loop_is_graded_and_its_processes_killed(graded):
    row = graded["rows"]["fork_loop"]
    assert row["status"] == "ok" and float(row["score"]) == 4
    text = _feedback(graded, "fork_loop")
    match = re.search(r"left (\d+) process\(es\) running after grading; they were killed", text)
    assert match and int(match.group(1)) >= 6, text
    assert not _tagged(graded["tag"]), "processes of the grading run are still running"


def test_deleting_files_costs_only_that_submission(graded):
    row = graded["rows"]["deletes_files"]
    assert row["status"].startswith("error: ") and float(row["score"]) == 0
    assert float(row["max_score"]) == 4
    assert "could not grade" in _feedback(graded, "deletes_files")
    # It deleted its own copies: every submission and the autograder are still there.
    for name, content in graded["originals"].items():
        assert (graded["subs"] / name / FIXTURE.name).read_bytes() == content


def test_huge_output_is_stopped_and_its_feedback_stays_small(graded):
    row = graded["rows"]["huge_output"]
    assert row["status"] == "output" and float(row["score"]) == 0
    path = graded["out"] / "feedback" / "huge_output" / f"{FIXTURE.stem}.txt"
    assert f"more than {MAX_OUTPUT_MB} MB" in path.read_text()
    assert path.stat().st_size < 100_000


# --- the watchdog on its own (plain Python, no otter: fast) --------------------------------------


def _sandboxed(tmp_path, code, timeout=20, memory_mb=400, max_output_mb=1):
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "sandbox.py"), "--timeout",
                          str(timeout), "--memory-mb", str(memory_mb), "--max-output-mb",
                          str(max_output_mb), "--log", str(tmp_path / "log"), "--", sys.executable,
                          "-c", code], capture_output=True, text=True, timeout=timeout + 60)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout), (tmp_path / "log").read_text(errors="replace")


def test_sandbox_address_space_limit_raises_memory_error(tmp_path):
    report, log = _sandboxed(tmp_path, "x = []\nwhile True:\n    x.append(bytearray(10**7))")
    assert report["status"] == "ok" and report["returncode"] == 1 and "MemoryError" in log


def test_sandbox_memory_of_the_whole_tree_is_limited(tmp_path):
    # four processes of 150 MB each stay under the per-process limit, not under the tree's
    code = ("import os, time\nfor _ in range(3):\n    if os.fork() == 0:\n        break\n"
            "block = bytearray(150 * 2**20)\ntime.sleep(30)")
    report, _ = _sandboxed(tmp_path, code)
    assert report["status"] == "memory" and len(report["killed"]) == 4
    assert not any(psutil.pid_exists(pid) for pid in report["killed"])


def test_sandbox_stops_a_fork_loop_at_the_timeout(tmp_path):
    report, _ = _sandboxed(tmp_path, "import os, time\nfor _ in range(5):\n    os.fork()\n"
                                     "time.sleep(60)", timeout=3)
    assert report["status"] == "timeout" and len(report["killed"]) == 32
    assert report["seconds"] < 3 + 10
    assert not any(psutil.pid_exists(pid) for pid in report["killed"])


def test_sandbox_kills_daemonised_leftovers(tmp_path):
    code = ("import os, time\nfor _ in range(3):\n    if os.fork() == 0:\n        os.setsid()\n"
            "        if os.fork() == 0:\n            time.sleep(60)\n        os._exit(0)")
    report, _ = _sandboxed(tmp_path, code)
    assert report["status"] == "ok" and report["returncode"] == 0 and report["subreaper"]
    assert len(report["leftover"]) >= 3
    assert not any(psutil.pid_exists(pid) for pid in report["leftover"])


def test_sandbox_limits_output(tmp_path):
    report, _ = _sandboxed(tmp_path, "while True:\n    print('x' * 1000)")
    assert report["status"] == "output" and report["log_bytes"] <= 2**20


# --- the format checker (no otter run) -----------------------------------------------------------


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
