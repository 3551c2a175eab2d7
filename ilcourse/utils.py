"""Small helpers shared by the whole package."""

from __future__ import annotations

import ctypes.util
import os
import random
import sys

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
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise TypeError(f"seed must be an int, got {type(seed).__name__} ({seed!r})")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    random.seed(int(seed))
    np.random.seed(int(seed) % 2**32)
    try:
        import torch

        torch.manual_seed(int(seed))
    except ImportError:  # torch is a dependency, but seeding numpy alone is still useful
        pass
    return np.random.default_rng(int(seed))


def check_finite_array(name: str, value, shape: tuple | None = None) -> np.ndarray:
    """Return ``value`` as a float array; raise ValueError naming ``name`` if NaN/inf or
    (when ``shape`` is given) if its shape differs. ``None`` in ``shape`` matches any size."""
    arr = np.asarray(value, dtype=np.float64)
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == d for s, d in zip(shape, arr.shape))
        if not ok:
            want = str(tuple("N" if s is None else s for s in shape)).replace("'N'", "N")
            raise ValueError(f"{name} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {arr.tolist()}")
    return arr
