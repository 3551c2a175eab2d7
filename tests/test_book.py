"""The course website works offline, checked in a real browser.

A small fixture site is built with the real configuration (book/_config.yml, book/build.py) and
execution OFF: its one notebook is made here with stored outputs (a figure, a 3D replay, maths),
so no course notebook is executed. Headless Chromium then opens every page with its network cut
(tests/browser.py's trap proxy records whatever it tries to fetch) and we check: every page loads, no
request leaves the machine, MathJax (served by the site) typesets the maths, the figure is there,
and the replay's WebGL canvas is not blank (the learner is painted magenta, and magenta pixels
must show). Without Chromium this skips, except in CI (ILCOURSE_CI=1), where it fails.
"""

import base64
import io
import re
import subprocess
import sys
from pathlib import Path

import matplotlib
import nbformat
import numpy as np
import pytest
from browser import FLAGS, Trap, chromium
from test_browser import _magenta

from ilcourse.envs.reacher import ReacherEnv
from ilcourse.viz.replay import replay

matplotlib.use("Agg")
ROOT = Path(__file__).resolve().parents[1]
MAGENTA = (1.0, 0.0, 1.0)


def _fixture_notebook(folder: Path) -> Path:
    """A notebook with outputs already in it: a replay first (so it is in view), maths, a figure."""
    import matplotlib.pyplot as plt

    env = ReacherEnv(horizon=30)
    obs0, _ = env.reset(seed=0)
    obs = np.array([obs0] + [env.step(np.array([0.3, 0.3]))[0] for _ in range(30)])
    frame = replay(obs, env, learner_color=MAGENTA, height=500)

    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([1, 2, 3], [1, 4, 9], color="tab:green")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    png = base64.b64encode(buffer.getvalue()).decode("ascii")

    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    replay_cell = nbformat.v4.new_code_cell("replay(obs, env)")
    replay_cell.outputs = [nbformat.v4.new_output("display_data", data={"text/html": frame.data,
                                                                        "text/plain": "<Replay>"})]
    figure_cell = nbformat.v4.new_code_cell("plt.plot([1, 2, 3], [1, 4, 9])")
    figure_cell.outputs = [nbformat.v4.new_output("display_data", data={"image/png": png,
                                                                        "text/plain": "<Figure>"})]
    nb.cells = [
        nbformat.v4.new_markdown_cell("# 99 · Fixture\n\nA replay:"),
        replay_cell,
        nbformat.v4.new_markdown_cell("## Maths and a figure\n\n"
                                      "The bound $J(\\pi) - J(\\pi^*) \\le T^2\\epsilon$."),
        figure_cell,
        nbformat.v4.new_markdown_cell("*What to notice:* the curve bends **up**, as $t^2$ does."),
        nbformat.v4.new_markdown_cell("### Going further: a folded detail\n\nFOLDED-PROSE behind a click."),
        nbformat.v4.new_code_cell("folded_code = 1"),
        nbformat.v4.new_markdown_cell("## After the fold"),
    ]
    for cell in nb.cells[5:7]:
        cell.metadata["tags"] = ["going-further"]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "99_fixture.ipynb"
    nbformat.write(nb, path)
    return path


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    browser = chromium()
    tmp = tmp_path_factory.mktemp("book")
    _fixture_notebook(tmp / "notebooks")
    done = subprocess.run(
        [sys.executable, str(ROOT / "book" / "build.py"), "--execute", "off", "--no-check-links",
         "--notebooks", str(tmp / "notebooks"), "--out", str(tmp / "out")],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return browser, tmp / "out" / "_build" / "html", tmp


def test_notebooks_execute_with_figures_captured(monkeypatch):
    """The website's notebooks run under build.kernel_env: plt.show() must leave an image in the
    notebook even when the shell says MPLBACKEND=Agg (under Agg the pages would have no figures)."""
    from nbclient import NotebookClient

    sys.path.insert(0, str(ROOT / "book"))
    import build

    for key, value in build.kernel_env({"MPLBACKEND": "Agg"}).items():
        monkeypatch.setenv(key, value)
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import matplotlib.pyplot as plt\nplt.plot([1, 2])\nplt.show()")]
    NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    kinds = [key for o in nb.cells[0].outputs for key in o.get("data", {})]
    assert "image/png" in kinds, nb.cells[0].outputs


def _open(browser, page: Path, tmp: Path, tag: str, *, screenshot: bool = False):
    """Load ``page`` offline; return (DOM after scripts ran, or the screenshot path) and its requests."""
    trap = Trap()
    out = tmp / f"{tag}.png"
    mode = [f"--screenshot={out}", "--window-size=1200,1400"] if screenshot else ["--dump-dom"]
    try:
        done = subprocess.run(
            [browser, *FLAGS, "--virtual-time-budget=5000", *mode,
             f"--user-data-dir={tmp / ('profile-' + tag)}", trap.flag,
             page.as_uri()],
            capture_output=True, text=True, timeout=120, check=True,
        )
    finally:
        trap.close()
    return (out if screenshot else done.stdout), trap.page_requests()


def test_every_page_loads_offline_and_asks_for_nothing(site):
    browser, html, tmp = site
    pages = sorted(html.glob("*.html")) + sorted((html / "notebooks").glob("*.html"))
    names = {p.relative_to(html).as_posix() for p in pages}
    assert {"intro.html", "questions.html", "notebooks/99_fixture.html"} <= names, names
    for i, page in enumerate(pages):
        dom, requests = _open(browser, page, tmp, f"page{i}")
        assert "<body" in dom and len(dom) > 1000, f"{page.name} did not load"
        assert requests == [], f"{page.name} tried to fetch {requests}"


def test_maths_figure_and_landing_page(site):
    browser, html, tmp = site
    dom, _ = _open(browser, html / "notebooks" / "99_fixture.html", tmp, "fixture")
    assert "<mjx-container" in dom, "MathJax did not typeset the maths (is it served by the site?)"
    assert (html / "mathjax" / "es5" / "tex-mml-chtml.js").exists()
    images = [src for src in re.findall(r'<img[^>]+src="([^"]+)"', dom) if src.endswith(".png")]
    assert images, "the figure is missing"
    for src in images:
        file = (html / "notebooks" / src).resolve()
        assert file.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{src} is not a PNG"
    # the figure's alt text is its "What to notice" caption, plain (book/build.py add_alt_text)
    tags = [tag for tag in re.findall(r"<img[^>]+>", dom) if re.search(r'src="[^"]+\.png"', tag)]
    alts = [re.search(r'alt="([^"]*)"', tag) for tag in tags]
    caption = "Figure. What to notice: the curve bends up, as $t^2$ does."
    assert [a and a.group(1) for a in alts] == [caption], tags
    # the going-further run: its heading in view, its prose in a closed dropdown, its code hidden
    assert "Going further: a folded detail" in dom
    # (the sidebar's table of contents has <details> blocks of its own: find the one with the prose)
    folds = [m.group(1) for m in re.finditer(r"<details([^>]*)>(.*?)</details>", dom, re.S)
             if "FOLDED-PROSE" in m.group(2)]
    assert folds, "the going-further prose is not folded"
    assert "open" not in folds[0], f"the fold is open: <details{folds[0]}>"
    assert "folded_code" in dom and re.search(r"<details[^>]*hide[^>]*>|tag_hide-cell", dom), \
        "the going-further code cell is not hidden"
    intro, _ = _open(browser, html / "intro.html", tmp, "intro")
    assert "notebooks/99_fixture.html" in intro or "The notebooks" in intro
    assert "question index" in intro


def test_replay_canvas_is_not_blank(site):
    browser, html, tmp = site
    shot, requests = _open(browser, html / "notebooks" / "99_fixture.html", tmp, "replay", screenshot=True)
    import matplotlib.image

    pixels = (matplotlib.image.imread(shot)[..., :3] * 255).astype(int)
    magenta = _magenta(pixels)
    assert magenta.sum() > 200, f"only {magenta.sum()} magenta pixels: the replay's arm is not drawn"
    assert requests == [], requests


def test_every_figure_of_the_course_gets_alt_text():
    """Every code cell that draws (a matplotlib call in its source) is followed by its "What to
    notice" caption, which the site turns into the figure's alt text."""
    sys.path.insert(0, str(ROOT / "book"))
    import build

    draws = re.compile(r"\bplt\.|\bplots\.\w+\(|\.subplots\(|savefig|\.imshow\(|\bfig\b")
    checked = []
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        build.add_alt_text(nb)
        for i, cell in enumerate(nb.cells):
            if cell.cell_type == "code" and draws.search(cell.source):
                alt = cell.metadata.get("mystnb", {}).get("image", {}).get("alt", "")
                assert len(alt) > len("Figure. What to notice: ") + 20, f"{path.name} cell {i}: no alt text"
                checked.append((path.name, i))
    assert len(checked) >= 40, f"only {len(checked)} drawing cells found: is the pattern still right?"

