"""Proximal Policy Optimisation (Schulman et al. 2017) for continuous actions: the RL step of GAIL.

One function, read top to bottom like CleanRL's ``ppo_continuous_action.py`` (Huang et al. 2022,
"The 37 implementation details of PPO"), in the lecture's symbols. Each iteration:

1. ROLLOUT: run pi_theta(a | s) = N(mu_theta(s), sigma^2) for ``n_steps`` steps in each of
   ``n_envs`` env copies, ONE batched forward pass per step for all copies (a plain loop over the
   copies: a Steer or Reacher step costs tens of microseconds, less than the inter-process round
   trip of ``AsyncVectorEnv``; see ``benchmarks/bench_ppo.py``).
2. REWARD: the env's reward r_t, or ``reward_fn(batch)`` (GAIL: the discriminator's reward).
3. ADVANTAGES by GAE(lambda) (Schulman et al. 2016), backwards over the rollout:

       delta_t = r_t + gamma * (1 - terminated_t) * V(s_{t+1}) - V(s_t)
       A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1},      R_t = A_t + V(s_t)

   ``terminated`` (the task ended: no future reward) and ``truncated`` (the clock ran out: the
   future exists, so we bootstrap with V of the true last state) are kept apart.
4. UPDATE: ``n_epochs`` passes over the batch in ``n_minibatches`` shuffled minibatches, on

       L(theta) = -E[min(rho_t A_t, clip(rho_t, 1 - eps, 1 + eps) A_t)]     (clipped surrogate)
                  + c_v E[(V_phi(s_t) - R_t)^2] / 2 - c_H E[H(pi_theta(. | s_t))],
       rho_t = pi_theta(a_t | s_t) / pi_theta_old(a_t | s_t),

   with advantages normalised per minibatch and the gradient norm clipped.

Observations are normalised by running mean and standard deviation (frozen within an iteration,
so rho_t = 1 at the start of each update) and clipped to +-``obs_clip`` standard deviations (10,
as CleanRL's ``TransformObservation``): a feature that is almost always 0 early in training, such
as a goal flag, has a tiny running std and would otherwise reach the networks at thousands of
sigmas when it first turns on; rewards are divided by the running standard deviation
of the discounted return (CleanRL's ``NormalizeReward``), which keeps the value targets O(1)
whatever the reward's scale, an environment's or a discriminator's.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from ilcourse.policies import GaussianPolicy, mlp
from ilcourse.utils import check_number, check_positive, check_positive_int, check_probability, make_config


def make_envs(env, n_envs: int) -> list[gym.Env]:
    """``n_envs`` independent copies of ``env``: a Gymnasium id, a zero-argument callable, or an
    env made with ``gym.make`` (copied through its spec, keyword arguments and wrappers included).

    Wrappers are kept: a ``TimeLimit`` is what ends a Pendulum episode, and a user's own wrapper
    (a time limit, an observation transform) is part of the task being learnt."""
    if isinstance(env, str):
        return [gym.make(env) for _ in range(n_envs)]
    if isinstance(env, gym.Env):
        if env.spec is None:
            raise TypeError("env must be a Gymnasium id, a callable making an env, or an env made by "
                            f"gym.make (it has a spec to copy); got a {type(env).__name__} without spec")
        return [gym.make(env.spec) for _ in range(n_envs)]
    if callable(env):
        return [env() for _ in range(n_envs)]
    raise TypeError(f"env must be a Gymnasium id, a callable or an env, got {type(env).__name__}")


class RunningMeanStd:
    """Running mean and variance of a stream of batches (Chan et al.'s parallel update)."""

    def __init__(self, shape=()):
        self.mean, self.var, self.count = np.zeros(shape), np.ones(shape), 1e-4

    def update(self, x: np.ndarray) -> None:
        b_mean, b_var, n = x.mean(0), x.var(0), len(x)
        delta, total = b_mean - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + b_var * n + delta**2 * self.count * n / total) / total
        self.count = total


