"""Demonstrations as data: trajectories, flat (s, a) pairs, rollouts, and files.

- ``Trajectory``: one episode. ``obs`` has T+1 rows (s_0 .. s_T, the last one is where the
  episode stopped) and ``acts`` has T rows (a_0 .. a_{T-1}). Checked when it is built, so a
  mistake (an off-by-one, a missing action) fails at once with a message, not later in training.
- ``Transitions``: the flat dataset D = {(s_i, a_i)} that behaviour cloning trains on. DAgger
  grows it by aggregation: ``D_next = D + new_pairs``.
- ``rollout(env, policy, n_episodes, seed)``: run any callable ``obs -> action`` in an env;
  ``rollout_from(env, policy, state)``: one episode from an exact simulator state (``set_state``).
- ``save(path, trajectories)`` / ``load(path)``: a versioned ``.npz`` file.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ilcourse.utils import atomic_write, check_fraction, check_positive_int

FORMAT_VERSION = 1


def _as_array(name: str, value) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype == object:
        raise TypeError(f"{name} must be a numeric array, got an object array (ragged rows?)")
    if arr.ndim == 0:
        raise ValueError(f"{name} must have a leading time axis, got a scalar {arr!r}")
    return arr


def check_trajectories(trajectories) -> list:
    """``trajectories`` as a non-empty list of Trajectory, or an error naming the bad entry."""
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories must contain at least one Trajectory, got an empty list")
    for i, traj in enumerate(trajectories):
        if not isinstance(traj, Trajectory):
            raise TypeError(f"trajectories[{i}] must be a Trajectory, got {type(traj).__name__}")
    return trajectories


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode: ``obs`` (T+1, ...), ``acts`` (T, ...), optional ``rews`` (T,), ``infos`` (T dicts).

    ``terminal`` is True when the episode ended in a terminal state (``terminated`` in
    Gymnasium), False when it was cut off by the horizon or by the caller (``truncated``).
    """

    obs: np.ndarray
    acts: np.ndarray
    rews: np.ndarray | None = None
    infos: list[dict] | None = None
    terminal: bool = False

    def __post_init__(self):
        obs = _as_array("obs", self.obs)
        acts = _as_array("acts", self.acts)
        if len(obs) != len(acts) + 1:
            raise ValueError(
                "obs must have one more row than acts (s_0..s_T and a_0..a_{T-1}), got "
                f"obs with {len(obs)} rows and acts with {len(acts)} rows"
            )
        object.__setattr__(self, "obs", obs)
        object.__setattr__(self, "acts", acts)
        if self.rews is not None:
            rews = _as_array("rews", self.rews)
            if rews.shape != (len(acts),):
                raise ValueError(
                    f"rews must have shape ({len(acts)},) (one reward per action), got {rews.shape}"
                )
            object.__setattr__(self, "rews", rews)
        if self.infos is not None:
            infos = list(self.infos)
            if len(infos) != len(acts):
                raise ValueError(
                    f"infos must have {len(acts)} entries (one per action), got {len(infos)}"
                )
            if not all(isinstance(i, dict) for i in infos):
                raise TypeError("infos must be a list of dicts")
            object.__setattr__(self, "infos", infos)
        object.__setattr__(self, "terminal", bool(self.terminal))

    def __len__(self) -> int:
        """The number of steps T (actions), not of observations."""
        return len(self.acts)

    @property
    def ret(self) -> float:
        """The undiscounted return sum_t r_t (NaN if there are no rewards)."""
        return float(np.sum(self.rews)) if self.rews is not None else float("nan")

    @property
    def is_success(self) -> bool:
        """``info['is_success']`` of the last step (False when absent)."""
        return bool(self.infos and self.infos[-1].get("is_success", False))


