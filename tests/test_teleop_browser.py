"""The teleoperation page in a real browser: headless Chromium (Playwright) presses keys and the
recorded trajectory has exactly those steps, with the actions the keys mean.

(a) JupyterLab on 127.0.0.1 (a free port, a token, a temporary directory) opens a small fixture
    notebook with two widgets (a recorder and an HG-DAgger session whose learner always drives up);
(b) ``ilcourse teleop steer`` (``run_teleop``) serves the same page, then ``--clone`` replays BC.

Deterministic: the page advances the simulation one control step per key press (clock "key"), and
the test waits for the drawn step's number, never for a time. Chromium's proxy is a trap that
records every request for another host, and the page must make none (the loopback is not proxied).
Without Playwright or Chromium this skips, except in CI (ILCOURSE_CI=1), where it fails.
"""

import io
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from browser import jupyter_lab, private_dirs

from ilcourse.data import load

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "teleop" / "teleop_fixture.ipynb"


def b_trap(browser) -> list[str]:
    """The requests for other hosts the pages made so far (the trap blocked them)."""
    return browser.trap.page_requests()


def _step(page, canvas, key: str, seq: int, down_up: bool = True):
    """Press ``key`` on ``canvas`` and wait until the page has drawn step message number ``seq``."""
    canvas.press(key) if down_up else page.keyboard.down(key)
    page.wait_for_function("([c, s]) => Number(c.dataset.seq) >= s", arg=[canvas.element_handle(), seq],
                           timeout=60_000)
    assert int(canvas.get_attribute("data-seq")) == seq  # one message, one step: no more


def _red_centroid(png: bytes) -> tuple[np.ndarray, int]:
    """(x, y) pixel centroid and area of the operator-driven agent's red (220, 60, 60)."""
    import matplotlib.image

    pixels = (matplotlib.image.imread(io.BytesIO(png))[..., :3] * 255).astype(int)
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    mask = (r > 180) & (g < 110) & (b < 110)
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()]) if len(rows) else np.array([np.nan, np.nan]), int(mask.sum())


def _to_pixels(xy, size: int) -> np.ndarray:
    """Arena (x, y), y up, in [-1, 1]^2 -> canvas pixels (column, row)."""
    return np.array([(xy[0] + 1) / 2 * size, (1 - xy[1]) / 2 * size])


def _check_recording(page, canvas, out: Path):
    """Five right-arrow steps, a screenshot, one mouse step, Enter: the saved episode matches."""
    canvas.focus()
    size = canvas.evaluate("c => c.width")
    for i in range(1, 6):
        _step(page, canvas, "ArrowRight", i)
    png = canvas.screenshot()
    box = canvas.bounding_box()
    page.mouse.click(box["x"] + size / 2, box["y"] + 0.05 * size)  # a target at the top centre: one step
    page.wait_for_function("c => Number(c.dataset.seq) >= 6", arg=canvas.element_handle(), timeout=60_000)
    _step(page, canvas, "Enter", 7)  # ends the episode: saved
    (traj,) = load(out)
    assert len(traj) == 6
    np.testing.assert_allclose(traj.acts[:5], np.tile([1.0, 0.0], (5, 1)), atol=1e-6)
    assert all(info["operator"] for info in traj.infos)
    # the click: heading for the point (0, 0.9) at full speed
    to = np.array([0.0, 0.9]) - traj.obs[5, :2]
    np.testing.assert_allclose(traj.acts[5], to / np.linalg.norm(to), atol=0.03)
    # the canvas is drawn, with the agent where the five steps put it
    centre, area = _red_centroid(png)
    assert area > 100, f"only {area} agent pixels: the canvas is blank or the agent is missing"
    expected = _to_pixels(traj.obs[5, :2], size)
    assert np.abs(centre - expected).max() < 4, (centre, expected)
    assert np.abs(_to_pixels(traj.obs[0, :2], size) - expected).max() > 0.05 * size  # it moved


def _check_takeover(page, canvas, out: Path, learner_action):
    """The learner drives 3 steps; space held: the operator's 2 steps; released: the learner's."""
    canvas.focus()
    for i in range(1, 4):
        _step(page, canvas, "n", i)
    page.keyboard.down(" ")  # hold the take-over key: no step by itself
    _step(page, canvas, "ArrowLeft", 4)
    _step(page, canvas, "ArrowLeft", 5)
    page.keyboard.up(" ")
    _step(page, canvas, "n", 6)
    _step(page, canvas, "Enter", 7)
    (traj,) = load(out)
    operator = [info["operator"] for info in traj.infos]
    assert operator == [False, False, False, True, True, False], operator
    np.testing.assert_allclose(traj.acts[3:5], np.tile([-1.0, 0.0], (2, 1)), atol=1e-6)
    for t in (0, 1, 2, 5):
        np.testing.assert_allclose(traj.acts[t], learner_action(traj.obs[t]), atol=1e-5)


