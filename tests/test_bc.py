import numpy as np
import pytest
import torch

from ilcourse.algos import bc
from ilcourse.data import Transitions
from ilcourse.policies import CategoricalPolicy, DeterministicPolicy, GaussianPolicy


def linear_expert_data(n=1000, seed=0, noise=0.0):
    rng = np.random.default_rng(seed)
    W = np.array([[1.0, -2.0, 0.5], [0.3, 0.0, -1.0]])
    obs = rng.uniform(-1, 1, size=(n, 3))
    acts = obs @ W.T + noise * rng.normal(size=(n, 2))
    return Transitions(obs, acts), W


def test_bc_mse_fits_a_linear_expert():
    D, W = linear_expert_data()
    policy, history = bc.train(D, loss="mse", n_epochs=150, lr=3e-3, seed=0)
    assert isinstance(policy, DeterministicPolicy)
    test_obs = np.random.default_rng(1).uniform(-1, 1, size=(500, 3))
    err = np.mean(np.sum((policy(test_obs) - test_obs @ W.T) ** 2, axis=1))
    assert err < 2e-3, err  # the function class contains the expert: near-exact fit
    assert history["val_loss"][history["best_epoch"] - 1] == min(history["val_loss"])
    assert history["train_loss"][-1] < history["train_loss"][0] / 50


def test_bc_nll_learns_the_noise_level():
    D, W = linear_expert_data(noise=0.2, n=2000)
    policy, _ = bc.train(D, loss="nll", n_epochs=150, lr=3e-3, seed=0)
    assert isinstance(policy, GaussianPolicy)
    sigma = policy.log_std.exp().detach().numpy()
    np.testing.assert_allclose(sigma, [0.2, 0.2], atol=0.03)
    x = np.array([0.2, -0.4, 0.6])
    np.testing.assert_allclose(policy(x), W @ x, atol=0.1)


def test_bc_ce_classifies_discrete_actions():
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, size=(2000, 2))
    acts = (obs[:, 0] > obs[:, 1]).astype(int) + 2 * (obs[:, 0] > 0)  # 4 classes
    policy, _ = bc.train(Transitions(obs, acts), loss="ce", n_epochs=100, lr=3e-3, seed=0)
    assert isinstance(policy, CategoricalPolicy) and policy.n_actions == 4
    test = rng.uniform(-1, 1, size=(1000, 2))
    truth = (test[:, 0] > test[:, 1]).astype(int) + 2 * (test[:, 0] > 0)
    assert np.mean(policy(test) == truth) > 0.95


def test_bc_ce_on_integer_states():
    states = np.tile(np.arange(5), 40)
    acts = (states % 2 == 0).astype(int)
    policy, _ = bc.train(Transitions(states, acts), loss="ce", n_states=5, n_epochs=50,
                         lr=1e-2, seed=0)
    np.testing.assert_array_equal(policy(np.arange(5)), [1, 0, 1, 0, 1])
    with pytest.raises(ValueError, match="n_states must be given"):
        bc.train(Transitions(states, acts), loss="ce")


def test_bc_is_deterministic_given_seed():
    D, _ = linear_expert_data(n=300)
    p1, h1 = bc.train(D, n_epochs=5, seed=3)
    p2, h2 = bc.train(D, n_epochs=5, seed=3)
    assert h1["train_loss"] == h2["train_loss"]
    np.testing.assert_array_equal(p1(D.obs[:5]), p2(D.obs[:5]))


def test_a_config_and_keyword_settings_train_the_same_policy():
    D, _ = linear_expert_data(n=300)
    by_keywords = bc.train(D, n_epochs=4, lr=3e-3, batch_size=64, seed=2)
    by_config = bc.train(D, bc.BCConfig(n_epochs=4, lr=3e-3, batch_size=64), seed=2)
    overridden = bc.train(D, bc.BCConfig(n_epochs=9, lr=3e-3), batch_size=64, n_epochs=4, seed=2)
    for policy, history in (by_config, overridden):
        assert history["train_loss"] == by_keywords[1]["train_loss"]
        np.testing.assert_array_equal(policy(D.obs[:5]), by_keywords[0](D.obs[:5]))
    with pytest.raises(TypeError, match="config must be a BCConfig or None, got dict"):
        bc.train(D, {"n_epochs": 4})