@dataclass(frozen=True, eq=False)
class Transitions:
    """The flat dataset D = {(s_i, a_i)}_{i=1..N}: ``obs`` (N, ...) and ``acts`` (N, ...).

    ``D1 + D2`` concatenates (dataset aggregation, D_{n+1} = D_n U new pairs); ``D[idx]``
    indexes rows; ``D.minibatches(batch_size, seed)`` shuffles and yields batches.
    """

    obs: np.ndarray
    acts: np.ndarray

    def __post_init__(self):
        obs = _as_array("obs", self.obs)
        acts = _as_array("acts", self.acts)
        if len(obs) != len(acts):
            raise ValueError(
                "obs and acts must have the same number of rows (one action per state), "
                f"got {len(obs)} and {len(acts)}"
            )
        # 1-D obs are allowed: a tabular MDP's states are integers, one per row.
        for name, arr in (("obs", obs), ("acts", acts)):
            if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr).reshape(len(arr), -1).all(1))[0])
                raise ValueError(
                    f"{name} must be finite (no NaN or inf), got {arr[bad]!r} in row {bad}"
                )
        object.__setattr__(self, "obs", obs)
        object.__setattr__(self, "acts", acts)

    @classmethod
    def from_trajectories(cls, trajectories: Sequence[Trajectory]) -> Transitions:
        """Flatten episodes into (s_t, a_t) pairs, dropping each episode's last observation s_T
        (no action was taken there)."""
        trajectories = check_trajectories(trajectories)
        obs = np.concatenate([t.obs[:-1] for t in trajectories])
        acts = np.concatenate([t.acts for t in trajectories])
        return cls(obs, acts)

    def __len__(self) -> int:
        return len(self.obs)

    def __getitem__(self, idx) -> Transitions:
        if isinstance(idx, (int, np.integer)):
            idx = [idx]
        return Transitions(self.obs[idx], self.acts[idx])

    def __add__(self, other: Transitions) -> Transitions:
        """Dataset aggregation: every pair of both datasets, in order."""
        if not isinstance(other, Transitions):
            return NotImplemented
        if self.obs.shape[1:] != other.obs.shape[1:] or self.acts.shape[1:] != other.acts.shape[1:]:
            raise ValueError(
                "cannot concatenate Transitions of different shapes: "
                f"obs {self.obs.shape[1:]} vs {other.obs.shape[1:]}, "
                f"acts {self.acts.shape[1:]} vs {other.acts.shape[1:]}"
            )
        return Transitions(
            np.concatenate([self.obs, other.obs]), np.concatenate([self.acts, other.acts])
        )

    @staticmethod
    def concatenate(datasets: Sequence[Transitions]) -> Transitions:
        datasets = list(datasets)
        if not datasets:
            raise ValueError("datasets must contain at least one Transitions, got an empty list")
        out = datasets[0]
        for d in datasets[1:]:
            out = out + d
        return out

    def split(self, val_fraction: float, seed: int = 0) -> tuple[Transitions, Transitions]:
        """A random (train, validation) split; ``val_fraction`` in [0, 1)."""
        check_fraction("val_fraction", val_fraction)
        perm = np.random.default_rng(seed).permutation(len(self))
        n_val = int(round(val_fraction * len(self)))
        return self[perm[n_val:]], self[perm[:n_val]]

    def minibatches(self, batch_size: int, seed: int | np.random.Generator = 0):
        """Yield shuffled ``(obs, acts)`` batches covering the dataset once (one epoch)."""
        batch_size = check_positive_int("batch_size", batch_size)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        perm = rng.permutation(len(self))
        for start in range(0, len(self), batch_size):
            idx = perm[start : start + batch_size]
            yield self.obs[idx], self.acts[idx]


Policy = Callable[[np.ndarray], np.ndarray]


