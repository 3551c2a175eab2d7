"""``ilcourse teleop steer``: the notebook's teleoperation page, served on 127.0.0.1 for a lecture.

    ilcourse teleop steer                 # drive Steer; every episode is saved as a demonstration
    ilcourse teleop steer --clone         # train BC on those demonstrations and watch it drive
                                          # (hold the space bar to take over: HG-DAgger's gate)

A small standard-library HTTP server: ``GET /`` is the page, ``GET /teleop.js`` the same module the
notebook widget uses, ``GET /model`` its initial state and ``POST /msg`` one step message, answered
with the frame to draw (the simulation advances one control step per POST, as with the widget).
It listens on 127.0.0.1 only and the page loads nothing from elsewhere.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from ilcourse.viz.teleop import ASSETS, CLOCKS, TeleopSession, load_recorded, operator_transitions, page_html

DEFAULT_DIR = Path("artifacts") / "teleop"
MAX_BODY = 64 * 1024  # a step message is a few dozen bytes


def make_server(session: TeleopSession, *, port: int = 0, clock: str = "realtime", size: int = 500,
                title: str = "ilcourse teleop") -> ThreadingHTTPServer:
    """An HTTP server on 127.0.0.1:``port`` (0: a free port) driving ``session``; call
    ``serve_forever()`` (and ``shutdown()`` from another thread to stop it)."""
    if clock not in CLOCKS:
        raise ValueError(f"clock must be 'realtime' or 'key', got {clock!r}")
    lock = threading.Lock()  # one step at a time, whatever the browser sends
    fps = float(session.env.unwrapped.metadata["render_fps"])
    files = {"/teleop.js": ("teleop.js", "text/javascript"), "/teleop.css": ("teleop.css", "text/css")}

    class Handler(BaseHTTPRequestHandler):
        def _reply(self, body: bytes, content_type: str, code: int = 200):
            self.send_response(code)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self):  # noqa: N802 (the http.server API)
            path = self.path.split("?")[0]
            if path == "/":
                self._reply(page_html(title).encode(), "text/html; charset=utf-8")
            elif path in files:
                name, kind = files[path]
                self._reply((ASSETS / name).read_bytes(), kind + "; charset=utf-8")
            elif path == "/model":
                with lock:
                    state = {"frame": session.frame(status="click the canvas, then drive"),
                             "clock": clock, "fps": fps, "size": size}
                self._reply(json.dumps(state).encode(), "application/json")
            else:
                self._reply(b"not found", "text/plain", 404)

        def do_POST(self):  # noqa: N802
            length = int(self.headers.get("Content-Length") or 0)
            if self.path != "/msg" or not 0 < length <= MAX_BODY:
                return self._reply(b"bad request", "text/plain", 400)
            try:
                msg = json.loads(self.rfile.read(length))
                with lock:
                    frame = session.handle_message(msg)
            except (ValueError, TypeError) as err:
                return self._reply(str(err).encode(), "text/plain", 400)
            self._reply(json.dumps(frame).encode(), "application/json")

        def log_message(self, *args):  # quiet: one line per step would flood the lecture's terminal
            pass

    return ThreadingHTTPServer(("127.0.0.1", int(port)), Handler)


def add_teleop_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``teleop`` to the ``ilcourse`` command's subparsers."""
    p = subparsers.add_parser(
        "teleop", help="drive a task yourself in the browser and record demonstrations",
        description="Serve the teleoperation page on 127.0.0.1: drive with the arrows / W A S D or the "
        "mouse; every episode is saved as a demonstration. With --clone, BC trained on them drives "
        "and you can take over (hold the space bar). Notebook: 04d_you_are_the_expert.")
    p.add_argument("task", choices=["steer"], help="the task (Steer; PushBox is not supported yet)")
    p.add_argument("--clone", action="store_true",
                   help="train BC on the recorded demonstrations and let it drive (hold space to take over)")
    p.add_argument("--port", type=int, default=8765,
                   help="port on 127.0.0.1 (0: any free one; default %(default)s)")
    p.add_argument("--demos", metavar="PATH", default=str(DEFAULT_DIR / "steer_demos.npz"),
                   help="where demonstrations are saved / read (default %(default)s)")
    p.add_argument("--episodes", type=int, default=0, help="stop after this many episodes (0: until Ctrl-C)")
    p.add_argument("--clock", choices=CLOCKS, default="realtime",
                   help="'realtime': 10 steps a second while you drive; 'key': one step per key press")
    p.add_argument("--obstacle", action=argparse.BooleanOptionalAction, default=True,
                   help="an obstacle between start and goal (default on)")
    p.add_argument("--seed", type=int, default=0,
                   help="episode i starts from reset(seed + i) (default %(default)s)")
    return p


def run_teleop(args) -> int:
    """Run ``ilcourse teleop`` with parsed ``args``; returns the exit code."""
    from ilcourse.envs.steer import SteerEnv

    env = SteerEnv(obstacle=args.obstacle)
    demos = Path(args.demos)
    if args.clone:
        from ilcourse.algos import bc

        data = operator_transitions(load_recorded(demos))
        if data is None:
            print(f"no demonstrations at {demos}: record some first with `ilcourse teleop {args.task}`")
            return 1
        policy, _ = bc.train(data, n_steps=1000, val_fraction=0.0, lr=3e-3, seed=args.seed)
        print(f"BC trained on {len(data)} (s, a) pairs from {demos}")
        save_path = demos.with_name(demos.stem + "_clone_hg.npz")
        session = TeleopSession(env, mode="hg", learner=policy, seed=args.seed + 1000, save_path=save_path)
        title = "ilcourse teleop: your clone drives (hold space to take over)"
    else:
        save_path = demos
        # Adds to the demonstrations recorded earlier (episode i is still reset(seed + i)).
        session = TeleopSession(env, mode="record", seed=args.seed, save_path=save_path,
                                episodes=load_recorded(demos))
        title = "ilcourse teleop: you are the expert"
    server = make_server(session, port=args.port, clock=args.clock, title=title)
    host, port = server.server_address[:2]
    host = host.decode() if isinstance(host, bytes) else host
    print(f"teleop page: http://{host}:{port}/  (episodes are saved to {save_path}; Ctrl-C stops)",
          flush=True)
    start = len(session.episodes)
    stop = threading.Event()

    def watch():
        while not stop.wait(0.2):
            if args.episodes and len(session.episodes) - start >= args.episodes:
                server.shutdown()
                return

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        print("stopped", flush=True)
    finally:
        stop.set()
        server.server_close()
    print(f"{len(session.episodes) - start} episode(s) recorded this run, saved to {save_path}", flush=True)
    return 0


def main(argv=None) -> int:
    """``python -m ilcourse.viz.teleop_server steer [--clone ...]``: the same as ``ilcourse teleop``."""
    parser = argparse.ArgumentParser(prog="ilcourse")
    add_teleop_parser(parser.add_subparsers(dest="command", required=True))
    return run_teleop(parser.parse_args(["teleop", *(argv if argv is not None else sys.argv[1:])]))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
