"""Generative adversarial imitation learning (Ho & Ermon 2016): occupancy matching with a discriminator.

The game (the lecture's equation, with its label convention)::

    min_pi max_D  E_{(s,a) ~ rho_E}[log D(s, a)] + E_{(s,a) ~ rho_pi}[log(1 - D(s, a))]

LABEL CONVENTION, used everywhere in this file: D(s, a) is the probability that (s, a) came from
the EXPERT. Expert pairs have label 1, policy pairs label 0, and the discriminator minimises the
logistic (binary cross-entropy) loss

    L(D) = -E_{rho_E}[log D(s, a)] - E_{rho_pi}[log(1 - D(s, a))].

(Ho & Ermon's paper uses the opposite labels, D = probability of the POLICY, and a cost log D.
Same game, mirrored: check which convention a codebase uses before you copy its reward.)

For fixed occupancies, L is minimised pointwise by D*(s, a) = rho_E / (rho_E + rho_pi), and then
the game's value is 2 JS(rho_E, rho_pi) - log 4 (Goodfellow et al. 2014, Prop. 1 and Thm 1).
The policy is trained by RL (``ilcourse.algos.ppo``) on a reward made of D:

=====================  ====================================  =====================================
``reward_form``        r(s, a)                               sign, on a task whose episodes can end
=====================  ====================================  =====================================
``"-log(1-D)"``        -log(1 - D) = softplus(logit)         > 0: every extra step pays (SURVIVAL)
``"log(D)"``           log D = -softplus(-logit)             < 0: every extra step costs (ENDING)
``"log(D)-log(1-D)"``  logit D (AIRL's form)                 either sign: ending pays where D < 1/2
=====================  ====================================  =====================================

None of the three is free of the TERMINATION BIAS. When an episode terminates, the return
implicitly pays 0 for every step after it, whatever the discriminator would have said about the
terminal state (Kostrikov et al. 2019, "Discriminator-actor-critic"). With -log(1 - D) > 0 that
makes ending a loss, with log D < 0 a gain; with the logit it depends on the state: where the
pairs that would follow look unlike the expert's (D < 1/2, a negative reward), ending pays, so a
policy that has strayed is paid to end its episode (notebook 06, section 6, measures all three:
on its gridworld the logit steps on a terminal hazard as often as log D). The first two forms
are not equivalent either (the lecture says "or equivalently log D"): their gradients differ
(-log(1 - D) is steep where D is near 1, log D where D is near 0).

The fix, for every form: an absorbing state and a fixed horizon (``SteerEnv(absorbing_goal=True)``),
so that every episode has the same length and the absorbing state is a state the discriminator
scores like any other. ``train`` refuses an env that can terminate before its horizon unless the
caller accepts the bias (``accept_termination_bias=True``).

This file has the continuous algorithm (``train``); the exact tabular versions, with which
notebook 06 checks the theory to 1e-6, are ``ilcourse.algos.tabular_gail``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ilcourse.algos import ppo
from ilcourse.data import Trajectory, Transitions
from ilcourse.envs import box_dim
from ilcourse.policies import mlp
from ilcourse.utils import check_fraction, check_number, check_positive, check_positive_int, make_config

REWARD_FORMS = ("-log(1-D)", "log(D)", "log(D)-log(1-D)")


def check_reward_form(reward_form: str) -> str:
    if reward_form not in REWARD_FORMS:
        raise ValueError(f"reward_form must be one of {REWARD_FORMS}, got {reward_form!r}")
    return reward_form


# ---------------------------------------------------------------------------------------------
# The pieces, on logits (numerically safe: log sigmoid(z) = -softplus(-z))
# ---------------------------------------------------------------------------------------------


def discriminator_loss(logits_expert: torch.Tensor, logits_policy: torch.Tensor) -> torch.Tensor:
    """L(D) = -E_expert[log D] - E_policy[log(1 - D)] with D = sigmoid(logit): expert label 1."""
    return F.softplus(-logits_expert).mean() + F.softplus(logits_policy).mean()


def reward_from_logits(logits, reward_form: str = "-log(1-D)"):
    """The policy's reward from the discriminator's logit z = log D - log(1 - D) (table above).
    Works on numpy arrays and torch tensors."""
    check_reward_form(reward_form)
    as_torch = torch.is_tensor(logits)
    z = logits if as_torch else torch.as_tensor(np.asarray(logits, dtype=np.float64))
    if reward_form == "-log(1-D)":
        r = F.softplus(z)  # -log(1 - sigmoid z)
    elif reward_form == "log(D)":
        r = -F.softplus(-z)  # log sigmoid z
    else:
        r = z
    return r if as_torch else r.numpy()


def reward_from_d(D, reward_form: str = "-log(1-D)") -> np.ndarray:
    """The same reward from probabilities D in (0, 1) (ValueError outside)."""
    D = np.asarray(D, dtype=np.float64)
    if not np.all((D > 0) & (D < 1)):
        raise ValueError(f"D must be probabilities strictly inside (0, 1), got min {D.min():.3g} "
                         f"and max {D.max():.3g}")
    return reward_from_logits(np.log(D) - np.log1p(-D), reward_form)


class Discriminator(nn.Module):
    """D_omega(s, a) = sigmoid(f_omega(s, a)), an MLP on the normalised state and the action.

    ``forward`` returns the LOGIT f = log D - log(1 - D). With ``absorbing_index`` set, the
    action is zeroed where the observation's flag at that index is 1: in an absorbing state no
    action has any effect, so the discriminator must not tell expert from policy by it
    (Kostrikov et al. 2019 do the same).
    """

    obs_mean: torch.Tensor  # buffers (saved with the weights, moved with .to())
    obs_std: torch.Tensor

    def __init__(self, obs_dim: int, act_dim: int, hidden=(64, 64), obs_mean=None, obs_std=None,
                 absorbing_index: int | None = None, seed: int = 0):
        super().__init__()
        torch.manual_seed(seed)
        self.net = mlp(obs_dim + act_dim, 1, tuple(hidden))
        self.register_buffer("obs_mean", torch.zeros(obs_dim) if obs_mean is None
                             else torch.as_tensor(obs_mean, dtype=torch.float32))
        self.register_buffer("obs_std", torch.ones(obs_dim) if obs_std is None
                             else torch.as_tensor(obs_std, dtype=torch.float32).clamp_min(1e-3))
        self.absorbing_index = absorbing_index

    def inputs(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        if self.absorbing_index is not None:
            # torch.where, not acts * mask: a product leaves -0.0 for negative actions, so two
            # absorbing rows would differ in their sign bits; here they are the same +0.0.
            absorbing = obs[:, self.absorbing_index : self.absorbing_index + 1] >= 0.5
            acts = torch.where(absorbing, torch.zeros_like(acts), acts)
        return torch.cat([(obs - self.obs_mean) / self.obs_std, acts], dim=-1)

    def forward(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        return self.net(self.inputs(obs, acts)).squeeze(-1)

    def logits_of_inputs(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


def gradient_penalty(disc: Discriminator, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
    """R1 penalty E_expert ||grad_x f(x)||^2 on the expert inputs (Mescheder et al. 2018): keeps
    the discriminator smooth where the expert is, so its reward does not cliff off next to it."""
    x = disc.inputs(obs, acts).detach().requires_grad_(True)
    (grad,) = torch.autograd.grad(disc.logits_of_inputs(x).sum(), x, create_graph=True)
    return (grad**2).sum(-1).mean()


# ---------------------------------------------------------------------------------------------
# GAIL on a continuous task
# ---------------------------------------------------------------------------------------------


TERMINATION_FIX = ("give the env an absorbing state and a fixed horizon (SteerEnv(absorbing_goal=True)), or "
                   "pass accept_termination_bias=True to train with the bias")


def _termination_error(what: str) -> ValueError:
    return ValueError(f"{what}: a discriminator reward implicitly pays 0 after termination, which biases "
                      "the policy towards ending or prolonging episodes whatever the expert did (Kostrikov "
                      f"et al. 2019). Fix: {TERMINATION_FIX}")


def terminates_early(env) -> bool | None:
    """Whether ``env`` (wrapped or not) can terminate an episode before its horizon, as the env
    declares it in a ``terminates_early`` attribute (``SteerEnv``: True unless ``absorbing_goal``);
    None when it declares nothing (``train`` then watches the rollouts' ``terminated`` flags)."""
    declared = getattr(getattr(env, "unwrapped", env), "terminates_early", None)
    return None if declared is None else bool(declared)


def split_demonstrations(n_demos: int, heldout_fraction: float, seed: int = 0):
    """(train, held-out) indices of ``n_demos`` demonstrations: round(heldout_fraction * n_demos)
    whole demonstrations held out (at least 1 when the fraction is > 0, at most n_demos - 1), drawn
    with ``seed``. Whole demonstrations, not pairs: the pairs of one demonstration are near-copies of
    each other (its absorbing pairs are identical), so a split by pair tests on training pairs."""
    heldout_fraction = check_fraction("heldout_fraction", heldout_fraction)
    n_held = 0
    if heldout_fraction > 0 and n_demos >= 2:
        n_held = min(n_demos - 1, max(1, round(heldout_fraction * n_demos)))
    perm = np.random.default_rng(seed).permutation(n_demos)
    return np.sort(perm[n_held:]), np.sort(perm[:n_held])


@dataclass(frozen=True)
class GAILConfig:
    """GAIL's hyperparameters (PPO's own are ``ppo_kwargs``/``ppo.PPOConfig``). ``__post_init__``
    checks them once, so ``train`` below reads as its pseudocode."""

    total_steps: int = 60_000
    """Environment steps of PPO in all."""
    reward_form: str = "log(D)-log(1-D)"
    """One of ``REWARD_FORMS`` (module docstring). The default, the logit, has no fixed sign, but
    no form is free of the termination bias."""
    disc_hidden: tuple = (64, 64)
    """Hidden layers of the discriminator MLP."""
    disc_lr: float = 3e-4
    """Adam's step size for the discriminator."""
    disc_epochs: int = 1
    """Passes over each rollout's policy pairs per iteration."""
    disc_batch_size: int = 128
    """Policy pairs (and as many expert pairs) per discriminator step."""
    grad_penalty: float = 1.0
    """Weight of the R1 gradient penalty on the expert pairs (0 = off): it penalises the slope of
    D's logit at the demonstrated pairs, a guard against a discriminator that memorises a handful
    of demonstrations."""
    heldout_fraction: float = 0.2
    """Share of the DEMONSTRATIONS held out (whole ones, ``split_demonstrations``) to measure the
    discriminator's accuracy on expert pairs it never trained on, where memorising the training
    demonstrations would show first. With one demonstration nothing is held out (accuracy NaN)."""
    absorbing_index: int | str | None = "auto"
    """The observation index of an absorbing-state flag whose action the discriminator ignores;
    "auto" reads ``OBS_LAYOUT['absorbing']`` from the env if any."""
    disc_features: tuple | None = None
    """Observation indices the discriminator sees (default: all). The reward is then a function of
    these features and the action only. With random goals and a handful of demonstrations, a
    discriminator that sees the absolute goal position tells expert from policy by the GOAL (4
    demonstrations = 4 goals), which the policy cannot change; giving it only what the policy
    controls (relative position, velocity) makes its reward about behaviour. This is a prior on
    the reward, like IRL's features."""
    task_reward_weight: float = 0.0
    """w in r = r_D + w * r_env: GAIL plus the task's own reward (0 = pure imitation)."""
    accept_termination_bias: bool = False
    """False refuses, with a ValueError naming the fix, an env that declares it can terminate
    before its horizon (``terminates_early``), demonstrations that end in a terminal state, and,
    for an env that declares nothing, the first rollout in which an episode terminates. True trains
    anyway (notebook 06 measures the bias this causes)."""

    def __post_init__(self):
        check_positive_int("total_steps", self.total_steps)
        check_reward_form(self.reward_form)
        object.__setattr__(self, "disc_hidden",
                           tuple(check_positive_int("disc_hidden[i]", h) for h in self.disc_hidden))
        check_positive("disc_lr", self.disc_lr)
        check_positive_int("disc_epochs", self.disc_epochs)
        check_positive_int("disc_batch_size", self.disc_batch_size)
        check_number("grad_penalty", self.grad_penalty, 0.0)
        check_fraction("heldout_fraction", self.heldout_fraction)
        index = self.absorbing_index
        if not (index in ("auto", None) or isinstance(index, (int, np.integer))):
            raise TypeError(f"absorbing_index must be 'auto', None or an observation index, got "
                            f"{self.absorbing_index!r}")
        if self.disc_features is not None:
            features = np.asarray(self.disc_features).ravel()
            if features.size == 0 or not np.issubdtype(features.dtype, np.integer):
                raise ValueError(f"disc_features must be observation indices (ints), "
                                 f"got {self.disc_features!r}")
            object.__setattr__(self, "disc_features", tuple(int(i) for i in features))
        check_number("task_reward_weight", self.task_reward_weight)


def _expert_data(env, expert, cfg: GAILConfig, seed: int):
    """The checks that need the env and the demonstrations, and GAIL's data set-up: returns
    (train_set, heldout, heldout_demos, features, absorbing column, obs_dim, act_dim)."""
    if isinstance(expert, Transitions):
        trajectories, pairs = None, expert
    else:
        trajectories = list(expert) if isinstance(expert, (list, tuple)) else None
        if not trajectories or not all(isinstance(t, Trajectory) for t in trajectories):
            raise TypeError("expert must be a non-empty list of ilcourse.data.Trajectory or "
                            f"ilcourse.data.Transitions, got {type(expert).__name__}")
        pairs = Transitions.from_trajectories(trajectories)
    if pairs.obs.ndim != 2 or pairs.acts.ndim != 2:
        raise ValueError(f"expert must have obs (N, obs_dim) and acts (N, act_dim), got obs "
                         f"{pairs.obs.shape} and acts {pairs.acts.shape}")
    probe = ppo.make_envs(env, 1)[0]
    obs_dim = box_dim(probe.observation_space, "the env's observation space")
    act_dim = box_dim(probe.action_space, "the env's action space")
    declared = terminates_early(probe)
    layout = getattr(probe.unwrapped, "OBS_LAYOUT", {})  # wrappers do not forward attributes
    env_name = type(probe.unwrapped).__name__
    probe.close()
    if pairs.obs.shape[1] != obs_dim or pairs.acts.shape[1] != act_dim:
        raise ValueError(f"expert pairs must match the env: obs dim {obs_dim} and act dim {act_dim}, "
                         f"got obs {pairs.obs.shape} and acts {pairs.acts.shape}")
    if trajectories is None and cfg.heldout_fraction != 0:
        raise ValueError(f"heldout_fraction={cfg.heldout_fraction!r} holds out whole demonstrations, and "
                         "Transitions has no episode boundaries: pass the demonstrations as a list of "
                         "Trajectory (what ilcourse.data.rollout returns), or heldout_fraction=0")
    absorbing_index = cfg.absorbing_index
    if absorbing_index == "auto":
        absorbing_index = layout["absorbing"].start if "absorbing" in layout else None
    if not cfg.accept_termination_bias:
        if declared:
            raise _termination_error(f"the env ({env_name}) terminates episodes before "
                                     "its horizon (it declares terminates_early=True)")
        if trajectories is not None and any(t.terminal for t in trajectories):
            raise _termination_error("the demonstrations end in terminal states (Trajectory.terminal): they "
                                     "were recorded where episodes terminate before the horizon")
    features = np.arange(obs_dim) if cfg.disc_features is None else np.asarray(cfg.disc_features, dtype=int)
    if features.min() < 0 or features.max() >= obs_dim:
        raise ValueError(f"disc_features must be observation indices in [0, {obs_dim}), "
                         f"got {cfg.disc_features!r}")
    if absorbing_index is not None:
        if absorbing_index not in features:
            features = np.append(features, absorbing_index)
        absorbing_index = int(np.flatnonzero(features == absorbing_index)[0])  # its column in D's input

    if trajectories is None:
        train_set, heldout, heldout_demos = pairs, pairs[np.arange(0)], np.arange(0)
    else:
        train_demos, heldout_demos = split_demonstrations(len(trajectories), cfg.heldout_fraction, seed)
        train_set = Transitions.from_trajectories([trajectories[i] for i in train_demos])
        heldout = (Transitions.from_trajectories([trajectories[i] for i in heldout_demos])
                   if len(heldout_demos) else pairs[np.arange(0)])
    return train_set, heldout, heldout_demos, features, absorbing_index, obs_dim, act_dim


def train(
    env,
    expert,
    config: GAILConfig | None = None,
    *,
    ppo_kwargs: dict | None = None,
    seed: int = 0,
    verbose: bool = False,
    **settings,
):
    """GAIL: alternate one discriminator fit and one PPO update per iteration.

    Pseudocode::

        hold out whole demonstrations: D_train and D_heldout
        for each PPO iteration:
            roll out pi_theta (n_envs x n_steps pairs)                 # inside ppo.train
            for disc_epochs passes over the policy pairs, in minibatches:
                omega <- Adam step on L(D) on (policy minibatch, expert minibatch) [+ R1 penalty]
            r(s, a) <- reward_form(D_omega(s, a)) on the rollout           # ppo's reward_fn hook
            theta <- PPO update on r                                       # inside ppo.train

    There is no entropy term lambda H(pi) beyond what PPO's ``ent_coef`` adds (default 0).

    Args:
        env: as ``ppo.train`` (a Gymnasium id, a callable or an env from gym.make). It must not
            terminate episodes before its horizon (see ``accept_termination_bias``).
        expert: the demonstrations: a list of ``Trajectory`` (what ``rollout`` returns; needed for
            a held-out split), or ``Transitions`` (obs (N, obs_dim), acts (N, act_dim)) with
            ``heldout_fraction=0``.
        config, settings: the hyperparameters, a ``GAILConfig``, any of its fields given as
            keywords replacing the config's (``train(env, demos, total_steps=40_000)``).
        ppo_kwargs: passed to ``ppo.train`` (n_envs, n_steps, lr, ...).

    Returns:
        ``(policy, history)``: PPO's history (``episode_return`` and ``success_rate`` are the
        TRUE task's, measured on the training episodes) plus per-iteration ``disc_loss``,
        ``d_expert`` and ``d_policy`` (mean D on the expert's training pairs and on the
        policy's), ``train_expert_accuracy``, ``heldout_expert_accuracy`` (D > 1/2 on expert
        pairs) and ``policy_accuracy`` (D < 1/2 on the policy's pairs), and ``heldout_demos``
        (the indices of the held-out demonstrations in ``expert``).
    """
    cfg = make_config(GAILConfig, config, settings, what="GAIL", elsewhere="(PPO's go in ppo_kwargs)")
    train_set, heldout, heldout_demos, features, absorbing_index, obs_dim, act_dim = _expert_data(
        env, expert, cfg, seed)
    features_t = torch.as_tensor(features)
    e_obs = torch.as_tensor(train_set.obs[:, features], dtype=torch.float32)
    e_act = torch.as_tensor(train_set.acts, dtype=torch.float32)
    h_obs = torch.as_tensor(heldout.obs[:, features], dtype=torch.float32)
    h_act = torch.as_tensor(heldout.acts, dtype=torch.float32)
    disc = Discriminator(len(features), act_dim, cfg.disc_hidden, e_obs.mean(0), e_obs.std(0, unbiased=False),
                         absorbing_index, seed)
    optimizer = torch.optim.Adam(disc.parameters(), lr=cfg.disc_lr)
    rng = torch.Generator().manual_seed(seed + 1)
    log: dict[str, list] = {k: [] for k in ("disc_loss", "d_expert", "d_policy", "train_expert_accuracy",
                           "heldout_expert_accuracy", "policy_accuracy")}

    def reward_fn(batch: dict) -> np.ndarray:
        if not cfg.accept_termination_bias and batch["terminated"].any():
            t, i = np.argwhere(batch["terminated"])[0]
            raise _termination_error(f"an episode terminated before the horizon (rollout step {t}, "
                                     f"env copy {i})")
        n_steps, n_envs = batch["env_reward"].shape
        p_obs = torch.as_tensor(batch["obs"].reshape(n_steps * n_envs, obs_dim))[:, features_t]
        p_act = torch.as_tensor(batch["acts"].reshape(n_steps * n_envs, act_dim))
        # ALGO LOGIC: fit D_omega on policy pairs (label 0) vs expert pairs (label 1).
        losses = []
        for _ in range(cfg.disc_epochs):
            perm = torch.randperm(len(p_obs), generator=rng)
            for s in range(0, len(perm), cfg.disc_batch_size):
                idx = perm[s : s + cfg.disc_batch_size]
                e_idx = torch.randint(len(e_obs), (len(idx),), generator=rng)
                loss = discriminator_loss(disc(e_obs[e_idx], e_act[e_idx]), disc(p_obs[idx], p_act[idx]))
                if cfg.grad_penalty > 0:
                    loss = loss + cfg.grad_penalty * gradient_penalty(disc, e_obs[e_idx], e_act[e_idx])
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                losses.append(loss.item())
        with torch.no_grad():
            logits = disc(p_obs, p_act)
            d_train = torch.sigmoid(disc(e_obs, e_act))
            log["disc_loss"].append(float(np.mean(losses)))
            log["d_expert"].append(d_train.mean().item())
            log["d_policy"].append(torch.sigmoid(logits).mean().item())
            log["train_expert_accuracy"].append((d_train > 0.5).float().mean().item())
            log["heldout_expert_accuracy"].append(
                (disc(h_obs, h_act) > 0).float().mean().item() if len(h_obs) else np.nan)
            log["policy_accuracy"].append((logits < 0).float().mean().item())
            # The policy's reward: r(s, a) from the freshly fitted discriminator.
            r = reward_from_logits(logits, cfg.reward_form).numpy().reshape(n_steps, n_envs)
            return r + cfg.task_reward_weight * batch["env_reward"]

    kwargs = {"total_steps": cfg.total_steps, "seed": seed, "verbose": verbose, **(ppo_kwargs or {})}
    policy, history = ppo.train(env, reward_fn=reward_fn, **kwargs)
    history.update(log)
    history["heldout_demos"] = [int(i) for i in heldout_demos]
    policy.discriminator = disc  # kept for inspection (its logit is the reward of the last iteration)
    policy.disc_features = features  # the observation columns it reads
    return policy, history
