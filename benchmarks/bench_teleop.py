"""Teleoperation latency: key press to drawn step, in milliseconds, through each path a step takes.

    python benchmarks/bench_teleop.py                  # all three
    python benchmarks/bench_teleop.py python server    # some: python, server, jupyter

- ``python``: one step message through ``TeleopSession.handle_message`` (parse, map to an action,
  step Steer, build the frame), no browser: the floor under the two others.
- ``server``: headless Chromium on the page ``ilcourse teleop steer`` serves (one HTTP POST per step).
- ``jupyter``: headless Chromium on JupyterLab with the widget (anywidget; the step goes to the
  kernel as a comm message and the frame comes back as a synced trait).

In the browser the page itself measures each step: ``performance.now()`` at the key press and again
after the frame for that step is drawn on the canvas (``canvas.latencies``); 50 presses (clock
"key", one step each, the next press after the previous step is drawn). Printed: median and 90th
percentile. At 10 control steps a second, a step has 100 ms; a round trip well under that keeps up.
Playwright drives the system Chromium (``/usr/bin/chromium``); nothing is downloaded. Not a test.
"""

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]
PRESSES = 50


def private_env(base: Path) -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1",
            **{name: str(base / name.lower()) for name in
               ("XDG_CACHE_HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME", "MPLCONFIGDIR", "IPYTHONDIR",
                "JUPYTER_RUNTIME_DIR", "JUPYTER_CONFIG_DIR")}}


def report(name: str, ms) -> None:
    ms = np.asarray(ms, dtype=float)
    print(f"{name:<34} median {np.median(ms):7.2f} ms | 90th percentile {np.percentile(ms, 90):7.2f} ms "
          f"| {len(ms)} steps")


def bench_python() -> None:
    from ilcourse.envs.steer import SteerEnv
    from ilcourse.viz.teleop import TeleopSession

    session = TeleopSession(SteerEnv(obstacle=True), seed=0)
    times = []
    for i in range(500):
        t0 = time.perf_counter()
        session.handle_message({"kind": "step", "keys": ["ArrowRight" if i % 20 < 10 else "ArrowUp"],
                                "target": None})
        times.append(1000 * (time.perf_counter() - t0))
    report("python: handle_message", times)


def press_and_measure(page, canvas) -> list:
    canvas.focus()
    start = int(canvas.get_attribute("data-seq") or 0)
    for i in range(1, PRESSES + 1):
        canvas.press("ArrowRight" if i % 10 < 5 else "ArrowLeft")
        page.wait_for_function("([c, s]) => Number(c.dataset.seq) >= s",
                               arg=[canvas.element_handle(), start + i], timeout=60_000)
    return canvas.evaluate("c => c.latencies")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_server(browser, tmp: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "ilcourse.viz.teleop_server", "steer", "--port", "0",
                             "--clock", "key", "--demos", str(tmp / "demos.npz")],
                            cwd=tmp, stdout=subprocess.PIPE, text=True, env=private_env(tmp / "server"))
    try:
        url = None
        for line in proc.stdout:
            m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
            if m:
                url = m.group(1)
                break
        page = browser.new_page()
        page.goto(url)
        canvas = page.locator("canvas.ilc-teleop-canvas")
        canvas.wait_for()
        report("server: key press -> drawn step", press_and_measure(page, canvas))
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def bench_jupyter(browser, tmp: Path) -> None:
    root = tmp / "root"
    root.mkdir()
    fixture = ROOT / "tests" / "fixtures" / "teleop" / "teleop_fixture.ipynb"
    shutil.copy(fixture, root / fixture.name)
    port, token = free_port(), os.urandom(16).hex()
    env = {**private_env(tmp / "lab"), "ILCOURSE_TELEOP_DIR": str(tmp / "out")}
    root_flag = ["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
    proc = subprocess.Popen(
        [str(Path(sys.executable).parent / "jupyter"), "lab", "--no-browser", f"--port={port}",
         "--ServerApp.ip=127.0.0.1", "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
         f"--ServerApp.root_dir={root}", f"--LabApp.workspaces_dir={tmp / 'ws'}",
         f"--LabApp.user_settings_dir={tmp / 'settings'}", "--LabApp.expose_app_in_browser=True",
         "--LabApp.news_url=None", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
         "--LabApp.extension_manager=readonly", *root_flag],
        cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        for _ in range(240):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}", timeout=5)
                break
            except OSError:
                time.sleep(0.5)
        page = browser.new_page(viewport={"width": 1200, "height": 1400})
        page.goto(f"http://127.0.0.1:{port}/lab/tree/{fixture.name}?token={token}", timeout=120_000)
        page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget"
                               " && window.jupyterapp.shell.currentWidget.sessionContext.session"
                               " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel",
                               timeout=120_000)
        page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
        canvas = page.locator("canvas.ilc-teleop-canvas").first
        canvas.wait_for(timeout=120_000)
        report("jupyter: key press -> drawn step", press_and_measure(page, canvas))
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


def main(sections) -> int:
    sections = sections or ["python", "server", "jupyter"]
    if "python" in sections:
        bench_python()
    browser_sections = [s for s in sections if s in ("server", "jupyter")]
    if not browser_sections:
        return 0
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        tmp = Path(tmp)
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, env=private_env(tmp / "chromium"))
        try:
            if "server" in browser_sections:
                bench_server(browser, tmp)
            if "jupyter" in browser_sections:
                bench_jupyter(browser, tmp)
        finally:
            browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
