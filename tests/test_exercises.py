"""Every notebook's "Your turn" exercises, checked in-process by grading/harness.py.

For each notebook in notebooks/ with `# BEGIN QUESTION` cells, one fresh interpreter runs the
notebook's set-up cell once, then per question the solution cell and each test cell (visible and
hidden), each answer from a fresh copy of the set-up's namespace (grading/README.md: an exercise
runs after only the set-up cell), every test under `forbid_package` of the question's declared
answer functions. No notebook is executed: nbval does that once in `make test`.

Checked for every exercise notebook:
  (a) the instructor solution passes every test;
  (b) the unanswered stub (otter's release of the solution cell) fails every test;
  (c) each wrong answer in grading/wrong_answers/<stem>.py loses points (fails a test).
Checked for every exercise notebook whose stem is NOT in ``NOT_YET_CONVERTED`` (the exercise
contract of grading/README.md, "Answer functions, right and wrong answers"):
  (d) at least 8 wrong answers per question, of at least 8 distinct classes, each description
      starting with its class tag in brackets (``[axis] ...``), one of them ``[package-call]``;
  (e) at least 2 right answers per question in grading/right_answers/<stem>.py, each passing
      every test;
  (f) the first test cell is visible and runs the student's function under
      ``forbid_package`` of exactly ``ANSWER_FUNCTIONS[question]``, and the automatic
      package-calling answer (the solution's signature, calling the first answer function) fails
      it with the guard's message;
  (g) no code cell before the question's `# END QUESTION` (the set-up cell included) imports an
      answer function or its module, or shows its source (checked from the notebook's cells);
  (h) no code cell after the exercise uses or rebinds the student's function (the solution
      cell's ``def`` name).

``NOT_YET_CONVERTED``: the notebooks whose exercises do not follow that contract yet. They are
held to (a)-(c) and to the older minimum of 3 wrong answers only. A notebook leaves the set when
its exercises are converted; then (d)-(h) hold for it. The set is the ONE place that says which
notebooks are exempt (tests/test_student_repo.py reads it too); it must end up empty.
Every check is also verified on the grading fixture (tests/fixtures/grading/), which follows
the whole contract, together with broken copies of it that each check must catch.
"""

import functools
import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import load_grading_module, skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
WRONG_ANSWERS = ROOT / "grading" / "wrong_answers"
RIGHT_ANSWERS = ROOT / "grading" / "right_answers"
FIXTURES = ROOT / "tests" / "fixtures" / "grading"
FIXTURE = FIXTURES / "grading_fixture.ipynb"

# The notebooks held to (a)-(c) only (module docstring). Empty it one stem at a time.
NOT_YET_CONVERTED: set[str] = set()
MIN_WRONG_ANSWERS = 8
MIN_WRONG_ANSWERS_NOT_YET_CONVERTED = 3
MIN_RIGHT_ANSWERS = 2
TAG = re.compile(r"^\[([a-z][a-z0-9-]*)\]\s")
# The classes of grading/README.md; a tag outside this list is allowed when none fits.
KNOWN_TAGS = {"package-call", "sign", "convention", "axis", "mean-vs-sum", "boundary", "randomness",
              "stability", "off-by-one", "heterogeneous-batch", "missing-term", "formula", "shape",
              "dtype"}

# Starts fresh interpreters (conftest.py: integration tests run in make test, not test-fast).
pytestmark = pytest.mark.integration

if importlib.util.find_spec("otter") is None:
    skip_or_fail("otter-grader is not installed (pip install -e '.[grading]')")


release_py = load_grading_module("release")
harness_py = load_grading_module("harness")
EXERCISE_NOTEBOOKS = release_py.find_exercise_notebooks(NOTEBOOKS)


def run_harness(notebook: Path, wrong_answers: Path = WRONG_ANSWERS,
                right_answers: Path = RIGHT_ANSWERS) -> dict:
    """grading/harness.py in a fresh interpreter (one notebook's set-up cannot leak into another)."""
    env = os.environ | {"MPLBACKEND": "Agg", "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "harness.py"), str(notebook),
                          "--wrong-answers", str(wrong_answers), "--right-answers",
                          str(right_answers)], capture_output=True, text=True,
                         env=env, cwd=notebook.parent, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["setup_error"] is None, (
        f"{notebook.name}: the set-up cell (first code cell) failed: {report['setup_error']}")
    return report


