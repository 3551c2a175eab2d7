"""DAgger (Ross, Gordon & Bagnell 2011) and HG-DAgger (Kelly et al. 2019).

Behaviour cloning trains on the expert's states d_expert but is deployed on its own, d_learner.
DAgger trains on the learner's states with the expert's labels::

    D <- {} (or the expert's demonstrations)
    for n = 1 .. N:
        pi_mix = beta_n * pi_expert + (1 - beta_n) * pi_n        # beta_1 = 1: round 1 is the expert
        run pi_mix for `episodes_per_round` episodes, visiting states s_t
        D_n = {(s_t, pi_expert(s_t))}                          # label EVERY visited state
        D   = D U D_n                                           # aggregate, never discard
        pi_{n+1} = bc.train(D)                                  # from scratch or warm-started

HG-DAgger lets the learner drive and lets a (simulated) human take over when a failure is
near; only the human-driven steps are labelled and aggregated::

    for n = 1 .. N:
        for each episode: at every step the gate watches (s_t, pi_n(s_t));
            if the human is in control: execute a_t = pi_human(s_t) and record (s_t, a_t)
            else:                       execute a_t = pi_n(s_t)  and record nothing
        D = D U {recorded pairs};  pi_{n+1} = bc.train(D)

The mixture policy can draw its coin **per step** (Ross et al.'s pi_i = beta_i pi* + (1-beta_i)
pi_hat_i, executed as "at each step, act with the expert with probability beta") or **per episode**
(one coin per episode: the whole episode is the expert's or the learner's). Per step is the
paper's definition; per episode is what a robot operator can actually do.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ilcourse.algos import bc
from ilcourse.data import Trajectory, Transitions, rollout

# --------------------------------------------------------------------------------------
# beta schedules: beta(n) for rounds n = 1, 2, ...
# --------------------------------------------------------------------------------------


def _check_beta(name: str, beta: float) -> float:
    if isinstance(beta, bool) or not isinstance(beta, (int, float, np.floating)) or not (
        0.0 <= float(beta) <= 1.0
    ):
        raise ValueError(f"{name} must be a number in [0, 1], got {beta!r}")
    return float(beta)


def constant_beta(beta: float) -> Callable[[int], float]:
    """beta_n = beta for every round (beta = 1 every round is plain behaviour cloning)."""
    beta = _check_beta("beta", beta)
    return lambda n: beta


def linear_beta(n_decay: int) -> Callable[[int], float]:
    """beta_n = max(0, 1 - (n - 1) / n_decay): 1 in round 1, 0 from round n_decay + 1 on."""
    if not isinstance(n_decay, int) or n_decay < 1:
        raise ValueError(f"n_decay must be a positive int, got {n_decay!r}")
    return lambda n: max(0.0, 1.0 - (n - 1) / n_decay)


def exponential_beta(p: float) -> Callable[[int], float]:
    """beta_n = p^(n-1), Ross et al.'s beta_i = p^(i-1): 1 in round 1, then geometric decay."""
    p = _check_beta("p", p)
    return lambda n: p ** (n - 1)


def pure_beta() -> Callable[[int], float]:
    """beta_1 = 1, beta_n = 0 for n >= 2: the expert once, then only the learner's states."""
    return lambda n: 1.0 if n == 1 else 0.0


SCHEDULES = {"constant": constant_beta, "linear": linear_beta, "exponential": exponential_beta,
             "pure": pure_beta}


class MixturePolicy:
    """pi_mix = beta * pi_expert + (1 - beta) * pi_learner, drawn per step or per episode.

    ``rollout`` calls ``reset()`` before each episode, which draws the episode's coin.
    ``last_was_expert`` tells which policy chose the last action (for the history).
    """

    def __init__(self, pi_expert, pi_learner, beta: float, mixture: str = "step", seed: int = 0):
        if mixture not in ("step", "episode"):
            raise ValueError(f"mixture must be 'step' or 'episode', got {mixture!r}")
        self.pi_expert, self.pi_learner = pi_expert, pi_learner
        self.beta = _check_beta("beta", beta)
        self.mixture = mixture
        self.rng = np.random.default_rng(seed)
        self.episode_is_expert = True
        self.expert_steps = self.learner_steps = 0

    def reset(self):
        self.episode_is_expert = bool(self.rng.random() < self.beta)

    def __call__(self, obs):
        if self.mixture == "step":
            use_expert = bool(self.rng.random() < self.beta)
        else:
            use_expert = self.episode_is_expert
        if use_expert:
            self.expert_steps += 1
            return self.pi_expert(obs)
        self.learner_steps += 1
        return self.pi_learner(obs)


