"""Every notebook's core path fits a lab, and its going-further part collapses (book/core_path.py).

The core path is the markdown outside cells tagged ``going-further`` and outside the closing
self-check; DESIGN.md's budget is ~1,800 words. Each run of tagged cells opens with a
"Going further: ..." heading that hides exactly the run when JupyterLab collapses it, and the
website folds it (a dropdown, code cells hidden).
"""

import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book"))
import core_path  # noqa: E402 - book/ is not a package

NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

# Notebooks whose core path is still over the budget, with the count when this list was made.
# Each must move its derivation details, extra checks and ablations into going-further runs;
# the test below fails as soon as one fits (so it leaves the list) or grows.
OVER_BUDGET: dict[str, int] = {}
# Runs whose heading is not yet a collapsible "Going further: ..." one.
NOT_YET_COLLAPSIBLE: set[str] = set()


def _md(source, tags=(), collapsed=None):
    """A markdown cell; a tagged "Going further" heading is saved folded unless ``collapsed=False``."""
    cell = nbformat.v4.new_markdown_cell(source)
    if tags:
        cell.metadata["tags"] = list(tags)
    if collapsed is None:
        collapsed = bool(tags) and source.lstrip("# ").lower().startswith("going further")
    if collapsed:
        cell.metadata[core_path.COLLAPSED] = True
    return cell


def _code(source, tags=()):
    cell = nbformat.v4.new_code_cell(source)
    if tags:
        cell.metadata["tags"] = list(tags)
    return cell


def _nb(*cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = list(cells)
    return nb


GF = ("going-further",)


def test_words_count_prose_once_and_skip_the_tagged_cells_and_the_self_check():
    nb = _nb(_md("# Title\n\nOne two three."),                      # 4 words
             _md("A formula $J(\\pi) = \\sum_t c_t$ here.", GF),      # tagged: not counted
             _md("See [the index](questions.md) and <b>this</b>."),  # 5 words: the link target is not prose
             _md("## Self-check\n\nMany many words here."),          # the self-check: not counted
             _md("<details>answer words</details>"),
             _md("## Summary\n\nFour more words here."))             # 5 words
    assert core_path.core_words(nb) == 4 + 5 + 5
    assert core_path.count_words("$a + b$ and $$\\int f$$") == 3  # a maths span is one word


def test_a_well_formed_run_collapses_under_its_heading():
    nb = _nb(_md("## Part 1"), _md("### Going further: the proof", GF), _code("x = 1", GF),
             _md("#### A detail", GF), _md("## Part 2"))
    assert core_path.going_further_problems(nb) == []
    assert core_path.going_further_runs(nb) == [(1, 4)]


@pytest.mark.parametrize("cells, problem", [
    ((_md("## Part 1"), _md("Some detail", GF), _md("## Part 2")), "must open with a heading"),
    ((_md("### Going further: a", GF), _md("## Inner", GF), _md("## Next")), "not deeper"),
    ((_md("### Going further: a", GF), _code("y = 2")), "must be a heading"),
    ((_md("## Going further: a", GF), _md("### Smaller heading")), "must be a heading"),
    ((_md("## Going further: a", GF, collapsed=False), _md("## Next")), "opens the run folded"),
])
def test_a_run_that_would_not_collapse_is_reported(cells, problem):
    problems = core_path.going_further_problems(_nb(*cells))
    assert len(problems) == 1 and problem in problems[0], problems


def test_the_site_folds_the_run_and_keeps_its_heading():
    nb = _nb(_md("## Core"), _md("### Going further: the proof\n\nStep one.\n\n#### Detail\n\nStep two.", GF),
             _code("x = 1", GF), _code("y = 2"))
    site = core_path.render_for_site(nb)
    first = site.cells[1].source
    assert first.startswith("### Going further: the proof\n")   # the heading and its anchor stay
    assert "::::{dropdown} Going further" in first and "**Detail**" in first
    assert "#### Detail" not in first                          # no heading inside a dropdown
    assert "hide-cell" in site.cells[2].metadata["tags"]
    assert "tags" not in site.cells[3].metadata                # untagged cells untouched
    assert nb.cells[1].source.startswith("### Going further: the proof\n\nStep one.")  # a copy


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_core_path_within_budget(path):
    words = core_path.core_words(nbformat.read(path, as_version=4))
    if path.stem in OVER_BUDGET:
        assert words <= OVER_BUDGET[path.stem], (
            f"{path.name}: the core path grew to {words} words (listed at {OVER_BUDGET[path.stem]})")
        assert words > core_path.WORD_BUDGET, (
            f"{path.name} fits the budget now ({words} words): remove it from OVER_BUDGET")
    else:
        assert words <= core_path.WORD_BUDGET, (
            f"{path.name}: {words} words of markdown on the core path (budget "
            f"{core_path.WORD_BUDGET}); tag derivations, extra checks and ablations going-further")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_going_further_runs_collapse(path):
    problems = core_path.going_further_problems(nbformat.read(path, as_version=4))
    if path.stem in NOT_YET_COLLAPSIBLE:
        assert problems, f"{path.name} collapses now: remove it from NOT_YET_COLLAPSIBLE"
    else:
        assert problems == [], "\n".join(problems)


def test_the_lists_name_existing_notebooks():
    stems = {p.stem for p in NOTEBOOKS}
    assert set(OVER_BUDGET) <= stems and NOT_YET_COLLAPSIBLE <= stems
