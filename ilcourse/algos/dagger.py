"""DAgger, Dataset Aggregation (Ross, Gordon & Bagnell 2011, "A reduction of imitation learning and
structured prediction to no-regret online learning", AISTATS, Algorithm 3.1).

Behaviour cloning trains on the expert's states d_expert but is deployed on its own, d_learner.
DAgger trains on the learner's states with the expert's labels::

    D <- the expert's demonstrations (or {})
    pi_1 <- train(D)
    for n = 1 .. N:
        pi_mix = beta_n * pi_expert + (1 - beta_n) * pi_n      # a coin per step; beta_1 = 1 if D = {}
        run pi_mix for `episodes_per_round` episodes, visiting states s_t
        D_n = {(s_t, pi_expert(s_t))}                          # label EVERY visited state
        D   = D U D_n                                          # aggregate, never discard
        pi_{n+1} = train(D)                                    # bc.train, from scratch or warm
    return pi_{N+1}

Ross et al.'s guarantee (Thm 3.2 with infinitely many rollouts a round, Thm 3.4 with finitely many)
bounds the cost of the BEST of pi_1 .. pi_N (or of their uniform mixture), not of the last one returned
here (the history's per-round ``success`` shows how the iterates compare; notebook 04, section 2).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ilcourse import evaluation
from ilcourse.algos import bc
from ilcourse.data import Trajectory, Transitions
from ilcourse.stats import dataset_shift
from ilcourse.utils import (
    beta_at,
    beta_schedule,
    check_int,
    check_positive_int,
    check_probability,
    constant_beta,
    make_config,
)


class MixturePolicy:
    """pi_mix = beta * pi_expert + (1 - beta) * pi_learner, with a fresh coin at every step.

    Ross et al.'s pi_i = beta_i pi* + (1 - beta_i) pi_hat_i, read per step: at every step the expert
    acts with probability beta (their Lemma 4.1 bounds the steps at which it does). On a batch of
    observations (``ilcourse.evaluation``) one coin per row.
    """

    accepts_batch = True

    def __init__(self, pi_expert, pi_learner, beta: float, seed: int = 0):
        self.pi_expert, self.pi_learner = pi_expert, pi_learner
        self.beta = check_probability("beta", beta)
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        rows = np.asarray(obs)
        single = rows.ndim == (0 if np.issubdtype(rows.dtype, np.integer) else 1)  # one obs, not a batch
        rows = rows[None] if single else rows
        coin = self.rng.random(len(rows)) < self.beta  # per row: does the expert act at this step?
        actions = [self.pi_expert(s) if c else None for s, c in zip(rows, coin)]
        mine = np.flatnonzero(~coin)  # the rows the learner acts on (in round 1 it may not exist)
        if len(mine):
            batched = getattr(self.pi_learner, "accepts_batch", False)
            learned = self.pi_learner(rows[mine]) if batched else [self.pi_learner(s) for s in rows[mine]]
            for i, a in zip(mine, learned):
                actions[i] = a
        return actions[0] if single else np.asarray(actions)


def label_with_expert(trajectories: Sequence[Trajectory] | None, pi_expert) -> Transitions:
    """D_n = {(s_t, pi_expert(s_t))} for every state s_t at which an action was taken (of the
    trajectories an evaluation kept: ``evaluate(..., keep_trajectories=True).trajectories``)."""
    if trajectories is None:
        raise ValueError("trajectories must be the episodes to label, got None (evaluate them with "
                         "keep_trajectories=True)")
    obs = np.concatenate([t.obs[: len(t)] for t in trajectories])
    return Transitions(obs, np.asarray([pi_expert(s) for s in obs]))


@dataclass(frozen=True)
class DAggerConfig:
    """DAgger's settings (BC's own are ``bc_kwargs``/``bc.BCConfig``); ``__post_init__`` checks
    them once, so ``train`` below reads as the pseudocode. ``train(env, pi_expert, n_rounds=4)``
    builds one for you."""

    n_rounds: int = 8
    """N, the rounds of collection and retraining."""
    episodes_per_round: int = 5
    """Episodes of pi_mix per round (every visited state is labelled)."""
    beta: object = "pure"
    """The mixing schedule: a callable ``n -> beta_n``, a number in [0, 1] or a name
    (``ilcourse.utils.beta_schedule``): ``"pure"`` (1, 0, 0, ...), ``"linear"``, ``"exponential"``
    (0.5^(n-1)), ``"constant"`` (0.5)."""
    collect_max_steps: int | None = None
    """Cut each COLLECTION episode after this many steps (None: the env's own horizon), to spend
    labels where the learner first drifts. Evaluation runs in full."""
    bc_kwargs: dict | None = None
    """Passed to ``bc.train`` in every round. Fast: ``dict(n_steps=500, val_fraction=0.0)`` with
    ``warm_start=True``, a fixed budget per round. On the Reacher from 20 demonstrations, 18 rounds
    of 10 episodes (20,000 labels) it reached 0.960 [0.907, 0.983] success over 5 seeds x 100
    held-out episodes in 11-14 CPU seconds a seed on one core (``python benchmarks/bench_dagger.py
    --seeds``). It is not the default: callers that set ``bc_kwargs`` but not ``warm_start``
    (notebook 07b) retrain from scratch every round."""
    warm_start: bool = False
    """Start each round's training from the previous round's weights (and its observation
    normaliser, fitted once on the first data) instead of from scratch."""
    eval_episodes: int = 20
    """After each round, evaluate pi_{n+1} (``ilcourse.evaluation``) on this many episodes (0: no
    evaluation) ..."""
    eval_seed: int = 10_000
    """... seeded eval_seed, eval_seed + 1, ... (the same every round)."""

    def __post_init__(self):
        check_positive_int("n_rounds", self.n_rounds)
        check_positive_int("episodes_per_round", self.episodes_per_round)
        beta_schedule(self.beta, self.n_rounds)  # a known name, a number in [0, 1] or a callable
        if self.collect_max_steps is not None:
            check_positive_int("collect_max_steps", self.collect_max_steps)
        if self.bc_kwargs is not None and not isinstance(self.bc_kwargs, dict):
            raise TypeError(f"bc_kwargs must be a dict of bc.train's settings or None, got "
                            f"{type(self.bc_kwargs).__name__}")
        check_int("eval_episodes", self.eval_episodes, low=0)
        check_int("eval_seed", self.eval_seed)


def train(env, pi_expert, config: DAggerConfig | None = None, *, initial_data: Transitions | None = None,
          seed: int = 0, verbose: bool = False, **settings):
    """DAgger: train on the learner's own states, labelled by ``pi_expert`` (pseudocode above).

    Args:
        env: a Gymnasium env (or id); pi_expert: callable obs -> action, queryable at any state.
        config, settings: a ``DAggerConfig`` (rounds, episodes, beta, BC's settings, evaluation),
            with any of its fields given as keywords replacing the config's.
        initial_data: expert demonstrations to start D with (optional).
        seed: the initial weights, minibatch order, coins and collection episodes. verbose: a bar.

    Returns:
        ``(policy, history)`` with per-round lists ``round``, ``beta``, ``labels`` (expert labels in D
        so far), ``new_labels``, ``train_loss`` (at the kept epoch), ``seconds`` (collection and
        training so far, not evaluation), and with evaluation ``success``, ``return`` and ``shift``
        (energy distance of the learner's states to D's, ``ilcourse.stats``); ``history["data"]``: D.
    """
    cfg = make_config(DAggerConfig, config, settings, what="DAgger", elsewhere="(BC's go in bc_kwargs)")
    n_rounds, episodes_per_round = cfg.n_rounds, cfg.episodes_per_round
    beta_fn = beta_schedule(cfg.beta, n_rounds)
    bc_kwargs = {"seed": seed, **(cfg.bc_kwargs or {})}

    data, clock = initial_data, time.perf_counter()  # clock: collection and training, not evaluation
    # pi_1: trained on the demonstrations if there are any; otherwise round 1 must be the expert's
    policy = bc.train(data, **bc_kwargs)[0] if data is not None else None
    keys = ("round", "beta", "labels", "new_labels", "train_loss", "seconds", "success", "return", "shift")
    history: dict[str, Any] = {k: [] for k in keys}
    for n in (bar := tqdm(range(1, n_rounds + 1), desc="dagger", disable=not verbose)):
        beta_n = beta_at(beta_fn, n)
        if policy is None and beta_n != 1.0:
            raise ValueError(f"beta_1 must be 1 when initial_data is None (no learner yet), got {beta_n}")
        # ALGO LOGIC: run pi_mix = beta_n pi_expert + (1 - beta_n) pi_n ...
        pi_mix = MixturePolicy(pi_expert, policy, beta_n, seed=seed + n)
        first = seed + 1000 * n  # collection episodes: seeds first, first + 1, ...
        trajs = evaluation.evaluate(env, pi_mix, range(first, first + episodes_per_round),
                                    max_steps=cfg.collect_max_steps, keep_trajectories=True).trajectories
        # ... label every state it visited with the expert, and aggregate: D <- D U D_n ...
        new_data = label_with_expert(trajs, pi_expert)
        data = new_data if data is None else data + new_data
        # ... and retrain pi_{n+1} on all of D
        start = policy.copy() if (cfg.warm_start and policy is not None) else None
        policy, fit = bc.train(data, policy=start, **bc_kwargs)
        history["round"].append(n)
        history["beta"].append(beta_n)
        history["labels"].append(len(data))
        history["new_labels"].append(len(new_data))
        history["train_loss"].append(fit["train_loss"][fit["best_epoch"] - 1])
        history["seconds"].append(time.perf_counter() - clock)
        if cfg.eval_episodes:
            episodes = range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes)
            success = record_evaluation(history, env, policy, data, episodes, seed)
            bar.set_postfix(labels=len(data), success=success)
            clock += time.perf_counter() - clock - history["seconds"][-1]  # evaluation is not counted
    history["data"] = data
    return policy, history


def record_evaluation(history: dict, env, policy, data: Transitions, episodes, seed: int) -> float:
    """Evaluate ``policy`` on the episode seeds ``episodes`` and append, to ``history``, its
    ``success`` rate, mean ``return`` and ``shift`` (how far its states are from the training
    states in ``data``, ``stats.dataset_shift``). Returns the success rate. HG-DAgger shares it."""
    result = evaluation.evaluate(env, policy, episodes, keep_trajectories=True)
    history["success"].append(result.success_rate)
    history["return"].append(result.mean_return)
    history["shift"].append(dataset_shift(result.trajectories, data.obs, seed=seed))
    return result.success_rate


def mixture_gap_bound(beta, horizon: int, n_rounds: int) -> float:
    """The beta term of Ross et al.'s bound, exactly: (1/N) sum_{n=1}^N 2 P_n(the expert acts at least
    once in T steps), for a mixture that tosses a coin per step (``MixturePolicy``).

    Coupling: run pi_mix and pi_n on the same randomness, the mixture's coins on top. The two runs
    coincide until the first step at which the expert acts, so ||d_mix - d_n||_1 <= 2 P_n(it acts at
    least once). The T coins are independent, each "learner" with probability 1 - beta_n, so
    P_n = 1 - (1 - beta_n)^T, below the union bound min(1, T beta_n) of their Lemma 4.1.

    Args:
        beta: a schedule n -> beta_n (``beta_schedule``'s forms) or a number in [0, 1].
        horizon: T >= 0 steps per episode. n_rounds: N >= 1 rounds averaged over.
    """
    horizon = check_int("horizon", horizon, low=0)
    n_rounds = check_positive_int("n_rounds", n_rounds)
    beta_fn = beta if callable(beta) else constant_beta(check_probability("beta", beta))
    betas = np.array([check_probability("beta_n", float(beta_fn(n))) for n in range(1, n_rounds + 1)])
    return float(np.mean(2.0 * (1.0 - (1.0 - betas) ** horizon)))
