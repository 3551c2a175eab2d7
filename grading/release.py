"""Build the student release of every notebook that has "Your turn" exercises.

    python grading/release.py [--notebooks notebooks] [--out artifacts]

For each notebook with a ``# BEGIN QUESTION`` raw cell (the format is in grading/README.md), this
checks the exercise cells, adds otter's ``# ASSIGNMENT CONFIG`` cell
(grading/assignment_config.yaml, named after the notebook) and runs ``otter assign``, which
strips solutions and hidden tests.
Output, under --out:

    student/NN_topic.ipynb      the notebook students get
    autograder/NN_topic.zip     every test, hidden ones included, for `otter run` / Gradescope
    otter/NN_topic/             otter assign's raw output (its autograder notebook has solutions)

    python grading/release.py --student-repo DEST      (make student-repo DEST=folder)

also writes the course tree students get into DEST (:func:`write_student_repo`): every notebook
as students get it (the release of those with exercises, the others as they are), each with its
Colab set-up cell pointing at the student repository (``[tool.ilcourse] student_repository`` in
pyproject.toml) and installing the extras the notebook imports; the package; pyproject.toml and
the lock; the student README, Makefile (``make lab``, ``make test``) and smoke test.

In the autograder, every test of a question but its first (the visible package-call test, which
has its own guard) runs under ``forbid_package`` of the question's ``ANSWER_FUNCTIONS``
(grading/right_answers/<stem>.py), so an answer that calls the package loses every test, hidden
ones included, when otter grades it too; the package-call test itself is worth 0 points.
"""

import argparse
import ast
import importlib.metadata
import os
import re
import runpy
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat
import yaml

GRADING_DIR = Path(__file__).resolve().parent
ROOT = GRADING_DIR.parent
ASSIGNMENT_CONFIG = GRADING_DIR / "assignment_config.yaml"
RIGHT_ANSWERS = GRADING_DIR / "right_answers"
STUDENT_TREE = GRADING_DIR / "student_tree"
# Until pyproject.toml has `[tool.ilcourse] student_repository = "..."`, the release uses this.
DEFAULT_STUDENT_REPOSITORY = "https://github.com/ilcourse/ilcourse-student"


def _first_line(cell) -> str:
    lines = cell.source.strip().splitlines()
    return lines[0].strip() if lines else ""


def is_marker(cell, marker: str) -> bool:
    """A raw cell whose first line is ``# <marker>`` (otter matches case-insensitively)."""
    return cell.cell_type == "raw" and bool(
        re.fullmatch(rf"#\s*{marker}", _first_line(cell), flags=re.IGNORECASE)
    )


def has_exercises(nb) -> bool:
    return any(is_marker(cell, "BEGIN QUESTION") for cell in nb.cells)


def find_exercise_notebooks(notebooks_dir: Path) -> list[Path]:
    """Every ``*.ipynb`` directly in ``notebooks_dir`` with at least one exercise, sorted."""
    return [path for path in sorted(Path(notebooks_dir).glob("*.ipynb"))
            if has_exercises(nbformat.read(path, as_version=4))]


# Calls that return None, so doctest shows nothing: list/dict mutators, backward, assert_*.
SILENT_CALLS = {"append", "extend", "insert", "update", "clear", "sort", "reverse", "backward",
                "zero_grad"}


def _shows_a_value(node) -> bool:
    """Whether an expression statement may print in a doctest (any value but None is shown)."""
    if not isinstance(node.value, ast.Call):
        return True
    func = node.value.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    return name in {"print", "display"} or not (name in SILENT_CALLS or name.startswith("assert"))


def _check_test_cell(cell, where: str) -> None:
    """The doctest gotchas of otter's test cells (README rules 1 and 2)."""
    first = _first_line(cell)
    if "hidden" in first.lower() and first.upper() != "# HIDDEN":
        raise ValueError(f"{where}: a hidden test's first line must be exactly '# HIDDEN', "
                         f"got {first!r} (a visible test's first line must not say 'hidden')")
    # Test cells are doctests compared with the (empty) saved output: a value shown anywhere,
    # even inside a for loop, fails them. Function bodies do not print their expressions.
    def walk(nodes):
        for node in nodes:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                continue
            if isinstance(node, ast.Expr) and _shows_a_value(node):
                raise ValueError(f"{where}: test cells must not print or show a value, got line "
                                 f"{node.lineno}: {ast.unparse(node)!r}; assign it "
                                 "(`_ = ...`) or use assert")
            for field in ("body", "orelse", "finalbody", "handlers"):
                walk(getattr(node, field, []))

    walk(ast.parse(cell.source).body)


