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
"""

import argparse
import ast
import re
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
ASSIGNMENT_CONFIG = GRADING_DIR / "assignment_config.yaml"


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


def with_assignment_config(nb, name: str):
    """A copy of ``nb`` that starts with otter's assignment config cell, named ``name``."""
    config = yaml.safe_load(ASSIGNMENT_CONFIG.read_text()) | {"name": name}
    nb = nbformat.from_dict(nb)
    config_yaml = yaml.safe_dump(config, sort_keys=False)
    nb.cells.insert(0, nbformat.v4.new_raw_cell("# ASSIGNMENT CONFIG\n" + config_yaml))
    return nb


def release_notebook(path: Path, out_dir: Path) -> dict:
    """Run ``otter assign`` on one notebook; return the paths it produced."""
    name = path.stem
    nb = nbformat.read(path, as_version=4)
    check_format(nb, path.name)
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


def build(notebooks_dir: Path, out_dir: Path, workers: int = 2) -> dict[str, dict]:
    """Release every exercise notebook of ``notebooks_dir`` into ``out_dir`` (see module doc)."""
    notebooks = find_exercise_notebooks(notebooks_dir)
    out_dir = Path(out_dir)
    for sub in ("student", "autograder"):
        shutil.rmtree(out_dir / sub, ignore_errors=True)  # no stale release of a removed notebook
    with ThreadPoolExecutor(max_workers=workers) as pool:
        released = list(pool.map(lambda path: release_notebook(path, out_dir), notebooks))
    return {path.stem: paths for path, paths in zip(notebooks, released)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--notebooks", type=Path, default=Path("notebooks"))
    parser.add_argument("--out", type=Path, default=Path("artifacts"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    start = time.time()
    try:
        released = build(args.notebooks, args.out, workers=args.workers)
    except (ValueError, RuntimeError) as err:
        sys.exit(f"make student: {err}")
    for name, paths in released.items():
        print(f"{name}: {paths['student']}  +  {paths['autograder']}")
    print(f"make student: released {len(released)} notebook(s) in {time.time() - start:.0f} s "
          f"(grading/README.md says what to do next)")


if __name__ == "__main__":
    main()