@functools.cache
def report_of(stem: str) -> dict:
    if stem == FIXTURE.stem:
        return run_harness(FIXTURE, FIXTURES / "wrong_answers", FIXTURES / "right_answers")
    return run_harness(NOTEBOOKS / f"{stem}.ipynb")


def notebook_of(stem: str):
    path = FIXTURE if stem == FIXTURE.stem else NOTEBOOKS / f"{stem}.ipynb"
    return nbformat.read(path, as_version=4)


def _failures(question, key):
    return "\n".join(m[-800:] for m in question["messages"][key] if m)


STEMS = [path.stem for path in EXERCISE_NOTEBOOKS]
# The fixture is held to every check, so each check is seen to work before notebooks rely on it.
CONVERTED = [stem for stem in STEMS if stem not in NOT_YET_CONVERTED] + [FIXTURE.stem]
ALL = STEMS + [FIXTURE.stem]


def test_not_yet_converted_names_only_exercise_notebooks():
    assert NOT_YET_CONVERTED <= set(STEMS), (
        f"NOT_YET_CONVERTED names notebooks without exercises: {sorted(NOT_YET_CONVERTED - set(STEMS))}")


@pytest.mark.parametrize("stem", STEMS)
def test_exercise_cells_follow_the_format(stem):
    release_py.check_format(notebook_of(stem), stem)


# --- (a)-(c): every exercise notebook -----------------------------------------------------------


@pytest.mark.parametrize("stem", ALL)
def test_instructor_solution_passes_every_test(stem):
    for question in report_of(stem)["questions"]:
        assert question["tests"], f"{stem}:{question['name']} has no test"
        assert all(question["solution"]), (
            f"{stem}:{question['name']}: the solution fails tests {question['solution']} after only "
            f"the set-up cell, under forbid_package{tuple(question['answer_functions'])}:\n"
            f"{_failures(question, 'solution')}")


@pytest.mark.parametrize("stem", ALL)
def test_unanswered_stub_fails_every_test(stem):
    for question in report_of(stem)["questions"]:
        assert not any(question["stub"]), (
            f"{stem}:{question['name']}: the released stub passes tests {question['stub']} "
            "(a test that passes without an answer gives free points; the package-call test must "
            "also check that the function returned a value: `assert _value is not None, ...`)")


@pytest.mark.parametrize("stem", ALL)
def test_each_wrong_answer_loses_points(stem):
    report = report_of(stem)
    assert not report["unknown_questions"], (
        f"{report['wrong_answers_file']} / {report['right_answers_file']} list questions the "
        f"notebook does not have: {report['unknown_questions']}")
    passing = [f"{stem}:{q['name']}: {label!r}" for q in report["questions"]
               for label, passed in q["wrong"].items() if all(passed)]
    assert not passing, "wrong answers that pass every test (add a test they fail):\n" + "\n".join(
        passing)


def test_not_yet_converted_notebooks_list_three_wrong_answers():
    missing = [f"{stem}:{q['name']} has {len(q['wrong'])}" for stem in sorted(NOT_YET_CONVERTED)
               if stem in STEMS for q in report_of(stem)["questions"]
               if len(q["wrong"]) < MIN_WRONG_ANSWERS_NOT_YET_CONVERTED]
    assert not missing, (f"questions with fewer than {MIN_WRONG_ANSWERS_NOT_YET_CONVERTED} wrong "
                         "answers in grading/wrong_answers/<notebook stem>.py:\n" + "\n".join(missing))


# --- (d)-(h): converted notebooks and the fixture ------------------------------------------------


def wrong_answer_classes(labels) -> tuple[set, list]:
    """(the class tags, the labels without a tag) of a question's wrong answers."""
    tags, untagged = set(), []
    for label in labels:
        match = TAG.match(label)
        if match:
            tags.add(match.group(1))
        else:
            untagged.append(label)
    return tags, untagged


