"""Conditional flow matching over action chunks: a small generative policy.

A regression (MSE) policy predicts the mean of the demonstrated actions, between two modes when the
demonstrations go both ways (notebook 02b). A generative policy instead learns to SAMPLE from
p(A | s), A an action chunk (the next k actions, flattened; ``chunking.chunk_targets`` builds
them). Flow matching (Lipman et al. 2023, "Flow Matching for Generative Modeling", arXiv
2210.02747) learns a velocity field v_theta(s, x, tau) that carries Gaussian noise x_0 at tau = 0
to a data chunk x_1 at tau = 1 along the straight path x_tau = (1 - tau) x_0 + tau x_1, whose
velocity is x_1 - x_0. Diffusion Policy (Chi et al. 2023, arXiv 2303.04137) does the same job
with a denoising diffusion model over action sequences; flow matching is its simplest relative:
a plain regression loss, and a deterministic sampler of a few Euler steps.

Pseudocode (``train`` and ``FlowPolicy.sample`` follow it)::

    repeat n_steps times (step i):
        (s, x_1) <- a minibatch of observations and (normalised) action chunks
        x_0 ~ N(0, I),  tau ~ U(0, 1)
        x_tau <- (1 - tau) x_0 + tau x_1
        theta <- Adam step, learning rate lr * (1 + cos(pi i / n_steps)) / 2, on
                 || v_theta(s, x_tau, tau) - (x_1 - x_0) ||^2
    sample(s):  x ~ N(0, I);  for i = 0 .. n_integration - 1:  x <- x + v_theta(s, x, i / n) / n

Different noise draws x_0 end in different modes: the sampler commits to one whole chunk.

The budget matters: the loss keeps falling over tens of thousands of Adam steps, and
closed-loop success on notebook 02b's bimodal task follows it, with crashes into the obstacle,
not timeouts, as the failures (``benchmarks/bench_multimodal.py``; how many of each chunk's
actions are played changes little). Hence the defaults: a wider network, a larger learning rate
decayed to zero by a cosine (as Diffusion Policy's training does) and ``DEFAULT_STEPS`` steps.
"""

from __future__ import annotations

import numpy as np
import torch

from ilcourse.data import Transitions
from ilcourse.policies import mlp
from ilcourse.utils import check_positive, check_positive_int

DEFAULT_STEPS = 10_000

