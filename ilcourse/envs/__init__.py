"""The course's tasks. Importing this module registers the Gymnasium ids.

- ``ilcourse/PushBox-v0``: pymunk, top-down 2D pushing (``ilcourse.envs.pushbox``).
- ``ilcourse/Reacher-v0``: MuJoCo 2-link planar arm (``ilcourse.envs.reacher``).
- ``ilcourse/Steer-v0``: pymunk point mass steered to a goal, GAIL's fast task
  (``ilcourse.envs.steer``).
- Tabular MDPs with exact dynamic programming live in ``ilcourse.envs.tabular``.

The physics modules are imported lazily by Gymnasium (entry points are strings), so
``import ilcourse`` stays fast and does not need MuJoCo unless you make a Reacher.

Each task class answers the two questions the rest of the package asks about a task:
``env.make_expert(**kwargs)``, its scripted expert (what ``ilcourse.experts.expert_for`` returns),
and ``env.replay_shapes(obs)``, what a replay draws at each observation (plain data,
``ilcourse.envs.shapes.Shape``; ``ilcourse.viz.replay`` draws it). So a new task is one module here
plus its line in ``_ENVS`` below; nothing elsewhere dispatches on the task's class.

PushBox, Reacher and Steer have a state API: ``state = env.get_state()`` is a plain dict of numbers
and numpy arrays (each env's docstring lists the fields), ``obs = env.set_state(state)`` puts
the simulation in exactly that state and returns its observation (no step is taken). All
check a state with ``check_state`` below.
"""

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

_ENVS = {
    "ilcourse/PushBox-v0": ("ilcourse.envs.pushbox:PushBoxEnv", 200),
    "ilcourse/Reacher-v0": ("ilcourse.envs.reacher:ReacherEnv", 100),
    "ilcourse/Steer-v0": ("ilcourse.envs.steer:SteerEnv", 50),
}

for _env_id, (_entry_point, _steps) in _ENVS.items():
    if _env_id not in registry:
        # The env enforces its own horizon (it truncates at `horizon` steps), so the
        # TimeLimit wrapper is not added here: one place decides when an episode ends.
        register(id=_env_id, entry_point=_entry_point)


def box_dim(space, name: str = "space") -> int:
    """The width of a 1-D ``gymnasium.spaces.Box`` (an observation or action space), else a TypeError."""
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"{name} must be a 1-D gymnasium.spaces.Box, got {space}")
    return space.shape[0]


def check_state(state, fields: dict) -> dict:
    """Check a ``set_state`` argument against ``fields``, a dict ``name -> kind``.

    ``kind`` is a shape tuple (a finite float array of that shape; ``()`` is one number),
    ``("int", low, high)`` (an integer in [low, high]) or ``("bool", n)`` (n booleans).
    Returns a new dict of float arrays / ints / bool arrays, so the env never keeps a
    reference to the caller's arrays. Every error is a ValueError (a TypeError for a state
    that is not a dict) naming the field, what was expected and what was given.
    """
    if not isinstance(state, Mapping):
        raise TypeError(f"state must be a dict as returned by get_state(), got {type(state).__name__}")
    unknown = [k for k in state if k not in fields]
    if unknown:
        raise ValueError(f"state has an unknown field {unknown[0]!r}: expected exactly the fields "
                         f"{list(fields)}, got {list(state)}")
    missing = [k for k in fields if k not in state]
    if missing:
        raise ValueError(f"state is missing the field {missing[0]!r}: expected exactly the fields "
                         f"{list(fields)}, got {list(state)}")
    out: dict[str, object] = {}
    for name, kind in fields.items():
        value, label = state[name], f"state[{name!r}]"
        if isinstance(kind, tuple) and kind and kind[0] == "int":
            _, low, high = kind
            ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
            if not ok or not low <= value <= high:
                raise ValueError(f"{label} must be an int in [{low}, {high}], got {value!r}")
            out[name] = int(value)
        elif isinstance(kind, tuple) and kind and kind[0] == "bool":
            arr = np.asarray(value)
            if arr.shape != (kind[1],) or not (arr.dtype == bool or np.isin(arr, (0, 1)).all()):
                raise ValueError(f"{label} must be {kind[1]} booleans, shape ({kind[1]},), "
                                 f"got {arr.dtype} array of shape {arr.shape}: {arr.tolist()}")
            out[name] = arr.astype(bool)
        else:
            try:
                arr = np.array(value, dtype=np.float64)  # a copy
            except (TypeError, ValueError):
                raise ValueError(f"{label} must be a finite float array of shape {kind}, "
                                 f"got {value!r}") from None
            if arr.shape != kind:
                raise ValueError(f"{label} must have shape {kind}, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{label} must be finite (no NaN or inf), got {arr.tolist()}")
            out[name] = arr
    return out
