"""Policies pi_theta(a | s): small MLPs for continuous and discrete actions, and tables.

Every policy is a callable ``obs -> action`` on numpy arrays (one observation or a batch),
so the same ``rollout`` runs an expert, a learner or a DAgger mixture. The MLPs keep their
torch network in ``policy.net`` and define the loss they are trained with:

=====================  ==========================  =======================================
policy                 output                      behaviour-cloning loss
=====================  ==========================  =======================================
DeterministicPolicy    a = mu_theta(s)             MSE: E ||a - mu_theta(s)||^2
GaussianPolicy         N(mu_theta(s), sigma^2)     NLL: -E log N(a; mu_theta(s), sigma^2)
CategoricalPolicy      softmax(logits_theta(s))    cross-entropy: -E log pi_theta(a | s)
GaussianMixturePolicy  sum_k w_k N(mu_k, sigma_k)  mixture NLL (keeps several modes)
=====================  ==========================  =======================================

MSE is the Gaussian NLL with a fixed sigma, up to a constant and a factor 1 / (2 sigma^2).
``TabularPolicy`` (a table pi[s, a]) is defined beside the tabular MDPs, in ``ilcourse.envs.tabular``
(their experts are tabular policies too); import it from there.
"""

from __future__ import annotations

import copy
import math
import os

import numpy as np
import torch
from torch import nn

from ilcourse.utils import check_positive, check_positive_int

