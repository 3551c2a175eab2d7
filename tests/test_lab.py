"""`make lab` serves JupyterLab on 127.0.0.1 only, keeps its token, and the notebooks open."""

import os
import re
import signal
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

import psutil
import pytest
from browser import free_port

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def lab():
    port = free_port()
    proc = subprocess.Popen(
        ["make", "-s", "lab", f"JUPYTER_ARGS=--no-browser --port={port} --ServerApp.port_retries=0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )
    url, deadline, lines = None, time.time() + 90, []
    os.set_blocking(proc.stdout.fileno(), False)
    while time.time() < deadline and url is None and proc.poll() is None:
        chunk = proc.stdout.readline()
        if not chunk:
            time.sleep(0.2)
            continue
        lines.append(chunk)
        m = re.search(rf"(http://127\.0\.0\.1:{port}/lab\?token=[0-9a-f]+)", chunk)
        url = m.group(1) if m else None
    try:
        assert url, "make lab did not print its URL:\n" + "".join(lines[-20:])
        yield proc, port, url
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


def test_make_lab_listens_on_loopback_only_with_a_token(lab):
    proc, port, url = lab

    def listening_sockets():
        procs = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
        return [c for p in procs for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]

    # The URL can be printed a moment before the server's socket shows as listening (seen once in
    # a clean CI-like run): wait for it, up to 20 s, then check every listening socket.
    deadline = time.time() + 20
    listening = listening_sockets()
    while not any(c.laddr.port == port for c in listening) and time.time() < deadline:
        time.sleep(0.5)
        listening = listening_sockets()
    assert any(c.laddr.port == port for c in listening), listening
    assert all(c.laddr.ip in ("127.0.0.1", "::1") for c in listening), listening
    token = url.split("token=")[1]
    api = f"http://127.0.0.1:{port}/api/contents/00_welcome.ipynb"
    with urllib.request.urlopen(f"{api}?token={token}", timeout=30) as r:
        assert r.status == 200 and b"Welcome to ilcourse" in r.read()
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(api, timeout=30)  # without the token: refused
    assert err.value.code == 403
