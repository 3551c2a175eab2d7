"""The one-way import graph is enforced: import-linter's contracts (pyproject.toml, run by
``make lint``) pass on the package and FAIL as soon as a lower layer imports a higher one, or an
algorithm imports one it does not extend.

The check runs on a copy of the package in a temporary directory, so the back-arrow we add never
touches the working tree.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import skip_or_fail

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports() -> str:
    exe = Path(sys.executable).with_name("lint-imports")
    found = str(exe) if exe.exists() else shutil.which("lint-imports")
    if found is None:
        skip_or_fail("lint-imports (import-linter) is not installed: pip install import-linter")
    return found


@pytest.fixture
def package_copy(tmp_path):
    """tmp/ilcourse (the package, without caches) and tmp/pyproject.toml (with the contract)."""
    shutil.copytree(ROOT / "ilcourse", tmp_path / "ilcourse",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "assets"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def _run(exe: str, where: Path) -> subprocess.CompletedProcess:
    # PYTHONPATH first: import-linter must read the COPY, not the installed (editable) package.
    env = {**os.environ, "PYTHONPATH": str(where)}
    return subprocess.run([exe, "--no-logo", "--no-cache", "--config", str(where / "pyproject.toml")],
                          cwd=where, env=env, capture_output=True, text=True, timeout=300)


def test_layers_contract_kept_and_broken_by_a_back_arrow(package_copy):
    exe = _lint_imports()
    clean = _run(exe, package_copy)
    assert clean.returncode == 0, clean.stdout + clean.stderr
    assert re.search(r"Contracts: [1-9]\d* kept, 0 broken", clean.stdout), clean.stdout  # every contract

    # A back-arrow: the bottom layer (utils) imports an algorithm (top of the stack).
    utils = package_copy / "ilcourse" / "utils.py"
    utils.write_text(utils.read_text() + "\nfrom ilcourse.algos import bc  # noqa: E402,F401\n")
    broken = _run(exe, package_copy)
    assert broken.returncode != 0
    assert "BROKEN" in broken.stdout and "ilcourse.utils -> ilcourse.algos.bc" in broken.stdout


def test_the_contract_lists_every_top_level_module():
    """A new top-level module must be placed in a layer, or the contract would not see it."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = config["contracts"][0]["layers"]
    named = {m.strip() for layer in layers for m in layer.replace("|", ":").split(":")}
    modules = {f"ilcourse.{p.stem}" for p in (ROOT / "ilcourse").glob("*.py") if p.stem != "__init__"}
    modules |= {f"ilcourse.{p.name}" for p in (ROOT / "ilcourse").iterdir()
                if p.is_dir() and (p / "__init__.py").exists()}
    assert modules <= named, f"not in any layer of [tool.importlinter]: {sorted(modules - named)}"


def test_algorithms_contract_broken_by_an_import_between_unrelated_algorithms(package_copy):
    """BC must not import GAIL: the independence contract names every allowed edge, no others."""
    exe = _lint_imports()
    bc_file = package_copy / "ilcourse" / "algos" / "bc.py"
    bc_file.write_text(bc_file.read_text() + "\nfrom ilcourse.algos import gail  # noqa: E402,F401\n")
    broken = _run(exe, package_copy)
    assert broken.returncode != 0
    assert "each algorithm imports only the one it extends BROKEN" in broken.stdout, broken.stdout
    assert "ilcourse.algos.bc -> ilcourse.algos.gail" in broken.stdout, broken.stdout


def test_the_algorithms_contract_lists_every_algorithm():
    """A new file in ilcourse/algos must join the independence contract, or it would not be checked."""
    import tomllib

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    (independence,) = [c for c in contracts if c["type"] == "independence"]
    algos = ROOT / "ilcourse" / "algos"
    files = {f"ilcourse.algos.{p.stem}" for p in algos.glob("*.py") if p.stem != "__init__"}
    assert files == set(independence["modules"]), (
        f"missing from the contract: {sorted(files - set(independence['modules']))}; "
        f"listed but absent: {sorted(set(independence['modules']) - files)}")

