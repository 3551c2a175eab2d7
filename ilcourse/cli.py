"""``ilcourse demo``: the course's key effects, one command each, for a live lecture.

    ilcourse demo --list                      # what there is
    ilcourse demo bc-drift                    # BC's box drifts away from the expert's (PushBox)
    ilcourse demo bc-drift --demos 5 --html replay.html   # also write a self-contained page
    python -m ilcourse demo t2-vs-t --horizon 400

Every demo is WIRING ONLY: it calls the package functions its notebook uses (``ilcourse.algos``,
``ilcourse.theory``, ``ilcourse.viz``), at lecture settings small enough for <= 30 s on a laptop
CPU (each demo's ``--help`` says which, and how they differ from the notebook's). A demo returns
a ``Result``: its figure, an optional rollout to replay in 3D, and a few lines of numbers. The
runner (``run_demo``) then does the same for every demo:

- the figure is shown in a window, or, without a display (``MPLBACKEND=Agg``), saved to a PNG
  whose path is printed;
- the rollout plays in the live meshcat viewer (its server listens on 127.0.0.1 only), or with
  ``--html PATH`` goes into one self-contained HTML page (figure, numbers and 3D replay; it
  plays offline, with no server) whose path is printed.

The demos themselves live in ``ilcourse.demos``, one module each (adding one: see that package).
"""

from __future__ import annotations

import argparse
import base64
import html
import io
import os
import sys
import tempfile
from pathlib import Path

from ilcourse.demos import DEMOS, Demo, Result

# ---------------------------------------------------------------------------------------------
# The runner: progress bar, figure, replay (the same for every demo)
# ---------------------------------------------------------------------------------------------

NON_INTERACTIVE = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}


def _has_display() -> bool:
    import matplotlib

    backend = matplotlib.get_backend().lower()
    return backend not in NON_INTERACTIVE and not backend.startswith("module://matplotlib_inline")


def _png(figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def html_page(name: str, result: Result, replay_page: str | None) -> str:
    """One self-contained page: the figure (an inline PNG), the numbers, the 3D replay (an iframe
    whose page inlines meshcat's JavaScript). It loads nothing from the network."""
    figure = base64.b64encode(_png(result.figure)).decode("ascii")
    numbers = html.escape("\n".join(result.lines))
    frame = ""
    if replay_page is not None:
        frame = (f'<iframe srcdoc="{html.escape(replay_page, quote=True)}" '
                 'style="width: 100%; height: 480px; border: none"></iframe>')
    return (f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>ilcourse demo {name}</title></head>'
            f'<body style="font-family: sans-serif; max-width: 1100px; margin: auto">\n'
            f"<h1>ilcourse demo {html.escape(name)}</h1>\n"
            f'<img alt="{html.escape(name)} figure" style="max-width: 100%" '
            f'src="data:image/png;base64,{figure}">\n'
            f"<pre>{numbers}</pre>\n{frame}\n</body></html>\n")


def run_demo(spec: Demo, args) -> int:
    import matplotlib.pyplot as plt
    from tqdm.auto import tqdm

    from ilcourse import seed_everything

    seed_everything(args.seed)
    try:
        import torch

        torch.set_num_threads(1)  # tiny networks: one thread is faster, and leaves a core free
    except ImportError:  # pragma: no cover - torch is a dependency
        pass

    with tqdm(desc=spec.name, unit="step", file=sys.stderr, dynamic_ncols=True) as bar:

        def progress(stage: str):
            bar.set_postfix_str(stage)
            bar.update(1)

        result = spec.run(args, progress)
        progress("done")
    for line in result.lines:
        print(line)

    replay_page, viewer_url = None, None
    if result.replay is not None and not args.no_replay:
        from ilcourse.viz.live import get_viewer
        from ilcourse.viz.replay import replay

        learner, env, expert = result.replay
        live = args.html is None
        shown = replay(learner, env, expert=expert, live=live)
        replay_page = shown.page
        if live:
            viewer_url = get_viewer().url()
            print(f"3D replay (learner solid, expert ghost) in the meshcat viewer: {viewer_url}")
    if args.html is not None:
        path = Path(args.html)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(html_page(spec.name, result, replay_page), encoding="utf-8")
        print(f"wrote {path.resolve()}")

    if _has_display():
        if viewer_url is not None:
            import webbrowser

            webbrowser.open(viewer_url)
        plt.show()  # blocks until the window is closed
    else:
        figure_path = Path(args.figure or Path(tempfile.gettempdir()) / "ilcourse-demos" / f"{spec.name}.png")
        figure_path.parent.mkdir(parents=True, exist_ok=True)
        result.figure.savefig(figure_path, dpi=110)
        print(f"no display: saved the figure to {figure_path.resolve()}")
    if viewer_url is not None and sys.stdin.isatty():
        input("press Enter to stop the viewer ")
    plt.close(result.figure)
    return 0


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ilcourse", description="Imitation-learning course tools.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo_parser = commands.add_parser(
        "demo", help="run a lecture demo", description="Run a lecture demo (each <= 30 s on a laptop CPU).",
        epilog="`ilcourse demo NAME --help` lists a demo's settings.")
    demo_parser.add_argument("--list", action="store_true", help="list the demos and exit")
    names = demo_parser.add_subparsers(dest="name", metavar="NAME")
    for spec in DEMOS.values():
        sub = names.add_parser(spec.name, help=spec.help.split(". ")[0], description=spec.help,
                               epilog=f"Notebook: {spec.notebook}.")
        sub.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
        for flags, kwargs in spec.knobs:
            sub.add_argument(*flags, **kwargs)
        sub.add_argument("--html", metavar="PATH", default=None,
                         help="write a self-contained HTML page (figure + 3D replay) to PATH and print "
                         "the path, instead of opening the live meshcat viewer")
        sub.add_argument("--figure", metavar="PATH", default=None,
                         help="where to save the figure when there is no display (default: a temp dir)")
        sub.add_argument("--no-replay", action="store_true", help="skip the 3D replay")
        sub.set_defaults(demo_parser=sub)
    parser.set_defaults(demo_parser=demo_parser)
    from ilcourse.viz.teleop_server import add_teleop_parser  # `ilcourse teleop steer`: drive it yourself

    add_teleop_parser(commands)
    return parser


def list_demos() -> str:
    width = max(len(name) for name in DEMOS)
    return "\n".join(f"{spec.name:<{width}}  {spec.help.split('. ')[0]}  [notebook {spec.notebook}]"
                     for spec in DEMOS.values())


def main(argv=None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "teleop":
        from ilcourse.viz.teleop_server import run_teleop

        return run_teleop(args)
    if args.command != "demo":
        parser.print_usage(sys.stderr)
        parser.exit(2, "ilcourse: error: choose a command: demo or teleop\n")
    if args.list:
        print(list_demos())
        return 0
    demo_parser: argparse.ArgumentParser = args.demo_parser
    if args.name is None:
        demo_parser.error("choose a demo NAME, or --list")
    try:
        return run_demo(DEMOS[args.name], args)
    except argparse.ArgumentTypeError as err:  # a knob combination the type check could not see
        demo_parser.error(str(err))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
