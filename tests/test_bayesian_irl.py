"""Bayesian IRL (ilcourse.algos.bayesian_irl): the exact Boltzmann likelihood against brute-force
enumeration, the sampler against quadrature, and what the posterior can and cannot learn."""

import itertools

import numpy as np
import pytest

from ilcourse.algos import bayesian_irl, irl_common
from ilcourse.envs.tabular import TabularMDP, gridworld


def tiny_mdp(seed=0, S=3, A=2, T=3):
    rng = np.random.default_rng(seed)
    P = rng.random((S, A, S))
    P /= P.sum(axis=2, keepdims=True)
    return TabularMDP(P, np.zeros((S, A)), np.full(S, 1.0 / S), T), rng


def brute_force_q(mdp, reward, T):
    """Q*_t(s, a) = r(s, a) + the best expected future reward over ALL deterministic time-dependent
    policies for steps t+1 .. T-1, each scored by enumerating every future state sequence."""
    S, A = mdp.n_states, mdp.n_actions
    Q = np.zeros((T, S, A))
    for t in range(T):
        n_future = T - 1 - t
        for s, a in itertools.product(range(S), range(A)):
            best = 0.0 if n_future == 0 else -np.inf
            for flat in itertools.product(range(A), repeat=S * n_future):
                policy = np.array(flat).reshape(n_future, S) if n_future else None
                value = 0.0
                for states in itertools.product(range(S), repeat=n_future):
                    prob, prev_s, prev_a, ret = 1.0, s, a, 0.0
                    for k, s_next in enumerate(states):
                        prob *= mdp.P[prev_s, prev_a, s_next]
                        a_next = policy[k, s_next]
                        ret += reward[s_next, a_next]
                        prev_s, prev_a = s_next, a_next
                    value += prob * ret
                best = max(best, value)
            Q[t, s, a] = reward[s, a] + best
    return Q


def test_exact_log_likelihood_matches_brute_force_enumeration():
    mdp, rng = tiny_mdp()
    T = mdp.horizon
    phi = rng.normal(size=(mdp.n_states, mdp.n_actions, 2))
    theta = rng.normal(size=2)
    states = rng.integers(0, mdp.n_states, size=(4, T))
    actions = rng.integers(0, mdp.n_actions, size=(4, T))
    for temperature in (0.5, 2.0):
        Q = brute_force_q(mdp, phi @ theta, T) / temperature
        log_pi = Q - np.log(np.exp(Q).sum(axis=2, keepdims=True))
        by_hand = sum(log_pi[t, s, a] for ss, aa in zip(states, actions)
                      for t, (s, a) in enumerate(zip(ss, aa)))
        exact = bayesian_irl.log_likelihood(mdp, theta, (states, actions), features=phi,
                                            temperature=temperature)
        assert abs(exact - by_hand) <= 1e-9
    assert np.allclose(irl_common.optimal_q_time(mdp, phi @ theta, T), brute_force_q(mdp, phi @ theta, T),
                       atol=1e-12)


def test_boltzmann_policy():
    mdp = gridworld()
    r = -mdp.cost
    pi = bayesian_irl.boltzmann_policy(mdp, r, temperature=0.5)
    assert pi.shape == (mdp.horizon, mdp.n_states, mdp.n_actions) and np.allclose(pi.sum(-1), 1.0)
    cold = bayesian_irl.boltzmann_policy(mdp, r, temperature=1e-10)
    Q = irl_common.optimal_q_time(mdp, r)
    best = irl_common.optimal_action_sets(Q)
    # cold: uniform over the optimal actions (ties within 1e-9; near-ties at 1e-5 are resolved)
    assert np.allclose(cold, best / best.sum(-1, keepdims=True), atol=1e-5)


def one_feature_problem(n_demos=30, horizon=14):
    mdp = gridworld(horizon=horizon)
    phi = mdp.features[:, :1]  # reward = theta * not_goal(s)
    expert = bayesian_irl.boltzmann_policy(mdp, phi @ np.array([-1.0]), horizon=horizon)
    demos = irl_common.sample_demonstrations(mdp, expert, n_demos, seed=0)
    return mdp, phi, demos


def test_sampler_matches_the_exact_posterior_by_quadrature():
    mdp, phi, demos = one_feature_problem()
    mean, std = exact_posterior_moments(mdp, phi, demos)
    assert std < 0.5 and abs(mean + 1) < 3 * std  # the data moved the posterior away from the prior N(0, 1)
    _, _, history = bayesian_irl.train(mdp, demos, features=phi, n_samples=8000, burn_in=500, seed=0)
    samples = np.array(history["theta"])[:, 0]
    assert abs(samples.mean() - mean) < 0.1 * std
    assert abs(samples.std() - std) < 0.1 * std
    assert 0.15 < history["acceptance_rate"] < 0.6
    assert history["n_solves"] == 1 + 500 + 8000  # one exact DP per proposal (+ the start)


