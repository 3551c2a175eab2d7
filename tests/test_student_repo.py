"""`make student-repo DEST=dir`: the course tree students get (grading/README.md, "The student
course tree").

The tree is built once (grading/release.py --student-repo, what the make target runs) from every
notebook in notebooks/. Checked: it has what students need and nothing of the instructor's (no
solution line, no hidden test, no instructor notebook, no right or wrong answers); no notebook
shows the source of a declared answer function before its exercise (for the notebooks that
follow the exercise contract: tests/test_exercises.py's NOT_YET_CONVERTED); each notebook's Colab
cell clones the student repository and installs what the notebook imports (a static comparison);
`make lab` in the tree serves its notebooks on 127.0.0.1 (`make -n`); its `make test` smoke test
passes; and the smallest course notebook with an exercise runs top to bottom unanswered.
"""

import ast
import importlib.metadata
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
from test_exercises import NOT_YET_CONVERTED

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"

pytestmark = pytest.mark.integration  # runs otter assign on every notebook (minutes)

if importlib.util.find_spec("otter") is None:
    skip_or_fail("otter-grader is not installed (pip install -e '.[grading]')")

release_py = load_grading_module("release")
harness_py = load_grading_module("harness")
EXERCISE_STEMS = [p.stem for p in release_py.find_exercise_notebooks(NOTEBOOKS)]
# The smallest course notebook with an exercise (fewest code cells), run unanswered below.
SMALLEST = min(EXERCISE_STEMS, key=lambda stem: (len([
    c for c in nbformat.read(NOTEBOOKS / f"{stem}.ipynb", as_version=4).cells
    if c.cell_type == "code"]), stem))


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    dest = tmp_path_factory.mktemp("student-repo")
    out = tmp_path_factory.mktemp("release")
    env = os.environ | {"MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks",
                          str(NOTEBOOKS), "--out", str(out), "--workers", "2", "--student-repo",
                          str(dest)], capture_output=True, text=True, env=env, timeout=1800)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    return dest


def _notebook(tree, stem):
    return nbformat.read(tree / "notebooks" / f"{stem}.ipynb", as_version=4)