def _layer_init(net: nn.Sequential, last_std: float) -> nn.Sequential:
    """Orthogonal weights (gain sqrt 2 in hidden layers, ``last_std`` in the output), zero biases:
    implementation detail 2 of Huang et al. (2022). A small last layer starts pi near mean 0."""
    linears = [m for m in net if isinstance(m, nn.Linear)]
    for m in linears:
        nn.init.orthogonal_(m.weight, np.sqrt(2) if m is not linears[-1] else last_std)
        nn.init.zeros_(m.bias)
    return net






def gae(rewards, values, next_values, terminated, done, gamma: float, gae_lambda: float) -> np.ndarray:
    """Generalised advantage estimation (Schulman et al. 2016, eq. 16), backwards over time.

    All arrays have shape (n_steps, ...) with time first: ``values[t] = V(s_t)``,
    ``next_values[t] = V(s_{t+1})`` of the TRUE next state (also at an episode's last step),
    ``terminated[t]`` the task ended at t (no future: no bootstrap), ``done[t]`` the episode
    ended at t, terminated or truncated (the next row belongs to a new episode: cut the sum).

        delta_t = r_t + gamma * (1 - terminated_t) * V(s_{t+1}) - V(s_t)
        A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1},   A_n = 0 after the last row.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    for name, arr in [("values", values), ("next_values", next_values), ("terminated", terminated),
                      ("done", done)]:
        if np.shape(arr) != rewards.shape:
            raise ValueError(f"{name} must have the shape of rewards {rewards.shape}, got {np.shape(arr)}")
    gamma, gae_lambda = check_probability("gamma", gamma), check_probability("gae_lambda", gae_lambda)
    not_terminated = 1.0 - np.asarray(terminated, dtype=np.float64)
    not_done = 1.0 - np.asarray(done, dtype=np.float64)
    advantages = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1:])
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * not_terminated[t] * next_values[t] - values[t]
        last = delta + gamma * gae_lambda * not_done[t] * last
        advantages[t] = last
    return advantages


@dataclass(frozen=True)
class PPOConfig:
    """PPO's hyperparameters (CleanRL's ``Args``); ``__post_init__`` checks them once, so the
    training loop below carries no validation. ``train(env, n_envs=4)`` builds one for you."""

    total_steps: int = 60_000
    """Environment steps in all (summed over the copies)."""
    n_envs: int = 8
    """Env copies stepped in lockstep (batch = n_envs * n_steps transitions per update)."""
    n_steps: int = 64
    """Steps per copy per iteration."""
    gamma: float = 0.99
    """The discount, in [0, 1]. 0.99 suits Steer's short episodes; on the Reacher (dense distance
    reward, 100 steps) use 0.9: at 0.99 neither this PPO nor SB3's learns to reach in 300k steps,
    at 0.9 this one gets ~0.95 of the expert's normalised return (``benchmarks/bench_ppo.py``)."""
    gae_lambda: float = 0.95
    """GAE's lambda, in [0, 1]."""
    n_epochs: int = 5
    """Passes over each batch."""
    n_minibatches: int = 2
    """Minibatches per pass (5 x 2 = 10 gradient steps per batch: on Steer as sample-efficient as
    CleanRL's 10 x 32 and ~2x cheaper)."""
    clip_coef: float = 0.2
    """epsilon of the clipped surrogate, > 0."""
    ent_coef: float = 0.0
    """c_H, the entropy bonus's weight, >= 0."""
    vf_coef: float = 0.5
    """c_v, the value loss's weight, >= 0."""
    lr: float = 1e-3
    """Adam's step size, > 0."""
    anneal_lr: bool = True
    """Decay the step size linearly to 0 over training."""
    max_grad_norm: float = 0.5
    """The global gradient norm is clipped to this, > 0."""
    hidden: tuple = (64, 64)
    """Hidden layers of the actor and of the critic."""
    init_log_std: float = -0.5
    """Initial log sigma of the Gaussian policy."""
    normalize_obs: bool = True
    """Running normalisation of the observations (module docstring)."""
    normalize_rewards: bool = True
    """Rewards divided by the running std of the discounted return (module docstring)."""
    obs_clip: float = 10.0
    """Normalised observations are clipped to [-obs_clip, obs_clip] (with normalize_obs), > 0."""

    def __post_init__(self):
        for name in ("total_steps", "n_envs", "n_steps", "n_epochs", "n_minibatches"):
            check_positive_int(name, getattr(self, name))
        for name in ("gamma", "gae_lambda"):
            check_probability(name, getattr(self, name))
        for name in ("clip_coef", "lr", "max_grad_norm", "obs_clip"):
            check_positive(name, getattr(self, name))
        for name in ("ent_coef", "vf_coef"):
            check_number(name, getattr(self, name), 0.0)
        check_number("init_log_std", self.init_log_std)
        object.__setattr__(self, "hidden", tuple(check_positive_int("hidden[i]", h) for h in self.hidden))