def exact_posterior_moments(mdp, phi, demos):
    """Mean and std of the 1-D posterior p(theta | D) ∝ p(D | theta) N(theta; 0, 1), by quadrature."""
    grid = np.linspace(-4, 2, 301)
    logp = np.array([bayesian_irl.log_likelihood(mdp, [g], demos, features=phi) - 0.5 * g**2 for g in grid])
    w = np.exp(logp - logp.max())
    w /= w.sum()
    mean = grid @ w
    return mean, np.sqrt(((grid - mean) ** 2) @ w)


def test_posterior_concentrates_with_more_demonstrations():
    # The exact posterior (quadrature, no sampler), for 5 independent draws of the demonstrations:
    # 40x the data shrinks its std by about sqrt(40) ~ 6 on every draw.
    mdp = gridworld(horizon=14)
    phi = mdp.features[:, :1]
    expert = bayesian_irl.boltzmann_policy(mdp, phi @ np.array([-1.0]))
    for seed in range(5):
        demos = {n: irl_common.sample_demonstrations(mdp, expert, n, seed=seed) for n in (5, 200)}
        stds = {n: exact_posterior_moments(mdp, phi, demos[n])[1] for n in demos}
        assert stds[200] < stds[5] / 3, (seed, stds)


def test_states_the_expert_never_visits_stay_uncertain():
    mdp = gridworld()
    expert = bayesian_irl.boltzmann_policy(mdp, 10 * mdp.features @ mdp.theta_true)
    demos = irl_common.sample_demonstrations(mdp, expert, 50, seed=0)
    visited = irl_common.demo_occupancy(mdp, demos).sum(axis=(0, 2)) > 0
    mean, pi, history = bayesian_irl.train(mdp, demos, features=np.eye(mdp.n_states), n_samples=2500,
                                           burn_in=500, seed=0)
    assert mean.shape == (mdp.n_states,) and pi.shape == (mdp.horizon, mdp.n_states, mdp.n_actions)
    std = history["reward_std"]
    assert 0 < (~visited).sum() and std[~visited].mean() > 1.5 * std[visited].mean()
    walls = [10, 11, 13]  # unreachable: the likelihood does not depend on their reward at all
    assert np.all((0.6 < std[walls]) & (std[walls] < 1.4))  # so their posterior is the prior N(0, 1)


def test_same_seed_same_chain():
    mdp, phi, demos = one_feature_problem()
    a = bayesian_irl.train(mdp, demos, features=phi, n_samples=200, burn_in=50, seed=3)[2]
    b = bayesian_irl.train(mdp, demos, features=phi, n_samples=200, burn_in=50, seed=3)[2]
    assert np.array_equal(np.array(a["theta"]), np.array(b["theta"]))


def test_uniform_prior_stays_in_its_box():
    mdp, phi, demos = one_feature_problem()
    _, _, history = bayesian_irl.train(mdp, demos, features=phi, prior="uniform", prior_scale=0.5,
                                       n_samples=500, burn_in=100, seed=0)
    assert np.all(np.abs(np.array(history["theta"])) <= 0.5)
    assert history["n_solves"] < 1 + 100 + 500  # proposals outside the box are rejected without a DP solve


