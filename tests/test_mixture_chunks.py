"""ilcourse.algos.mixture_chunks: a mixture density network over action chunks, on tiny data."""

import numpy as np
import pytest
import torch

from ilcourse.algos import mixture_chunks
from ilcourse.data import Trajectory
from ilcourse.policies import GaussianMixturePolicy

LENGTH = 12  # steps per demonstration


def demos(action: float, n: int = 1, obs_dim: int = 2, act_dim: int = 2) -> list[Trajectory]:
    """``n`` demonstrations through the same states (obs_t = t / LENGTH in every coordinate), each
    playing the constant ``action`` in every coordinate."""
    obs = np.repeat(np.linspace(0.0, 1.0, LENGTH + 1)[:, None], obs_dim, axis=1).astype(np.float32)
    acts = np.full((LENGTH, act_dim), action, dtype=np.float32)
    return [Trajectory(obs, acts) for _ in range(n)]


def components(mixture: GaussianMixturePolicy, obs: np.ndarray):
    """(weights (N, K), means (N, K, d), stds (N, K, d)) of the fitted mixture at ``obs``."""
    with torch.no_grad():
        dist = mixture.forward(torch.as_tensor(obs, dtype=torch.float32))
    comp = dist.component_distribution
    return dist.mixture_distribution.probs.numpy(), comp.mean.numpy(), comp.stddev.numpy()


def test_shapes_one_component_proposes_a_whole_chunk():
    mixture = mixture_chunks.train(demos(0.3, obs_dim=3, act_dim=2), seed=0, n_steps=5, chunk=4,
                                   n_components=3)
    assert isinstance(mixture, GaussianMixturePolicy)
    assert mixture.n_components == 3 and mixture.act_dim == 4 * 2  # chunk * act_dim
    assert mixture.act(np.zeros(3)).shape == (8,)
    assert mixture.act(np.zeros((5, 3))).shape == (5, 8)
    weights, means, stds = components(mixture, np.zeros((5, 3)))
    assert weights.shape == (5, 3) and means.shape == stds.shape == (5, 3, 8)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_modes_each_get_a_component(seed):
    # Half the demonstrations play +0.5, half -0.5, through the same states: MSE's answer would be
    # 0 (neither). The mixture puts one component on each mode, with about half the weight each.
    mixture = mixture_chunks.train(demos(0.5, 2) + demos(-0.5, 2), seed=seed, n_steps=300, chunk=2,
                                   lr=1e-2)
    weights, means, _ = components(mixture, demos(0.5)[0].obs)
    order = np.argsort(means[:, :, 0], axis=1)  # per state: the lower component first
    lower = np.take_along_axis(means, order[:, :, None], axis=1)
    np.testing.assert_allclose(lower[:, 0], -0.5, atol=0.1)
    np.testing.assert_allclose(lower[:, 1], 0.5, atol=0.1)
    assert np.all((weights > 0.3) & (weights < 0.7))


def test_sigma_stays_at_or_above_its_floor_on_deterministic_data():
    # One demonstration, a constant action: the likelihood grows without bound as sigma -> 0, so
    # only the floor min_std keeps the components from collapsing.
    mixture = mixture_chunks.train(demos(0.2), seed=0, n_steps=200, chunk=3, min_std=0.25, lr=1e-2)
    _, _, stds = components(mixture, demos(0.2)[0].obs)
    assert stds.min() >= 0.25 * (1 - 1e-5)
    assert stds.min() <= 0.3  # and the fit did push it down to the floor (it starts at 0.3)


def test_same_seed_same_mixture_another_seed_another():
    data = demos(0.5) + demos(-0.5)
    obs = data[0].obs

    def fitted_means(seed):
        return components(mixture_chunks.train(data, seed=seed, n_steps=20, chunk=2), obs)[1]

    np.testing.assert_array_equal(fitted_means(0), fitted_means(0))
    assert not np.array_equal(fitted_means(0), fitted_means(1))


@pytest.mark.parametrize("settings, error, name", [
    ({"chunk": 0}, ValueError, "chunk"),
    ({"chunk": 2.5}, TypeError, "chunk"),
    ({"n_components": 0}, ValueError, "n_components"),
    ({"n_steps": -1}, ValueError, "n_steps"),
    ({"min_std": 0.0}, ValueError, "min_std"),
])
def test_bad_settings_name_the_argument(settings, error, name):
    with pytest.raises(error, match=name):
        mixture_chunks.train(demos(0.5), **settings)


def test_bad_demonstrations_are_refused():
    with pytest.raises(ValueError, match="trajectories"):
        mixture_chunks.train([])
    with pytest.raises(TypeError, match=r"trajectories\[0\]"):
        mixture_chunks.train([np.zeros((3, 2))])
