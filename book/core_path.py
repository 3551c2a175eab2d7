"""A notebook's core path and its "going further" part.

A lab runs a notebook's core path: the key idea, the experiment, its figure, the exercise and
the lecture question's answer. Everything else (derivation details, extra checks, ablations)
sits in cells tagged ``going-further``: complete, executed and asserted like the rest, but out
of the lab's way. Two readers see the tag:

- **JupyterLab** collapses everything under a markdown heading (the caret beside it). So each
  run of consecutive tagged cells opens with its own heading, ``### Going further: <topic>``
  (any level), and holds only deeper headings, and the next untagged cell is a heading of the
  same or a higher level (or the notebook ends). Collapsing that one heading then hides exactly
  the run. The heading cell carries JupyterLab's ``jp-MarkdownHeadingCollapsed: true``, so the
  run opens folded and a lab reads straight past it. ``going_further_problems`` checks both.
- **The website** (``book/build.py``) shows the run's heading, and its cells folded:
  markdown inside a ``dropdown`` (its inner headings become bold lines, since headings inside a
  dropdown break the page's outline) and code cells with MyST-NB's ``hide-cell`` tag.

The word budget of DESIGN.md (a core path of at most ~1,800 words of markdown) is counted by
``core_words``: the markdown outside tagged cells and outside the closing ``## Self-check``
(which is read after the lab, answers folded). ``tests/test_core_path.py`` holds every notebook
to it.
"""

from __future__ import annotations

import copy
import re

TAG = "going-further"
COLLAPSED = "jp-MarkdownHeadingCollapsed"  # JupyterLab's cell metadata for a heading saved folded
WORD_BUDGET = 1800
HEADING = re.compile(r"^(#{1,6})\s+(.*\S)\s*$", re.M)
_MATH = re.compile(r"\$\$.*?\$\$|\$[^$\n]+\$", re.S)
_WORD = re.compile(r"[A-Za-z0-9][A-Za-z0-9'_-]*")


def tagged(cell) -> bool:
    return TAG in cell.get("metadata", {}).get("tags", [])


def _first_heading(cell) -> tuple[int, str] | None:
    """(level, text) of the heading on a markdown cell's first non-blank line, if it is one."""
    if cell.cell_type != "markdown":
        return None
    lines = [line for line in cell.source.splitlines() if line.strip()]
    match = HEADING.match(lines[0]) if lines else None
    return (len(match.group(1)), match.group(2)) if match else None


def _headings(cell) -> list[int]:
    return [len(m.group(1)) for m in HEADING.finditer(cell.source)] if cell.cell_type == "markdown" else []


def self_check_cells(nb) -> set[int]:
    """Indices of the cells in the ``Self-check`` section (its heading up to the next heading of
    the same or a higher level)."""
    inside, level, cells = False, 0, set()
    for i, cell in enumerate(nb.cells):
        head = _first_heading(cell)
        if head and re.match(r"self-check\b", head[1], re.I):
            inside, level = True, head[0]
        elif head and inside and head[0] <= level:
            inside = False
        if inside:
            cells.add(i)
    return cells


def count_words(markdown: str) -> int:
    """Words of prose: each maths span counts as one word, HTML tags and link targets none."""
    text = _MATH.sub(" x ", markdown)
    text = re.sub(r"<[^>]+>", " ", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    return len(_WORD.findall(text))


def core_words(nb) -> int:
    """Markdown words on the core path (untagged cells outside the self-check)."""
    skip = self_check_cells(nb)
    return sum(count_words(c.source) for i, c in enumerate(nb.cells)
               if c.cell_type == "markdown" and not tagged(c) and i not in skip)


def going_further_runs(nb) -> list[tuple[int, int]]:
    """``(start, stop)`` index ranges of the maximal runs of consecutive tagged cells."""
    runs, start = [], None
    for i, cell in enumerate(nb.cells):
        if tagged(cell) and start is None:
            start = i
        elif not tagged(cell) and start is not None:
            runs.append((start, i))
            start = None
    if start is not None:
        runs.append((start, len(nb.cells)))
    return runs


def going_further_problems(nb) -> list[str]:
    """Why a notebook's tagged cells would not collapse under one heading in JupyterLab."""
    problems = []
    for start, stop in going_further_runs(nb):
        head = _first_heading(nb.cells[start])
        where = f"cells {start}-{stop - 1}"
        if head is None or not head[1].lower().startswith("going further"):
            problems.append(f"{where}: a going-further run must open with a heading "
                            f"'Going further: ...', not {nb.cells[start].source[:60]!r}")
            continue
        if not nb.cells[start].get("metadata", {}).get(COLLAPSED):
            problems.append(f"{where}: the run's heading cell must carry the metadata {COLLAPSED}: true, so "
                            f"JupyterLab opens the run folded")
        level = head[0]
        inner = [lv for c in nb.cells[start:stop] for lv in _headings(c)][1:]
        if any(lv <= level for lv in inner):
            problems.append(f"{where}: a heading inside the run is not deeper than its opening "
                            f"heading (level {level}), so collapsing it would not hide the run")
        if stop < len(nb.cells):
            after = _first_heading(nb.cells[stop])
            if after is None or after[0] > level:
                problems.append(f"{where}: the cell after the run (cell {stop}) must be a heading of "
                                f"level <= {level}, or collapsing the run's heading hides it too")
    return problems


def render_for_site(nb):
    """A copy of ``nb`` with its going-further runs folded, for the website."""
    nb = copy.deepcopy(nb)
    for start, stop in going_further_runs(nb):
        for i in range(start, stop):
            cell = nb.cells[i]
            if cell.cell_type == "code":
                tags = cell.metadata.setdefault("tags", [])
                if "hide-cell" not in tags:
                    tags.append("hide-cell")
                continue
            if cell.cell_type != "markdown":
                continue
            source = cell.source
            keep = ""
            if i == start:  # the run's own heading stays visible (and keeps its anchor)
                first, _, source = source.lstrip("\n").partition("\n")
                keep = first + "\n\n"
            body = HEADING.sub(lambda m: f"**{m.group(2)}**", source).strip()
            if body:
                cell.source = f"{keep}::::{{dropdown}} Going further\n{body}\n::::\n"
            else:
                cell.source = keep.strip() + "\n"
    return nb
