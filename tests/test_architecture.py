"""The README's architecture section lists the layers and the algorithm edges that pyproject.toml's
import-linter contracts enforce, in the same order: the picture cannot drift from the rules."""

import re
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _contracts():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contracts = config["tool"]["importlinter"]["contracts"]
    layers = next(c for c in contracts if c["type"] == "layers")["layers"]
    edges = next(c for c in contracts if c["type"] == "independence")["ignore_imports"]
    return layers, edges


def _block(name: str) -> list[str]:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(rf"<!-- architecture: {name} -->\n(.*?)<!-- /architecture -->", readme, re.S)
    assert match, f"README.md has no '<!-- architecture: {name} -->' block"
    return [line for line in match.group(1).splitlines() if line.strip()]


def test_readme_layers_are_the_contracts_layers_in_order():
    layers, _ = _contracts()
    rows = [re.sub(r"^\d+\.\s*", "", line) for line in _block("layers")]
    listed = [[m.strip(" `") for m in row.split(" : ")] for row in rows]
    expected = [[m.removeprefix("ilcourse.") for m in layer.split(" : ")] for layer in layers]
    assert listed == expected


def test_readme_algos_edges_are_the_contracts_edges():
    _, edges = _contracts()
    listed = [line.strip("- `") for line in _block("algos edges")]
    assert listed == [edge.replace("ilcourse.algos.", "") for edge in edges]