def label_with_expert(trajectories: list[Trajectory], pi_expert) -> Transitions:
    """D_n = {(s_t, pi_expert(s_t))} for every state s_t at which an action was taken."""
    obs = np.concatenate([t.obs[:-1] for t in trajectories])
    labels = np.asarray([pi_expert(s) for s in obs])
    return Transitions(obs, labels)


def evaluate(env, policy, n_episodes: int, seed: int) -> dict:
    """Closed-loop success rate and mean return of ``policy`` over seeded episodes."""
    trajs = rollout(env, policy, n_episodes, seed=seed)
    return {
        "success": float(np.mean([t.is_success for t in trajs])),
        "return": float(np.mean([t.ret for t in trajs])),
        "trajectories": trajs,
    }


def _shift(learner_trajs, data: Transitions, seed: int) -> float:
    """Distance between the learner's states and the training states (energy distance)."""
    from ilcourse.viz.shift import distribution_distance

    learner_obs = np.concatenate([t.obs for t in learner_trajs]).astype(np.float64)
    if learner_obs.ndim == 1:  # integer states: compare one-hot histograms instead
        return float("nan")
    return float(distribution_distance(data.obs.astype(np.float64), learner_obs, method="energy",
                                       max_samples=500, seed=seed))


def _record_evaluation(history, env, policy, data, eval_episodes, eval_seed, seed):
    """Append this round's closed-loop success, return and shift to ``history``."""
    result = evaluate(env, policy, eval_episodes, eval_seed)
    history["success"].append(result["success"])
    history["return"].append(result["return"])
    history["shift"].append(_shift(result["trajectories"], data, seed))


def _check_common(n_rounds, episodes_per_round, eval_episodes):
    for name, value in [("n_rounds", n_rounds), ("episodes_per_round", episodes_per_round)]:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    if not isinstance(eval_episodes, (int, np.integer)) or eval_episodes < 0:
        raise ValueError(f"eval_episodes must be an int >= 0, got {eval_episodes!r}")


