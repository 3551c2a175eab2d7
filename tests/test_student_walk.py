"""A student's walk through a graded exercise, in a real browser.

The student release of the grading fixture (tests/fixtures/grading/, as `make student-repo`
writes it) is served by JupyterLab on 127.0.0.1 (a temporary folder, a free port, a token) and
opened in headless Chromium driven by Playwright (the system `chromium`; Playwright's own
browser download is never used). As a student would: run the notebook, type a wrong answer
(a sum where the batch mean is asked) into the exercise cell, run it and its `grader.check`
cell, read the failure from the page (the visible test's message: what was expected, what was
given, the idea), type a correct answer, run both again, read the pass.

Without Chromium or Playwright this skips, except in CI (ILCOURSE_CI=1), where it fails.
"""

import importlib.util
import re
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest
from browser import jupyter_lab
from conftest import load_grading_module, skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "grading"
FIXTURE = FIXTURES / "grading_fixture.ipynb"
QUESTION = "squared_error"
SIGNATURE = "def squared_error(pred, target):\n"
WRONG = SIGNATURE + "    return float(((np.asarray(target) - np.asarray(pred)) ** 2).sum())\n"
RIGHT = SIGNATURE + "    return float(((np.asarray(target) - np.asarray(pred)) ** 2).sum(axis=1).mean())\n"

pytestmark = pytest.mark.integration


def _require_otter() -> None:
    if importlib.util.find_spec("otter") is None:
        skip_or_fail("otter-grader is not installed (pip install -e '.[grading]')")


@pytest.fixture(scope="module")
def student_notebook(tmp_path_factory):
    """The fixture's student release, with the student tree's set-up cell, in a lab folder."""
    release_py = load_grading_module("release")
    out = tmp_path_factory.mktemp("release")
    run = subprocess.run([sys.executable, str(ROOT / "grading" / "release.py"), "--notebooks",
                          str(FIXTURES), "--out", str(out), "--right-answers",
                          str(FIXTURES / "right_answers")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    lab_dir = tmp_path_factory.mktemp("lab")
    nb = release_py.student_notebook(nbformat.read(out / "student" / FIXTURE.name, as_version=4),
                                     release_py.student_repository())
    nbformat.write(nb, lab_dir / FIXTURE.name)
    return lab_dir


@pytest.fixture(scope="module")
def lab(student_notebook, tmp_path_factory):
    """JupyterLab on 127.0.0.1 serving the student notebook; every file it writes in a temp dir."""
    home = tmp_path_factory.mktemp("jupyter-home")
    settings = home / "jupyterlab_settings_dir" / "@jupyterlab" / "notebook-extension"
    settings.mkdir(parents=True)
    # every cell in the page (no windowing), so that the test finds cells by their position
    (settings / "tracker.jupyterlab-settings").write_text('{"windowingMode": "none"}')
    with jupyter_lab(student_notebook, home) as (base, token):
        yield base, token


def _cell_index(nb_path: Path, predicate) -> int:
    nb = nbformat.read(nb_path, as_version=4)
    return next(i for i, c in enumerate(nb.cells) if predicate(c))


def test_a_student_types_a_wrong_answer_reads_the_failure_then_passes(student_notebook, lab,
                                                                     offline_browser):
    _require_otter()
    base, token = lab
    nb_path = student_notebook / FIXTURE.name
    answer = _cell_index(nb_path, lambda c: c.source.startswith(SIGNATURE))
    check = _cell_index(nb_path, lambda c: f'grader.check("{QUESTION}")' in c.source)
    assert check == answer + 1  # the release puts the check right after the answer cell

    page = offline_browser.browser.new_page(viewport={"width": 1280, "height": 2400})
    page.set_default_timeout(120_000)
    page.goto(f"{base}/lab/tree/{FIXTURE.name}?token={token}")
    cells = page.locator(".jp-NotebookPanel .jp-Notebook .jp-Cell")
    cells.nth(check).wait_for()
    _wait_for_idle_kernel(page)

    # Run the whole notebook as it came: the unanswered exercise fails its check.
    page.locator(".jp-NotebookPanel .jp-Notebook").click(position={"x": 5, "y": 5})
    page.keyboard.press("Escape")
    page.get_by_role("menuitem", name="Run", exact=True).click()
    page.get_by_text("Run All Cells", exact=True).click()
    unanswered = _output_of(page, cells.nth(check))
    assert "squared_error" in unanswered and "passed" not in unanswered.lower(), unanswered

    # A wrong answer: the failure says what was expected, what was given, the idea.
    _type_into(page, cells.nth(answer), WRONG)
    failure = _run_answer_and_check(page, cells, answer, check)
    assert "got 11 where 5.5 was expected" in failure, failure
    assert "weighs the 2 samples equally" in failure, failure

    # A right answer passes.
    _type_into(page, cells.nth(answer), RIGHT)
    success = _run_answer_and_check(page, cells, answer, check)
    assert "passed" in success.lower() and "was expected" not in success, success


def _wait_for_idle_kernel(page) -> None:
    page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle'], "
                 "#jp-main-statusbar :text('Idle')").first.wait_for(timeout=180_000)


def _type_into(page, cell, source: str) -> None:
    """Replace a code cell's text, as a student selecting all and typing (CodeMirror's own
    auto-indent would mangle key-by-key typing of indented code, so the text is inserted)."""
    editor = cell.locator(".cm-content")
    editor.click()
    page.keyboard.press("Control+a")
    page.keyboard.press("Delete")
    page.keyboard.insert_text(source.rstrip("\n"))
    assert editor.inner_text().strip().startswith(SIGNATURE.strip())


def _run_answer_and_check(page, cells, answer: int, check: int) -> str:
    """Shift+Enter on the answer cell (runs it, moves to the check cell), Shift+Enter again."""
    before = _execution_count(cells.nth(check))
    cells.nth(answer).locator(".cm-content").click()
    page.keyboard.press("Shift+Enter")
    page.keyboard.press("Shift+Enter")
    deadline = time.time() + 180
    while _execution_count(cells.nth(check)) == before and time.time() < deadline:
        time.sleep(0.5)
    return _output_of(page, cells.nth(check))


def _execution_count(cell) -> str:
    return cell.locator(".jp-InputPrompt").first.inner_text().strip()


def _output_of(page, cell) -> str:
    """The cell's output text once the cell has run (its prompt shows a number, not '*')."""
    deadline = time.time() + 180
    while time.time() < deadline:
        prompt = _execution_count(cell)
        outputs = cell.locator(".jp-OutputArea-output")
        if re.search(r"\[\d+\]", prompt) and outputs.count():
            return "\n".join(outputs.nth(i).inner_text() for i in range(outputs.count()))
        time.sleep(0.5)
    pytest.fail(f"the cell did not finish: prompt {_execution_count(cell)!r}")