def test_bad_input():
    mdp, phi, demos = one_feature_problem()
    states = np.stack([d.obs for d in demos])
    actions = np.stack([d.acts for d in demos])
    with pytest.raises(ValueError, match="temperature"):
        bayesian_irl.train(mdp, demos, temperature=0.0)
    with pytest.raises(ValueError, match="temperature"):
        bayesian_irl.log_likelihood(mdp, [0.0, 0.0], demos, temperature=-1.0)
    with pytest.raises(ValueError, match="prior"):
        bayesian_irl.train(mdp, demos, prior="laplace")
    with pytest.raises(ValueError, match="coordinate_prob"):
        bayesian_irl.train(mdp, demos, coordinate_prob=1.5)
    with pytest.raises(ValueError, match="prior_scale"):
        bayesian_irl.train(mdp, demos, prior_scale=0)
    with pytest.raises(ValueError, match="features"):
        bayesian_irl.train(mdp, demos, features=np.ones((mdp.n_states + 1, 2)))
    with pytest.raises(ValueError, match="theta"):
        bayesian_irl.log_likelihood(mdp, [np.nan, 0.0], demos)
    with pytest.raises(ValueError, match="states"):
        bayesian_irl.train(mdp, (states - 1, actions))
    with pytest.raises(ValueError, match="actions"):
        bayesian_irl.train(mdp, (states, actions * 10))
    with pytest.raises(ValueError, match="horizon"):
        bayesian_irl.train(mdp, demos, horizon=0)
    with pytest.raises(ValueError, match="reward"):
        bayesian_irl.boltzmann_policy(mdp, np.full(mdp.n_states, np.inf))
    with pytest.raises(ValueError, match="theta_init"):
        bayesian_irl.train(mdp, demos, prior="uniform", prior_scale=1.0, theta_init=[5.0, 0.0])
    with pytest.raises(ValueError, match="temperature"):
        bayesian_irl.boltzmann_policy(mdp, -mdp.cost, temperature=-0.1)
    with pytest.raises(ValueError, match="n_samples"):
        bayesian_irl.train(mdp, demos, n_samples=0)
    with pytest.raises(ValueError, match="burn_in"):
        bayesian_irl.train(mdp, demos, burn_in=-1)
    with pytest.raises(ValueError, match="step_size"):
        bayesian_irl.train(mdp, demos, step_size=0.0)
    with pytest.raises(ValueError, match="features"):
        bayesian_irl.log_likelihood(mdp, [0.0], demos, features=np.ones((mdp.n_states, mdp.n_actions + 1, 1)))
    with pytest.raises(ValueError, match="demonstrations"):
        bayesian_irl.log_likelihood(mdp, [0.0, 0.0], (states, actions), horizon=mdp.horizon + 1)


# --- convergence diagnostics (Vehtari et al. 2021) on chains whose answer is known ---------------


def ar1_chains(phi, n_chains=4, n_draws=4000, seed=0):
    """x_t = phi x_{t-1} + sqrt(1 - phi^2) e_t, started in its stationary N(0, 1).
    Its ESS is S (1 - phi) / (1 + phi)."""
    rng = np.random.default_rng(seed)
    x = np.empty((n_chains, n_draws))
    x[:, 0] = rng.standard_normal(n_chains)
    noise = np.sqrt(1 - phi**2) * rng.standard_normal((n_chains, n_draws))
    for t in range(1, n_draws):
        x[:, t] = phi * x[:, t - 1] + noise[:, t]
    return x


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_independent_draws_have_rhat_one_and_ess_near_the_number_of_draws(seed):
    draws = np.random.default_rng(seed).standard_normal((4, 1000, 3))  # 4 chains, 3 parameters
    rhat, ess = bayesian_irl.split_rhat(draws), bayesian_irl.ess_bulk(draws)
    assert rhat.shape == ess.shape == (3,)
    assert np.all(np.abs(rhat - 1) < 0.01), rhat
    assert np.all((0.85 * 4000 < ess) & (ess < 1.15 * 4000)), ess
    # the MCSE of a mean of independent N(0, 1) draws is 1 / sqrt(S); of their std, 1 / sqrt(2 S)
    assert np.allclose(bayesian_irl.mcse_mean(draws), 1 / np.sqrt(4000), rtol=0.15)
    assert np.allclose(bayesian_irl.mcse_std(draws), 1 / np.sqrt(2 * 4000), rtol=0.15)


def test_chains_stuck_at_different_values_have_rhat_well_above_one():
    rng = np.random.default_rng(0)
    stuck = rng.standard_normal((4, 1000)) + np.arange(4)[:, None]  # the same spread, different centres
    assert bayesian_irl.split_rhat(stuck) > 1.5
    one_off = rng.standard_normal((4, 1000))
    one_off[3] += 1.0                                               # one chain of four elsewhere
    assert bayesian_irl.split_rhat(one_off) > 1.05  # far above the 1.01 bar
    wide = rng.standard_normal((4, 1000)) * np.array([1.0, 1.0, 1.0, 3.0])[:, None]  # same centre, wider
    assert bayesian_irl.split_rhat(wide) > 1.05  # seen by the folded draws |x - median|
    drifting = rng.standard_normal((4, 1000)) + np.linspace(0, 3, 1000)  # all trending: the halves disagree
    assert bayesian_irl.split_rhat(drifting) > 1.2