def dagger(
    env,
    pi_expert,
    n_rounds: int = 8,
    episodes_per_round: int = 5,
    beta="pure",
    mixture: str = "step",
    initial_data: Transitions | None = None,
    warm_start: bool = False,
    loss: str = "mse",
    bc_kwargs: dict | None = None,
    eval_episodes: int = 20,
    eval_seed: int = 10_000,
    seed: int = 0,
    verbose: bool = False,
    collect_max_steps: int | None = None,
):
    """DAgger: train on the learner's own states, labelled by ``pi_expert``.

    Args:
        env: a Gymnasium env; ``pi_expert``: callable obs -> action, queryable at any state.
        n_rounds: N, the number of collect-aggregate-retrain rounds.
        episodes_per_round: episodes run with pi_mix in each round (each visited state is labelled).
        beta: a schedule ``n -> beta_n`` or a name: ``"pure"`` (1, 0, 0, ...), ``"linear"``
            (1 down to 0 over the rounds), ``"exponential"`` (0.5^(n-1)), ``"constant"`` (0.5),
            or a number in [0, 1] for a constant beta.
        mixture: ``"step"`` (a coin per step, the paper's pi_mix) or ``"episode"`` (a coin per episode).
        initial_data: expert demonstrations to start D with (optional).
        warm_start: retrain from the previous round's weights instead of from scratch.
        loss, bc_kwargs: passed to ``bc.train`` at every round.
        eval_episodes, eval_seed: closed-loop evaluation of pi_{n+1} after each round (the same
            seeds every round, so rounds are compared on the same episodes).
        collect_max_steps: cut each COLLECTION episode after this many steps (None: the env's
            own horizon). Evaluation always runs the full horizon. A short collection horizon
            spends the labels on the early and mid-episode states where the learner first
            drifts, not on the far-off states a wandering early learner reaches later.

    Returns:
        ``(policy, history)`` with per-round lists: ``round``, ``beta``, ``labels`` (expert labels
        in D so far), ``new_labels``, ``expert_steps`` / ``learner_steps`` (who acted while
        collecting), ``train_loss``, ``success``, ``return``, ``shift`` (energy distance between
        the learner's evaluation states and D's states).
    """
    _check_common(n_rounds, episodes_per_round, eval_episodes)
    if collect_max_steps is not None and (
        isinstance(collect_max_steps, bool) or not isinstance(collect_max_steps, (int, np.integer))
        or collect_max_steps < 1
    ):
        raise ValueError(f"collect_max_steps must be None or a positive int, "
                         f"got {collect_max_steps!r}")
    if isinstance(beta, str):
        if beta not in SCHEDULES:
            raise ValueError(f"beta must be one of {sorted(SCHEDULES)}, a number or a function, "
                             f"got {beta!r}")
        beta_fn = {"pure": pure_beta(), "linear": linear_beta(max(1, n_rounds - 1)),
                   "exponential": exponential_beta(0.5), "constant": constant_beta(0.5)}[beta]
    elif callable(beta):
        beta_fn = beta
    else:
        beta_fn = constant_beta(beta)
    bc_kwargs = {"loss": loss, "seed": seed, **(bc_kwargs or {})}

    data = initial_data
    # pi_1: trained on the demonstrations if there are any; otherwise round 1 must be the expert's
    policy = bc.train(data, **bc_kwargs)[0] if data is not None else None
    history = {k: [] for k in ("round", "beta", "labels", "new_labels", "expert_steps",
                               "learner_steps", "train_loss", "success", "return", "shift")}
    for n in range(1, n_rounds + 1):
        beta_n = _check_beta(f"beta_{n}", beta_fn(n))
        if policy is None and beta_n != 1.0:
            raise ValueError(f"beta_1 must be 1 when initial_data is None (there is no learner to "
                             f"mix with yet), got {beta_n}")
        # ALGO LOGIC: run pi_mix = beta_n pi_expert + (1 - beta_n) pi_n ...
        pi_mix = MixturePolicy(pi_expert, policy, beta_n, mixture, seed=seed + n)
        trajs = rollout(env, pi_mix, episodes_per_round, seed=seed + 1000 * n,
                        max_steps=collect_max_steps)
        # ... label every state it visited with the expert, and aggregate: D <- D U D_n
        new_data = label_with_expert(trajs, pi_expert)
        data = new_data if data is None else data + new_data
        # retrain pi_{n+1} on all of D
        start = policy.copy() if (warm_start and policy is not None) else None
        policy, fit = bc.train(data, policy=start, **bc_kwargs)

        history["round"].append(n)
        history["beta"].append(beta_n)
        history["labels"].append(len(data))
        history["new_labels"].append(len(new_data))
        history["expert_steps"].append(pi_mix.expert_steps)
        history["learner_steps"].append(pi_mix.learner_steps)
        history["train_loss"].append(fit["train_loss"][fit["best_epoch"] - 1])
        if eval_episodes:
            _record_evaluation(history, env, policy, data, eval_episodes, eval_seed, seed)
        if verbose:
            print(f"round {n}: beta={beta_n:.2f} labels={len(data)} "
                  f"success={history['success'][-1] if eval_episodes else float('nan'):.2f}")
    history["data"] = data
    return policy, history


# --------------------------------------------------------------------------------------
# HG-DAgger: a simulated human behind a gate
# --------------------------------------------------------------------------------------