def rollout(
    env,
    policy: Policy,
    n_episodes: int,
    seed: int = 0,
    max_steps: int | None = None,
    verbose: bool = False,
) -> list[Trajectory]:
    """Run ``policy`` (any callable obs -> action) for ``n_episodes`` episodes.

    Episode i starts from ``env.reset(seed=seed + i)``, so the same seed gives the same
    episodes. An episode ends when the env says terminated or truncated, or after
    ``max_steps`` steps if given. ``policy`` may also be given a ``reset()`` method (for
    example a DAgger mixture that draws its coin per episode); it is called before each episode.
    """
    n_episodes = check_positive_int("n_episodes", n_episodes)
    if max_steps is not None:
        max_steps = check_positive_int("max_steps", max_steps)
    if not callable(policy):
        raise TypeError(f"policy must be callable obs -> action, got {type(policy).__name__}")
    trajectories = []
    for i in tqdm(range(n_episodes), desc="rollout", disable=not verbose):
        if hasattr(policy, "reset"):
            policy.reset()
        obs, _ = env.reset(seed=int(seed) + i)
        trajectories.append(_run_episode(env, policy, obs, max_steps))
    return trajectories


def _run_episode(env, policy: Policy, obs, max_steps: int | None) -> Trajectory:
    """The closed loop from observation ``obs``: act, step, record, until the env ends the
    episode (terminated or truncated) or ``max_steps`` actions were taken."""
    observations, actions, rewards, infos = [obs], [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        infos.append(info)
        if max_steps is not None and len(actions) >= max_steps:
            break
    return Trajectory(np.asarray(observations), np.asarray(actions),
                      np.asarray(rewards, dtype=np.float64), infos, terminal=bool(terminated))


def rollout_from(env, policy: Policy, state: dict, *, seed: int | None = None,
                 max_steps: int | None = None) -> Trajectory:
    """One episode of ``policy`` that starts from an exact simulator ``state`` instead of a reset.

    ``env.reset(seed=seed)`` runs first (it fixes what the state dict does not hold, e.g. the
    PushBox arena), then ``env.unwrapped.set_state(state)`` puts the simulation in ``state``
    (a ``get_state()`` dict, changed or not) and returns its observation: no step is taken, so
    ``obs[0]`` is the observation OF ``state``. The episode then runs as in ``rollout``: until
    terminated or truncated (the env's step counter ``state['t']`` counts towards its horizon),
    or ``max_steps`` actions.

    This is how the course asks "what does the expert do from a state no demonstration visits?"
    (a shoved box, an arm spun at random): get a state, perturb it, roll out from it.
    """
    if max_steps is not None:
        max_steps = check_positive_int("max_steps", max_steps)
    if not callable(policy):
        raise TypeError(f"policy must be callable obs -> action, got {type(policy).__name__}")
    if not isinstance(state, dict):
        raise TypeError(f"state must be a dict from env.unwrapped.get_state(), got {type(state).__name__}")
    base = getattr(env, "unwrapped", env)
    if not hasattr(base, "set_state"):
        raise TypeError(f"env must have set_state(state) (PushBox, Reacher), got {type(base).__name__}")
    if hasattr(policy, "reset"):
        policy.reset()
    env.reset(seed=seed)
    return _run_episode(env, policy, base.set_state(state), max_steps)


# --------------------------------------------------------------------------------------
# Files. One .npz holds all episodes concatenated, with their lengths, so a file of
# thousands of short episodes is still one small archive. Infos are stored as JSON.
# --------------------------------------------------------------------------------------


def to_jsonable(value, where: str):
    """``value`` (an ``infos`` entry) as plain JSON: numpy scalars as numbers, arrays as
    ``{"__ndarray__": list, "dtype": str}`` (``from_jsonable`` inverts it); a TypeError naming
    ``where`` for anything else."""
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return {"__ndarray__": value.tolist(), "dtype": str(value.dtype)}
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, where) for v in value]
    if value is None or isinstance(value, (str, int, float)):
        return value
    raise TypeError(
        f"{where} must hold numbers, strings, bools, lists, dicts or numpy arrays to be saved, "
        f"got {type(value).__name__}"
    )


