"""Multi-task, goal-conditioned demonstration datasets, collected in parallel.

Offline imitation at scale trains one policy on many tasks and conditions. Here a *task* is one
of our envs with its settings (``Task``): Reacher with its target drawn from a region of the
workspace, PushBox with or without the obstacle, an optional actuator gain (a dynamics change).
The goal is part of every observation (Reacher's ``target``, PushBox's ``goal_xy``), so a policy
trained on the pooled data is goal-conditioned: it reads which goal to reach from its input.

A region of the workspace is chosen WITHOUT touching the simulator's internals: episode seeds
are scanned and kept when the initial observation satisfies the region's predicate
(``episode_seeds``). The same seeds give the same episodes to ``collect`` and to
``ilcourse.evaluation.evaluate`` alike.

Collection runs the task's scripted expert pi_expert (``ilcourse.experts.expert_for``), optionally with
Gaussian noise injected into the EXECUTED action while the RECORDED label stays the expert's
clean action (DART's collection rule, Laskey et al. 2017; ``ilcourse.algos.dart``)::

    a_label = pi_expert(s_t)
    a_exec  = a_label + eta,   eta ~ N(0, noise_cov)          (noise_cov = 0: plain demos)
    record (s_t, a_label); step the env with a_exec

Parallelism: whole episodes per worker process (``concurrent.futures.ProcessPoolExecutor``),
each worker building its own env. An episode is a few milliseconds of work, so one process
boundary per *chunk of episodes* costs nothing, whereas Gymnasium's ``AsyncVectorEnv`` pays
an inter-process round trip on every step (``benchmarks/bench_collect.py`` measures both
ways of splitting the work).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

import ilcourse.envs  # noqa: F401  (registers the Gymnasium ids)
from ilcourse.data import Policy, Trajectory, Transitions
from ilcourse.envs import box_dim
from ilcourse.envs.pushbox import PushBoxEnv
from ilcourse.envs.reacher import ReacherEnv
from ilcourse.experts import expert_for
from ilcourse.utils import check_positive_int

REACHER = "ilcourse/Reacher-v0"
PUSHBOX = "ilcourse/PushBox-v0"


# --------------------------------------------------------------------------------------
# Regions: picklable predicates on the initial observation (so they travel to workers)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TargetSector:
    """Reacher targets whose polar angle atan2(y, x) lies in [low, high] (radians, in [-pi, pi])
    and whose distance from the shoulder lies in [r_min, r_max]."""

    low: float = -math.pi
    high: float = math.pi
    r_min: float = 0.0
    r_max: float = math.inf

    def __call__(self, obs) -> bool:
        x, y = np.asarray(obs)[ReacherEnv.OBS_LAYOUT["target"]].tolist()
        angle, radius = math.atan2(y, x), math.hypot(x, y)
        return self.low <= angle <= self.high and self.r_min <= radius <= self.r_max


@dataclass(frozen=True)
class GoalBox:
    """PushBox goals inside the rectangle [x_low, x_high] x [y_low, y_high]."""

    x_low: float = -1.0
    x_high: float = 1.0
    y_low: float = -1.0
    y_high: float = 1.0

    def __call__(self, obs) -> bool:
        x, y = np.asarray(obs)[PushBoxEnv.OBS_LAYOUT["goal_xy"]].tolist()
        return self.x_low <= x <= self.x_high and self.y_low <= y <= self.y_high


class ActuatorGain(gym.ActionWrapper):
    """A dynamics change: the env executes ``gain * a`` for the commanded action ``a`` (a weaker or
    stronger motor). Observations and the action space are unchanged, so a policy cannot see it."""

    def __init__(self, env, gain: float):
        super().__init__(env)
        self.gain = float(gain)

    def action(self, action):
        return self.gain * np.asarray(action, dtype=np.float64)


@dataclass(frozen=True)
class Task:
    """One task / condition of a multi-task dataset.

    Args:
        name: a label stored with every episode (``Demos.tasks``).
        env_id: a registered task id (``ilcourse/Reacher-v0``, ``ilcourse/PushBox-v0``, ...).
        env_kwargs: keyword arguments of the env (for example ``{"obstacle": True}``).
        expert_kwargs: keyword arguments of the task's expert, ``env.make_expert`` (for example
            ``{"side": "random"}``).
        region: a predicate on the initial observation (``TargetSector``, ``GoalBox``) or None.
        actuator_gain: the env executes ``actuator_gain * a`` (1.0: unchanged dynamics).
    """

    name: str
    env_id: str = REACHER
    env_kwargs: dict = field(default_factory=dict)
    expert_kwargs: dict = field(default_factory=dict)
    region: Callable[[np.ndarray], bool] | None = None
    actuator_gain: float = 1.0

    def make_env(self) -> gym.Env:
        env = gym.make(self.env_id, **self.env_kwargs)
        if self.actuator_gain != 1.0:
            env = ActuatorGain(env, self.actuator_gain)
        return env


def reacher_tasks(n_sectors: int = 4, horizon: int = 100, n_targets: int = 1) -> list[Task]:
    """Reacher with its targets in ``n_sectors`` equal angular sectors covering the workspace."""
    edges = np.linspace(-math.pi, math.pi, n_sectors + 1)
    kwargs = {"horizon": horizon, "n_targets": n_targets}
    return [Task(f"reacher/sector{i}", REACHER, kwargs, {}, TargetSector(float(lo), float(hi)))
            for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:]))]


def pushbox_tasks(horizon: int = 200) -> list[Task]:
    """PushBox without and with the obstacle (the expert picks a side per episode)."""
    kwargs = {"horizon": horizon, "relative_obs": True}
    return [
        Task("pushbox/open", PUSHBOX, dict(kwargs)),
        Task("pushbox/obstacle", PUSHBOX, {**kwargs, "obstacle": True}, {"side": "random"}),
    ]


# --------------------------------------------------------------------------------------
# Seeds and single-process collection
# --------------------------------------------------------------------------------------




def episode_seeds(task: Task, n: int, start: int = 0, max_scan: int = 1_000_000) -> np.ndarray:
    """The first ``n`` seeds ``s >= start`` whose initial observation lies in ``task.region``
    (all seeds ``start .. start + n - 1`` when the task has no region)."""
    n = check_positive_int("n", n)
    if task.region is None:
        return np.arange(start, start + n)
    env = task.make_env()
    seeds: list[int] = []
    s = int(start)
    while len(seeds) < n:
        if s - start >= max_scan:
            raise ValueError(f"task {task.name!r}: region {task.region} matched only {len(seeds)} "
                             f"of {max_scan} seeds; is it empty?")
        obs, _ = env.reset(seed=s)
        if task.region(obs):
            seeds.append(s)
        s += 1
    env.close()
    return np.asarray(seeds)


def check_noise_cov(noise_cov, act_dim: int) -> np.ndarray:
    """``noise_cov`` as an (act_dim, act_dim) symmetric positive semi-definite matrix (a scalar
    means ``scalar * I``); ValueError naming it otherwise."""
    cov = np.asarray(noise_cov, dtype=np.float64)
    if cov.ndim == 0:
        cov = float(cov) * np.eye(act_dim)
    if cov.shape != (act_dim, act_dim):
        raise ValueError(f"noise_cov must be a scalar or have shape ({act_dim}, {act_dim}), "
                         f"got shape {cov.shape}")
    if not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T, atol=1e-10):
        raise ValueError(f"noise_cov must be a finite symmetric matrix, got {cov.tolist()}")
    if np.linalg.eigvalsh(cov).min() < -1e-10:
        raise ValueError(f"noise_cov must be positive semi-definite, got eigenvalues "
                         f"{np.linalg.eigvalsh(cov).tolist()}")
    return cov


def rollout_expert(task: Task, seeds: Sequence[int], noise_cov=0.0, noise_seed: int = 0,
                   policy: Policy | None = None) -> list[Trajectory]:
    """Episodes of ``task`` from ``env.reset(seed=s)`` for each ``s`` in ``seeds``.

    The recorded action is ``pi_expert(s_t)``; the executed one is ``a_exec + eta`` with
    ``eta ~ N(0, noise_cov)``, where ``a_exec`` is ``policy(s_t)`` when a ``policy`` is given
    (the learner drives, the expert only labels, as in DAgger) and the expert's action otherwise.
    Each step's info also records ``executed_action``.
    """
    env = task.make_env()
    pi_expert = expert_for(env, **task.expert_kwargs)
    act_dim = box_dim(env.action_space, "the action space")
    cov = check_noise_cov(noise_cov, act_dim)
    noisy = bool(np.any(cov != 0))
    chol = np.linalg.cholesky(cov + 1e-12 * np.eye(act_dim)) if noisy else np.zeros((act_dim, act_dim))
    trajectories = []
    for s in seeds:
        rng = np.random.default_rng([int(noise_seed), int(s)])  # same episode, same noise
        obs, _ = env.reset(seed=int(s))
        observations, labels, rewards, infos = [obs], [], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            label = pi_expert(obs)
            executed = np.asarray(policy(obs) if policy is not None else label, dtype=np.float64)
            if noisy:
                executed = executed + chol @ rng.standard_normal(act_dim)
            obs, reward, terminated, truncated, info = env.step(executed)
            observations.append(obs)
            labels.append(label)
            rewards.append(reward)
            infos.append({**info, "executed_action": executed})
        trajectories.append(Trajectory(np.asarray(observations), np.asarray(labels),
                                       np.asarray(rewards, dtype=np.float64), infos,
                                       terminal=bool(terminated)))
    env.close()
    return trajectories


# --------------------------------------------------------------------------------------
# The multi-task dataset
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Demos:
    """Episodes of several tasks: ``trajectories[i]`` is of task ``tasks[i]``, started from
    ``episode_seeds[i]``."""

    trajectories: list
    tasks: np.ndarray
    episode_seeds: np.ndarray

    def __len__(self) -> int:
        return len(self.trajectories)

    def select(self, task: str | None = None, n: int | None = None) -> Demos:
        """The episodes of ``task`` (all tasks if None), the first ``n`` of them if given."""
        idx = np.flatnonzero(self.tasks == task) if task is not None else np.arange(len(self))
        if n is not None:
            idx = idx[:n]
        return Demos([self.trajectories[i] for i in idx], self.tasks[idx], self.episode_seeds[idx])

    def transitions(self) -> Transitions:
        """The pooled (s_t, a_t) pairs of every episode: the dataset BC trains on."""
        return Transitions.from_trajectories(self.trajectories)

    @property
    def n_steps(self) -> int:
        return int(sum(len(t) for t in self.trajectories))


def _work(job):
    task, seeds, noise_cov, noise_seed = job
    return rollout_expert(task, seeds, noise_cov, noise_seed)


def collect(tasks: Sequence[Task], episodes_per_task: int, *, seed: int = 0, noise_cov=0.0,
            n_workers: int = 1, chunk_episodes: int = 25) -> Demos:
    """Expert demonstrations of every task in ``tasks``, ``episodes_per_task`` each.

    Task k uses the first ``episodes_per_task`` seeds at or after ``seed + 1_000_000 * k`` that lie
    in its region (``episode_seeds``), so tasks never share an episode. ``noise_cov`` (a scalar or
    an (act_dim, act_dim) PSD matrix) is injected into the executed actions (DART), never into the
    labels. ``n_workers > 1`` splits the episodes into chunks of ``chunk_episodes`` WHOLE episodes
    and runs them in that many processes; the result is identical to ``n_workers=1``.
    """
    tasks = list(tasks)
    if not tasks or not all(isinstance(t, Task) for t in tasks):
        raise TypeError("tasks must be a non-empty list of ilcourse.collect.Task")
    episodes_per_task = check_positive_int("episodes_per_task", episodes_per_task)
    n_workers = check_positive_int("n_workers", n_workers)
    chunk_episodes = check_positive_int("chunk_episodes", chunk_episodes)
    jobs, names, all_seeds = [], [], []
    for k, task in enumerate(tasks):
        seeds = episode_seeds(task, episodes_per_task, start=seed + 1_000_000 * k)
        for i in range(0, len(seeds), chunk_episodes):
            jobs.append((task, seeds[i:i + chunk_episodes], noise_cov, seed))
        names += [task.name] * len(seeds)
        all_seeds.append(seeds)
    if n_workers == 1:
        results = [_work(job) for job in jobs]
    else:
        # Whole chunks of episodes per process: one inter-process round trip per chunk.
        with ProcessPoolExecutor(max_workers=min(n_workers, os.cpu_count() or 1)) as pool:
            results = list(pool.map(_work, jobs))
    trajectories = [t for chunk in results for t in chunk]
    return Demos(trajectories, np.asarray(names), np.concatenate(all_seeds))


def independent_draws(tasks: Sequence[Task], n_episodes: int, training_seeds: Sequence[int], *,
                      noise_cov=0.0, n_workers: int = 1) -> list[Demos]:
    """One independent dataset per training seed: the units of a claim "over training seeds".

    Training seed s gets ``collect(tasks, n_episodes // len(tasks), seed=1000 * (s + 1))``: its own
    demonstrations (its own episode seeds and noise), so seed-to-seed variation includes the luck
    of the data draw, not only of the initial weights. ``n_episodes`` is split evenly over the
    tasks. Smaller datasets of the same seed are its nested prefixes: ``draw.select(n=k)``.
    """
    tasks = list(tasks)
    n_episodes = check_positive_int("n_episodes", n_episodes)
    if tasks and n_episodes < len(tasks):
        raise ValueError(f"n_episodes must be >= the number of tasks ({len(tasks)}), got {n_episodes}")
    return [collect(tasks, n_episodes // len(tasks), seed=1000 * (int(s) + 1), noise_cov=noise_cov,
                    n_workers=n_workers) for s in training_seeds]