class FlowPolicy:
    """v_theta(s, x, tau): an MLP on [normalised obs, x, tau]; ``sample`` draws chunks (numpy)."""

    def __init__(self, obs_dim: int, out_dim: int, hidden=(256, 256), n_integration: int = 10, seed: int = 0):
        self.obs_dim = check_positive_int("obs_dim", obs_dim)
        self.out_dim = check_positive_int("out_dim", out_dim)
        self.n_integration = check_positive_int("n_integration", n_integration)
        torch.manual_seed(seed)
        self.net = mlp(self.obs_dim + self.out_dim + 1, self.out_dim, tuple(hidden))
        self.obs_mean, self.obs_std = torch.zeros(obs_dim), torch.ones(obs_dim)
        self.act_mean, self.act_std = torch.zeros(out_dim), torch.ones(out_dim)
        self._generator = torch.Generator().manual_seed(seed)

    def fit_normalizer(self, obs: np.ndarray, acts: np.ndarray) -> None:
        obs_t, acts_t = torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(acts, dtype=torch.float32)
        self.obs_mean, self.obs_std = obs_t.mean(0), obs_t.std(0, unbiased=False).clamp_min(1e-6)
        self.act_mean, self.act_std = acts_t.mean(0), acts_t.std(0, unbiased=False).clamp_min(1e-6)

    def velocity(self, obs: torch.Tensor, x: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        z = (obs - self.obs_mean) / self.obs_std
        return self.net(torch.cat([z, x, tau.reshape(-1, 1)], dim=1))

    def loss(self, obs: torch.Tensor, acts: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """The flow-matching loss E || v_theta(s, x_tau, tau) - (x_1 - x_0) ||^2 on one minibatch."""
        x1 = (acts - self.act_mean) / self.act_std
        x0 = torch.randn(x1.shape, generator=generator)
        tau = torch.rand(len(x1), 1, generator=generator)
        x_tau = (1 - tau) * x0 + tau * x1
        return ((self.velocity(obs, x_tau, tau) - (x1 - x0)) ** 2).sum(-1).mean()

    @torch.no_grad()
    def sample(self, obs, seed: int | None = None) -> np.ndarray:
        """One chunk per observation: (out_dim,) for one obs, (N, out_dim) for a batch. ``seed``
        fixes the noise (same seed, same samples); by default the policy's own generator runs on."""
        arr = np.asarray(obs, dtype=np.float32)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.obs_dim or not np.all(np.isfinite(arr)):
            raise ValueError(f"obs must be finite with shape ({self.obs_dim},) or (N, {self.obs_dim}), "
                             f"got shape {arr.shape}")
        s = torch.as_tensor(arr).reshape(-1, self.obs_dim)
        gen = self._generator if seed is None else torch.Generator().manual_seed(int(seed))
        x = torch.randn(len(s), self.out_dim, generator=gen)
        for i in range(self.n_integration):  # Euler steps along the learned flow, tau: 0 -> 1
            x = x + self.velocity(s, x, torch.full((len(s),), i / self.n_integration)) / self.n_integration
        out = (x * self.act_std + self.act_mean).numpy()
        return out[0] if arr.ndim == 1 else out


class FlowChunkPolicy:
    """Run a ``FlowPolicy`` over chunks as a policy obs -> action: every ``execute`` steps sample a
    chunk of ``chunk`` actions and play its first ``execute``. Call ``reset()`` per episode."""

    def __init__(self, flow: FlowPolicy, chunk: int, act_dim: int, execute: int | None = None):
        self.flow = flow
        self.chunk, self.act_dim = check_positive_int("chunk", chunk), check_positive_int("act_dim", act_dim)
        if flow.out_dim != self.chunk * self.act_dim:
            raise ValueError(f"flow must output chunk * act_dim = {self.chunk * self.act_dim} numbers, "
                             f"got out_dim {flow.out_dim}")
        self.execute = self.chunk if execute is None else check_positive_int("execute", execute)
        if self.execute > self.chunk:
            raise ValueError(f"execute must be <= chunk = {self.chunk}, got {self.execute}")
        self.reset()

    def reset(self) -> None:
        self.plan: list[np.ndarray] = []

    def __call__(self, obs) -> np.ndarray:
        if not self.plan:  # a decision: one sampled chunk, one mode
            seq = self.flow.sample(obs).reshape(self.chunk, self.act_dim)
            self.plan = list(seq[: self.execute].astype(np.float32))
        return self.plan.pop(0)


def train(transitions: Transitions, n_steps: int = DEFAULT_STEPS, batch_size: int = 256, lr: float = 3e-3,
          hidden=(256, 256), n_integration: int = 10, seed: int = 0, verbose: bool = False):
    """Fit v_theta by flow matching on (obs, chunk) pairs (``transitions.acts`` of shape (N, d)).

    Returns ``(policy, history)``: a ``FlowPolicy`` and ``{"loss": [...]}``, one entry per step.
    """
    if not isinstance(transitions, Transitions):
        raise TypeError(f"transitions must be ilcourse.data.Transitions, got {type(transitions).__name__}")
    obs, acts = np.asarray(transitions.obs, np.float32), np.asarray(transitions.acts, np.float32)
    if obs.ndim != 2 or acts.ndim != 2 or len(obs) == 0:
        raise ValueError(f"transitions must hold obs (N, obs_dim) and acts (N, d) with N >= 1, "
                         f"got obs {obs.shape} and acts {acts.shape}")
    if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(acts))):
        raise ValueError("transitions.obs and transitions.acts must be finite: found NaN or inf")
    n_steps, batch_size = check_positive_int("n_steps", n_steps), check_positive_int("batch_size", batch_size)
    lr = check_positive("lr", lr)
    policy = FlowPolicy(obs.shape[1], acts.shape[1], hidden, n_integration, seed)
    policy.fit_normalizer(obs, acts)
    obs_t, acts_t = torch.as_tensor(obs), torch.as_tensor(acts)
    optimizer = torch.optim.Adam(policy.net.parameters(), lr=lr)
    # cosine decay to 0: large steps early, small ones to settle the field where the modes part
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda i: 0.5 * (1 + np.cos(np.pi * i / n_steps)))
    generator = torch.Generator().manual_seed(seed)
    history: dict[str, list[float]] = {"loss": []}
    for _ in range(n_steps):
        # ALGO LOGIC: one Adam step on the flow-matching loss of a random minibatch
        idx = torch.randint(0, len(obs_t), (min(batch_size, len(obs_t)),), generator=generator)
        loss = policy.loss(obs_t[idx], acts_t[idx], generator)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
        history["loss"].append(loss.item())
    return policy, history