def check_format(nb, name: str) -> list[str]:
    """Check the exercise cells of notebook ``name``; return the question names.

    Raises ValueError naming the cell and the rule of grading/README.md that it breaks.
    """
    questions, question, block = [], None, None
    for index, cell in enumerate(nb.cells):
        where = f"{name}, cell {index}"
        if is_marker(cell, "ASSIGNMENT CONFIG"):
            raise ValueError(f"{where}: do not write '# ASSIGNMENT CONFIG'; make student adds it")
        if is_marker(cell, "BEGIN QUESTION"):
            config = yaml.safe_load(cell.source.split("\n", 1)[1] if "\n" in cell.source else "")
            if not isinstance(config, dict) or "name" not in config or "points" not in config:
                raise ValueError(f"{where}: '# BEGIN QUESTION' needs YAML with 'name' and "
                                 f"'points', got {config!r}")
            if config["name"] in questions:
                raise ValueError(f"{where}: question name {config['name']!r} is used twice")
            question = {"name": config["name"], "solution": False, "visible": 0, "hidden": 0}
            questions.append(config["name"])
        elif is_marker(cell, "END QUESTION"):
            if question is None:
                raise ValueError(f"{where}: '# END QUESTION' without '# BEGIN QUESTION'")
            if not question["solution"]:
                raise ValueError(f"{where}: question {question['name']!r} has no code cell "
                                 "with '# BEGIN SOLUTION' ... '# END SOLUTION' lines in a "
                                 "SOLUTION block")
            if not (question["visible"] and question["hidden"]):
                raise ValueError(f"{where}: question {question['name']!r} needs at least one "
                                 f"visible and one hidden test, got {question['visible']} "
                                 f"visible and {question['hidden']} hidden")
            question = None
        elif cell.cell_type == "raw" and _first_line(cell).startswith("#"):
            match = re.fullmatch(r"#\s*(BEGIN|END)\s+(SOLUTION|TESTS)", _first_line(cell), re.I)
            if match:
                block = match.group(2).upper() if match.group(1).upper() == "BEGIN" else None
        elif cell.cell_type == "code" and question is not None and block == "SOLUTION":
            question["solution"] |= "# BEGIN SOLUTION" in cell.source or "# SOLUTION" in cell.source
        elif cell.cell_type == "code" and question is not None and block == "TESTS":
            _check_test_cell(cell, where)
            question["hidden" if _first_line(cell).upper() == "# HIDDEN" else "visible"] += 1
    if question is not None:
        raise ValueError(f"{name}: question {question['name']!r} has no '# END QUESTION' cell")
    return questions


def answer_functions_of(stem: str, right_answers_dir: Path = RIGHT_ANSWERS) -> dict:
    """``ANSWER_FUNCTIONS`` of grading/right_answers/<stem>.py ({} without the file)."""
    path = Path(right_answers_dir) / f"{stem}.py"
    return runpy.run_path(str(path)).get("ANSWER_FUNCTIONS", {}) if path.is_file() else {}


def guarded_test(source: str, targets) -> str:
    """A test cell's source that runs under ``forbid_package(*targets)``: its first line (the
    visibility comment) stays first, the rest moves into the ``with`` block."""
    first, _, rest = source.partition("\n")
    head, body = (first, rest) if first.lstrip().startswith("#") else ("", source)
    indented = "\n".join("    " + line if line.strip() else line for line in body.split("\n"))
    guard = ("from ilcourse.exercises import forbid_package as _forbid_package\n"
             f"with _forbid_package({', '.join(map(repr, targets))}):\n{indented}")
    return f"{head}\n{guard}" if head else guard


def with_guarded_tests(nb, answer_functions: dict):
    """A copy of ``nb`` for otter assign: each question's tests but the first (the package-call
    test) run under the guard of its answer functions, and the first is worth 0 points."""
    nb = nbformat.from_dict(nb)
    question, block, seen, points = None, None, 0, None
    for cell in nb.cells:
        if is_marker(cell, "BEGIN QUESTION"):
            config = yaml.safe_load(cell.source.split("\n", 1)[1])
            question, points, seen = config["name"], config.get("points"), 0
        elif is_marker(cell, "END QUESTION"):
            question = None
        elif cell.cell_type == "raw":
            match = re.fullmatch(r"#\s*(BEGIN|END)\s+(SOLUTION|TESTS)", _first_line(cell), re.I)
            if match:
                block = match.group(2).upper() if match.group(1).upper() == "BEGIN" else None
        elif cell.cell_type == "code" and question is not None and block == "TESTS":
            seen += 1
            if seen > 1 and answer_functions.get(question):
                cell.source = guarded_test(cell.source, answer_functions[question])
            elif answer_functions.get(question) and isinstance(points, (int, float)):
                # The package-call test scores nothing itself: an answer that merely returns
                # something does not earn points by not calling the package. (A question with
                # a list of points per test sets the package-call test's points itself.)
                cell.source = ('""" # BEGIN TEST CONFIG\npoints: 0\n""" # END TEST CONFIG\n'
                               + cell.source)
    return nb


