import math
import random

import numpy as np
import pytest
import torch

from ilcourse import seed_everything
from ilcourse.envs.tabular import TabularPolicy
from ilcourse.policies import (
    CategoricalPolicy,
    DeterministicPolicy,
    GaussianPolicy,
    gaussian_nll_fixed_sigma,
)


@pytest.mark.parametrize("cls", [DeterministicPolicy, GaussianPolicy])
def test_continuous_policies_take_single_and_batch(cls):
    pi = cls(obs_dim=3, act_dim=2, seed=0)
    a = pi(np.zeros(3))
    assert a.shape == (2,) and a.dtype == np.float32
    assert pi(np.zeros((5, 3))).shape == (5, 2)
    np.testing.assert_allclose(pi(np.ones((4, 3)))[1], pi(np.ones(3)), rtol=1e-6)


@pytest.mark.parametrize("cls", [DeterministicPolicy, GaussianPolicy])
def test_policy_input_errors(cls):
    pi = cls(obs_dim=3, act_dim=2)
    with pytest.raises(ValueError, match=r"obs must have shape \(3,\) or \(N, 3\), got \(4,\)"):
        pi(np.zeros(4))
    with pytest.raises(ValueError, match="obs must be finite"):
        pi(np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match="act_dim must be an int >= 1, got 0"):
        cls(obs_dim=3, act_dim=0)
    with pytest.raises(ValueError, match="obs_dim must be an int >= 1, got -1"):
        cls(obs_dim=-1, act_dim=2)


def test_same_seed_same_weights():
    a, b = DeterministicPolicy(4, 2, seed=7), DeterministicPolicy(4, 2, seed=7)
    c = DeterministicPolicy(4, 2, seed=8)
    x = np.random.default_rng(0).normal(size=(3, 4))
    np.testing.assert_array_equal(a(x), b(x))
    assert not np.allclose(a(x), c(x))


def test_mse_loss_is_the_lecture_formula():
    pi = DeterministicPolicy(2, 2, seed=0)
    obs, acts = torch.randn(8, 2), torch.randn(8, 2)
    expected = ((acts - pi.forward(obs)) ** 2).sum(1).mean()
    assert torch.isclose(pi.loss(obs, acts), expected)


def test_gaussian_nll_matches_closed_form_and_mse_relation():
    pi = GaussianPolicy(2, 2, seed=0, init_log_std=math.log(0.5))
    obs, acts = torch.randn(16, 2), torch.randn(16, 2)
    mu = pi.net(pi.normalize(obs))
    mse = ((acts - mu) ** 2).sum(1).mean().item()
    # with a fixed sigma the NLL is the MSE scaled by 1/(2 sigma^2) plus a constant
    assert pi.loss(obs, acts).item() == pytest.approx(gaussian_nll_fixed_sigma(mse, 0.5, 2),
                                                      rel=1e-5)


def test_gaussian_sampling_is_seeded():
    a, b = GaussianPolicy(2, 1, seed=3), GaussianPolicy(2, 1, seed=3)
    xs = [a(np.zeros(2), deterministic=False) for _ in range(3)]
    ys = [b(np.zeros(2), deterministic=False) for _ in range(3)]
    np.testing.assert_array_equal(np.array(xs), np.array(ys))
    assert len({float(x[0]) for x in xs}) == 3


def test_categorical_policy_features_and_states():
    pi = CategoricalPolicy(obs_dim=3, n_actions=4, seed=0)
    a = pi(np.zeros(3))
    assert isinstance(a, int) and 0 <= a < 4
    assert pi(np.zeros((6, 3))).shape == (6,)
    tab = CategoricalPolicy(None, n_actions=2, n_states=5)
    assert isinstance(tab(3), int) and tab(np.arange(5)).shape == (5,)
    with pytest.raises(ValueError, match=r"obs must be integer states in \[0, 5\), got 7"):
        tab(7)
    obs, acts = torch.randn(10, 3), torch.randint(0, 4, (10,))
    logp = torch.log_softmax(pi.net(pi.normalize(obs)), -1)[torch.arange(10), acts]
    assert torch.isclose(pi.loss(obs, acts), -logp.mean())
    with pytest.raises(ValueError, match="obs_dim must be given unless n_states"):
        CategoricalPolicy(None, 2)


def test_normalizer_standardises_inputs():
    pi = DeterministicPolicy(2, 1)
    obs = np.array([[0.0, 100.0], [2.0, 300.0]])
    pi.fit_normalizer(obs)
    z = pi.normalize(torch.as_tensor(obs, dtype=torch.float32))
    np.testing.assert_allclose(z.numpy(), [[-1, -1], [1, 1]], atol=1e-6)
    clone = pi.copy()
    clone.net[0].weight.data += 1
    assert not torch.equal(clone.net[0].weight, pi.net[0].weight)


def test_tabular_policy():
    pi = TabularPolicy([[0.2, 0.8], [1.0, 0.0], [0.5, 0.5]], seed=0)
    assert pi(0) == 1 and pi(1) == 0 and pi(2) == 0
    np.testing.assert_array_equal(pi(np.array([0, 1])), [1, 0])
    draws = np.array([pi.act(0, deterministic=False) for _ in range(2000)])
    assert abs(draws.mean() - 0.8) < 0.04
    assert np.all(np.array([pi.act(1, deterministic=False) for _ in range(200)]) == 0)
    det = TabularPolicy.from_actions([1, 0, 1], n_actions=2)
    np.testing.assert_array_equal(det(np.arange(3)), [1, 0, 1])


def test_tabular_policy_errors():
    with pytest.raises(ValueError, match=r"probs rows must sum to 1, row 1 sums to 0.5"):
        TabularPolicy([[0.5, 0.5], [0.25, 0.25]])
    with pytest.raises(ValueError, match=r"probs must have shape \(n_states, n_actions\)"):
        TabularPolicy([0.5, 0.5])
    with pytest.raises(ValueError, match="probs must be finite and non-negative"):
        TabularPolicy([[1.5, -0.5]])
    with pytest.raises(TypeError, match=r"obs must be an int state index"):
        TabularPolicy([[1.0, 0.0]])(0.5)
    with pytest.raises(ValueError, match=r"obs must be in \[0, 1\), got 1"):
        TabularPolicy([[1.0, 0.0]])(1)
    with pytest.raises(ValueError, match=r"actions must be a 1-D array of ints in \[0, 2\)"):
        TabularPolicy.from_actions([0, 2], n_actions=2)


def test_seed_everything():
    g1 = seed_everything(5)
    x = (random.random(), np.random.rand(), torch.rand(1).item(), g1.random())
    g2 = seed_everything(5)
    assert x == (random.random(), np.random.rand(), torch.rand(1).item(), g2.random())
    with pytest.raises(TypeError, match=r"seed must be an int >= 0, got str \('5'\)"):
        seed_everything("5")
    with pytest.raises(ValueError, match="seed must be an int >= 0, got -1"):
        seed_everything(-1)