@pytest.mark.parametrize("phi", [0.9, 0.99])
def test_autocorrelated_chains_have_a_small_ess(phi):
    draws = ar1_chains(phi)
    expected = draws.size * (1 - phi) / (1 + phi)  # 842 for 0.9, 80 for 0.99, of 16,000 draws
    ess = bayesian_irl.ess_bulk(draws)
    assert 0.6 * expected < ess < 1.5 * expected, (ess, expected)
    assert ess < 0.1 * draws.size
    # the MCSE grows by sqrt(S / ESS) (4.4 for 0.9) over the independent-draws value
    assert bayesian_irl.mcse_mean(draws) > 3 * draws.std() / np.sqrt(draws.size)


def test_ess_of_ar1_matches_theory_over_many_replications():
    # phi = 0.5: tau = 3, so ESS = S / 3; the estimate is unbiased to within a few per cent on average
    ratios = [bayesian_irl.ess_bulk(ar1_chains(0.5, n_draws=2000, seed=s)) / (8000 / 3) for s in range(20)]
    assert abs(np.mean(ratios) - 1) < 0.1, np.mean(ratios)


def test_diagnostics_reject_bad_draws():
    with pytest.raises(ValueError, match="draws"):
        bayesian_irl.split_rhat(np.zeros(100))  # one chain given as a vector: which axis is which?
    with pytest.raises(ValueError, match="draws"):
        bayesian_irl.ess_bulk(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="draws"):
        bayesian_irl.mcse_mean(np.full((4, 100), np.nan))
    assert bayesian_irl.split_rhat(np.ones((4, 100))) == 1.0  # constant and equal chains agree


# --- several chains of the sampler -------------------------------------------------------------


def test_chains_on_an_identified_posterior_agree_with_each_other_and_with_quadrature():
    mdp, phi, demos = one_feature_problem()
    mean, std = exact_posterior_moments(mdp, phi, demos)
    _, _, history = bayesian_irl.train_chains(mdp, demos, features=phi, n_chains=4, n_samples=2000,
                                              burn_in=300, seed=0)
    chains = history["chains"]
    assert chains.shape == (4, 2000, 1) and history["rhat"].shape == history["ess_bulk"].shape == (1,)
    assert len(np.unique(history["starts"][:, 0])) == 4  # dispersed, different starts
    assert history["rhat"][0] < 1.01 and history["ess_bulk"][0] > 500
    se = bayesian_irl.mcse_mean(chains)[0]
    assert abs(chains.mean() - mean) < 4 * se + 1e-3  # the pooled mean within its Monte Carlo error
    assert history["n_solves"] == 4 * (1 + 300 + 2000)
    again = bayesian_irl.train_chains(mdp, demos, features=phi, n_chains=4, n_samples=50, burn_in=10,
                                      seed=0)[2]
    assert np.array_equal(again["starts"], history["starts"])  # same seed, same chains


def test_constant_reward_direction_and_its_move():
    mdp = gridworld()
    u = bayesian_irl._constant_direction(np.eye(mdp.n_states)[:, None, :].repeat(mdp.n_actions, axis=1))
    assert np.allclose(u, np.full(mdp.n_states, 1 / np.sqrt(mdp.n_states)))
    assert bayesian_irl._constant_direction(mdp.features[:, None, :1].repeat(mdp.n_actions, axis=1)) is None
    # the likelihood cannot see a constant added to every reward: the move along u explores the prior
    expert = bayesian_irl.boltzmann_policy(mdp, -mdp.cost, temperature=0.5)
    demos = irl_common.sample_demonstrations(mdp, expert, 20, seed=0)
    theta = np.random.default_rng(0).normal(size=mdp.n_states)
    ll = [bayesian_irl.log_likelihood(mdp, theta + c, demos, features=np.eye(mdp.n_states), temperature=0.5)
          for c in (0.0, 3.0)]
    assert abs(ll[0] - ll[1]) < 1e-9 * abs(ll[0])


def test_bad_chain_input():
    mdp, phi, demos = one_feature_problem()
    with pytest.raises(ValueError, match="n_chains"):
        bayesian_irl.train_chains(mdp, demos, features=phi, n_chains=1)
    with pytest.raises(ValueError, match="theta_init"):
        bayesian_irl.train_chains(mdp, demos, features=phi, theta_init=[0.0])
    with pytest.raises(ValueError, match="init_scale"):
        bayesian_irl.train_chains(mdp, demos, features=phi, init_scale=0.0)
    with pytest.raises(ValueError, match="shift_prob"):
        bayesian_irl.train(mdp, demos, features=np.eye(mdp.n_states), coordinate_prob=0.6,
                           shift_prob=0.5)
    # without a constant-reward direction there is no shift move, so any coordinate_prob is allowed
    bayesian_irl.train(mdp, demos, features=phi, coordinate_prob=1.0, n_samples=5, burn_in=0)