class SimulatedHuman:
    """The scripted expert behind a gate, standing in for a human operator.

    Gate rule (documented, so students can reason about it): the human watches the learner and
    judges risk by how far the learner's action is from what they would do,
    ``risk_t = ||pi_learner(s_t) - pi_expert(s_t)||``. They TAKE OVER when ``risk_t > threshold``
    and HAND BACK after ``release_steps`` consecutive steps in which ``risk_t <= release``
    (a hysteresis, so control does not flicker). An imperfect operator:

    - ``delay``: reacts ``delay`` steps after the risk first crosses the threshold;
    - ``noise``: their actions carry Gaussian noise of this standard deviation (and are what
      gets recorded, as on a real robot where the label is what the operator did).

    The gate compares the learner with the noise-free expert, i.e. with what the operator
    *intends*; so a noisy operator hands back as readily as a precise one, but while it drives,
    its noise pushes the system into states the learner then mishandles, and a very noisy
    operator ends up driving most of the time.
    """

    def __init__(self, pi_expert, threshold: float = 0.5, release: float | None = None,
                 release_steps: int = 5, delay: int = 0, noise: float = 0.0, seed: int = 0,
                 action_low=None, action_high=None):
        if not (isinstance(threshold, (int, float)) and threshold > 0 and math.isfinite(threshold)):
            raise ValueError(f"threshold must be a positive number, got {threshold!r}")
        release = threshold / 2 if release is None else release
        if not (isinstance(release, (int, float)) and 0 <= release <= threshold):
            raise ValueError(f"release must be a number in [0, threshold={threshold}], got {release!r}")
        for name, value in [("release_steps", release_steps), ("delay", delay)]:
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name} must be an int >= 0, got {value!r}")
        if not (isinstance(noise, (int, float)) and noise >= 0):
            raise ValueError(f"noise must be a number >= 0, got {noise!r}")
        self.pi_expert = pi_expert
        self.threshold, self.release = float(threshold), float(release)
        self.release_steps, self.delay, self.noise = release_steps, delay, float(noise)
        self.low, self.high = action_low, action_high
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self):
        self.in_control = False
        self.alarm_steps = 0  # steps since the risk crossed the threshold (for the delay)
        self.calm_steps = 0

    def act(self, obs) -> np.ndarray:
        a = np.asarray(self.pi_expert(obs), dtype=np.float64)
        if self.noise > 0:
            a = a + self.noise * self.rng.normal(size=a.shape)
            if self.low is not None:
                a = np.clip(a, self.low, self.high)  # a human cannot push past the joystick's range
        return a

    def gate(self, obs, learner_action) -> bool:
        """Update who is in control for this step; True if the human acts."""
        risk = float(np.linalg.norm(np.asarray(learner_action, dtype=np.float64)
                                    - np.asarray(self.pi_expert(obs), dtype=np.float64)))
        if not self.in_control:
            self.alarm_steps = self.alarm_steps + 1 if risk > self.threshold else 0
            if self.alarm_steps > self.delay:  # the operator has noticed and reacted
                self.in_control, self.calm_steps = True, 0
        else:
            self.calm_steps = self.calm_steps + 1 if risk <= self.release else 0
            if self.calm_steps >= self.release_steps:
                self.in_control, self.alarm_steps = False, 0
        return self.in_control


def hg_rollout(env, pi_learner, human: SimulatedHuman, n_episodes: int, seed: int = 0):
    """Run the learner with the human gating; return (trajectories, human_masks).

    ``human_masks[i][t]`` is True when the human chose action t of episode i.
    """
    trajectories, masks = [], []
    for i in range(n_episodes):
        human.reset()
        obs, _ = env.reset(seed=seed + i)
        observations, actions, rewards, infos, mask = [obs], [], [], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            learner_action = pi_learner(obs)
            human_acts = human.gate(obs, learner_action)
            action = human.act(obs) if human_acts else learner_action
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