def with_assignment_config(nb, name: str):
    """A copy of ``nb`` that starts with otter's assignment config cell, named ``name``."""
    config = yaml.safe_load(ASSIGNMENT_CONFIG.read_text()) | {"name": name}
    nb = nbformat.from_dict(nb)
    config_yaml = yaml.safe_dump(config, sort_keys=False)
    nb.cells.insert(0, nbformat.v4.new_raw_cell("# ASSIGNMENT CONFIG\n" + config_yaml))
    return nb


def release_notebook(path: Path, out_dir: Path, right_answers_dir: Path = RIGHT_ANSWERS) -> dict:
    """Run ``otter assign`` on one notebook; return the paths it produced."""
    name = path.stem
    nb = nbformat.read(path, as_version=4)
    check_format(nb, path.name)
    nb = with_guarded_tests(nb, answer_functions_of(name, right_answers_dir))
    with tempfile.TemporaryDirectory(prefix=f"release-{name}-") as tmp:
        master = Path(tmp) / path.name
        nbformat.write(with_assignment_config(nb, name), master)
        dist = Path(tmp) / "dist"
        run = subprocess.run([sys.executable, "-m", "otter", "assign", "--no-pdfs", str(master),
                              str(dist)], capture_output=True, text=True, cwd=tmp)
        if run.returncode != 0:
            raise RuntimeError(f"otter assign failed on {path}:\n{run.stdout}\n{run.stderr}")
        otter_dir = out_dir / "otter" / name
        shutil.rmtree(otter_dir, ignore_errors=True)
        shutil.copytree(dist, otter_dir)
    # otter stamps the zip's name with the time; a stable name lets `make grade` find it.
    (zip_path,) = (otter_dir / "autograder").glob("*.zip")
    autograder = out_dir / "autograder" / f"{name}.zip"
    student = out_dir / "student" / path.name
    for target in (autograder, student):
        target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(zip_path, autograder)
    shutil.copy(otter_dir / "student" / path.name, student)
    return {"student": student, "autograder": autograder,
            "solutions": otter_dir / "autograder" / path.name}


def build(notebooks_dir: Path, out_dir: Path, workers: int = 2,
          right_answers_dir: Path = RIGHT_ANSWERS) -> dict[str, dict]:
    """Release every exercise notebook of ``notebooks_dir`` into ``out_dir`` (see module doc)."""
    notebooks = find_exercise_notebooks(notebooks_dir)
    out_dir = Path(out_dir)
    for sub in ("student", "autograder"):
        shutil.rmtree(out_dir / sub, ignore_errors=True)  # no stale release of a removed notebook
    with ThreadPoolExecutor(max_workers=workers) as pool:
        released = list(pool.map(lambda path: release_notebook(path, out_dir, right_answers_dir),
                                 notebooks))
    return {path.stem: paths for path, paths in zip(notebooks, released)}


# --- the student course tree ---------------------------------------------------------------------


