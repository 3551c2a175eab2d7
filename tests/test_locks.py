"""The two locks: requirements/student.lock (what `make lab` and the student tree install) is a
subset of requirements/lock.txt with the same pins, and it covers every module the notebooks import."""

import ast
import importlib.metadata
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _pins(path: Path) -> dict:
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"{path.name}: {line!r} is not pinned with =="
            pins[re.sub(r"[-_.]+", "-", name).lower()] = version
    return pins


def test_every_student_pin_is_the_full_locks_pin():
    full, student = _pins(ROOT / "requirements" / "lock.txt"), _pins(ROOT / "requirements" / "student.lock")
    assert "torch" in student and student["torch"] == "2.13.0"
    assert {k: (v, full.get(k)) for k, v in student.items() if full.get(k) != v} == {}
    for tool in ("pytest", "ruff", "import-linter", "jupyter-book", "stable-baselines3", "nbval"):
        assert tool not in student, f"{tool} is for tests, the site or instructors, not students"


def notebook_imports(path: Path) -> set:
    """The top-level modules a notebook imports (.ci/run imports them in the student venv)."""
    modules = set()
    for cell in json.loads(path.read_text(encoding="utf-8"))["cells"]:
        if cell["cell_type"] != "code":
            continue
        # IPython lines (!pip, %magic) are not Python: drop them before parsing
        source = "\n".join(line for line in "".join(cell["source"]).splitlines()
                           if not line.lstrip().startswith(("!", "%")))
        try:
            tree = ast.parse(source)
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                modules.add(node.module.split(".")[0])
    return modules


def test_the_student_lock_covers_every_notebook_import():
    student = _pins(ROOT / "requirements" / "student.lock")
    owners = importlib.metadata.packages_distributions()  # top-level module -> distributions
    missing = {}
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for module in notebook_imports(path):
            if module in sys.stdlib_module_names or module in ("ilcourse", "google"):
                continue  # the standard library, the package itself, Colab's own module
            dists = {re.sub(r"[-_.]+", "-", d).lower() for d in owners.get(module, [])}
            if not dists & set(student):
                missing.setdefault(module, []).append(path.name)
    assert missing == {}, f"imported by notebooks but not in requirements/student.lock: {missing}"
