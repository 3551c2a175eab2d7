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
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from conftest import skip_or_fail

from ilcourse.data import load

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "teleop" / "teleop_fixture.ipynb"
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Trap:
    """A fake HTTP proxy on 127.0.0.1 that notes the first line of every request and hangs up."""

    def __init__(self):
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port, self.requests = self.server.getsockname()[1], []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(2)
                try:
                    line = conn.recv(4096).split(b"\r\n")[0].decode()
                except OSError:
                    continue
                if line:
                    self.requests.append(line)

    def page_requests(self) -> list[str]:
        """Requests except Chromium's own background ones (accounts, updates), which the trap
        blocks like any other but which no page asked for."""
        own = (".google.com", ".googleapis.com", ".gvt1.com")
        host = re.compile(r"^\S+ (https?://)?([^/:\s]+)")
        return [r for r in self.requests
                if not ((m := host.match(r)) and m.group(2).endswith(own))]


def _private_dirs(base: Path) -> dict:
    """Environment variables that keep a program's caches, settings and data under ``base``."""
    return {name: str(base / name.lower()) for name in
            ("XDG_CACHE_HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME", "MPLCONFIGDIR", "IPYTHONDIR",
             "JUPYTER_RUNTIME_DIR", "JUPYTER_CONFIG_DIR")}


@pytest.fixture
def browser(tmp_path_factory):
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        skip_or_fail("playwright is not installed (pip install playwright; never `playwright install`)")
    if not Path(CHROMIUM).exists():
        skip_or_fail(f"no Chromium at {CHROMIUM} (Debian: apt-get install -y chromium)")
    trap = _Trap()
    with sync_playwright() as p:
        env = {**os.environ, **_private_dirs(tmp_path_factory.mktemp("chromium-home"))}
        b = p.chromium.launch(executable_path=CHROMIUM, env=env,
                              args=[*FLAGS, f"--proxy-server=http://127.0.0.1:{trap.port}"])
        try:
            yield b, trap
        finally:
            b.close()
    trap.server.close()


def b_trap(browser) -> list[str]:
    """The requests for other hosts the pages made so far (the trap blocked them)."""
    return browser[1].page_requests()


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
    if shutil.which("jupyter", path=str(Path(sys.executable).parent)) is None:
        skip_or_fail("jupyter is not installed in this environment")
    root, out, home = tmp_path / "root", tmp_path / "out", tmp_path / "jupyter"
    root.mkdir()
    shutil.copy(FIXTURE, root / FIXTURE.name)
    port, token = _free_port(), os.urandom(16).hex()
    log = (tmp_path / "jupyter.log").open("w")
    env = {**os.environ, **_private_dirs(home), "ILCOURSE_TELEOP_DIR": str(out), "OMP_NUM_THREADS": "1"}
    root_flag = ["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
    proc = subprocess.Popen(
        [str(Path(sys.executable).parent / "jupyter"), "lab", "--no-browser", f"--port={port}",
         "--ServerApp.ip=127.0.0.1", "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
         f"--ServerApp.root_dir={root}", f"--LabApp.workspaces_dir={home / 'workspaces'}",
         f"--LabApp.user_settings_dir={home / 'settings'}", "--LabApp.expose_app_in_browser=True",
         "--LabApp.news_url=None", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
         "--LabApp.extension_manager=readonly", *root_flag],
        cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.time() + 120
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}", timeout=5)
                break
            except OSError:
                if time.time() > deadline or proc.poll() is not None:
                    log_text = (tmp_path / "jupyter.log").read_text()[-3000:]
                    pytest.fail("JupyterLab did not start:\n" + log_text)
                time.sleep(0.5)
        yield f"http://127.0.0.1:{port}/lab/tree/{FIXTURE.name}?token={token}", out
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        log.close()


def test_widget_in_jupyterlab_records_the_keys_and_hands_over(browser, lab):
    b, _ = browser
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
    assert b_trap(browser) == [], "JupyterLab's page asked for something outside the machine"


# ---------------------------------------------------------------------------------------------
# (b) the same page from `ilcourse teleop steer`
# ---------------------------------------------------------------------------------------------


def _serve(tmp_path, *extra):
    """Start ``run_teleop`` (through ``python -m ilcourse.viz.teleop_server``); return (proc, url)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ilcourse.viz.teleop_server", "steer", "--port", "0", "--clock", "key",
         "--episodes", "1", "--demos", str(tmp_path / "demos.npz"), *extra],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, **_private_dirs(tmp_path / "home"), "OMP_NUM_THREADS": "1"})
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


def test_teleop_server_records_then_clone_drives_and_hands_over(browser, tmp_path):
    b, _ = browser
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
    assert b_trap(browser) == [], "the teleop page asked for something outside the machine"
