"""The registry of lecture demos: a demo is a function plus its name, help and knobs.

Each demo lives in a module of this package (one experiment a file) and registers itself with
``@demo(...)``; ``ilcourse.cli`` parses the command line and runs whichever is asked for.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class Result:
    """What a demo hands back to the runner.

    figure: a matplotlib Figure. replay: ``(learner, env, expert)`` for
    ``ilcourse.viz.replay.replay`` (expert may be None), or None for a demo with nothing 3D.
    lines: the numbers to print, one string per line.
    """

    figure: object
    replay: tuple | None = None
    lines: list[str] = field(default_factory=list)


@dataclass
class Demo:
    name: str
    run: Callable
    help: str
    notebook: str
    knobs: list = field(default_factory=list)  # [(flags, argparse kwargs), ...]


DEMOS: dict[str, Demo] = {}


def demo(name: str, *, help: str, notebook: str, knobs=()):
    """Register ``fn(args, progress) -> Result`` as ``ilcourse demo <name>``."""

    def register(fn):
        DEMOS[name] = Demo(name, fn, help, notebook, list(knobs))
        return fn

    return register


def positive_int(text: str) -> int:
    """argparse type: an int >= 1 (anything else is a usage error, exit 2)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an int >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an int >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {value}")
    return value


def probability(text: str) -> float:
    """argparse type: a float in (0, 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {value}")
    return value


def knob(*flags, **kwargs):
    return (flags, kwargs)


DEMOS_KNOB = knob("--demos", type=positive_int, help="expert demonstrations (default %(default)s)")
HORIZON_KNOB = knob("--horizon", type=positive_int, help="episode length T (default %(default)s)")
EPISODES_KNOB = knob("--episodes", type=positive_int,
                     help="evaluation episodes per policy (default %(default)s)")


def with_default(k, default):
    """The knob ``k`` (flags, argparse keywords) with another default: a demo's own lecture setting."""
    flags, kwargs = k
    return flags, {**kwargs, "default": default}
