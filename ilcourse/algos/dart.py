"""DART: Disturbances for Augmenting Robot Trajectories (Laskey, Lee, Fox, Dragan & Goldberg 2017).

Behaviour cloning fails because the learner's small errors take it to states the expert never
visited, so the data holds no way back. DAgger fixes that by letting the LEARNER drive and asking
the expert to label its states (an expert on call at any state). DART keeps the expert in control
and instead perturbs it: noise is injected into the actions the expert EXECUTES, so the
demonstrations wander off the nominal path the way the learner will, while every recorded label
is the expert's clean correction pi_expert(s_t). The noise level is matched to the learner: its
covariance is the learner's action error ON THE STATES OF THE NOISY DEMONSTRATIONS (the paper's
closed-form update: the expected outer product of pi_theta(s) - pi_expert(s) over the supervisor's
noise-injected trajectory distribution, averaged over the T steps), so the demonstrations visit
roughly the states the learner's mistakes would lead to. The learner's own states would be the
better target, but measuring them means running the learner, which is what DART avoids::

    Sigma_1 = initial_noise (0: plain demonstrations)
    for k = 1 .. n_rounds:
        run pi_expert + N(0, Sigma_k) for `episodes_per_round` episodes, recording (s_t, pi_expert(s_t))
        D <- D U (80 % of the new episodes);  keep 20 % held out
        pi_k <- BC on D
        Sigma_{k+1} = alpha * mean over the held-out states s of
                      (pi_k(s) - pi_expert(s)) (pi_k(s) - pi_expert(s))^T      # the learner's error

The second moment is not centred: the injected noise is zero-mean, N(0, Sigma), and the zero-mean
Gaussian that best fits (maximum likelihood) the errors e_i is Sigma = mean_i e_i e_i^T; a learner
biased in one direction makes the same mistake at every step, and the noise must cover that drift,
not only the spread around it.

``alpha`` here is a plain multiplier on the estimate (1 = the learner's measured error). The paper
also describes setting the noise's overall size from a prior guess of the final learner's error
(rescaling the estimate's trace); that variant is not implemented. Holding out 20 % of each round's
episodes to measure the error (so the learner is scored on states it was not trained on) is this
implementation's choice.
Compared with DAgger, DART needs no expert labels at learner states (a human can keep
demonstrating as usual), only a way to add noise to the demonstrator's commands.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ilcourse.algos import bc
from ilcourse.collect import Task, check_noise_cov, collect
from ilcourse.data import Transitions
from ilcourse.envs import box_dim
from ilcourse.utils import check_finite_array, check_number, check_positive_int, make_config


def noise_covariance(learner_actions, expert_actions, alpha: float = 1.0) -> np.ndarray:
    """DART's noise estimate: alpha * (1/N) sum_i (a_i - a*_i)(a_i - a*_i)^T for the learner's
    actions a_i and the expert's a*_i at the same N states (both (N, act_dim))."""
    learner_actions = np.asarray(learner_actions, dtype=np.float64)
    expert_actions = np.asarray(expert_actions, dtype=np.float64)
    if learner_actions.shape != expert_actions.shape or learner_actions.ndim != 2:
        raise ValueError("learner_actions and expert_actions must both have shape (N, act_dim), got "
                         f"{learner_actions.shape} and {expert_actions.shape}")
    alpha = check_number("alpha", alpha, 0.0)
    error = learner_actions - expert_actions
    return alpha * error.T @ error / len(error)


def _default_fit(data: Transitions, seed: int):
    policy, _ = bc.train(data, n_epochs=100, batch_size=256, lr=3e-3, val_fraction=0.0, seed=seed)
    return policy


@dataclass(frozen=True)
class DARTConfig:
    """DART's settings; ``__post_init__`` checks them once, so ``train`` below reads as the
    pseudocode. ``train(task, n_rounds=2)`` builds one for you."""

    n_rounds: int = 3
    """Collection rounds; round 1 uses ``initial_noise``, later ones the estimate."""
    episodes_per_round: int = 30
    """Expert episodes per round (every step of each is one label; a fifth, at least one, is held
    out to estimate the learner's error)."""
    initial_noise: object = 0.0
    """Sigma_1, a scalar >= 0 (times the identity) or a PSD (act_dim, act_dim) matrix."""
    alpha: float = 1.0
    """A multiplier >= 0 on the estimated covariance (1 = the learner's measured error)."""

    def __post_init__(self):
        check_positive_int("n_rounds", self.n_rounds)
        check_positive_int("episodes_per_round", self.episodes_per_round)
        check_finite_array("initial_noise", self.initial_noise)  # its shape is checked against the task's
        check_number("alpha", self.alpha, 0.0)


def _action_dim(task) -> int:
    if not isinstance(task, Task):
        raise TypeError(f"task must be an ilcourse.collect.Task, got {type(task).__name__}")
    return box_dim(task.make_env().action_space, "the action space")


def train(task: Task, config: DARTConfig | None = None, *, fit=None, seed: int = 0, verbose: bool = False,
          **settings):
    """Collect demonstrations of ``task`` with DART and train a BC policy on them.

    Args:
        task: an ``ilcourse.collect.Task`` (env, settings, region of initial states).
        config, settings: a ``DARTConfig`` (rounds, episodes, Sigma_1, alpha), with any of its
            fields given as keywords replacing the config's.
        fit: ``fit(transitions, seed) -> policy``; default ``bc.train`` (100 epochs, MSE).
        seed: episode seeds, noise and training.

    Returns:
        ``(policy, history)``: the last round's policy, and per-round lists ``round``,
        ``noise_cov`` (the Sigma_k used), ``noise_trace``, ``n_labels`` (cumulative),
        ``collect_seconds``, ``train_seconds``; plus ``trajectories``, every demonstration kept
        for training (so the dataset can be reused, exported or re-trained on other seeds).
    """
    cfg = make_config(DARTConfig, config, settings, what="DART")
    n_rounds, episodes_per_round, alpha = cfg.n_rounds, cfg.episodes_per_round, cfg.alpha
    fit = fit or _default_fit
    noise = check_noise_cov(cfg.initial_noise, _action_dim(task))  # Sigma_1 as a matrix
    n_heldout = max(1, episodes_per_round // 5)
    keys = ("round", "noise_cov", "noise_trace", "n_labels", "collect_seconds", "train_seconds",
            "trajectories")
    history: dict[str, list] = {k: [] for k in keys}
    policy, n_labels = None, 0
    for k in range(1, n_rounds + 1):
        # ALGO LOGIC: the expert demonstrates with noise Sigma_k in its executed actions ...
        t0 = time.process_time()
        demos = collect([task], episodes_per_round, seed=seed + 10_000 * k, noise_cov=noise)
        history["collect_seconds"].append(time.process_time() - t0)
        kept, heldout = demos.trajectories[n_heldout:], demos.trajectories[:n_heldout]
        if episodes_per_round == 1:
            kept = heldout
        history["trajectories"] += kept
        n_labels += sum(len(t) for t in demos.trajectories)

        # ... BC on every demonstration so far ...
        t0 = time.process_time()
        policy = fit(Transitions.from_trajectories(history["trajectories"]), seed)
        history["train_seconds"].append(time.process_time() - t0)
        history["round"].append(k)
        history["noise_cov"].append(noise)
        history["noise_trace"].append(float(np.trace(noise)))
        history["n_labels"].append(n_labels)

        # ... and the next round's noise is the learner's error on held-out demonstrations.
        held = Transitions.from_trajectories(heldout)
        noise = noise_covariance(np.clip(policy(held.obs), -1, 1), held.acts, alpha)
    return policy, history