def test_bc_early_stopping_stops_and_warm_start_continues():
    D, _ = linear_expert_data(n=200, noise=1.0)
    _, history = bc.train(D, n_epochs=500, patience=3, lr=1e-2, seed=0)
    assert len(history["epoch"]) < 500
    policy, _ = bc.train(D, n_epochs=3, val_fraction=0.0, seed=0)
    again, h = bc.train(D, policy=policy, n_epochs=3, val_fraction=0.0, seed=0)
    assert again is policy and np.isnan(h["val_loss"]).all()


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"loss": "l1"}, ValueError, r"loss must be one of \('mse', 'nll', 'ce', 'gmm'\), got 'l1'"),
        ({"n_epochs": 0}, ValueError, "n_epochs must be an int >= 1, got 0"),
        ({"batch_size": 2.5}, TypeError, r"batch_size must be an int >= 1, got float \(2.5\)"),
        ({"lr": -1.0}, ValueError, "lr must be a finite number > 0, got -1.0"),
        ({"lr": "fast"}, TypeError, "lr must be a finite number > 0, got str"),
        ({"weight_decay": -0.1}, ValueError, "weight_decay must be a finite number >= 0, got -0.1"),
        ({"val_fraction": 1.0}, ValueError, r"val_fraction must be a number in \[0, 1\), got 1.0"),
        ({"patience": 0}, ValueError, "patience must be an int >= 1, got 0"),
        ({"n_steps": 0}, ValueError, "n_steps must be an int >= 1, got 0"),
    ],
)
def test_bc_argument_errors(kwargs, error, match):
    D, _ = linear_expert_data(n=20)
    with pytest.raises(error, match=match):
        bc.train(D, **kwargs)


def test_bc_data_errors():
    with pytest.raises(TypeError, match="transitions must be ilcourse.data.Transitions"):
        bc.train((np.zeros((3, 2)), np.zeros((3, 1))))
    with pytest.raises(ValueError, match="obs must be finite"):  # refused where it enters
        Transitions(np.array([[0.0, np.nan]]), np.zeros((1, 1)))
    with pytest.raises(ValueError, match=r"loss='mse' needs obs of shape \(N, obs_dim\)"):
        bc.train(Transitions(np.zeros((4, 2)), np.zeros(4)))


def test_bc_gmm_keeps_both_modes_where_mse_averages():
    """Half the demonstrations go left (a = -1), half right (a = +1), from the same states."""
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, size=(2000, 2))
    side = rng.integers(0, 2, size=2000) * 2 - 1
    acts = np.stack([side * 1.0, 0.5 * np.ones(2000)], axis=1) + 0.05 * rng.normal(size=(2000, 2))
    D = Transitions(obs, acts)
    mse_policy, _ = bc.train(D, loss="mse", n_epochs=30, lr=3e-3, seed=0)
    gmm_policy, _ = bc.train(D, loss="gmm", n_epochs=60, lr=3e-3, seed=0)
    test = rng.uniform(-1, 1, size=(200, 2))
    assert np.mean(np.abs(mse_policy(test)[:, 0])) < 0.2  # the average of left and right: straight
    assert np.mean(np.abs(gmm_policy(test)[:, 0])) > 0.8  # commits to one of the modes
    samples = np.array([gmm_policy.act(test[0], deterministic=False)[0] for _ in range(100)])
    assert 0.2 < np.mean(samples > 0) < 0.8  # and samples both


def test_bc_n_steps_is_an_exact_budget_of_gradient_steps():
    D, _ = linear_expert_data(n=300)  # 270 training pairs: 5 minibatches of 64 per epoch
    _, h = bc.train(D, n_steps=12, batch_size=64, seed=0)
    assert h["n_steps"] == 12 and h["epoch"] == [1, 2, 3]  # 5 + 5 + 2 steps
    _, h = bc.train(D, n_epochs=2, batch_size=64, seed=0)
    assert h["n_steps"] == 10  # without a budget: whole epochs
    # the same budget costs the same whatever the dataset size (here 10x more data)
    big, _ = linear_expert_data(n=3000)
    _, h_big = bc.train(big, n_steps=12, batch_size=64, seed=0)
    assert h_big["n_steps"] == 12 and h_big["epoch"] == [1]


def test_bc_warm_start_keeps_the_normaliser_unless_asked():
    D, _ = linear_expert_data(n=200)
    policy, _ = bc.train(D, n_epochs=2, val_fraction=0.0, seed=0)
    mean, std = policy.obs_mean.clone(), policy.obs_std.clone()
    shifted = Transitions(D.obs + 5.0, D.acts)  # new data on another scale (the learner's states)
    bc.train(shifted, policy=policy, n_epochs=1, val_fraction=0.0, seed=0)
    assert torch.equal(policy.obs_mean, mean) and torch.equal(policy.obs_std, std)
    bc.train(shifted, policy=policy, n_epochs=1, val_fraction=0.0, seed=0, fit_normalizer=True)
    np.testing.assert_allclose(policy.obs_mean.numpy(), mean.numpy() + 5.0, atol=1e-4)
    fresh, _ = bc.train(D, n_epochs=1, seed=0, fit_normalizer=False)
    assert torch.equal(fresh.obs_mean, torch.zeros_like(fresh.obs_mean))
