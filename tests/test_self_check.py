"""Every notebook ends with a self-check: 3-5 questions, each with its answer behind a collapsed block.

The course design (a lab notebook, item 7) asks for a short self-check near the end of each notebook,
on the ideas of its core path, with the answers revealed on demand, and at least one question that asks the
student to predict the outcome of a variant of an experiment before running it. The answers sit in HTML
`<details><summary>Answer</summary> ... </details>` blocks, which render collapsed in JupyterLab, on GitHub
and on the course site. This reads the notebooks as JSON; it executes nothing.
"""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

# The authors of these notebooks are writing their self-checks; remove a name once its notebook has one.
EXEMPT: set[str] = set()

QUESTION = re.compile(r"^(\d+)\.\s+(.*?)(?=^<details>)", re.MULTILINE | re.DOTALL)
ANSWER = re.compile(r"<details>\s*<summary>\s*Answer\s*</summary>(.*?)</details>", re.DOTALL)


def _cells(path):
    return json.loads(path.read_text(encoding="utf-8"))["cells"]


def _self_check(path):
    """The markdown cell starting with '## Self-check' among the last three cells (its source), or None."""
    for cell in _cells(path)[-3:]:
        source = "".join(cell["source"])
        if cell["cell_type"] == "markdown" and source.lstrip().startswith("## Self-check"):
            return source
    return None


def check_self_check(source):
    """The problems of one self-check cell's markdown, as sentences (an empty list when well formed)."""
    problems = []
    questions = QUESTION.findall(source)
    answers = ANSWER.findall(source)
    numbers = [int(n) for n, _ in questions]
    if not 3 <= len(questions) <= 5:
        problems.append(f"{len(questions)} numbered questions followed by an answer block, expected 3 to 5")
    if numbers != list(range(1, len(numbers) + 1)):
        problems.append(f"questions numbered {numbers}, expected 1, 2, ... in order")
    opened, closed = source.count("<details>"), source.count("</details>")
    if not (opened == closed == len(answers) == len(questions)):
        problems.append(f"{len(questions)} questions, {len(answers)} answer blocks, "
                        f"{opened} <details> and {closed} </details>: expected one answer block per question")
    if any(not answer.strip() for answer in answers):
        problems.append("an answer block is empty")
    if not any("predict" in text.lower() for _, text in questions):
        problems.append("no question asks the student to predict an outcome")
    return problems


@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if p.stem not in EXEMPT], ids=lambda p: p.stem)
def test_notebook_ends_with_a_self_check(path):
    source = _self_check(path)
    assert source is not None, (
        f"{path.name}: no markdown cell starting with '## Self-check' among its last three cells")
    problems = check_self_check(source)
    assert not problems, f"{path.name}: " + "; ".join(problems)


def test_the_exempt_notebooks_exist():
    # An exemption for a notebook that was renamed or removed would silently exempt nothing.
    assert EXEMPT <= {p.stem for p in NOTEBOOKS}, EXEMPT - {p.stem for p in NOTEBOOKS}


GOOD = """## Self-check

1. Why does BC drift?

<details><summary>Answer</summary>

Its errors take it off the expert's states.

</details>

2. Before you rerun section 4 with 80 demonstrations, predict whether the ratio rises.

<details><summary>Answer</summary>

It rises.

</details>

3. What does DAgger label?

<details><summary>Answer</summary>

The learner's states.

</details>
"""


def test_the_check_accepts_a_well_formed_self_check():
    assert check_self_check(GOOD) == []


@pytest.mark.parametrize("broken, why", [
    (GOOD.replace("predict", "say"), "no question asks to predict"),
    (GOOD.split("3. What")[0], "only two questions"),
    (GOOD.replace("<details><summary>Answer</summary>\n\nThe learner's states.\n\n</details>",
                  "The learner's states."), "a question without its answer block"),
    (GOOD.replace("\nIt rises.\n", "\n"), "an empty answer"),
    (GOOD.replace("3. What", "4. What"), "numbering skips 3"),
    (GOOD + "\n".join(f"\n{n}. Another question?\n\n<details><summary>Answer</summary>\n\nYes.\n\n</details>"
                      for n in (4, 5, 6)), "six questions"),
])
def test_the_check_rejects(broken, why):
    assert check_self_check(broken), why