@pytest.mark.parametrize("stem", CONVERTED)
def test_eight_wrong_answers_of_eight_classes(stem):
    problems = []
    for q in report_of(stem)["questions"]:
        tags, untagged = wrong_answer_classes(q["wrong"])
        where = f"{stem}:{q['name']}"
        if len(q["wrong"]) < MIN_WRONG_ANSWERS:
            problems.append(f"{where}: {len(q['wrong'])} wrong answers, at least "
                            f"{MIN_WRONG_ANSWERS} needed")
        if untagged:
            problems.append(f"{where}: descriptions without a class tag first, e.g. '[axis] ...': "
                            f"{untagged}")
        if len(tags) < MIN_WRONG_ANSWERS:
            problems.append(f"{where}: {len(tags)} distinct classes {sorted(tags)}, at least "
                            f"{MIN_WRONG_ANSWERS} needed")
        if "package-call" not in tags:
            problems.append(f"{where}: no [package-call] wrong answer (one that only calls ilcourse)")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("stem", CONVERTED)
def test_right_answers_pass_every_test(stem):
    report, problems = report_of(stem), []
    for q in report["questions"]:
        where = f"{stem}:{q['name']}"
        if len(q["right"]) < MIN_RIGHT_ANSWERS:
            problems.append(f"{where}: {len(q['right'])} right answers in "
                            f"{report['right_answers_file'] or 'grading/right_answers/' + stem + '.py'}"
                            f", at least {MIN_RIGHT_ANSWERS} needed")
        for label, passed in q["right"].items():
            if not all(passed):
                problems.append(f"{where}: the right answer {label!r} fails tests {passed} (a test "
                                f"that fails a correct answer):\n{_failures(q, 'right:' + label)}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("stem", CONVERTED)
def test_first_test_is_the_package_call_test_and_fails_a_package_call(stem):
    problems = []
    for q in report_of(stem)["questions"]:
        where = f"{stem}:{q['name']}"
        if not q["answer_functions"]:
            problems.append(f"{where}: no ANSWER_FUNCTIONS declared in grading/right_answers/"
                            f"{stem}.py")
            continue
        if q["answer_functions_error"]:
            problems.append(f"{where}: {q['answer_functions_error']}")
            continue
        first_test = [p for p in q["static_problems"] if p.startswith(("the first test", "has no"))]
        problems += [f"{where}: {p}" for p in first_test]
        passed = q["package_call"]
        message = q["messages"]["package_call"][0] if q["messages"].get("package_call") else ""
        if passed is None or passed[0] or "PackageAnswerCalled" not in message:
            problems.append(f"{where}: the answer that only calls {q['answer_functions'][0]} does "
                            f"not fail the first test with PackageAnswerCalled:\n{message[-800:]}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("stem", CONVERTED)
def test_no_answer_function_in_sight_before_the_exercise_ends(stem):
    problems = [f"{stem}:{q['name']}: {p}" for q in report_of(stem)["questions"]
                for p in q["static_problems"] if " imports " in p or "source of" in p]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("stem", CONVERTED)
def test_no_later_cell_uses_the_students_function(stem):
    problems = [f"{stem}:{q['name']}: {p}" for q in report_of(stem)["questions"]
                for p in q["static_problems"] if "after the exercise" in p]
    assert not problems, "\n".join(problems)


# --- the harness itself, on the grading fixture --------------------------------------------------


def test_harness_on_the_fixture():
    questions = {q["name"]: q for q in report_of(FIXTURE.stem)["questions"]}
    assert list(questions) == ["discounted_return", "squared_error"]
    assert [t["hidden"] for t in questions["discounted_return"]["tests"]] == [False, False, True,
                                                                              True, True]
    assert questions["discounted_return"]["function"] == "discounted_return"
    assert questions["squared_error"]["answer_functions"] == ["ilcourse.stats:action_errors"]
    for question in questions.values():
        assert all(question["solution"]) and not any(question["stub"])
        assert all(all(passed) for passed in question["right"].values())
        assert question["static_problems"] == []
        # the package-call answers fail every test: every test runs under the guard
        assert question["package_call"] == [False] * len(question["tests"])
        (label,) = [k for k in question["wrong"] if k.startswith("[package-call]")]
        assert not any(question["wrong"][label])
    # the visible test's teaching message reaches the report
    text = "".join(questions["squared_error"]["messages"]["wrong:[mean-vs-sum] sum over the batch "
                                                         "instead of the mean"])
    assert "weighs the 2 samples equally" in text and "got 11 where 5.5 was expected" in text


def test_harness_controls_right_answers_as_wrong_a_package_call_as_right_unknown_names(tmp_path):
    """The controls, in one harness run: right answers listed as wrong pass every test (so (c)
    can fail); an answer calling the package fails every test, hidden ones too, because every test
    runs under forbid_package; an answer function that cannot be resolved is reported; a question
    the notebook does not have is reported."""
    from runpy import run_path

    right = run_path(str(FIXTURES / "right_answers" / "grading_fixture.py"))["RIGHT_ANSWERS"]
    (tmp_path / "wrong").mkdir()
    (tmp_path / "right").mkdir()
    (tmp_path / "wrong" / "grading_fixture.py").write_text(
        "WRONG_ANSWERS = " + repr({q: {"right": next(iter(a.values()))} for q, a in right.items()})
        + "\nWRONG_ANSWERS['no_such_question'] = {}\n")
    calls_gae = next(v for k, v in _fixture_wrong()["discounted_return"].items()
                     if k.startswith("[package-call]"))
    (tmp_path / "right" / "grading_fixture.py").write_text(
        "ANSWER_FUNCTIONS = {'discounted_return': ['ilcourse.algos.ppo:gae'], "
        "'squared_error': ['ilcourse.stats:no_such_function']}\n"
        f"RIGHT_ANSWERS = {{'discounted_return': {{'calls gae': {calls_gae!r}}}}}\n")
    report = run_harness(FIXTURE, tmp_path / "wrong", tmp_path / "right")
    assert report["unknown_questions"] == ["no_such_question"]
    assert all(all(q["wrong"]["right"]) for q in report["questions"])
    questions = {q["name"]: q for q in report["questions"]}
    assert questions["discounted_return"]["right"]["calls gae"] == [False] * 5
    assert "write it yourself" in questions["discounted_return"]["messages"]["right:calls gae"][3]
    assert "no_such_function" in questions["squared_error"]["answer_functions_error"]


def test_harness_fails_a_test_that_prints_and_a_solution_that_needs_later_cells(tmp_path):
    nb = nbformat.read(FIXTURE, as_version=4)
    for cell in nb.cells:
        if cell.source.startswith("# visible: three rewards"):
            cell.source += "\nprint(value)"  # otter's doctest expects no output
        if cell.source.startswith("def squared_error"):
            cell.source = cell.source.replace("return float(per_sample.mean())",
                                              "return float(per_sample.mean()) + 0 * means.sum()")
    nbformat.write(nb, tmp_path / "broken.ipynb")
    questions = {q["name"]: q for q in run_harness(tmp_path / "broken.ipynb", tmp_path,
                                                   tmp_path)["questions"]}
    assert questions["discounted_return"]["solution"] == [True, False, True, True, True]
    assert questions["squared_error"]["solution"] == [False] * 5  # `means` is not set-up
    assert "NameError" in "".join(questions["squared_error"]["messages"]["solution"])


def _fixture_wrong() -> dict:
    from runpy import run_path

    return run_path(str(FIXTURES / "wrong_answers" / "grading_fixture.py"))["WRONG_ANSWERS"]


# --- the checks (d)-(h) catch what they must, on broken copies of the fixture --------------------


def _static(nb) -> dict:
    from runpy import run_path

    functions = run_path(str(FIXTURES / "right_answers" / "grading_fixture.py"))["ANSWER_FUNCTIONS"]
    return harness_py.static_problems(nb, functions)


def _with_cell(source: str, where: int):
    nb = nbformat.read(FIXTURE, as_version=4)
    nb.cells.insert(where, nbformat.v4.new_code_cell(source))
    return nb


def _end_of(nb, question: str) -> int:
    _, questions = harness_py.parse(nb)
    return next(q["end"] for q in questions if q["name"] == question)


@pytest.mark.parametrize("source", [
    "from ilcourse.algos import ppo",
    "import ilcourse.algos.ppo as p",
    "from ilcourse.algos.ppo import gae as g",
    "import inspect\nprint(inspect.getsource(ppo.gae))",
    "from inspect import getsource\nsource = getsource(gae)",
    "ppo.gae??",
])
def test_static_check_finds_an_answer_function_before_the_exercise(source):
    for where in (1, 3):  # in the set-up cell's place and in an ordinary cell before the exercise
        found = _static(_with_cell(source, where))["discounted_return"]
        assert any(" imports " in p or "source of" in p for p in found), (source, found)
    # after the exercise (where the notebook moves on with the package's version) it is allowed
    nb = nbformat.read(FIXTURE, as_version=4)
    nb.cells.insert(_end_of(nb, "discounted_return") + 1, nbformat.v4.new_code_cell(source))
    assert _static(nb)["discounted_return"] == []


def test_static_check_lets_other_package_imports_pass():
    nb = _with_cell("import ilcourse\nfrom ilcourse.algos.ppo import make_envs\n"
                    "from ilcourse import stats as statistics_module_is_another_target", 1)
    found = _static(nb)
    assert found["discounted_return"] == []
    assert any("ilcourse.stats" in p for p in found["squared_error"])  # squared_error's module


@pytest.mark.parametrize("source, word", [
    ("x = discounted_return([1.0], 0.5)", "uses"),
    ("returns = list(map(discounted_return, [[1.0]], [0.5]))", "uses"),
    ("def discounted_return(rewards, gamma):\n    return 0.0", "rebinds"),
    ("from ilcourse.algos.ppo import gae as discounted_return", "rebinds"),
])
def test_static_check_finds_a_later_cell_using_the_students_function(source, word):
    nb = nbformat.read(FIXTURE, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(source))
    found = _static(nb)["discounted_return"]
    assert any("after the exercise" in p and word in p for p in found), found


@pytest.mark.parametrize("change, expected", [
    (lambda s: "# HIDDEN\n" + s.split("\n", 1)[1], "the first test is hidden"),
    (lambda s: s.replace('"ilcourse.algos.ppo:gae"', '"ilcourse.algos.ppo:gae", '
                                                     '"ilcourse.stats:action_errors"'),
     "must name exactly"),
    (lambda s: s.replace("with forbid_package", "if True or forbid_package"), "does not run"),
    (lambda s: s.replace("_value = discounted_return(np.ones(3), 0.5)", "_value = 1.0"),
     "does not call discounted_return"),
])
def test_static_check_finds_a_wrong_package_call_test(change, expected):
    nb = nbformat.read(FIXTURE, as_version=4)
    (cell,) = [c for c in nb.cells if 'forbid_package("ilcourse.algos.ppo:gae")' in c.source]
    cell.source = change(cell.source)
    found = _static(nb)["discounted_return"]
    assert any(expected in p for p in found), found


def test_package_call_answer_keeps_the_signature():
    source = "def f(a, b=2, *rest, key=None, **extra):\n    # BEGIN SOLUTION\n    return a\n"
    answer = harness_py.package_call_answer(source, "ilcourse.algos.ppo:gae", "f")
    assert answer.startswith("def f(a, b=2, *rest, key=None, **extra):")
    assert "return _target(a, b, *rest, key=key, **extra)" in answer
    namespace = {}
    exec(answer, namespace)  # noqa: S102 - our own generated source
    with pytest.raises(TypeError):  # without the guard: gae called with the wrong arguments
        namespace["f"](1)
    klass = harness_py.package_call_answer("class Mixture:\n    pass\n",
                                           "ilcourse.algos.dagger:MixturePolicy.act", "Mixture")
    namespace = {}
    exec(klass, namespace)  # noqa: S102
    assert namespace["Mixture"].__name__ == "MixturePolicy"


def test_wrong_answer_classes_reads_the_tags():
    tags, untagged = wrong_answer_classes(["[axis] per row", "[axis] again", "[off-by-one] T+1",
                                           "no tag", "[Axis] upper case"])
    assert tags == {"axis", "off-by-one"} and untagged == ["no tag", "[Axis] upper case"]
    assert KNOWN_TAGS >= tags
