"""A BC ensemble: M behaviour-cloning networks trained side by side in one batched pass.

Each member m minimises its own L_BC on its own dataset D_m, from its own initial weights and
its own minibatch order::

    for step = 1 .. n_steps:                       # a FIXED gradient-step budget
        for every member m (all at once, as one batched matrix product):
            B_m <- batch_size pairs drawn from D_m with member m's generator
            theta_m <- Adam step on (1/|B_m|) sum_{(s,a) in B_m} ||a - pi_{theta_m}(s)||^2

Two uses in the course:

- **training seeds for claims.** The members are statistically independent runs of BC (own
  data draw, own initial weights, own minibatches); the batch just computes them together, so
  5 seeds cost less than 3 separate runs (2.5-2.8x one member for a 64-64 network, batch 256,
  on one CPU thread). ``policy.member(m)`` is one trained network, ready for
  ``ilcourse.evaluation.evaluate_many``.
- **uncertainty.** On one dataset, the members agree where the data pins the function down and
  disagree away from it: ``policy.disagreement(obs)``, the spread of the members' actions, is
  the ensemble's epistemic uncertainty (Lakshminarayanan et al. 2017; the gate of
  EnsembleDAgger, Menda et al. 2019, and of HG-DAgger-style requests for help).

Outputs may be any width: ``chunking`` trains members that predict k future actions at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from ilcourse.data import Transitions
from ilcourse.utils import check_hidden, check_positive, check_positive_int, make_config


def _linear_init(n_members: int, fan_in: int, fan_out: int, generator: torch.Generator):
    # nn.Linear's default: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases.
    bound = 1.0 / math.sqrt(fan_in)
    w = (torch.rand(n_members, fan_in, fan_out, generator=generator) * 2 - 1) * bound
    b = (torch.rand(n_members, 1, fan_out, generator=generator) * 2 - 1) * bound
    return w.requires_grad_(), b.requires_grad_()


class EnsemblePolicy:
    """M tanh MLPs stored as stacked weights (M, fan_in, fan_out); numpy in, numpy out.

    ``policy(obs)`` is the members' mean action; ``member(m)`` is member m alone;
    ``predict_all(obs)`` gives every member's output (M, N, out_dim).
    """

    accepts_batch = True

    def __init__(self, weights, biases, obs_mean, obs_std):
        self.weights, self.biases = weights, biases
        self.obs_mean, self.obs_std = obs_mean, obs_std  # (M, 1, obs_dim): each member's own D_m
        self.n_members = weights[0].shape[0]
        self.obs_dim = weights[0].shape[1]
        self.out_dim = weights[-1].shape[2]

    def forward(self, x: torch.Tensor, normalized: bool = False) -> torch.Tensor:
        """x (M, N, obs_dim) -> (M, N, out_dim), member m reading x[m] (already standardised with
        member m's statistics when ``normalized``)."""
        h = x if normalized else (x - self.obs_mean) / self.obs_std
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if i < len(self.weights) - 1:
                h = torch.tanh(h)
        return h

    @torch.no_grad()
    def predict_all(self, obs) -> np.ndarray:
        arr = np.asarray(obs, dtype=np.float32)
        single = arr.ndim == 1
        if arr.shape[-1] != self.obs_dim or arr.ndim not in (1, 2):
            raise ValueError(f"obs must have shape ({self.obs_dim},) or (N, {self.obs_dim}), "
                             f"got {arr.shape}")
        x = torch.as_tensor(arr).reshape(1, -1, self.obs_dim).expand(self.n_members, -1, -1)
        out = self.forward(x).numpy()
        return out[:, 0] if single else out

    def __call__(self, obs) -> np.ndarray:
        return self.predict_all(obs).mean(axis=0)

    def disagreement(self, obs) -> np.ndarray:
        """Uncertainty u(s): the members' standard deviation, averaged over output dimensions."""
        return self.predict_all(obs).std(axis=0).mean(axis=-1)

    def subset(self, members) -> EnsemblePolicy:
        """The ensemble of the given members only (for example one condition of a batched run)."""
        idx = list(members)
        return EnsemblePolicy([w[idx] for w in self.weights], [b[idx] for b in self.biases],
                              self.obs_mean[idx], self.obs_std[idx])

    def member(self, m: int) -> _Member:
        if not 0 <= m < self.n_members:
            raise ValueError(f"m must be in [0, {self.n_members}), got {m}")
        return _Member(self, m)

    def members(self) -> list:
        return [self.member(m) for m in range(self.n_members)]


class _Member:
    """One network of an ensemble, as a policy obs -> action."""

    accepts_batch = True

    def __init__(self, ensemble: EnsemblePolicy, m: int):
        self.ensemble, self.m = ensemble, m
        self.obs_dim, self.out_dim = ensemble.obs_dim, ensemble.out_dim

    @torch.no_grad()
    def __call__(self, obs) -> np.ndarray:
        e, m = self.ensemble, self.m
        arr = np.asarray(obs, dtype=np.float32)
        single = arr.ndim == 1
        h = (torch.as_tensor(arr).reshape(1, -1, e.obs_dim) - e.obs_mean[m:m + 1]) / e.obs_std[m:m + 1]
        for i, (w, b) in enumerate(zip(e.weights, e.biases)):
            h = torch.baddbmm(b[m:m + 1], h, w[m:m + 1])
            if i < len(e.weights) - 1:
                h = torch.tanh(h)
        out = h[0].numpy()
        return out[0] if single else out


@dataclass(frozen=True)
class EnsembleConfig:
    """The ensemble's hyperparameters; ``__post_init__`` checks them once, so ``train`` below reads
    as the pseudocode. ``train(data, n_members=5, n_steps=500)`` builds one for you."""

    n_members: int | None = None
    """M, when ``datasets`` is a single Transitions shared by all members (a list of datasets
    has one member per dataset)."""
    hidden: tuple = (64, 64)
    """Hidden layer widths (tanh), as ``bc.train``."""
    n_steps: int = 2000
    """Gradient steps per member; the SAME for every dataset size, so a comparison of sizes is at
    a fixed compute budget."""
    batch_size: int = 256
    """Minibatch size (drawn with replacement)."""
    lr: float = 3e-3
    """Adam's step size, > 0."""
    snapshots: tuple = ()
    """Step counts (each in 1 .. n_steps) at which to keep a copy of the ensemble, so one pass gives
    every budget of a sweep (choose among them on held-out episodes)."""

    def __post_init__(self):
        if self.n_members is not None:
            check_positive_int("n_members", self.n_members)
        object.__setattr__(self, "hidden", check_hidden("hidden", self.hidden))
        check_positive_int("n_steps", self.n_steps)
        check_positive_int("batch_size", self.batch_size)
        check_positive("lr", self.lr)
        single = isinstance(self.snapshots, (int, str))  # one number or a string is not a list of steps
        steps = None if single else sorted({int(k) for k in self.snapshots})
        if steps is None or not all(1 <= k <= self.n_steps for k in steps):
            raise ValueError(f"snapshots must be step counts in [1, n_steps={self.n_steps}], got "
                             f"{self.snapshots!r}")
        object.__setattr__(self, "snapshots", tuple(steps))


def _member_datasets(datasets, n_members: int | None) -> list:
    """One Transitions per member: ``datasets`` itself, or one shared dataset ``n_members`` times."""
    if isinstance(datasets, Transitions):
        if n_members is None:
            raise ValueError("n_members must be an int >= 1 with a single dataset, got None")
        datasets = [datasets] * n_members
    datasets = list(datasets)
    if not datasets or not all(isinstance(d, Transitions) and len(d) > 0 for d in datasets):
        raise TypeError("datasets must be a non-empty Transitions or a list of non-empty Transitions")
    shapes = {(d.obs.shape[1:], d.acts.reshape(len(d), -1).shape[1:]) for d in datasets}
    if len(shapes) != 1:
        raise ValueError(f"every member's dataset must have the same obs and action shapes, got {shapes}")
    return datasets


def train(datasets: Transitions | Sequence[Transitions], config: EnsembleConfig | None = None, *,
          seed: int = 0, verbose: bool = False, **settings):
    """Train an ensemble of BC networks (MSE loss) for a fixed number of gradient steps.

    Args:
        datasets: one Transitions shared by all members (give ``n_members``), or a list with one
            Transitions per member (independent data draws: members are independent seeds).
        config, settings: an ``EnsembleConfig`` (n_members, hidden, n_steps, batch_size, lr,
            snapshots), with any of its fields given as keywords replacing the config's.
        seed: member m's initial weights and minibatches come from ``seed`` and m.

    Returns:
        ``(policy, history)``: an ``EnsemblePolicy`` and ``{"step": [...], "train_loss": [...],
        "snapshots": {step: EnsemblePolicy}}`` (the members' mean loss every 100 steps; the copies
        asked for by ``snapshots``; a copy at step k is exactly what ``n_steps=k`` returns).
    """
    cfg = make_config(EnsembleConfig, config, settings, what="ensemble")
    datasets = _member_datasets(datasets, cfg.n_members)
    n_steps, batch_size, snapshots = cfg.n_steps, cfg.batch_size, cfg.snapshots
    M = len(datasets)
    obs_dim = datasets[0].obs.shape[1]
    out_dim = datasets[0].acts.reshape(len(datasets[0]), -1).shape[1]

    # Each member's data padded into one (M, N_max, .) tensor; member m samples rows < N_m.
    n_rows = torch.tensor([len(d) for d in datasets])
    n_max = int(n_rows.max())
    obs = torch.zeros(M, n_max, obs_dim)
    acts = torch.zeros(M, n_max, out_dim)
    for m, d in enumerate(datasets):
        obs[m, : len(d)] = torch.as_tensor(np.asarray(d.obs, dtype=np.float32))
        acts[m, : len(d)] = torch.as_tensor(np.asarray(d.acts, dtype=np.float32).reshape(len(d), -1))
    obs_mean = torch.stack([obs[m, : n_rows[m]].mean(0) for m in range(M)]).unsqueeze(1)
    obs_std = torch.stack([obs[m, : n_rows[m]].std(0, unbiased=False).clamp_min(1e-6)
                           for m in range(M)]).unsqueeze(1)

    generator = torch.Generator().manual_seed(int(seed))
    sizes = [obs_dim, *cfg.hidden, out_dim]
    weights, biases = zip(*[_linear_init(M, a, b, generator) for a, b in zip(sizes[:-1], sizes[1:])])
    policy = EnsemblePolicy(list(weights), list(biases), obs_mean, obs_std)
    optimizer = torch.optim.Adam([*weights, *biases], lr=cfg.lr, foreach=True)
    obs = (obs - obs_mean) / obs_std  # standardise once, not at every step
    history: dict[str, Any] = {"step": [], "train_loss": [], "snapshots": {}}
    member_index = torch.arange(M).unsqueeze(1)

    for step in tqdm(range(1, n_steps + 1), desc="bc ensemble", disable=not verbose):
        # ALGO LOGIC: every member draws its own minibatch from its own D_m ...
        rows = (torch.rand(M, batch_size, generator=generator) * n_rows.unsqueeze(1)).long()
        pred = policy.forward(obs[member_index, rows], normalized=True)
        # ... and takes an Adam step on its own L_BC (the members' losses are summed, so their
        # gradients do not mix: member m's weights only see member m's loss).
        per_member = ((acts[member_index, rows] - pred) ** 2).sum(-1).mean(-1)
        optimizer.zero_grad()
        per_member.sum().backward()
        optimizer.step()
        if step % 100 == 0 or step == n_steps:
            history["step"].append(step)
            history["train_loss"].append(float(per_member.detach().mean()))
        if step in snapshots:
            history["snapshots"][step] = EnsemblePolicy([w.detach().clone() for w in weights],
                                                        [b.detach().clone() for b in biases],
                                                        obs_mean, obs_std)
    for p in [*weights, *biases]:
        p.requires_grad_(False)
    return policy, history


class FallbackPolicy:
    """The lecture's remedy (c): act with the ensemble while it is confident, ask for help when not.

    While the disagreement u(s_t) = ``policy.disagreement(s_t)`` stays at or below ``threshold`` the
    ensemble's mean action is executed; at the first step where it exceeds ``threshold``, control
    passes to ``fallback`` (a safe controller, or a human asked for help) for the rest of the
    episode. That is HG-DAgger's gate with the learner's own uncertainty as the trigger (Menda et
    al. 2019, EnsembleDAgger). ``handovers`` lists, per episode, the step of the handover (None if
    none); call ``reset()`` before each episode (``ilcourse.evaluation`` does).
    """

    def __init__(self, policy: EnsemblePolicy, fallback, threshold: float):
        if not (isinstance(threshold, (int, float)) and np.isfinite(threshold) and threshold >= 0):
            raise ValueError(f"threshold must be a finite number >= 0, got {threshold!r}")
        self.policy, self.fallback, self.threshold = policy, fallback, float(threshold)
        self.handovers: list = []
        self._t = 0

    def reset(self) -> None:
        self.handovers.append(None)
        self._t = 0

    def __call__(self, obs) -> np.ndarray:
        if not self.handovers:
            self.reset()
        if self.handovers[-1] is None and float(self.policy.disagreement(obs)) > self.threshold:
            self.handovers[-1] = self._t  # uncertain: ask for help from here on
        self._t += 1
        if self.handovers[-1] is not None:
            return np.asarray(self.fallback(obs), dtype=np.float32)
        return self.policy(obs)


def train_conditions(conditions, config: EnsembleConfig | None = None, *, seed: int = 0, **settings):
    """One ensemble per experimental condition, all trained in ONE batched pass.

    ``conditions`` is a list of conditions, each a list of datasets, one per training seed (a
    ``Transitions``, or anything with ``.transitions()`` such as ``ilcourse.collect.Demos``). Every
    dataset gets its own network with the same ``n_steps`` gradient steps (a comparison of dataset
    sizes at a fixed compute budget); the networks are then split back, in order, into one
    ``EnsemblePolicy`` per condition whose member m is training seed m of that condition.
    ``config`` and ``settings`` are ``train``'s.

    Returns:
        ``(policies, history)``: a list with one EnsemblePolicy per condition, and ``train``'s history.
    """
    conditions = [list(c) for c in conditions]
    if not conditions or not all(conditions):
        raise ValueError(f"conditions must be a non-empty list of non-empty lists of datasets, got "
                         f"{[len(c) for c in conditions]} datasets per condition")
    datasets = [d if isinstance(d, Transitions) else d.transitions() for c in conditions for d in c]
    policy, history = train(datasets, config, seed=seed, **settings)
    bounds = np.cumsum([0, *[len(c) for c in conditions]])
    return [policy.subset(range(lo, hi)) for lo, hi in zip(bounds[:-1], bounds[1:])], history
