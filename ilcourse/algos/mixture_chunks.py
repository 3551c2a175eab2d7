"""A mixture density network over action chunks (notebook 02b): one component per way round.

Each of ``n_components`` Gaussian components proposes a whole chunk, the next ``chunk`` actions
(``chunking.chunk_targets``), and the network is fitted by behaviour cloning with the mixture's
negative log-likelihood (``bc.train(loss="gmm")``). ``ilcourse.policies.MixtureChunkPolicy``
runs it: draw a component, play the first ``execute`` actions of its mean chunk, draw again.

    data <- pairs (s_t, [a_t, ..., a_{t+chunk-1}]) of every demonstrated step
    theta <- argmin  - sum log sum_c w_c(s) N([a_t..], mu_c(s), diag sigma_c(s)^2),  sigma_c >= min_std

The floor on sigma keeps a component from collapsing onto a few demonstrations (a likelihood
that grows without bound as sigma -> 0 on a single point).
"""

from __future__ import annotations

from ilcourse.algos import bc, chunking
from ilcourse.policies import GaussianMixturePolicy
from ilcourse.utils import check_positive, check_positive_int


def train(demos, seed: int = 0, n_steps: int = 3000, chunk: int = 6, n_components: int = 2,
          min_std: float = 0.1, lr: float = 1e-3) -> GaussianMixturePolicy:
    """Fit an ``n_components`` mixture over chunks of ``chunk`` actions, ``n_steps`` Adam steps.

    ``demos`` is a list of ``Trajectory``. Returns the fitted ``GaussianMixturePolicy`` (its
    ``act_dim`` is ``chunk * act_dim``: wrap it in ``MixtureChunkPolicy(mixture, chunk, act_dim)``).
    """
    chunk, n_components = check_positive_int("chunk", chunk), check_positive_int("n_components", n_components)
    n_steps, min_std = check_positive_int("n_steps", n_steps), check_positive("min_std", min_std)
    data = chunking.chunk_targets(demos, chunk)
    mixture = GaussianMixturePolicy(data.obs.shape[1], data.acts.shape[1], n_components=n_components,
                                    seed=seed, min_std=min_std)
    return bc.train(data, loss="gmm", policy=mixture, fit_normalizer=True, n_steps=n_steps, lr=lr,
                    val_fraction=0.0, seed=seed)[0]