def train(
    env,
    config: PPOConfig | None = None,
    *,
    reward_fn: Callable[[dict], np.ndarray] | None = None,
    callback: Callable[[int, GaussianPolicy, dict], bool | None] | None = None,
    seed: int = 0,
    verbose: bool = False,
    **settings,
):
    """Train a Gaussian policy with PPO on ``env`` (Box observations and actions).

    Args:
        env: a Gymnasium id, a zero-argument callable making the env, or an env from gym.make.
        config, settings: the hyperparameters, a ``PPOConfig``, with any of its fields given as
            keywords replacing the config's (``train(env, total_steps=20_000, gamma=0.9)``).
        reward_fn: replaces the env's reward. Called once per iteration, after the rollout and
            before GAE, with ``batch``, a dict of arrays of shape (n_steps, n_envs, ...):
            ``obs``, ``acts`` (the actions the env executed, clipped to its bounds),
            ``next_obs`` (the true s_{t+1}, also at episode ends), ``terminated``,
            ``truncated``, ``env_reward``. It returns the rewards, shape (n_steps, n_envs),
            and may train itself on the batch first (GAIL's discriminator does).
        callback: ``callback(iteration, policy, history)`` after each update; return True to stop.
        seed: initial weights, action noise and the env copies' first resets (copy i gets
            ``seed * 1000 + i``; later resets continue each copy's generator).

    Returns:
        ``(policy, history)``: a ``GaussianPolicy`` (call it for its mean action, or with
        ``deterministic=False`` to sample) and per-iteration lists ``env_steps``, ``seconds``
        (wall clock) and ``cpu_seconds`` (this process's CPU time, including the callback's),
        ``episode_return`` and ``success_rate`` (env reward and ``info['is_success']`` of the
        episodes that ended in the iteration; nan if none did), ``reward`` (mean reward
        optimised), ``policy_loss``, ``value_loss``, ``entropy``, ``approx_kl``, ``clip_fraction``.
    """
    cfg = make_config(PPOConfig, config, settings, what="PPO")
    if reward_fn is not None and not callable(reward_fn):
        raise TypeError(f"reward_fn must be callable batch -> rewards, got {type(reward_fn).__name__}")
    n_envs, n_steps, gamma = cfg.n_envs, cfg.n_steps, cfg.gamma  # the loop's most used symbols
    envs = make_envs(env, n_envs)
    obs_space, act_space = envs[0].observation_space, envs[0].action_space
    if not isinstance(obs_space, gym.spaces.Box) or not isinstance(act_space, gym.spaces.Box):
        raise TypeError(f"env must have Box observation and action spaces, got {obs_space} and {act_space}")
    obs_dim, act_dim = obs_space.shape[0], act_space.shape[0]
    batch_size = n_envs * n_steps
    minibatch_size = max(1, batch_size // cfg.n_minibatches)
    n_iterations = max(1, cfg.total_steps // batch_size)

    torch.manual_seed(seed)
    policy = GaussianPolicy(obs_dim, act_dim, cfg.hidden, seed, init_log_std=cfg.init_log_std)
    _layer_init(policy.net, last_std=0.01)
    if cfg.normalize_obs:
        policy.obs_clip = float(cfg.obs_clip)
    critic = _layer_init(mlp(obs_dim, 1, tuple(cfg.hidden)), last_std=1.0)  # V_phi(s)
    params = [*policy.parameters(), *critic.parameters()]
    optimizer = torch.optim.Adam(params, lr=cfg.lr, eps=1e-5, foreach=True)
    noise = torch.Generator().manual_seed(seed)
    obs_rms, ret_rms = RunningMeanStd((obs_dim,)), RunningMeanStd()
    discounted_return = np.zeros(n_envs)  # for the reward scale (NormalizeReward)

    def value(obs_t: torch.Tensor) -> torch.Tensor:
        return critic(policy.normalize(obs_t)).squeeze(-1)

    keys = ("env_steps", "seconds", "cpu_seconds", "episode_return", "success_rate", "reward",
            "policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction")
    history: dict[str, list] = {k: [] for k in keys}
    obs = np.stack([e.reset(seed=seed * 1000 + i)[0] for i, e in enumerate(envs)]).astype(np.float32)
    ep_return, env_steps = np.zeros(n_envs), 0
    start, start_cpu = time.perf_counter(), time.process_time()
    low, high = act_space.low, act_space.high

    for iteration in tqdm(range(n_iterations), desc="ppo", disable=not verbose):
        if cfg.anneal_lr:
            optimizer.param_groups[0]["lr"] = cfg.lr * (1.0 - iteration / n_iterations)
        buf = {"obs": np.zeros((n_steps, n_envs, obs_dim), np.float32),
               "acts": np.zeros((n_steps, n_envs, act_dim), np.float32),
               "next_obs": np.zeros((n_steps, n_envs, obs_dim), np.float32),
               "terminated": np.zeros((n_steps, n_envs), bool),
               "truncated": np.zeros((n_steps, n_envs), bool),
               "env_reward": np.zeros((n_steps, n_envs))}
        raw_actions = np.zeros((n_steps, n_envs, act_dim), np.float32)  # before clipping
        logp_old = np.zeros((n_steps, n_envs), np.float32)
        finished_returns, finished_success = [], []

        # ROLLOUT: one batched forward pass per step for all env copies.
        for t in range(n_steps):
            buf["obs"][t] = obs
            with torch.no_grad():
                dist = policy.forward(torch.as_tensor(obs))
                a = dist.mean + dist.stddev * torch.randn(dist.mean.shape, generator=noise)
                logp_old[t] = dist.log_prob(a).sum(-1).numpy()
            raw_actions[t] = a.numpy()
            buf["acts"][t] = np.clip(raw_actions[t], low, high)  # what the env executes
            for i, e in enumerate(envs):
                o, r, terminated, truncated, info = e.step(buf["acts"][t, i])
                buf["next_obs"][t, i], buf["env_reward"][t, i] = o, r
                buf["terminated"][t, i], buf["truncated"][t, i] = terminated, truncated
                ep_return[i] += r
                if terminated or truncated:
                    finished_returns.append(ep_return[i])
                    finished_success.append(bool(info.get("is_success", False)))
                    ep_return[i] = 0.0
                    o, _ = e.reset()
                obs[i] = o
        env_steps += batch_size

        # REWARD: the env's, or the one reward_fn supplies (GAIL's discriminator).
        if reward_fn is None:
            rewards = buf["env_reward"]
        else:
            rewards = np.asarray(reward_fn(buf), dtype=np.float64)
            if rewards.shape != (n_steps, n_envs) or not np.all(np.isfinite(rewards)):
                raise ValueError(f"reward_fn must return finite rewards of shape ({n_steps}, {n_envs}), "
                                 f"got shape {rewards.shape} (finite: {bool(np.all(np.isfinite(rewards)))})")
        history["reward"].append(float(rewards.mean()))
        done = buf["terminated"] | buf["truncated"]
        if cfg.normalize_rewards:
            # Scale by the running std of the discounted return, reset at episode ends.
            for t in range(n_steps):
                discounted_return = discounted_return * gamma + rewards[t]
                ret_rms.update(discounted_return)
                discounted_return[done[t]] = 0.0
            rewards = rewards / np.sqrt(ret_rms.var + 1e-8)

        # ADVANTAGES: GAE(lambda), backwards; bootstrap from V(s_{t+1}) unless terminated.
        with torch.no_grad():
            v = value(torch.as_tensor(buf["obs"])).numpy()
            v_next = value(torch.as_tensor(buf["next_obs"])).numpy()
        advantages = gae(rewards, v, v_next, buf["terminated"], done, gamma, cfg.gae_lambda)
        returns = advantages + v

        # UPDATE: n_epochs of minibatch Adam on the clipped surrogate + value loss - entropy.
        b_obs = torch.as_tensor(buf["obs"].reshape(batch_size, obs_dim))
        b_act = torch.as_tensor(raw_actions.reshape(batch_size, act_dim))
        b_logp = torch.as_tensor(logp_old.reshape(batch_size))
        b_adv = torch.as_tensor(advantages.reshape(batch_size), dtype=torch.float32)
        b_ret = torch.as_tensor(returns.reshape(batch_size), dtype=torch.float32)
        stats: dict[str, list] = {k: [] for k in ("policy_loss", "value_loss", "entropy", "approx_kl",
                                                  "clip_fraction")}
        for _ in range(cfg.n_epochs):
            perm = torch.randperm(batch_size, generator=noise)
            for s in range(0, batch_size, minibatch_size):
                mb = perm[s : s + minibatch_size]
                dist = policy.forward(b_obs[mb])
                logp = dist.log_prob(b_act[mb]).sum(-1)
                log_ratio = logp - b_logp[mb]
                ratio = log_ratio.exp()  # rho_t
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)  # advantage normalisation
                clipped = ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)
                policy_loss = torch.max(-adv * ratio, -adv * clipped).mean()
                value_loss = 0.5 * ((value(b_obs[mb]) - b_ret[mb]) ** 2).mean()
                entropy = dist.entropy().sum(-1).mean()
                loss = policy_loss + cfg.vf_coef * value_loss - cfg.ent_coef * entropy
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
                optimizer.step()
                with torch.no_grad():  # diagnostics: KL(old || new) estimate (Schulman's k3)
                    stats["approx_kl"].append(((ratio - 1) - log_ratio).mean().item())
                    stats["clip_fraction"].append(((ratio - 1).abs() > cfg.clip_coef).float().mean().item())
                stats["policy_loss"].append(policy_loss.item())
                stats["value_loss"].append(value_loss.item())
                stats["entropy"].append(entropy.item())

        # Observation statistics: updated after the update, so they are frozen within an iteration.
        if cfg.normalize_obs:
            obs_rms.update(buf["obs"].reshape(batch_size, obs_dim).astype(np.float64))
            policy.obs_mean = torch.as_tensor(obs_rms.mean, dtype=torch.float32)
            policy.obs_std = torch.as_tensor(np.sqrt(obs_rms.var), dtype=torch.float32).clamp_min(1e-4)

        history["env_steps"].append(env_steps)
        history["seconds"].append(time.perf_counter() - start)
        history["cpu_seconds"].append(time.process_time() - start_cpu)  # honest on a busy machine
        history["episode_return"].append(float(np.mean(finished_returns)) if finished_returns else np.nan)
        history["success_rate"].append(float(np.mean(finished_success)) if finished_success else np.nan)
        for k, vals in stats.items():
            history[k].append(float(np.mean(vals)))
        if callback is not None and callback(iteration, policy, history):
            break
    for e in envs:
        e.close()
    return policy, history