# The course's networks are tiny (two layers of 64): on a laptop CPU one thread is several
# times faster than torch's default of one thread per core, which spends its time in
# synchronisation (measured: 1.7 s vs 10 s for the same BC fit on 2 cores). Respect an
# explicit OMP_NUM_THREADS for anyone who wants otherwise.
if "OMP_NUM_THREADS" not in os.environ:
    torch.set_num_threads(1)


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = (64, 64)) -> nn.Sequential:
    """A plain multilayer perceptron with tanh activations (smooth, well suited to control)."""
    layers, last = [], in_dim
    for h in hidden:
        layers += [nn.Linear(last, h), nn.Tanh()]
        last = h
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class MLPPolicy:
    """Shared plumbing: input checks, observation normalisation, numpy <-> torch.

    Observations are standardised with ``obs_mean`` / ``obs_std`` (set by ``fit_normalizer``,
    which ``bc.train`` calls on the training data) because raw positions and velocities
    differ in scale by orders of magnitude and an MLP learns much faster on unit-scale inputs.
    """

    # act() maps a batch (N, obs_dim) to N actions, so ilcourse.evaluation steps many episodes
    # with one forward pass.
    accepts_batch = True
    # None: no clipping (BC's statistics come from the data it is trained on). PPO sets 10: its
    # running statistics lag behind, so a rare feature (a goal flag seen 1 time in 10,000) would
    # otherwise reach the network thousands of standard deviations out.
    obs_clip: float | None = None

    def __init__(self, obs_dim: int, out_dim: int, hidden=(64, 64), seed: int = 0):
        self.obs_dim = check_positive_int("obs_dim", obs_dim)
        torch.manual_seed(seed)  # the initial weights depend on the seed only
        self.net = mlp(self.obs_dim, out_dim, tuple(hidden))
        self.obs_mean = torch.zeros(self.obs_dim)
        self.obs_std = torch.ones(self.obs_dim)
        self._generator = torch.Generator().manual_seed(seed)  # for sampled actions

    # -- plumbing ------------------------------------------------------------------------
    def fit_normalizer(self, obs: np.ndarray) -> None:
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(-1, self.obs_dim)
        self.obs_mean = x.mean(0)
        self.obs_std = x.std(0, unbiased=False).clamp_min(1e-6)

    def _obs_tensor(self, obs) -> tuple[torch.Tensor, bool]:
        arr = np.asarray(obs, dtype=np.float32)
        single = arr.ndim == 1
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.obs_dim:
            raise ValueError(
                f"obs must have shape ({self.obs_dim},) or (N, {self.obs_dim}), got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"obs must be finite (no NaN or inf), got {arr}")
        x = torch.as_tensor(arr).reshape(-1, self.obs_dim)
        return x, single

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        z = (obs - self.obs_mean) / self.obs_std
        return z if self.obs_clip is None else z.clamp(-self.obs_clip, self.obs_clip)

    def parameters(self):
        return list(self.net.parameters())

    def copy(self):
        """An independent copy (DAgger warm-starts from the previous round's policy)."""
        return copy.deepcopy(self)

    def act(self, obs, deterministic: bool = True):
        """The action at ``obs`` (each subclass's own distribution)."""
        raise NotImplementedError

    def __call__(self, obs, deterministic: bool = True):
        return self.act(obs, deterministic=deterministic)


class DeterministicPolicy(MLPPolicy):
    """a = mu_theta(s), trained with the mean squared error."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(64, 64), seed: int = 0):
        self.act_dim = check_positive_int("act_dim", act_dim)
        super().__init__(obs_dim, self.act_dim, hidden, seed)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(self.normalize(obs))

    def loss(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """L_BC(theta) = E_{(s,a) ~ D} ||a - pi_theta(s)||^2 (sum over action dims, mean over D)."""
        return ((acts - self.forward(obs)) ** 2).sum(-1).mean()

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True) -> np.ndarray:
        x, single = self._obs_tensor(obs)
        a = self.forward(x).numpy()
        return a[0] if single else a


class GaussianPolicy(MLPPolicy):
    """pi_theta(a | s) = N(mu_theta(s), diag(sigma^2)) with a learned, state-independent log sigma."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(64, 64), seed: int = 0,
                 init_log_std: float = -0.5):
        self.act_dim = check_positive_int("act_dim", act_dim)
        super().__init__(obs_dim, self.act_dim, hidden, seed)
        self.log_std = nn.Parameter(torch.full((self.act_dim,), float(init_log_std)))

    def parameters(self):
        return [*self.net.parameters(), self.log_std]

    def forward(self, obs: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(self.net(self.normalize(obs)), self.log_std.exp())

    def loss(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """L(theta) = -E_{(s,a) ~ D} log N(a; mu_theta(s), sigma^2) (summed over action dims)."""
        return -self.forward(obs).log_prob(acts).sum(-1).mean()

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True) -> np.ndarray:
        x, single = self._obs_tensor(obs)
        dist = self.forward(x)
        if deterministic:
            a = dist.mean
        else:
            a = dist.mean + dist.stddev * torch.randn(dist.mean.shape, generator=self._generator)
        action = a.numpy()
        return action[0] if single else action


class GaussianMixturePolicy(MLPPolicy):
    """pi_theta(a | s) = sum_k w_k(s) N(a; mu_k(s), diag(sigma_k(s)^2)): a mixture density network.

    Behaviour cloning with MSE averages the modes of multimodal demonstrations (half the experts go
    left of an obstacle, half right: the mean goes straight into it). A mixture keeps both modes;
    ``act`` plays the mean of the most probable component, so it commits to one side.
    """

    def __init__(self, obs_dim: int, act_dim: int, n_components: int = 2, hidden=(64, 64),
                 seed: int = 0, min_std: float | None = None):
        self.act_dim = check_positive_int("act_dim", act_dim)
        # A floor on sigma_k (None: exp(-5)). On demonstrations from a deterministic expert the NLL
        # rewards ever narrower components where the fit is already good and neglects the rest;
        # a floor keeps each component's loss close to a squared error, so every state counts.
        self.min_log_std = -5.0 if min_std is None else math.log(check_positive("min_std", min_std))
        self.n_components = check_positive_int("n_components", n_components)
        K, d = self.n_components, self.act_dim
        # one head: K mixture logits, K * d means, K * d log-stds
        super().__init__(obs_dim, K + 2 * K * d, hidden, seed)
        # Start the components apart (means spread over [-1, 1], the course's action range) and
        # narrow: from identical starts all components learn the same average and the mixture
        # collapses onto the MSE solution it exists to avoid.
        with torch.no_grad():
            last = self.net[-1]
            assert isinstance(last, nn.Linear)  # mlp() ends with its output layer
            bias = last.bias
            bias[K : K + K * d] = torch.linspace(-1.0, 1.0, K).repeat_interleave(d) if K > 1 else 0.0
            bias[K + K * d :] = math.log(0.3)

    def forward(self, obs: torch.Tensor):
        K, d = self.n_components, self.act_dim
        out = self.net(self.normalize(obs))
        logits = out[:, :K]
        mu = out[:, K : K + K * d].reshape(-1, K, d)
        log_std = out[:, K + K * d :].reshape(-1, K, d).clamp(self.min_log_std, 2.0)  # keep sigma sane
        components = torch.distributions.Independent(torch.distributions.Normal(mu, log_std.exp()), 1)
        return torch.distributions.MixtureSameFamily(
            torch.distributions.Categorical(logits=logits), components)

    def loss(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """L(theta) = -E_{(s,a) ~ D} log sum_k w_k(s) N(a; mu_k(s), sigma_k(s)^2)."""
        return -self.forward(obs).log_prob(acts).mean()

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True) -> np.ndarray:
        x, single = self._obs_tensor(obs)
        dist = self.forward(x)
        if deterministic:  # the most probable component's mean: commit to one mode
            k = dist.mixture_distribution.probs.argmax(-1)
            a = dist.component_distribution.mean[torch.arange(len(k)), k]
        else:
            torch.manual_seed(int(torch.randint(0, 2**31 - 1, (1,), generator=self._generator)))
            a = dist.sample()
        a = a.numpy()
        return a[0] if single else a


class CategoricalPolicy(MLPPolicy):
    """pi_theta(a | s) = softmax(logits_theta(s)) over ``n_actions`` discrete actions.

    With ``n_states`` set, observations are integer states that are one-hot encoded first
    (a tabular MDP seen by a neural network).
    """

    def __init__(self, obs_dim: int | None, n_actions: int, hidden=(64, 64), seed: int = 0,
                 n_states: int | None = None):
        self.n_actions = check_positive_int("n_actions", n_actions)
        self.n_states = None if n_states is None else check_positive_int("n_states", n_states)
        if self.n_states is not None:
            obs_dim = self.n_states
        if obs_dim is None:
            raise ValueError("obs_dim must be given unless n_states is (integer observations)")
        super().__init__(obs_dim, self.n_actions, hidden, seed)

    def _obs_tensor(self, obs):
        if self.n_states is None:
            return super()._obs_tensor(obs)
        s = np.asarray(obs)
        single = s.ndim == 0
        s = s.reshape(-1)
        if not np.issubdtype(s.dtype, np.integer) or np.any((s < 0) | (s >= self.n_states)):
            raise ValueError(f"obs must be integer states in [0, {self.n_states}), got {obs!r}")
        return self.one_hot(torch.as_tensor(s)), single

    def one_hot(self, states: torch.Tensor) -> torch.Tensor:
        assert self.n_states is not None, "one_hot is for integer-state inputs (n_states given)"
        return nn.functional.one_hot(states.long(), self.n_states).float()

    def fit_normalizer(self, obs) -> None:
        if self.n_states is None:  # one-hot inputs are already on a unit scale
            super().fit_normalizer(obs)

    def forward(self, obs: torch.Tensor) -> torch.distributions.Categorical:
        if self.n_states is not None and obs.ndim == 1:
            obs = self.one_hot(obs)
        return torch.distributions.Categorical(logits=self.net(self.normalize(obs)))

    def loss(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """Cross-entropy L(theta) = -E_{(s,a) ~ D} log pi_theta(a | s)."""
        return -self.forward(obs).log_prob(acts.long().reshape(-1)).mean()

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True):
        x, single = self._obs_tensor(obs)
        dist = self.forward(x)
        if deterministic:
            a = dist.probs.argmax(-1)
        else:
            a = torch.multinomial(dist.probs, 1, generator=self._generator).reshape(-1)
        action = a.numpy()
        return int(action[0]) if single else action


def gaussian_nll_fixed_sigma(mse: float, sigma: float, act_dim: int) -> float:
    """The Gaussian NLL with fixed sigma written through the MSE (per sample):
    -log N(a; mu, sigma^2 I) = ||a - mu||^2 / (2 sigma^2) + (act_dim / 2) log(2 pi sigma^2)."""
    return mse / (2 * sigma**2) + 0.5 * act_dim * math.log(2 * math.pi * sigma**2)





class MixtureChunkPolicy:
    """Run a mixture over action CHUNKS: draw one component, play part of its chunk, draw again.

    ``mixture`` is a ``GaussianMixturePolicy`` fitted to chunk targets (the next ``chunk`` actions
    flattened, ``ilcourse.algos.chunking.chunk_targets``): each component c proposes a whole
    sequence mu_c(s) = (a_t, ..., a_{t+chunk-1}). Every ``execute`` steps the policy draws
    ``c ~ Categorical(w(s))`` and plays the first ``execute`` actions of mu_c(s), open loop:

    - ``execute=1`` draws anew at every step: near the split, where the left and right components
      weigh about the same, consecutive steps can take different sides (mode switching);
    - ``execute=k > 1`` commits: one draw, one side, for k steps, long enough to leave the place
      where the sides split (too long a k loses the feedback that corrects small errors).

    Each played sequence is a component's mean, one a demonstrator could have produced, not the
    average of two. A stateful policy: ``reset()`` starts an episode (``ilcourse.evaluation``
    calls it); ``decisions`` counts the draws of the current episode.
    """

    def __init__(self, mixture: GaussianMixturePolicy, chunk: int, act_dim: int,
                 execute: int | None = None, seed: int = 0):
        if not isinstance(mixture, GaussianMixturePolicy):
            raise TypeError(f"mixture must be a GaussianMixturePolicy, got {type(mixture).__name__}")
        self.chunk = check_positive_int("chunk", chunk)
        self.act_dim = check_positive_int("act_dim", act_dim)
        if mixture.act_dim != self.chunk * self.act_dim:
            raise ValueError(f"mixture must output chunk * act_dim = {self.chunk * self.act_dim} numbers "
                             f"per component, got act_dim {mixture.act_dim}")
        self.execute = self.chunk if execute is None else check_positive_int("execute", execute)
        if self.execute > self.chunk:
            raise ValueError(f"execute must be <= chunk = {self.chunk}, got {self.execute}")
        self.mixture = mixture
        self._rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        self.plan: list[np.ndarray] = []
        self.decisions = 0

    @torch.no_grad()
    def __call__(self, obs) -> np.ndarray:
        if not self.plan:  # a decision: which demonstrated sequence to follow next
            x, single = self.mixture._obs_tensor(obs)
            if not single:
                raise ValueError(f"obs must be one observation of shape ({self.mixture.obs_dim},), "
                                 f"got a batch of shape {np.shape(obs)}")
            dist = self.mixture.forward(x)
            w = dist.mixture_distribution.probs[0].double().numpy()
            c = int(self._rng.choice(len(w), p=w / w.sum()))
            seq = dist.component_distribution.mean[0, c].numpy().reshape(self.chunk, self.act_dim)
            self.plan = list(seq[: self.execute].astype(np.float32))
            self.decisions += 1
        return self.plan.pop(0)