def student_repository(pyproject: Path = ROOT / "pyproject.toml") -> str:
    """``[tool.ilcourse] student_repository`` of pyproject.toml, else the default address."""
    text = pyproject.read_text(encoding="utf-8")  # a regex, not tomllib: Python 3.10 has none
    section = re.search(r"^\[tool\.ilcourse\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    match = section and re.search(r'^student_repository\s*=\s*"([^"]+)"', section.group(1), re.M)
    return match.group(1) if match else DEFAULT_STUDENT_REPOSITORY


def _imports(source: str) -> set[str]:
    """Every module a cell or file imports, at any depth (``from a import b`` gives a and a.b)."""
    from IPython.core.inputtransformer2 import TransformerManager

    try:
        tree = ast.parse(TransformerManager().transform_cell(source))
    except SyntaxError:
        return set()
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found |= {node.module} | {f"{node.module}.{alias.name}" for alias in node.names}
    return found


def _package_file(module: str, root: Path = ROOT) -> Path | None:
    path = root.joinpath(*module.split("."))
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def imported_modules(nb, root: Path = ROOT) -> set[str]:
    """The top-level modules a notebook needs: what its code cells import, and what the ilcourse
    modules they import import in turn (at any depth, also inside functions: ``formats`` imports
    minari when it reads a Minari dataset). ilcourse and the standard library left out."""
    todo = set().union(*[_imports(c.source) for c in nb.cells if c.cell_type == "code"])
    if "otter_answer_cell" in str(nb.cells) or nb.metadata.get("otter"):
        todo.add("otter")  # the release's grader.check cells
    seen, outside = set(), set()
    todo.add("ilcourse")
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        top = module.split(".")[0]
        if top != "ilcourse":
            outside.add(top)
            continue
        if "." in module:
            todo.add(module.rsplit(".", 1)[0])  # importing a.b runs a/__init__.py first
        path = _package_file(module, root)
        if path is not None:
            todo |= _imports(path.read_text(encoding="utf-8"))
    return {m for m in outside if m not in sys.stdlib_module_names and not m.startswith("_")}


def _requirement_name(requirement: str) -> str:
    return re.split(r"[\s\[<>=!~;,]", requirement.strip(), maxsplit=1)[0].lower().replace("_", "-")


def optional_dependencies(pyproject: Path = ROOT / "pyproject.toml") -> dict[str, set[str]]:
    """{extra: {distribution names}} of pyproject's [project.optional-dependencies]."""
    text = pyproject.read_text(encoding="utf-8")
    section = re.search(r"^\[project\.optional-dependencies\]\s*$(.*?)(?=^\[|\Z)", text,
                        re.M | re.S)
    extras = {}
    # an extra's list ends at the "]" that ends a line ("minari[hdf5]" has one inside)
    for match in re.finditer(r"^(\w[\w-]*)\s*=\s*\[(.*?)\][ \t]*(?:#[^\n]*)?$",
                             section.group(1) if section else "", re.M | re.S):
        extras[match.group(1)] = {_requirement_name(r) for r in re.findall(r'"([^"]+)"',
                                                                           match.group(2))}
    return extras


def needed_extras(nb, pyproject: Path = ROOT / "pyproject.toml") -> list[str]:
    """The extras of pyproject that list a distribution the notebook imports (e.g. otter-grader
    for ``grader.check``: ``grading``; minari: ``datasets``), sorted."""
    distributions = importlib.metadata.packages_distributions()
    imported = {_requirement_name(d) for module in imported_modules(nb)
                for d in distributions.get(module, [module])}
    return sorted(extra for extra, names in optional_dependencies(pyproject).items()
                  if names & imported)


COLAB_CLONE = re.compile(r"^(?P<indent>[ \t]*)!git clone -q \{COURSE_REPO\} (?P<dir>\S+) && pip install "
                         r"-q -e \S+(?P<more>[^\n]*)$", re.M)  # `more`: other packages to install
COURSE_REPO_LINE = re.compile(r'^(\s*COURSE_REPO = )"[^"]*"(.*)$', re.M)


def student_setup_cell(source: str, url: str, extras: list[str]) -> str:
    """The set-up cell as students get it: on Colab it clones the student repository, installs
    the package with ``extras``, makes it importable at once and moves into its notebooks folder
    (where ``grader.check`` finds the notebook). Raises ValueError if the cell has no Colab block.
    """
    if not COURSE_REPO_LINE.search(source) or not COLAB_CLONE.search(source):
        raise ValueError("the first code cell has no Colab block (a `COURSE_REPO = \"...\"` line "
                         "and `!git clone -q {COURSE_REPO} /content/ilcourse && pip install -q -e "
                         "/content/ilcourse`)")
    source = COURSE_REPO_LINE.sub(lambda m: f'{m.group(1)}"{url}"  # the student repository',
                                  source, count=1)
    spec = f"{{COURSE_DIR}}[{','.join(extras)}]" if extras else "{COURSE_DIR}"

    def install(match):
        indent, folder = match.group("indent"), match.group("dir")
        return (f'{indent}COURSE_DIR = "{folder}"\n'
                f'{indent}!git clone -q {{COURSE_REPO}} {{COURSE_DIR}} && pip install -q -e "{spec}"'
                f'{match.group("more").rstrip()}\n'
                f"{indent}sys.path.insert(0, COURSE_DIR)  # importable without restarting the kernel\n"
                f'{indent}os.chdir(COURSE_DIR + "/notebooks")  # where grader.check finds this notebook')
    source = COLAB_CLONE.sub(install, source, count=1)
    return source.replace("import sys\n", "import os\nimport sys\n", 1) if "import os\n" not in \
        source else source


def student_notebook(nb, url: str, pyproject: Path = ROOT / "pyproject.toml", name: str = "notebook"):
    """A copy of a notebook (a release or a notebook without exercises) with its set-up cell
    rewritten for students (:func:`student_setup_cell`) and placed first, before otter's
    ``import otter`` cell, which needs what it installs on Colab."""
    nb = nbformat.from_dict(nb)
    code = [i for i, cell in enumerate(nb.cells) if cell.cell_type == "code"]
    otter_init = [i for i in code if nb.cells[i].source.startswith("# Initialize Otter")]
    setup = next(i for i in code if i not in otter_init)
    try:
        nb.cells[setup].source = student_setup_cell(nb.cells[setup].source, url,
                                                    needed_extras(nb, pyproject))
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None
    if otter_init and otter_init[0] < setup:
        nb.cells.insert(setup, nb.cells.pop(otter_init[0]))  # otter's cell right after the set-up
    return nb


MARKER = ".ilcourse-student-tree"
TREE_ENTRIES = ["notebooks", "ilcourse", "tests", "requirements", "pyproject.toml", "README.md",
                "Makefile", ".gitignore", "LICENSE", MARKER]


def write_student_repo(dest: Path, released: dict[str, dict], notebooks_dir: Path = ROOT / "notebooks",
                       url: str | None = None) -> Path:
    """Write the student course tree into ``dest`` (see the module doc) from ``released`` (what
    :func:`build` returned). ``dest`` must be empty, new, or a tree this function wrote."""
    dest = Path(dest)
    if dest.exists() and any(dest.iterdir()) and not (dest / MARKER).is_file():
        raise ValueError(f"{dest} is not empty and is not a student tree (no {MARKER}): "
                         "choose a new folder")
    url = url or student_repository()
    for entry in TREE_ENTRIES:
        target = dest / entry
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
    (dest / "notebooks").mkdir(parents=True)
    for path in sorted(Path(notebooks_dir).glob("*.ipynb")):
        source = released[path.stem]["student"] if path.stem in released else path
        nb = student_notebook(nbformat.read(source, as_version=4), url, name=path.name)
        nbformat.write(nb, dest / "notebooks" / path.name)
    shutil.copytree(ROOT / "ilcourse", dest / "ilcourse",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (dest / "requirements").mkdir()
    # the student lock (what students install: no test, site or instructor tools) when there is one
    lock = ROOT / "requirements" / "student.lock"
    shutil.copy2(lock if lock.is_file() else ROOT / "requirements" / "lock.txt",
                 dest / "requirements" / "lock.txt")
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")
    if (ROOT / "LICENSE").is_file():
        shutil.copy2(ROOT / "LICENSE", dest / "LICENSE")
    shutil.copy2(GRADING_DIR / "student_README.md", dest / "README.md")
    shutil.copy2(STUDENT_TREE / "Makefile", dest / "Makefile")
    (dest / "tests").mkdir()
    shutil.copy2(STUDENT_TREE / "test_smoke.py", dest / "tests" / "test_smoke.py")
    (dest / ".gitignore").write_text(".venv/\n__pycache__/\n*.pyc\n.ipynb_checkpoints/\n"
                                     "artifacts/\n*.egg-info/\n.OTTER_LOG\n")
    (dest / MARKER).write_text(f"written by grading/release.py from {os.fspath(ROOT)}\n")
    return dest


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--notebooks", type=Path, default=Path("notebooks"))
    parser.add_argument("--out", type=Path, default=Path("artifacts"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--right-answers", type=Path, default=RIGHT_ANSWERS)
    parser.add_argument("--student-repo", type=Path, default=None,
                        help="also write the student course tree into this folder")
    args = parser.parse_args(argv)
    start = time.time()
    try:
        released = build(args.notebooks, args.out, workers=args.workers,
                         right_answers_dir=args.right_answers)
        if args.student_repo is not None:
            write_student_repo(args.student_repo, released, args.notebooks)
    except (ValueError, RuntimeError) as err:
        sys.exit(f"make student: {err}")
    for name, paths in released.items():
        print(f"{name}: {paths['student']}  +  {paths['autograder']}")
    if args.student_repo is not None:
        print(f"make student-repo: the student course tree is in {args.student_repo} "
              f"(Colab clones {student_repository()})")
    print(f"make student: released {len(released)} notebook(s) in {time.time() - start:.0f} s "
          f"(grading/README.md says what to do next)")


if __name__ == "__main__":
    main()
