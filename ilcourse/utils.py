"""Small helpers shared by the whole package: seeding, the argument validators, beta schedules.

This is the bottom layer: it imports nothing from ilcourse, and everything may import it.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import dataclasses
import math
import os
import random
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np


def choose_mujoco_gl() -> None:
    """Pick a headless OpenGL backend for MuJoCo before it is imported (Linux only).

    MuJoCo reads MUJOCO_GL once, when it is first imported, so this runs in
    ``ilcourse/__init__.py`` before anything can import mujoco. EGL renders without a display
    (Mesa's software EGL works on a CPU laptop); OSMesa is the fallback
    (Debian: ``apt-get install libosmesa6``). If neither library exists we leave the
    variable alone: importing and stepping still work, only ``render()`` fails.
    A value the user has set always wins.
    """
    if "MUJOCO_GL" in os.environ or not sys.platform.startswith("linux"):
        return
    if ctypes.util.find_library("EGL"):
        os.environ["MUJOCO_GL"] = "egl"
    elif ctypes.util.find_library("OSMesa"):
        os.environ["MUJOCO_GL"] = "osmesa"


def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python's ``random``, NumPy's global generator and torch; return a fresh Generator.

    Same seed, same numbers: every notebook calls this once in its set-up cell.
    """
    seed = check_int("seed", seed, low=0)
    random.seed(int(seed))
    np.random.seed(int(seed) % 2**32)
    try:
        import torch

        torch.manual_seed(int(seed))
    except ImportError:  # torch is a dependency, but seeding numpy alone is still useful
        pass
    return np.random.default_rng(int(seed))


# ---------------------------------------------------------------------------------------------
# Argument validators: one exception type per kind of mistake, everywhere in the package.
#   TypeError  - the argument has the wrong type ("half" for a probability, 2.5 for a count);
#   ValueError - the type is right but the value is not (-1 for a count, 1.5 for a probability,
#                NaN, a wrong shape).
# Every message names the argument, what was expected and what was given:
#   "horizon must be an int >= 1, got 0".
# ---------------------------------------------------------------------------------------------


def _given(value) -> str:
    """How a message shows a wrong-TYPE argument: its type and its value."""
    text = repr(value)
    return f"{type(value).__name__} ({text if len(text) <= 60 else text[:57] + '...'})"


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def check_int(name: str, value, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int in [low, high] (either end may be open: None).

    TypeError if it is not an integer (a bool or 2.0 is not); ValueError if it is out of range.
    """
    if low is not None and high is not None:
        expected = f"an int in [{low}, {high}]"
    elif low is not None:
        expected = f"an int >= {low}"
    elif high is not None:
        expected = f"an int <= {high}"
    else:
        expected = "an int"
    if not _is_int(value):
        raise TypeError(f"{name} must be {expected}, got {_given(value)}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{name} must be {expected}, got {value!r}")
    return int(value)


def check_positive_int(name: str, value) -> int:
    """``value`` as an int >= 1 (a count: rounds, episodes, epochs, samples)."""
    return check_int(name, value, low=1)


def check_number(name: str, value, low: float | None = None, high: float | None = None, *,
                 low_open: bool = False, high_open: bool = False, expected: str | None = None) -> float:
    """``value`` as a finite float in [low, high] (``low_open``/``high_open``: that end excluded).

    TypeError if it is not a real number (a str or a bool is not); ValueError if it is NaN,
    infinite or out of range. ``expected`` overrides the description in the message.
    """
    if expected is None:
        left = "" if low is None else (f"> {low:g}" if low_open else f">= {low:g}")
        right = "" if high is None else (f"< {high:g}" if high_open else f"<= {high:g}")
        expected = "a finite number" + (f" {left}" if left else "") + (
            f"{' and' if left else ''} {right}" if right else "")
    if not _is_real(value):
        raise TypeError(f"{name} must be {expected}, got {_given(value)}")
    x = float(value)
    bad = not math.isfinite(x) or (low is not None and (x <= low if low_open else x < low)) or (
        high is not None and (x >= high if high_open else x > high))
    if bad:
        raise ValueError(f"{name} must be {expected}, got {value!r}")
    return x


def check_positive(name: str, value) -> float:
    """``value`` as a finite float > 0 (a learning rate, a threshold, a bandwidth)."""
    return check_number(name, value, 0.0, low_open=True, expected="a finite number > 0")


def check_probability(name: str, value) -> float:
    """``value`` as a float in [0, 1]: TypeError for ``"half"``, ValueError for 1.5 or NaN."""
    return check_number(name, value, 0.0, 1.0, expected="a number in [0, 1]")


def check_fraction(name: str, value) -> float:
    """``value`` as a float in [0, 1) (a share held out, e.g. a validation fraction)."""
    return check_number(name, value, 0.0, 1.0, high_open=True, expected="a number in [0, 1)")


def check_horizon(horizon, default: int | None = None, name: str = "horizon") -> int:
    """T: ``default`` when ``horizon`` is None, else an int >= 1."""
    if horizon is None:
        if default is None:
            raise ValueError(f"{name} must be an int >= 1, got None (and there is no default)")
        return int(default)
    return check_int(name, horizon, low=1)


def check_choice(name: str, value, choices):
    """``value`` if it is one of ``choices``, else ValueError listing them."""
    choices = tuple(choices)
    try:
        ok = value in choices
    except TypeError:  # an unhashable value in a set-like choices
        ok = False
    if not ok:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


def check_finite_array(name: str, value, shape: tuple | None = None) -> np.ndarray:
    """``value`` as a float array: TypeError if it is not numeric; ValueError if it has NaN/inf
    or (when ``shape`` is given) another shape. ``None`` in ``shape`` matches any size."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a numeric array, got {_given(value)}") from err
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == d for s, d in zip(shape, arr.shape))
        if not ok:
            want = str(tuple("N" if s is None else s for s in shape)).replace("'N'", "N")
            raise ValueError(f"{name} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        text = np.array2string(arr, threshold=20)
        raise ValueError(f"{name} must be finite (no NaN or inf), got {text}")
    return arr


if TYPE_CHECKING:
    from _typeshed import DataclassInstance

ConfigT = TypeVar("ConfigT", bound="DataclassInstance")


def make_config(config_class: type[ConfigT], config: ConfigT | None, settings: dict, *, what: str,
                elsewhere: str = "") -> ConfigT:
    """An algorithm's hyperparameters: ``config`` (default ``config_class()``, a frozen dataclass)
    with the keyword ``settings`` replacing its fields, validated by its ``__post_init__``.

    TypeError when ``config`` is not a ``config_class`` or a setting is not one of its fields (the
    message lists them; ``elsewhere`` says where other settings go, e.g. "(PPO's go in ppo_kwargs)").
    """
    if config is not None and not isinstance(config, config_class):
        raise TypeError(f"config must be a {config_class.__name__} or None, got {_given(config)}")
    names = [f.name for f in dataclasses.fields(config_class)]
    unknown = sorted(set(settings) - set(names))
    if unknown:
        raise TypeError(f"unknown {what} setting {unknown[0]!r}: expected one of the fields of "
                        f"{config_class.__name__} {names}" + (f" {elsewhere}" if elsewhere else ""))
    return dataclasses.replace(config or config_class(), **settings)


def check_hidden(name: str, hidden) -> tuple:
    """Hidden layer widths as a tuple of ints >= 1 (a list or a tuple; () for no hidden layer)."""
    if not isinstance(hidden, (tuple, list)):
        raise TypeError(f"{name} must be a tuple of ints >= 1, got {_given(hidden)}")
    return tuple(check_positive_int(f"{name}[{i}]", h) for i, h in enumerate(hidden))


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb"):
    """Open a temporary file beside ``path`` for writing; on success rename it onto ``path``.

    ``os.replace`` is atomic on POSIX and Windows, so a reader (or a later run) sees either the
    old file or the complete new one, never half a file, even if the writer is killed mid-save.
    On an exception the temporary file is removed and the old file is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


# ---------------------------------------------------------------------------------------------
# beta schedules for DAgger's mixture pi_mix = beta_n pi_expert + (1 - beta_n) pi_n.
# They live here, below both ``ilcourse.theory`` (the exact ``tabular_dagger``) and
# ``ilcourse.algos.dagger``, so the two read a schedule's name the same way, in one place.
# A schedule maps the round n = 1, 2, ... to beta_n in [0, 1].
# ---------------------------------------------------------------------------------------------


def constant_beta(beta: float) -> Callable[[int], float]:
    """beta_n = beta for every round (beta = 1 every round is plain behaviour cloning)."""
    beta = check_probability("beta", beta)
    return lambda n: beta


def linear_beta(n_decay: int) -> Callable[[int], float]:
    """beta_n = max(0, 1 - (n - 1) / n_decay): 1 in round 1, 0 from round n_decay + 1 on."""
    n_decay = check_positive_int("n_decay", n_decay)
    return lambda n: max(0.0, 1.0 - (n - 1) / n_decay)


def exponential_beta(p: float) -> Callable[[int], float]:
    """beta_n = p^(n-1), Ross et al.'s beta_i = p^(i-1): 1 in round 1, then geometric decay."""
    p = check_probability("p", p)
    return lambda n: p ** (n - 1)


def pure_beta() -> Callable[[int], float]:
    """beta_1 = 1, beta_n = 0 for n >= 2: the expert once, then only the learner's states."""
    return lambda n: 1.0 if n == 1 else 0.0


BETA_SCHEDULES = ("pure", "linear", "exponential", "constant")


def beta_schedule(beta, n_rounds: int) -> Callable[[int], float]:
    """Read a ``beta`` argument as a schedule n -> beta_n, for a run of ``n_rounds`` rounds.

    ``beta`` is a schedule (any callable), a number in [0, 1] (constant), or a name:
    ``"pure"`` (1, 0, 0, ...), ``"linear"`` (1 down to 0 over the rounds: ``linear_beta(N - 1)``),
    ``"exponential"`` (0.5^(n-1)) or ``"constant"`` (0.5).
    """
    n_rounds = check_positive_int("n_rounds", n_rounds)
    if callable(beta):
        return beta
    if isinstance(beta, str):
        name = check_choice("beta", beta, BETA_SCHEDULES)
        return {"pure": pure_beta, "linear": lambda: linear_beta(max(1, n_rounds - 1)),
                "exponential": lambda: exponential_beta(0.5), "constant": lambda: constant_beta(0.5),
                }[name]()
    return constant_beta(beta)


def beta_at(schedule: Callable[[int], float], n: int) -> float:
    """beta_n = schedule(n), checked to be a number in [0, 1] (the message names the round)."""
    return check_probability(f"beta_{n}", schedule(n))
