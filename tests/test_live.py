"""The live meshcat viewer (ilcourse.viz.live): its server listens on loopback only, at free
ports, is reused, and is gone when Python ends."""

import os
import socket
import subprocess
import sys
import textwrap
import time
import urllib.request

import pytest

from ilcourse.viz import live
from ilcourse.viz.replay import replay

# ------------------------------------------------------------------ the live viewer

psutil = pytest.importorskip("psutil")


def _listening(pid: int) -> list:
    return [
        c.laddr
        for c in psutil.Process(pid).net_connections("inet")
        if c.status == psutil.CONN_LISTEN
    ]


@pytest.fixture
def fresh_viewer():
    live.close_viewer()
    yield
    live.close_viewer()


@pytest.mark.integration  # starts a meshcat server
def test_live_viewer_listens_on_loopback_only_and_is_reused(fresh_viewer, reacher_pair):
    vis = live.get_viewer()
    assert live.get_viewer() is vis
    proc = live._viewer[0]
    addrs = _listening(proc.pid)
    assert len(addrs) == 2  # the web server and the ZeroMQ socket
    assert all(a.ip == "127.0.0.1" for a in addrs), addrs
    # This process (the kernel) only connects: it listens on no address beyond loopback.
    assert [a for a in _listening(os.getpid()) if a.ip != "127.0.0.1"] == []
    ports = sorted(a.port for a in addrs)
    assert ports == sorted(
        [int(vis.url().split(":")[2].split("/")[0]), int(vis.window.zmq_url.rsplit(":", 1)[1])]
    )
    with urllib.request.urlopen(vis.url(), timeout=5) as r:
        assert r.status == 200 and b"MeshCat" in r.read()
    env, learner, expert = reacher_pair
    replay(learner, env, expert=expert, live=True)  # drawn through the live server too
    assert "<html" in vis.static_html()
    live.close_viewer()
    proc.wait(timeout=5)
    assert not psutil.pid_exists(proc.pid) or psutil.Process(proc.pid).status() == "zombie"


@pytest.mark.integration  # starts a meshcat server
def test_live_viewer_starts_when_meshcat_default_ports_are_taken(fresh_viewer):
    taken = []
    for port in (7000, 6000):
        s = socket.socket()
        try:
            s.bind(("127.0.0.1", port))
            s.listen()
            taken.append(s)
        except OSError:  # already taken by someone else: even better
            s.close()
    try:
        vis = live.get_viewer()
        with urllib.request.urlopen(vis.url(), timeout=5) as r:
            assert r.status == 200
        assert ":7000/" not in vis.url() and not vis.window.zmq_url.endswith(":6000")
    finally:
        for s in taken:
            s.close()


@pytest.mark.integration  # starts Python and a meshcat server
@pytest.mark.parametrize("how", ["exit", "killed"])
def test_no_server_left_behind_when_python_ends(how):
    script = textwrap.dedent(f"""
        import os, signal
        from ilcourse.viz import live
        live.get_viewer()
        print(live._viewer[0].pid, flush=True)
        if {how == "killed"!r}:
            os.kill(os.getpid(), signal.SIGKILL)  # no atexit: the server must notice alone
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    child = int(out.stdout.split()[-1])
    deadline = time.time() + 10
    while time.time() < deadline:
        if not psutil.pid_exists(child) or psutil.Process(child).status() == "zombie":
            break
        time.sleep(0.2)
    else:
        psutil.Process(child).kill()
        pytest.fail(f"meshcat server {child} still running after its kernel ended ({how})")
