"""The scene of a replay: the task's shapes for the learner and, beside it, the expert's ghost.

    learner, expert = task_shapes(env, learner_traj, expert_traj)  # lists of ilcourse.envs.shapes.Shape
    shapes = roles(learner, expert)                                  # named and coloured by role

The task draws itself: ``env.replay_shapes(obs)`` turns its observations into ``Shape``s (a box,
sphere, cylinder or capsule with a world pose per frame; ``ilcourse.envs.shapes``). This module
only asks it, names each shape by its role (``learner/``, ``expert/``, shared ``scene/``
scenery drawn once), paints the expert as a translucent ghost, and frames the scene
(``normalise``) so that one camera suits a 20 cm arm and a 2-unit arena alike. Drawing is
elsewhere: ``ilcourse.viz.replay`` (meshcat, one offline HTML page) and ``ilcourse.viz.plots``
(the same shapes top-down with matplotlib).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ilcourse.envs.shapes import Shape

GHOST_RGBA = (0.55, 0.7, 1.0, 0.35)  # the expert: pale blue, see-through


def task_env(env):
    """``env`` unwrapped (a Gymnasium id is made first); a TypeError if it cannot draw itself."""
    if isinstance(env, str):
        import gymnasium as gym

        import ilcourse  # noqa: F401  (registers the ids)

        env = gym.make(env)
    base = getattr(env, "unwrapped", env)
    if not callable(getattr(base, "replay_shapes", None)):
        raise TypeError(
            "env must be an ilcourse task that draws itself (an env with a replay_shapes(obs) "
            "method, such as PushBoxEnv or ReacherEnv; wrapped or not, or its Gymnasium id), "
            f"got {type(base).__module__}.{type(base).__name__}"
        )
    return base


def observations(name: str, value, obs_dim: int | None) -> np.ndarray:
    """``value`` (a Trajectory, or its observations) as a float array of shape (T+1, obs_dim)."""
    obs = getattr(value, "obs", value)  # a Trajectory, or the raw (T+1, obs_dim) array
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 2 or (obs_dim is not None and obs.shape[1] != obs_dim):
        want = f"(T+1, {obs_dim})" if obs_dim is not None else "(T+1, obs_dim)"
        raise ValueError(
            f"{name} must be a Trajectory or an obs array of shape {want}, got shape {obs.shape}"
        )
    if len(obs) == 0:
        raise ValueError(f"{name} must have at least one observation, got 0 rows")
    return obs


def task_shapes(env, learner, expert=None) -> tuple[list[Shape], list[Shape] | None]:
    """The task's own shapes (``env.replay_shapes``) for the learner's and the expert's observations."""
    base = task_env(env)
    shape = getattr(getattr(base, "observation_space", None), "shape", None)
    obs_dim = shape[0] if shape else None
    learner_shapes = base.replay_shapes(observations("learner", learner, obs_dim))
    expert_shapes = None if expert is None else base.replay_shapes(observations("expert", expert, obs_dim))
    return learner_shapes, expert_shapes


def roles(learner: list[Shape], expert: list[Shape] | None = None, learner_color=None) -> list[Shape]:
    """Prefix names by role; the expert becomes the ghost; shared scenery is kept once."""
    out = []
    for s in learner:
        rgba = s.rgba if (s.shared or learner_color is None) else _rgba(learner_color)
        out.append(replace(s, name=("scene/" if s.shared else "learner/") + s.name, rgba=rgba))
    for s in expert or []:
        if not s.shared:
            out.append(replace(s, name="expert/" + s.name, rgba=GHOST_RGBA))
    return out


def _rgba(color) -> tuple:
    c = tuple(float(v) for v in color)
    if len(c) not in (3, 4) or not all(0 <= v <= 1 for v in c):
        raise ValueError(f"learner_color must be 3 or 4 numbers in [0, 1], got {color!r}")
    return c if len(c) == 4 else c + (1.0,)


def normalise(shapes: list[Shape]) -> np.ndarray:
    """A transform that centres the scene at the origin and scales it to about 1 unit, so one
    camera placement suits both the Reacher (0.2 m) and PushBox (whatever units it uses)."""
    # Centres of everything, but only the moving parts' sizes: a wide floor must not count.
    points = np.concatenate([s.poses[:, :3, 3] for s in shapes])
    reach = max([max(s.size) for s in shapes if len(s.poses) > 1] or [0.0])
    lo, hi = points.min(axis=0) - reach, points.max(axis=0) + reach
    centre, radius = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-9)
    centre[2] = 0.0
    T = np.diag([1 / radius] * 3 + [1.0])
    T[:3, 3] = -centre / radius
    return T


def pad(poses: np.ndarray, n: int) -> np.ndarray:
    """Hold the last pose so that a shorter episode waits at its end for the longer one."""
    return np.concatenate([poses, np.repeat(poses[-1:], n - len(poses), axis=0)])