def hg_dagger(
    env,
    human: SimulatedHuman,
    initial_data: Transitions,
    n_rounds: int = 8,
    episodes_per_round: int = 5,
    warm_start: bool = False,
    loss: str = "mse",
    bc_kwargs: dict | None = None,
    eval_episodes: int = 20,
    eval_seed: int = 10_000,
    seed: int = 0,
    verbose: bool = False,
):
    """HG-DAgger: aggregate only the human-driven segments of learner-driven episodes.

    Starts from ``pi_1 = bc.train(initial_data)`` (Kelly et al. start from behaviour cloning).
    ``labels`` in the history counts every human-chosen action so far (the human's effort),
    including the initial demonstrations; ``interventions`` counts take-overs per round.
    """
    _check_common(n_rounds, episodes_per_round, eval_episodes)
    if not isinstance(human, SimulatedHuman):
        raise TypeError(f"human must be a SimulatedHuman, got {type(human).__name__}")
    if not isinstance(initial_data, Transitions) or len(initial_data) == 0:
        raise ValueError("initial_data must be non-empty Transitions (HG-DAgger starts from BC)")
    bc_kwargs = {"loss": loss, "seed": seed, **(bc_kwargs or {})}
    data = initial_data
    policy, _ = bc.train(data, **bc_kwargs)
    history = {k: [] for k in ("round", "labels", "new_labels", "interventions", "human_fraction",
                               "success", "return", "shift")}
    for n in range(1, n_rounds + 1):
        trajs, masks = hg_rollout(env, policy, human, episodes_per_round, seed=seed + 1000 * n)
        # ALGO LOGIC: keep only the steps the human drove: (s_t, a_t^human)
        obs = np.concatenate([t.obs[:-1][m] for t, m in zip(trajs, masks)])
        acts = np.concatenate([t.acts[m] for t, m in zip(trajs, masks)])
        if len(obs):
            data = data + Transitions(obs, acts.astype(data.acts.dtype))
            start = policy.copy() if warm_start else None
            policy, _ = bc.train(data, policy=start, **bc_kwargs)
        history["round"].append(n)
        history["labels"].append(len(data))
        history["new_labels"].append(len(obs))
        history["interventions"].append(int(sum(np.sum(np.diff(m.astype(int), prepend=0) == 1)
                                                for m in masks)))
        history["human_fraction"].append(float(np.mean(np.concatenate(masks))))
        if eval_episodes:
            _record_evaluation(history, env, policy, data, eval_episodes, eval_seed, seed)
        if verbose:
            print(f"round {n}: human labels={len(obs)} total={len(data)}")
    history["data"] = data
    return policy, history


# --------------------------------------------------------------------------------------
# DAgger on a tabular MDP, computed exactly (no sampling)
# --------------------------------------------------------------------------------------


def tabular_dagger(mdp, pi_expert, epsilon: float, n_rounds: int = 5, beta="pure",
                   horizon: int | None = None, default="uniform"):
    """DAgger with the idealised supervised learner, every quantity exact.

    The learner is ``imitate_with_error``: on the states it has labels for, it errs with
    probability ``epsilon``; elsewhere it plays ``default``. Each round visits, with positive
    probability, the states of d_{pi_mix}; DAgger labels them all, so the known set grows to
    include them. With ``n_rounds = 1`` (or beta = 1 every round) this is behaviour cloning.

    Returns ``(pi, history)``: the last learner's (S, A) table and per-round lists ``round``,
    ``beta``, ``J`` (exact expected total cost of pi_n), ``known_states`` (how many states have
    labels) and ``epsilon_learner`` (the 0-1 loss on the learner's own distribution).
    """
    from ilcourse import theory
    from ilcourse.envs.tabular import imitate_with_error

    if not isinstance(n_rounds, int) or n_rounds < 1:
        raise ValueError(f"n_rounds must be a positive int, got {n_rounds!r}")
    beta_fn = {"pure": pure_beta(), "linear": linear_beta(max(1, n_rounds - 1))}.get(beta) \
        if isinstance(beta, str) else (beta if callable(beta) else constant_beta(beta))
    if beta_fn is None:
        raise ValueError(f"beta must be 'pure', 'linear', a number or a function, got {beta!r}")
    expert_table = np.asarray(getattr(pi_expert, "probs", pi_expert), dtype=float)
    known = np.zeros(mdp.n_states, dtype=bool)
    pi = None
    history = {"round": [], "beta": [], "J": [], "known_states": [], "epsilon_learner": []}
    for n in range(1, n_rounds + 1):
        beta_n = _check_beta(f"beta_{n}", beta_fn(n))
        if pi is None and beta_n != 1.0:
            raise ValueError(f"beta_1 must be 1 (there is no learner yet), got {beta_n}")
        # pi_mix = beta_n pi_expert + (1 - beta_n) pi_n: per step, a convex mixture of the tables
        pi_mix = expert_table if pi is None else beta_n * expert_table + (1 - beta_n) * pi
        known[theory.visited_states(mdp, pi_mix, horizon)] = True      # label every visited state
        pi = imitate_with_error(mdp, expert_table, epsilon, known, default)  # retrain on D
        history["round"].append(n)
        history["beta"].append(beta_n)
        history["J"].append(theory.evaluate(mdp, pi, horizon))
        history["known_states"].append(int(known.sum()))
        history["epsilon_learner"].append(
            theory.per_step_error(mdp, pi, expert_table, horizon, under="learner"))
    return pi, history