def _text(path: Path) -> str:
    """A notebook's cells and metadata (the visible tests live there) as one string."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    return "\n".join(["".join(c["source"]) for c in nb["cells"]] + [json.dumps(nb["metadata"])])


def test_the_tree_has_what_students_need_and_nothing_of_the_instructors(tree):
    assert sorted(p.name for p in (tree / "notebooks").glob("*.ipynb")) == sorted(
        p.name for p in NOTEBOOKS.glob("*.ipynb"))
    for path in ["ilcourse/__init__.py", "ilcourse/exercises.py", "pyproject.toml",
                 "requirements/lock.txt", "README.md", "Makefile", "tests/test_smoke.py"]:
        assert (tree / path).is_file(), f"{path} is missing from the student tree"
    assert (tree / "README.md").read_text() == (ROOT / "grading" / "student_README.md").read_text()
    files = [p.relative_to(tree).as_posix() for p in tree.rglob("*") if p.is_file()]
    leaked = [f for f in files if f.startswith(("grading/", "book/", "benchmarks/", "artifacts/"))
              or f.endswith(".zip") or "right_answers" in f or "wrong_answers" in f
              or "__pycache__" in f]
    assert not leaked, f"instructor files in the student tree: {leaked[:10]}"


def test_no_solution_line_no_hidden_test_no_instructor_notebook(tree):
    problems = []
    for stem in EXERCISE_STEMS:
        master = nbformat.read(NOTEBOOKS / f"{stem}.ipynb", as_version=4)
        student = _notebook(tree, stem)
        text = _text(tree / "notebooks" / f"{stem}.ipynb")
        for marker in ("# BEGIN SOLUTION", "# END SOLUTION", "# HIDDEN", "# BEGIN QUESTION",
                       "# BEGIN TESTS"):
            if marker in text:
                problems.append(f"{stem}: {marker!r} is in the student notebook")
        if "otter" not in student.metadata or not any(
                "otter_answer_cell" in c.metadata.get("tags", []) for c in student.cells):
            problems.append(f"{stem}: not a student release (no otter metadata or answer cell)")
        shown = {s for c in master.cells if c.cell_type == "code" and not c.source.startswith(
            "# HIDDEN") for s in _statements(c.source)}
        solution_cells = [c for c in master.cells if c.cell_type == "code" and _solution_lines(c.source)]
        elsewhere = "\n".join(c.source for c in master.cells if c not in solution_cells
                              and not c.source.startswith("# HIDDEN"))
        for cell in master.cells:
            if cell.cell_type != "code":
                continue
            if cell.source.startswith("# HIDDEN"):
                for statement in set(_statements(cell.source)) - shown:
                    # a statement the visible cells also have (nested in a loop or a `with`:
                    # `_loss.backward()`) is no leak
                    if len(statement) > 12 and statement in text and statement not in elsewhere:
                        problems.append(f"{stem}: a hidden test's line is in the release: "
                                        f"{statement[:80]}")
            for line in _solution_lines(cell.source):
                # a line the instructor notebook also shows elsewhere (the worked form after the
                # exercise) is no leak of the solution cell
                if line in text and line not in elsewhere:
                    problems.append(f"{stem}: a solution line is in the release: {line[:80]}")
    assert not problems, "\n".join(problems)


def _statements(source: str) -> list[str]:
    try:
        return [ast.unparse(node) for node in ast.parse(harness_py._python(source)).body]
    except SyntaxError:
        return []


def _solution_lines(cell_source: str) -> list[str]:
    lines = harness_py.solution_lines(cell_source)
    # short or generic lines (`return x`, `)`) are no evidence of a leak
    return [line for line in lines if len(line) > 15 and not line.startswith(("#", "return "))]


def test_no_student_notebook_has_outputs(tree):
    with_outputs = [p.name for p in (tree / "notebooks").glob("*.ipynb")
                    if any(c.get("outputs") for c in nbformat.read(p, as_version=4).cells
                           if c.cell_type == "code")]
    assert not with_outputs, with_outputs


@pytest.mark.parametrize("stem", [s for s in EXERCISE_STEMS if s not in NOT_YET_CONVERTED])
def test_no_answer_function_in_sight_before_its_exercise(tree, stem):
    functions = release_py.answer_functions_of(stem)
    student = _notebook(tree, stem)
    problems = []
    for question, targets in functions.items():
        check = next((i for i, c in enumerate(student.cells)
                      if c.cell_type == "code" and f'grader.check("{question}")' in c.source), None)
        assert check is not None, f"{stem}: no grader.check cell for {question}"
        for index, cell in enumerate(student.cells[:check]):
            if cell.cell_type == "code":
                problems += [f"{stem} cell {index}: {leak}"
                             for leak in harness_py.answer_leaks(cell.source, targets)]
    assert not problems, "\n".join(problems)


def _covered_distributions(extras: list[str]) -> set[str]:
    """Every distribution that installing the package with ``extras`` brings (transitively)."""
    def name(requirement):
        return re.split(r"[\s\[<>=!~;(]", requirement.strip(), maxsplit=1)[0].lower().replace(
            "_", "-")

    todo = [name(r) for r in importlib.metadata.requires("ilcourse") or []
            if "extra ==" not in r or any(f'extra == "{e}"' in r for e in extras)]
    seen = set()
    while todo:
        dist = todo.pop()
        if dist in seen:
            continue
        seen.add(dist)
        try:
            requires = importlib.metadata.requires(dist) or []
        except importlib.metadata.PackageNotFoundError:
            continue
        todo += [name(r) for r in requires if "extra ==" not in r]
    return seen


# Modules a notebook may import that Colab's kernel itself provides.
COLAB_PROVIDED = {"IPython", "google", "ipykernel"}


@pytest.mark.parametrize("stem", [p.stem for p in sorted(NOTEBOOKS.glob("*.ipynb"))])
def test_colab_cell_clones_the_student_repository_and_installs_what_the_notebook_imports(tree, stem):
    nb = _notebook(tree, stem)
    setup = next(c for c in nb.cells if c.cell_type == "code")
    assert not setup.source.startswith("# Initialize Otter"), (
        "the set-up cell must come before otter's `import otter` cell (on Colab it installs otter)")
    url = release_py.student_repository()
    assert f'COURSE_REPO = "{url}"' in setup.source, setup.source[:600]
    match = re.search(r'!git clone -q \{COURSE_REPO\} \{COURSE_DIR\} && pip install -q -e '
                      r'"\{COURSE_DIR\}(?:\[([\w,-]*)\])?"([^\n]*)', setup.source)
    assert match, f"no clone-and-install line in the Colab block:\n{setup.source[:600]}"
    extras = [e for e in (match.group(1) or "").split(",") if e]
    # packages the line installs besides the course (e.g. a widget library), and what they bring
    more = [word.lower() for word in match.group(2).split() if not word.startswith("-")]
    covered = _covered_distributions(extras) | set(more)
    distributions = importlib.metadata.packages_distributions()
    missing = {}
    for module in release_py.imported_modules(nb) - COLAB_PROVIDED:
        names = {d.lower().replace("_", "-") for d in distributions.get(module, [module])}
        if not names & covered:
            missing[module] = sorted(names)
    assert not missing, (f"{stem} imports modules its Colab cell does not install "
                         f"(extras {extras}): {missing}")
    if stem in EXERCISE_STEMS:
        assert "grading" in extras, "grader.check needs otter-grader: the `grading` extra"


def _dry_run(tree, target) -> str:
    # Without the parent make's variables: under `make test`, MAKELEVEL makes a child make print
    # "Entering/Leaving directory" lines around its output.
    env = {k: v for k, v in os.environ.items() if k not in ("MAKELEVEL", "MAKEFLAGS", "MFLAGS")}
    run = subprocess.run(["make", "--no-print-directory", "-n", target], cwd=tree, capture_output=True,
                         text=True, timeout=60, env=env)
    assert run.returncode == 0, run.stderr
    return run.stdout


def test_make_lab_in_the_tree_serves_its_notebooks_on_loopback(tree):
    lab = [line for line in _dry_run(tree, "lab").splitlines() if "jupyter lab" in line]
    assert len(lab) == 1, lab
    assert "--ServerApp.ip=127.0.0.1" in lab[0] and "--ServerApp.root_dir=notebooks" in lab[0]
    assert "tests/test_smoke.py" in _dry_run(tree, "test").splitlines()[-1]


def test_make_test_smoke_test_passes_in_the_tree(tree):
    """What `make test` runs, with this interpreter (the tree's own `make setup` would install)."""
    env = os.environ | {"MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, "tests/test_smoke.py"], cwd=tree, capture_output=True,
                         text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert run.stdout.count("ok      test_") == 4, run.stdout


def test_the_smallest_student_notebook_runs_top_to_bottom_unanswered(tree):
    stem = SMALLEST
    code = ("import sys, nbformat\n"
            "from nbclient import NotebookClient\n"
            f"nb = nbformat.read('{stem}.ipynb', as_version=4)\n"
            "NotebookClient(nb, timeout=600, kernel_name='python3').execute()\n"
            "checks = [c for c in nb.cells if c.cell_type == 'code' and 'grader.check(' in c.source]\n"
            "text = [''.join(o.get('text', '') + str(o.get('data', {}).get('text/plain', ''))\n"
            "        for o in c.outputs) for c in checks]\n"
            "print(len(checks), sum('failed' in t.lower() for t in text))\n")
    env = os.environ | {"MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    run = subprocess.run([sys.executable, "-c", code], cwd=tree / "notebooks", capture_output=True,
                         text=True, env=env, timeout=900)
    assert run.returncode == 0, f"{stem} does not run unanswered:\n{run.stderr[-3000:]}"
    n_checks, n_failed = map(int, run.stdout.split()[-2:])
    assert n_checks >= 1 and n_failed == n_checks, (
        f"{stem}: {n_failed} of {n_checks} grader.check cells report a failure on the unanswered "
        "release (each should)")
