"""What the browser tests share: the system Chromium, its network trap, a JupyterLab to open.

Four test files open pages in a real browser (test_browser: an exported replay; test_book: the
course website; test_student_walk: a graded exercise in JupyterLab; test_teleop_browser: the
teleoperation widget). They all need the same few things, kept here once:

- ``chromium()``: the system browser (Debian's ``/usr/bin/chromium`` wrapper when present).
  Playwright drives it through ``executable_path``; ``playwright install`` (a download) is never
  used. Missing, it skips, except in CI (ILCOURSE_CI=1), where it fails.
- ``Trap``: a fake HTTP proxy on 127.0.0.1. Chromium sends every request for another host to it;
  it notes the request's first line and hangs up, so the browser is offline and the test sees
  what a page tried to fetch (the loopback is never proxied, so a local JupyterLab still loads).
- ``private_dirs(base)``: environment variables that keep a program's caches and settings under
  ``base`` (nothing written to the home directory: tests/leftovers.py checks).
- ``jupyter_lab(...)``: JupyterLab on 127.0.0.1, a free port and a token, stopped with its
  whole process group.

The Playwright browser itself is the ``offline_browser`` fixture of conftest.py.
"""

from __future__ import annotations

import contextlib
import importlib.util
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
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import skip_or_fail

# Flags for every headless run. Debian's chromium renders WebGL on the CPU with SwiftShader
# once it is told that is acceptable (the replays are WebGL).
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--no-first-run"]


def chromium() -> str:
    """The system Chromium's path (skips, or fails in CI, when there is none)."""
    # Debian's /usr/bin/chromium is a wrapper script that sets the browser's flags: use it
    if Path("/usr/bin/chromium").exists():
        return "/usr/bin/chromium"
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    skip_or_fail("headless Chromium not found (Debian: apt-get install -y chromium)")
    raise AssertionError("unreachable")  # skip_or_fail raises


def require_playwright() -> None:
    if importlib.util.find_spec("playwright") is None:
        skip_or_fail("the Python package playwright is not installed "
                     "(pip install playwright; never `playwright install`)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Trap:
    """A fake HTTP proxy on 127.0.0.1 that notes the first line of every request and hangs up."""

    def __init__(self):
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port, self.requests = self.server.getsockname()[1], []
        threading.Thread(target=self._serve, daemon=True).start()

    @property
    def flag(self) -> str:
        """The Chromium flag that sends every request for another host here."""
        return f"--proxy-server=http://127.0.0.1:{self.port}"

    def _serve(self):
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:  # closed
                return
            with conn:
                conn.settimeout(2)
                try:
                    line = conn.recv(4096).split(b"\r\n")[0].decode()
                except OSError:
                    continue
                if line:  # Chromium pre-connects sockets it may never use: no bytes, no request
                    self.requests.append(line)

    def page_requests(self) -> list[str]:
        """Requests except Chromium's own background ones (updates, accounts, dictionaries),
        which the trap blocks like any other but which no page asked for."""
        host = re.compile(r"^\S+ (https?://)?([^/:\s]+)")
        own = (".google.com", ".googleapis.com", ".gvt1.com")

        def background(request: str) -> bool:
            match = host.match(request)
            return match is not None and match.group(2).endswith(own)  # unparsed lines are kept

        return [r for r in self.requests if not background(r)]

    def close(self) -> None:
        self.server.close()


def private_dirs(base: Path) -> dict:
    """Environment variables that keep a program's caches, settings and data under ``base``."""
    return {name: str(base / name.lower()) for name in
            ("XDG_CACHE_HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME", "MPLCONFIGDIR", "IPYTHONDIR",
             "JUPYTER_RUNTIME_DIR", "JUPYTER_CONFIG_DIR", "JUPYTERLAB_SETTINGS_DIR",
             "JUPYTERLAB_WORKSPACES_DIR")}


@contextlib.contextmanager
def jupyter_lab(root: Path, home: Path, *, env: dict | None = None,
                args: tuple[str, ...] = ()) -> Iterator[tuple[str, str]]:
    """JupyterLab serving ``root`` on 127.0.0.1 (a free port, a token, every file it writes under
    ``home``); yields ``(base_url, token)`` and stops the server's whole process group."""
    if shutil.which("jupyter", path=str(Path(sys.executable).parent)) is None:
        skip_or_fail("jupyter is not installed in this environment")
    home.mkdir(parents=True, exist_ok=True)
    port, token = free_port(), os.urandom(16).hex()
    full_env = {**os.environ, **private_dirs(home), "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1",
                **(env or {})}
    command = [str(Path(sys.executable).parent / "jupyter"), "lab", "--no-browser",
               "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
               f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
               "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
               *args]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        command.append("--allow-root")
    log_path = home / "lab.log"
    log = log_path.open("w")
    proc = subprocess.Popen(command, cwd=root, env=full_env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        deadline = time.time() + 120
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}",
                                            timeout=5):
                    break
            except OSError:
                if time.time() > deadline or proc.poll() is not None:
                    pytest.fail("JupyterLab did not start:\n" + log_path.read_text()[-3000:])
                time.sleep(0.5)
        yield f"http://127.0.0.1:{port}", token
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        log.close()


class OfflineBrowser(tuple):
    """``(browser, trap)``: a Playwright Chromium whose requests for other hosts go to ``trap``."""

    @property
    def browser(self):
        return self[0]

    @property
    def trap(self) -> Trap:
        return self[1]


@pytest.fixture
def offline_browser(tmp_path_factory) -> Iterator[OfflineBrowser]:
    """Headless system Chromium under Playwright, offline (the trap proxy), its profile and
    caches in a temporary directory. Registered for every test by conftest.py's pytest_plugins."""
    require_playwright()
    path = chromium()
    from playwright.sync_api import sync_playwright

    trap = Trap()
    try:
        with sync_playwright() as p:
            env = {**os.environ, **private_dirs(tmp_path_factory.mktemp("chromium-home"))}
            browser = p.chromium.launch(executable_path=path, env=env, args=[*FLAGS, trap.flag])
            try:
                yield OfflineBrowser((browser, trap))
            finally:
                browser.close()
    finally:
        trap.close()
