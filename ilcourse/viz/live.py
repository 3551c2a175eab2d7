"""The live meshcat viewer: one server per kernel, on 127.0.0.1 only, stopped when Python exits.

    from ilcourse.viz.live import get_viewer
    get_viewer().url()      # open it in a browser; replay(..., live=True) draws there too

meshcat's own server listens on every network interface; this one runs meshcat's
ZeroMQ-to-WebSocket bridge in a child process (``python -m ilcourse.viz.live``) whose web and
ZeroMQ sockets are bound to the loopback address only, at free ports the system picks.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
from pathlib import Path

LOOPBACK = "127.0.0.1"

_viewer = None  # (process, Visualizer) of this kernel's server, started by get_viewer()


def get_viewer():
    """This kernel's live ``meshcat.Visualizer`` (started on first use, then reused).

    The server runs in a child process (``python -m ilcourse.viz.live``) whose web and
    ZeroMQ sockets listen on 127.0.0.1 at free ports the system picks, so it works when
    meshcat's defaults (7000, 6000) are taken. It stops when Python exits. Open ``.url()``.
    """
    global _viewer
    if _viewer is not None and _viewer[0].poll() is None:
        return _viewer[1]
    import meshcat
    from meshcat.visualizer import ViewerWindow

    log = tempfile.TemporaryFile()  # the server's chatter; read back only if it fails
    env = dict(os.environ)
    # The child must import this package even when it was put on sys.path by hand (Colab).
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "ilcourse.viz.live", "--parent", str(os.getpid())],
        stdout=subprocess.PIPE,
        stderr=log,
        stdin=subprocess.DEVNULL,
        env=env,
        # A new session: interrupting a notebook cell (SIGINT to the group) keeps the server.
        start_new_session=True,
    )
    urls = {}
    while len(urls) < 2:
        line = proc.stdout.readline().decode().strip()
        if not line:  # the child closed its output: it failed to start
            proc.wait()
            log.seek(0)
            raise RuntimeError("the meshcat server exited at start-up:\n" + log.read().decode())
        key, _, value = line.partition("=")
        urls[key] = value
    window = ViewerWindow(zmq_url=urls["zmq_url"], start_server=False, server_args=[])
    # ViewerWindow asked the server for its URL; keep the loopback one we were told.
    window.web_url = urls["web_url"]
    _viewer = (proc, meshcat.Visualizer(window=window))
    return _viewer[1]


def close_viewer() -> None:
    """Stop this kernel's live server (also done at exit). Safe to call twice.

    meshcat's own ``Visualizer.close()`` raises (its window has no ``close``), so the ZeroMQ
    socket is closed here and the server process is terminated, then killed if it lingers.
    """
    global _viewer
    if _viewer is None:
        return
    proc, vis = _viewer
    _viewer = None
    vis.window.zmq_socket.close(linger=0)
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    proc.stdout.close()


atexit.register(close_viewer)


def _serve(parent_pid: int) -> None:
    """The child: meshcat's ZeroMQ-to-WebSocket bridge, every socket on 127.0.0.1."""
    import tornado.httpserver
    import tornado.ioloop
    import tornado.netutil
    import tornado.web
    import zmq
    from meshcat.servers import zmqserver as zs
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackApp(tornado.web.Application):
        def listen(self, port, address="", **kwargs):
            # meshcat calls listen(port) with no address, which means every interface.
            sockets = tornado.netutil.bind_sockets(port, address=LOOPBACK)
            server = tornado.httpserver.HTTPServer(self, **kwargs)
            server.add_sockets(sockets)
            self.port = sockets[0].getsockname()[1]
            return server

    class LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self):  # meshcat's own routes, served by the loopback app
            return LoopbackApp(
                [
                    (
                        r"/static/(.*)",
                        zs.StaticFileHandlerNoCache,
                        {"path": zs.VIEWER_ROOT, "default_filename": zs.VIEWER_HTML},
                    ),
                    (r"/", zs.WebSocketHandler, {"bridge": self}),
                ]
            )

    # Port 0 and ":*": the system picks a free port, so taken defaults do not matter.
    bridge = LoopbackBridge(zmq_url=f"tcp://{LOOPBACK}:*", host=LOOPBACK, port=0)
    bridge.zmq_url = bridge.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
    bridge.fileserver_port = bridge.app.port
    bridge.web_url = f"http://{LOOPBACK}:{bridge.app.port}/static/"
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stdout = sys.stderr  # nobody reads our stdout any more: do not let it fill up

    def stop_if_orphaned():
        # If the kernel died without running atexit (killed), do not outlive it.
        if os.getppid() != parent_pid:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, 1000).start()
    bridge.run()


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="meshcat server on 127.0.0.1 (ilcourse)")
    parser.add_argument("--parent", type=int, required=True, help="pid of the kernel")
    _serve(parser.parse_args().parent)