def from_jsonable(value):
    """The inverse of ``to_jsonable``: arrays back from their ``{"__ndarray__", "dtype"}`` form."""
    if isinstance(value, dict):
        if set(value) == {"__ndarray__", "dtype"}:
            return np.asarray(value["__ndarray__"], dtype=value["dtype"])
        return {k: from_jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    return value


def save(path: str | os.PathLike, trajectories: Sequence[Trajectory]) -> Path:
    """Write trajectories to ``path`` (``.npz``, format version ``FORMAT_VERSION``)."""
    path = Path(path)
    trajectories = check_trajectories(trajectories)
    has_rews = [t.rews is not None for t in trajectories]
    has_infos = [t.infos is not None for t in trajectories]
    infos = [
        to_jsonable(t.infos, f"trajectories[{i}].infos") if t.infos is not None else None
        for i, t in enumerate(trajectories)
    ]
    arrays: dict[str, Any] = {  # Any: numpy's stub would read a bool among them as allow_pickle
        "format_version": np.asarray(FORMAT_VERSION),
        "lengths": np.asarray([len(t) for t in trajectories], dtype=np.int64),
        "obs": np.concatenate([t.obs for t in trajectories]),
        "acts": np.concatenate([t.acts for t in trajectories]),
        "has_rews": np.asarray(has_rews),
        "rews": np.concatenate(
            [t.rews if t.rews is not None else np.zeros(len(t)) for t in trajectories]
        ),
        "terminal": np.asarray([t.terminal for t in trajectories]),
        "has_infos": np.asarray(has_infos),
        "infos_json": np.asarray(json.dumps(infos)),
    }
    # A file object, so numpy does not append ".npz" to the name; written to a temporary file
    # and renamed, so an interrupted save leaves the previous file intact.
    with atomic_write(path) as f:
        np.savez_compressed(f, **arrays)
    return path


_REQUIRED = ("format_version", "lengths", "obs", "acts", "has_rews", "rews", "terminal",
             "has_infos", "infos_json")


def load(path: str | os.PathLike) -> list[Trajectory]:
    """Read trajectories written by ``save``. A missing, truncated, corrupted or wrong-version
    file raises ``ValueError`` naming the file and what is wrong."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no dataset file at {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in _REQUIRED if k not in npz.files]
            if "format_version" in npz.files:
                version = int(npz["format_version"])
                if version != FORMAT_VERSION:
                    raise ValueError(
                        f"{path}: format version {version} is not supported "
                        f"(this ilcourse reads version {FORMAT_VERSION})"
                    )
            if missing:
                raise ValueError(f"{path}: not an ilcourse dataset, missing fields {missing}")
            data = {k: npz[k] for k in _REQUIRED}  # reading checks each member's CRC
    except ValueError as err:
        if str(err).startswith(str(path)):
            raise
        raise ValueError(f"{path}: corrupted dataset file ({err})") from err
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, KeyError) as err:
        raise ValueError(f"{path}: truncated or corrupted dataset file ({err})") from err

    lengths = data["lengths"]
    n = len(lengths)
    if np.any(lengths < 0) or data["obs"].shape[0] != lengths.sum() + n \
            or data["acts"].shape[0] != lengths.sum() or data["rews"].shape[0] != lengths.sum():
        raise ValueError(
            f"{path}: corrupted dataset file (episode lengths {lengths.sum()} steps do not match "
            f"{data['acts'].shape[0]} actions and {data['obs'].shape[0]} observations)"
        )
    try:
        infos = json.loads(str(data["infos_json"]))
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: corrupted dataset file (infos are not valid JSON: {err})") from err
    if not isinstance(infos, list) or len(infos) != n:
        raise ValueError(f"{path}: corrupted dataset file (infos for {n} episodes expected)")

    trajectories, o, a = [], 0, 0
    for i, T in enumerate(lengths):
        T = int(T)
        trajectories.append(
            Trajectory(
                obs=data["obs"][o : o + T + 1],
                acts=data["acts"][a : a + T],
                rews=data["rews"][a : a + T] if data["has_rews"][i] else None,
                infos=from_jsonable(infos[i]) if data["has_infos"][i] else None,
                terminal=bool(data["terminal"][i]),
            )
        )
        o, a = o + T + 1, a + T
    return trajectories
