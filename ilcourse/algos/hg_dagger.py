"""HG-DAgger, Human-Gated DAgger (Kelly, Sidrane, Driggs-Campbell & Kochenderfer 2019,
"HG-DAgger: Interactive imitation learning with human experts", ICRA).

A person cannot label states they are not controlling (their hand is not on the joystick), so
HG-DAgger lets the learner drive and lets a (here simulated) human take over when a failure is
near; only the human-driven steps are labelled and aggregated::

    D <- the expert's demonstrations;  pi_1 <- train(D)
    for n = 1 .. N:
        for each episode: at every step the human watches (s_t, pi_n(s_t)) and decides who drives:
            if the human is in control: execute a_t = pi_human(s_t) and record (s_t, a_t)
            else:                       execute a_t = pi_n(s_t)     and record nothing
        D = D U {recorded pairs};  pi_{n+1} = train(D)

Human effort is more than the labels: to decide when to take over, the operator watches every
step. ``SimulatedHuman`` models that judgement as a query of its own policy (it compares the
learner's action with pi_expert(s_t)), so every watched step costs one query of pi_expert. That is
an assumption of the simulation: Kelly et al.'s operator judges the situation (is the car about
to leave the lane?), which need not take as much effort as saying what to do. The history counts
both: ``labels`` (actions the human gave) and ``expert_queries`` (steps judged, under this model,
plus the demonstrations' labels).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ilcourse.algos import bc
from ilcourse.algos.dagger import record_evaluation
from ilcourse.data import Trajectory, Transitions
from ilcourse.utils import check_int, check_number, check_positive, check_positive_int


class SimulatedHuman:
    """The scripted expert behind a gate, standing in for a human operator.

    Gate rule (documented, so students can reason about it): the human judges risk by how far the
    learner's action is from what they would do, ``risk_t = ||pi_learner(s_t) - pi_expert(s_t)||``.
    They TAKE OVER when the risk they perceive exceeds ``threshold`` and HAND BACK after
    ``release_steps`` consecutive steps in which it is ``<= release`` (a hysteresis, so control
    does not flicker). An imperfect operator:

    - ``delay``: a reaction time of ``delay`` steps. At step t the operator acts on the risk of step
      t - delay (they see the world late), so a take-over (and a hand-back) comes ``delay`` steps
      after the moment that caused it, however briefly that risk lasted.
    - ``noise``: their actions are pi_expert(s) + N(0, noise^2) per dimension, recorded as the
      labels (on a real robot the label is what the operator did). The noise is zero-mean in the
      labels: it is not clipped here. The env clips the torque it executes (as it does for the
      learner's actions), so where the expert saturates at the motor limit the EXECUTED action is
      biased towards the inside, but the label the learner regresses on is not.

    The gate compares the learner with the noise-free expert, i.e. with what the operator
    *intends*; so a noisy operator hands back as readily as a precise one, but while it drives,
    its noise pushes the system into states the learner then mishandles. (Unlike DART, which
    executes noisy actions but records the clean pi_expert(s) as the label, here the noisy action
    is both what is executed and what is recorded.)
    ``expert_queries`` counts the steps the operator judged: the gate decides by comparing actions,
    so each judgement is one query of pi_expert (a model of the human's judgement, an assumption).
    """

    def __init__(self, pi_expert, threshold: float = 0.5, release: float | None = None,
                 release_steps: int = 5, delay: int = 0, noise: float = 0.0, seed: int = 0):
        self.pi_expert = pi_expert
        self.threshold = check_positive("threshold", threshold)
        self.release = self.threshold / 2 if release is None else check_number(
            "release", release, 0.0, self.threshold, expected=f"a number in [0, threshold={threshold}]")
        self.release_steps = check_int("release_steps", release_steps, low=0)
        self.delay = check_int("delay", delay, low=0)
        self.noise = check_number("noise", noise, 0.0)
        self.rng = np.random.default_rng(seed)
        self.expert_queries = 0
        self.reset()

    def reset(self):
        """A new episode: the human starts with the learner in control and no memory of risk."""
        self.in_control = False
        self.calm_steps = 0
        self._seen = deque(maxlen=self.delay + 1)  # the risks of the last delay + 1 steps
        self._intended = None

    def gate(self, obs, learner_action) -> bool:
        """Judge this step (one query of pi_expert) and update who drives; True if the human acts."""
        self._intended = np.asarray(self.pi_expert(obs), dtype=np.float64)
        self.expert_queries += 1
        self._seen.append(float(np.linalg.norm(np.asarray(learner_action, dtype=np.float64)
                                               - self._intended)))
        if len(self._seen) <= self.delay:  # nothing perceived yet: the reaction time has not passed
            return self.in_control
        risk = self._seen[0]  # the risk of step t - delay, which the operator reacts to now
        if not self.in_control:
            if risk > self.threshold:
                self.in_control, self.calm_steps = True, 0
        else:
            self.calm_steps = self.calm_steps + 1 if risk <= self.release else 0
            if self.calm_steps >= self.release_steps:
                self.in_control = False
        return self.in_control

    def act(self, obs=None) -> np.ndarray:
        """The operator's action at the state just judged by ``gate`` (or at ``obs``, one query)."""
        if obs is not None or self._intended is None:
            self._intended = np.asarray(self.pi_expert(obs), dtype=np.float64)
            self.expert_queries += 1
        a = self._intended
        return a + self.noise * self.rng.normal(size=a.shape) if self.noise > 0 else a.copy()


def hg_rollout(env, pi_learner, human: SimulatedHuman, n_episodes: int, seed: int = 0):
    """Run the learner with the human gating; return (trajectories, human_masks).

    ``human_masks[i][t]`` is True when the human chose action t of episode i. Episode i starts
    from ``env.reset(seed=seed + i)``. One episode at a time: the gate has per-episode memory.
    """
    n_episodes = check_positive_int("n_episodes", n_episodes)
    trajectories, masks = [], []
    for i in range(n_episodes):
        human.reset()
        obs, _ = env.reset(seed=seed + i)
        observations, actions, rewards, infos, mask = [obs], [], [], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            learner_action = pi_learner(obs)
            human_acts = human.gate(obs, learner_action)
            action = human.act() if human_acts else learner_action
            obs, reward, terminated, truncated, info = env.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
            infos.append(info)
            mask.append(human_acts)
        trajectories.append(Trajectory(np.asarray(observations), np.asarray(actions),
                                       np.asarray(rewards, dtype=np.float64), infos,
                                       terminal=bool(terminated)))
        masks.append(np.asarray(mask, dtype=bool))
    return trajectories, masks


def train(env, human: SimulatedHuman, initial_data: Transitions, *, n_rounds: int = 8,
          episodes_per_round: int = 5, bc_kwargs: dict | None = None, warm_start: bool = False,
          eval_episodes: int = 20, eval_seed: int = 10_000, seed: int = 0,
          verbose: bool = False):
    """HG-DAgger: aggregate only the human-driven segments of learner-driven episodes.

    Starts from ``pi_1 = bc.train(initial_data)`` (Kelly et al. start from behaviour cloning).
    ``bc_kwargs``, ``warm_start``, ``eval_episodes``, ``eval_seed`` are as in
    ``ilcourse.algos.dagger.train``; collection episode i of round n is seeded seed + 1000 n + i.

    Returns ``(policy, history)`` with per-round lists ``round``, ``labels`` (human-chosen actions
    in D so far, the demonstrations included), ``new_labels``, ``expert_queries`` (the human's
    judgements so far: the demonstrations' labels plus every step the gate watched),
    ``interventions`` (take-overs in the round), ``human_fraction`` (share of steps the human
    drove), ``trajectories`` and ``human_masks`` (the round's collection episodes and, per
    episode, which steps the human drove: ``hg_rollout``'s output), and with evaluation
    ``success``, ``return``, ``shift``; ``history["data"]`` is D.
    """
    n_rounds = check_positive_int("n_rounds", n_rounds)
    episodes_per_round = check_positive_int("episodes_per_round", episodes_per_round)
    eval_episodes = check_int("eval_episodes", eval_episodes, low=0)
    if not isinstance(human, SimulatedHuman):
        raise TypeError(f"human must be a SimulatedHuman, got {type(human).__name__}")
    if not isinstance(initial_data, Transitions):
        raise TypeError(f"initial_data must be Transitions (HG-DAgger starts from BC), got "
                        f"{type(initial_data).__name__}")
    if len(initial_data) == 0:
        raise ValueError("initial_data must be non-empty (HG-DAgger starts from BC), got 0 pairs")
    bc_kwargs = {"seed": seed, **(bc_kwargs or {})}
    data = initial_data
    policy, _ = bc.train(data, **bc_kwargs)
    queries = len(initial_data)  # each demonstration label was one judgement of the human
    keys = ("round", "labels", "new_labels", "expert_queries", "interventions", "human_fraction",
            "trajectories", "human_masks", "success", "return", "shift")
    history: dict[str, Any] = {k: [] for k in keys}
    for n in tqdm(range(1, n_rounds + 1), desc="hg_dagger", disable=not verbose):
        before = human.expert_queries
        trajs, masks = hg_rollout(env, policy, human, episodes_per_round, seed=seed + 1000 * n)
        queries += human.expert_queries - before
        # ALGO LOGIC: keep only the steps the human drove: (s_t, a_t^human), and retrain on D
        obs = np.concatenate([t.obs[: len(t)][m] for t, m in zip(trajs, masks)])
        acts = np.concatenate([t.acts[m] for t, m in zip(trajs, masks)])
        if len(obs):
            data = data + Transitions(obs, acts.astype(data.acts.dtype))
            start = policy.copy() if warm_start else None
            policy, _ = bc.train(data, policy=start, **bc_kwargs)
        history["round"].append(n)
        history["labels"].append(len(data))
        history["new_labels"].append(len(obs))
        history["expert_queries"].append(queries)
        history["interventions"].append(int(sum(np.sum(np.diff(m.astype(int), prepend=0) == 1)
                                                for m in masks)))
        history["human_fraction"].append(float(np.mean(np.concatenate(masks))))
        history["trajectories"].append(trajs)
        history["human_masks"].append(masks)
        if eval_episodes:
            record_evaluation(history, env, policy, data, range(eval_seed, eval_seed + eval_episodes), seed)
    history["data"] = data
    return policy, history