# ---------------------------------------------------------------------------------------------
# (a) the widget in JupyterLab
# ---------------------------------------------------------------------------------------------


@pytest.fixture
def lab(tmp_path):
    root, out, home = tmp_path / "root", tmp_path / "out", tmp_path / "jupyter"
    root.mkdir()
    shutil.copy(FIXTURE, root / FIXTURE.name)
    with jupyter_lab(root, home, env={"ILCOURSE_TELEOP_DIR": str(out)},
                     args=("--LabApp.expose_app_in_browser=True",
                           "--LabApp.extension_manager=readonly")) as (base, token):
        yield f"{base}/lab/tree/{FIXTURE.name}?token={token}", out


def test_widget_in_jupyterlab_records_the_keys_and_hands_over(offline_browser, lab):
    b = offline_browser.browser
    url, out = lab
    page = b.new_page(viewport={"width": 1200, "height": 1400})
    page.goto(url, timeout=120_000)
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget"
                           " && window.jupyterapp.shell.currentWidget.sessionContext"
                           " && window.jupyterapp.shell.currentWidget.sessionContext.session"
                           " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel",
                           timeout=120_000)
    page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
    canvases = page.locator("canvas.ilc-teleop-canvas")
    canvases.nth(1).wait_for(timeout=120_000)
    _check_recording(page, canvases.nth(0), out / "record.npz")
    _check_takeover(page, canvases.nth(1), out / "hg.npz", lambda obs: np.array([0.0, 1.0]))
    assert b_trap(offline_browser) == [], "JupyterLab's page asked for something outside the machine"


# ---------------------------------------------------------------------------------------------
# (b) the same page from `ilcourse teleop steer`
# ---------------------------------------------------------------------------------------------


def _serve(tmp_path, *extra):
    """Start ``run_teleop`` (through ``python -m ilcourse.viz.teleop_server``); return (proc, url)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ilcourse.viz.teleop_server", "steer", "--port", "0", "--clock", "key",
         "--episodes", "1", "--demos", str(tmp_path / "demos.npz"), *extra],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, **private_dirs(tmp_path / "home"), "OMP_NUM_THREADS": "1"})
    lines = []
    for line in proc.stdout:  # blocks until the server prints its address (or exits)
        lines.append(line)
        m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
        if m:
            return proc, m.group(1)
    proc.wait(timeout=30)
    pytest.fail("run_teleop did not print its address:\n" + "".join(lines))


def _finish(proc) -> str:
    out, _ = proc.communicate(timeout=60)  # --episodes 1: it stops by itself after the episode
    assert proc.returncode == 0, out
    return out


def test_teleop_server_records_then_clone_drives_and_hands_over(offline_browser, tmp_path):
    b = offline_browser.browser
    proc, url = _serve(tmp_path)
    try:
        page = b.new_page(viewport={"width": 800, "height": 800})
        page.goto(url, timeout=60_000)
        canvas = page.locator("canvas.ilc-teleop-canvas")
        canvas.wait_for(timeout=60_000)
        _check_recording(page, canvas, tmp_path / "demos.npz")
        assert "1 episode(s) recorded" in _finish(proc)
    finally:
        proc.kill() if proc.poll() is None else None
    # --clone: BC on that one demonstration drives; the take-over key hands control over
    from ilcourse.algos import bc
    from ilcourse.viz.teleop import load_recorded, operator_transitions

    policy, _ = bc.train(operator_transitions(load_recorded(tmp_path / "demos.npz")), n_steps=1000,
                         val_fraction=0.0, lr=3e-3, seed=0)  # the clone run_teleop trains
    proc, url = _serve(tmp_path, "--clone")
    try:
        page = b.new_page(viewport={"width": 800, "height": 800})
        page.goto(url, timeout=60_000)
        canvas = page.locator("canvas.ilc-teleop-canvas")
        canvas.wait_for(timeout=60_000)
        _check_takeover(page, canvas, tmp_path / "demos_clone_hg.npz", policy)
        _finish(proc)
    finally:
        proc.kill() if proc.poll() is None else None
    assert b_trap(offline_browser) == [], "the teleop page asked for something outside the machine"
