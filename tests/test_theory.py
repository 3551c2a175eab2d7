"""ilcourse.theory checked against brute-force enumeration of every trajectory of tiny MDPs; then
notebook 03's quantities: per-step errors, the gap decomposition of the T^2 epsilon bound, and the
numbers of "any mistake is fatal"."""

import itertools
import time

import numpy as np
import pytest

from ilcourse import theory as th
from ilcourse.envs import dp
from ilcourse.envs.dp import optimal_expert
from ilcourse.envs.tabular import (
    TabularMDP,
    cliff_chain,
    self_correcting_chain,
)
from ilcourse.theory import imitate_with_error

S, A, T = 3, 2, 3


def random_mdp(seed, S=S, A=A, horizon=T, deterministic=False):
    rng = np.random.default_rng(seed)
    if deterministic:
        P = np.eye(S)[rng.integers(S, size=(S, A))]
    else:
        P = rng.dirichlet(np.ones(S), size=(S, A))
        P[0, 0] = np.eye(S)[2]  # some exact zeros, as in real tasks
    return TabularMDP(P, rng.random((S, A)), rng.dirichlet(np.ones(S)), horizon,
                      features=rng.normal(size=(S, 2)))


def random_policy(seed, time_dependent, S=S, A=A, horizon=T):
    rng = np.random.default_rng(seed)
    return rng.dirichlet(np.ones(A), size=(horizon, S) if time_dependent else S)


def trajectories(mdp, pi, horizon):
    """Every trajectory (s_0, a_0, ..., s_{T-1}, a_{T-1}) as arrays states (N, T), actions (N, T)
    and its probability (N,) under pi, multiplied out term by term."""
    pi = pi if pi.ndim == 3 else np.broadcast_to(pi, (horizon, *pi.shape))
    states, actions, probs = [], [], []
    for ss in itertools.product(range(mdp.n_states), repeat=horizon):
        for aa in itertools.product(range(mdp.n_actions), repeat=horizon):
            p = mdp.mu0[ss[0]]
            for t in range(horizon):
                p *= pi[t, ss[t], aa[t]]
                if t + 1 < horizon:
                    p *= mdp.P[ss[t], aa[t], ss[t + 1]]
            states.append(ss)
            actions.append(aa)
            probs.append(p)
    return np.array(states), np.array(actions), np.array(probs)


@pytest.mark.parametrize("time_dependent", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_distributions_cost_and_features_match_enumeration(seed, time_dependent):
    mdp, pi = random_mdp(seed), random_policy(seed + 10, time_dependent)
    states, actions, p = trajectories(mdp, pi, T)
    assert p.sum() == pytest.approx(1.0)
    d_brute = np.stack([np.bincount(states[:, t], weights=p, minlength=S) for t in range(T)])
    np.testing.assert_allclose(th.state_distributions(mdp, pi, T), d_brute, atol=1e-12)
    np.testing.assert_allclose(th.average_visitation(mdp, pi, T), d_brute.mean(0), atol=1e-12)
    J_brute = np.sum(p * mdp.cost[states, actions].sum(1))
    assert th.expected_cost(mdp, pi, T) == pytest.approx(J_brute, abs=1e-12)
    reward = np.array([1.0, -2.0, 0.5])
    assert th.expected_return(mdp, pi, T, reward=reward) == pytest.approx(
        np.sum(p * reward[states].sum(1)), abs=1e-12)
    assert th.expected_return(mdp, pi, T) == pytest.approx(-J_brute, abs=1e-12)
    np.testing.assert_allclose(th.feature_expectations(mdp, pi, T),
                               np.einsum("n,ntk->k", p, mdp.features[states]), atol=1e-12)


@pytest.mark.parametrize("time_dependent", [False, True])
def test_policy_occupancy_matches_enumeration_and_a_monte_carlo_count(time_dependent):
    mdp, pi = random_mdp(3), random_policy(13, time_dependent)
    rho = th.policy_occupancy(mdp, pi, T)
    states, actions, p = trajectories(mdp, pi, T)
    rho_brute = np.zeros((T, S, A))
    for t in range(T):
        np.add.at(rho_brute[t], (states[:, t], actions[:, t]), p)
    np.testing.assert_allclose(rho, rho_brute, atol=1e-12)
    # An independent sampler: N rollouts counted; each cell is a mean of N Bernoulli draws, so its
    # standard error is at most 0.5 / sqrt(N) and 5 of them bound the error of all T S A cells.
    n = 20_000
    rng = np.random.default_rng(0)
    table = pi if pi.ndim == 3 else np.broadcast_to(pi, (T, S, A))
    s = rng.choice(S, size=n, p=mdp.mu0)
    counts = np.zeros((T, S, A))
    for t in range(T):
        a = (rng.random((n, 1)) > np.cumsum(table[t, s], axis=1)).sum(axis=1)
        np.add.at(counts[t], (s, a), 1.0 / n)
        s = (rng.random((n, 1)) > np.cumsum(mdp.P[s, a], axis=1)).sum(axis=1)
    assert np.max(np.abs(rho - counts)) < 5 * 0.5 / np.sqrt(n)
    # the feature expectations are the occupancy's, for state and for state-action features
    np.testing.assert_allclose(th.occupancy_features(rho, mdp.features),
                               th.state_distributions(mdp, pi, T).sum(0) @ mdp.features, atol=1e-12)
    phi_sa = np.random.default_rng(1).normal(size=(S, A, 2))
    np.testing.assert_allclose(th.occupancy_features(rho, phi_sa),
                               np.einsum("n,ntk->k", p, phi_sa[states, actions]), atol=1e-12)
    with pytest.raises(ValueError, match="rho must be"):
        th.occupancy_features(rho, np.ones((S + 1, 2)))


def test_discounted_occupancy_is_the_discounted_sum_of_the_step_occupancies():
    mdp, pi, gamma = random_mdp(4), random_policy(14, False), 0.8
    rho = th.discounted_occupancy(mdp, pi, gamma=gamma)
    assert rho.shape == (S, A, S) and rho.sum() == pytest.approx(1.0, abs=1e-12)
    # (1 - gamma) sum_t gamma^t rho_t(s, a) P(s' | s, a), truncated where gamma^t < 1e-15
    horizon = 160
    steps = th.policy_occupancy(mdp, pi, horizon)
    series = (1 - gamma) * np.einsum("t,tsa,sap->sap", gamma ** np.arange(horizon), steps, mdp.P)
    np.testing.assert_allclose(rho, series, atol=1e-13)
    with pytest.raises(ValueError, match="gamma"):
        th.discounted_occupancy(mdp, pi, gamma=1.0)


@pytest.mark.parametrize("under", ["expert", "learner"])
def test_per_step_error_matches_enumeration(under):
    mdp, pi = random_mdp(2), random_policy(3, time_dependent=True)
    a_expert = np.array([[0, 1, 1], [1, 1, 0], [0, 0, 1]])  # time-dependent expert a*_t(s)
    pi_expert = np.eye(A)[a_expert]
    states, _, p = trajectories(mdp, pi_expert if under == "expert" else pi, T)
    t = np.arange(T)
    # 0-1 loss at (t, s_t): the probability that pi does not play the expert's action.
    loss = 1.0 - pi[t, states, a_expert[t, states]]
    eps_brute = np.sum(p * loss.mean(1))
    assert th.per_step_error(mdp, pi, pi_expert, T, under=under) == pytest.approx(eps_brute)
    assert th.per_step_error(mdp, pi_expert, pi_expert, T, under=under) == 0.0


def test_optimal_policy_beats_every_deterministic_policy():
    mdp = random_mdp(4)
    pi_star, V = dp.optimal_policy(mdp, T)
    # All A^(S*T) = 512 deterministic time-dependent policies, scored by enumeration.
    states, actions, _ = trajectories(mdp, np.full((S, A), 1 / A), T)
    costs = mdp.cost[states, actions].sum(1)
    best = np.inf
    for choice in itertools.product(range(A), repeat=S * T):
        pi = np.eye(A)[np.reshape(choice, (T, S))]
        t = np.arange(T)
        p = mdp.mu0[states[:, 0]] * np.prod(pi[t, states, actions], axis=1) * np.prod(
            mdp.P[states[:, :-1], actions[:, :-1], states[:, 1:]], axis=1)
        best = min(best, np.sum(p * costs))
    assert mdp.mu0 @ V[0] == pytest.approx(best, abs=1e-12)
    assert th.expected_cost(mdp, pi_star, T) == pytest.approx(best, abs=1e-12)
    np.testing.assert_array_equal(V[T], 0.0)
    assert pi_star.shape == (T, S, A) and set(np.unique(pi_star)) == {0.0, 1.0}


def test_optimal_policy_breaks_ties_towards_lowest_action():
    mdp = cliff_chain(horizon=5)  # at the last step every action costs 0 on the track
    pi_star, _ = dp.optimal_policy(mdp)
    np.testing.assert_array_equal(pi_star[:, 0], [[1, 0]] * 5)


def test_soft_backup_is_logsumexp_over_action_sequences_for_deterministic_dynamics():
    mdp = random_mdp(5, deterministic=True)
    reward = np.random.default_rng(0).normal(size=(S, A))
    pi, V = dp.soft_optimal_policy(mdp, reward, T)
    np.testing.assert_allclose(pi.sum(-1), 1.0)
    for s0 in range(S):
        totals = []
        for aa in itertools.product(range(A), repeat=T):
            s, total = s0, 0.0
            for a in aa:
                total += reward[s, a]
                s = int(np.argmax(mdp.P[s, a]))
            totals.append(total)
        assert V[0, s0] == pytest.approx(np.log(np.sum(np.exp(totals))))


def soft_objective(mdp, pi, reward):
    """E[sum_t r(s_t, a_t) - log pi_t(a_t | s_t)] by enumeration."""
    states, actions, p = trajectories(mdp, pi, T)
    t = np.arange(T)
    per_step = reward[states, actions] - np.log(pi[t, states, actions])
    return np.sum(p * per_step.sum(1))


def test_soft_policy_maximises_entropy_regularised_return():
    mdp = random_mdp(6)
    reward = np.random.default_rng(1).normal(size=(S, A))
    pi, V = dp.soft_optimal_policy(mdp, reward, T)
    best = soft_objective(mdp, pi, reward)
    assert best == pytest.approx(mdp.mu0 @ V[0])
    rng = np.random.default_rng(2)
    for _ in range(20):
        other = pi * rng.uniform(0.5, 1.5, size=pi.shape)
        other /= other.sum(-1, keepdims=True)
        assert soft_objective(mdp, other, reward) < best


def test_soft_backup_is_stable_for_large_rewards_and_takes_state_rewards():
    mdp = random_mdp(7)
    pi, V = dp.soft_optimal_policy(mdp, 1000.0 * np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    assert np.all(np.isfinite(pi)) and np.all(np.isfinite(V))
    np.testing.assert_allclose(pi.sum(-1), 1.0)
    # Rewards 1000 apart: the soft policy is the hard one in states 0 and 1.
    np.testing.assert_allclose(pi[0, 0], [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pi[0, 1], [0.0, 1.0], atol=1e-12)
    # A state reward (S,) is the same for every action: the last step is uniform.
    pi_s, _ = dp.soft_optimal_policy(mdp, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(pi_s[-1], 0.5)


def test_total_variation():
    assert th.total_variation([1.0, 0.0], [0.0, 1.0]) == 1.0
    assert th.total_variation([0.5, 0.5, 0.0], [0.25, 0.25, 0.5]) == 0.5
    np.testing.assert_allclose(th.total_variation([[1, 0], [0.5, 0.5]], [[1, 0], [1, 0]]),
                               [0.0, 0.5])
    with pytest.raises(ValueError, match=r"same shape.*got \(2,\) and \(3,\)"):
        th.total_variation([1, 0], [1, 0, 0])


def test_bounds_hold_on_random_mdps():
    """Ross & Bagnell 2010 Thm 2.1 and the u T epsilon bound, for arbitrary learners."""
    for seed in range(30):
        mdp = random_mdp(seed, S=4, A=3, horizon=8)
        pi_star, _ = dp.optimal_policy(mdp)
        pi = random_policy(seed, time_dependent=bool(seed % 2), S=4, A=3, horizon=8)
        pi = 0.8 * pi_star + 0.2 * pi  # a learner that is right most of the time
        gap = th.expected_cost(mdp, pi) - th.expected_cost(mdp, pi_star)
        eps_e = th.per_step_error(mdp, pi, pi_star)
        eps_l = th.per_step_error(mdp, pi, pi_star, under="learner")
        assert 0 <= gap <= th.bc_bound(8, eps_e) + 1e-12
        assert gap <= th.dagger_bound(8, eps_l, th.recoverability(mdp)) + 1e-12


def test_bound_helpers_and_fit_exponent():
    assert th.bc_bound(10, 0.01) == pytest.approx(1.0)
    np.testing.assert_allclose(th.dagger_bound([10, 20], 0.01, u=3.0), [0.3, 0.6])
    Ts = np.array([10, 20, 50, 100])
    assert th.fit_exponent(Ts, 3.0 * Ts**2) == pytest.approx(2.0)
    assert th.fit_exponent(Ts, 0.5 * Ts) == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"T and J must be > 0"):
        th.fit_exponent(Ts, [1.0, 0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match=r"same length >= 2, got shapes \(4,\) and \(3,\)"):
        th.fit_exponent(Ts, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"at least two different values"):
        th.fit_exponent([5, 5], [1.0, 2.0])


def test_recoverability_of_the_chains():
    assert th.recoverability(cliff_chain(horizon=50)) == 49.0  # fall at t=0: 49 steps down
    assert th.recoverability(cliff_chain(horizon=50, recoverable=True, depth=6)) == 6.0
    assert th.recoverability(self_correcting_chain(p_return=0.25)) == pytest.approx(4.0)
    for mdp in (cliff_chain(horizon=50), self_correcting_chain(p_return=0.25)):
        # the chains' expert is optimal, so its Q^{pi*} is Q* and the two u agree
        assert th.recoverability(mdp, pi_expert=optimal_expert(mdp)) == pytest.approx(
            th.recoverability(mdp), abs=1e-12)


def lazy_expert_mdp():
    """State 0: action 0 costs 0.5 and stays; action 1 costs 0 and falls into state 1, absorbing at
    cost 1 per step. T = 3. The optimal policy stays until the last step, then takes the free action
    1; the expert "always action 0" is not optimal (it pays 0.5 at the last step)."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, :, 1] = 1.0
    cost = np.array([[0.5, 0.0], [1.0, 1.0]])
    return TabularMDP(P, cost, np.array([1.0, 0.0]), 3)


def test_recoverability_uses_the_given_experts_q_not_q_star():
    mdp = lazy_expert_mdp()
    always_stay = np.array([[1.0, 0.0], [1.0, 0.0]])
    # By hand, Q* (V*_3 = 0):  t=2: Q*(0,.) = (0.5, 0), V* = 0;  Q*(1,.) = (1, 1)
    #   t=1: Q*(0,.) = (0.5 + 0, 0 + 1) = (0.5, 1), V* = 0.5;  t=0: Q*(0,.) = (1, 2), V* = 1
    #   gaps Q* - V*: 0.5, 0.5, 1 at state 0 (0 at state 1): u* = 1.
    # Q of the expert "always 0":  t=2: Q(0,.) = (0.5, 0), V = 0.5;  t=1: (1, 1), V = 1;
    #   t=0: (0.5 + 1, 0 + 2) = (1.5, 2), V = 1.5.  The other action's gap at t = 2, 1, 0:
    #   -0.5 (there the expert's own action is the worse one), 0, 0.5; so u = 0.5, not u* = 1.
    assert th.recoverability(mdp) == pytest.approx(1.0, abs=1e-12)
    assert th.recoverability(mdp, pi_expert=always_stay) == pytest.approx(0.5, abs=1e-12)
    Q, V = th.policy_q(mdp, always_stay)
    np.testing.assert_allclose(Q[:, 0], [[1.5, 2.0], [1.0, 1.0], [0.5, 0.0]], atol=1e-12)
    np.testing.assert_allclose(V[:, 0], [1.5, 1.0, 0.5, 0.0], atol=1e-12)
    assert mdp.mu0 @ V[0] == pytest.approx(th.expected_cost(mdp, always_stay), abs=1e-12)
    # ... and the bound with the expert's own u holds against that expert, for any learner
    for seed in range(10):
        pi = 0.7 * always_stay + 0.3 * random_policy(seed, time_dependent=True, S=2, A=2, horizon=3)
        gap = th.expected_cost(mdp, pi) - th.expected_cost(mdp, always_stay)
        eps_own = th.per_step_error(mdp, pi, always_stay, under="learner")
        assert gap <= th.dagger_bound(3, eps_own, th.recoverability(mdp, pi_expert=always_stay)) + 1e-12


def test_policy_q_of_an_optimal_policy_is_q_star():
    for seed in range(5):
        mdp = random_mdp(seed, S=4, A=3, horizon=6)
        pi_star, _ = dp.optimal_policy(mdp)
        Q_pi, V_pi = th.policy_q(mdp, pi_star)
        Q_star, V_star = dp.optimal_q(mdp)
        np.testing.assert_allclose(Q_pi, Q_star, atol=1e-12)
        np.testing.assert_allclose(V_pi, V_star, atol=1e-12)
        pi = random_policy(seed, time_dependent=True, S=4, A=3, horizon=6)
        assert mdp.mu0 @ th.policy_q(mdp, pi)[1][0] == pytest.approx(th.expected_cost(mdp, pi), abs=1e-12)


EPSILON = 1e-3
HORIZONS = np.arange(10, 201, 10)


def curve(mdp, known_states):
    pi_expert = optimal_expert(mdp)
    pi = imitate_with_error(mdp, pi_expert, EPSILON, known_states)
    return np.array([th.expected_cost(mdp, pi, int(T)) for T in HORIZONS])


def test_cliff_chain_is_quadratic_and_self_correcting_chain_is_linear():
    start = time.perf_counter()
    cliff, selfc = cliff_chain(), self_correcting_chain()
    J_cliff = curve(cliff, [0])
    J_self = curve(selfc, [0, 1])
    elapsed = time.perf_counter() - start
    # Exact: the learner is still on the track at t with probability (1 - eps)^t.
    np.testing.assert_allclose(
        J_cliff, [np.sum(1 - (1 - EPSILON) ** np.arange(T)) for T in HORIZONS], rtol=1e-12)
    ratio = J_cliff / th.bc_bound(HORIZONS, EPSILON)
    assert np.all((ratio > 0.44) & (ratio < 0.5)), ratio  # ~ T^2 eps / 2: tight up to 1/2
    assert th.fit_exponent(HORIZONS, J_cliff) == pytest.approx(2.0, abs=0.05)
    # Each mistake costs 1 / p_return = 2 steps off the track: J ~ 2 eps T (once the first
    # couple of steps, where no mistake has had time to cost anything, are amortised).
    ratio = J_self / (2 * EPSILON * HORIZONS)
    assert np.all((ratio[HORIZONS >= 50] > 0.95) & (ratio[HORIZONS >= 50] < 1.0)), ratio
    assert th.fit_exponent(HORIZONS, J_self) == pytest.approx(1.0, abs=0.1)
    assert elapsed < 1.0


def test_recoverable_cliff_bc_stays_down_dagger_climbs_out():
    mdp = cliff_chain(recoverable=True)
    pi_expert = optimal_expert(mdp)
    known_bc = th.visited_states(mdp, pi_expert)
    np.testing.assert_array_equal(known_bc, [0])  # the expert never shows a ditch state
    J_bc = curve(mdp, known_bc)
    J_dagger = curve(mdp, np.arange(mdp.n_states))
    assert th.fit_exponent(HORIZONS, J_bc) > 1.9
    assert th.fit_exponent(HORIZONS, J_dagger) < 1.2
    assert np.all(J_dagger[HORIZONS >= 50] * 3 < J_bc[HORIZONS >= 50])
    assert J_bc[-1] > 10 * J_dagger[-1]  # T = 200: 16.7 vs 1.56
    # DAgger's learner errs with prob. eps on its own states, and the u T eps bound holds.
    pi_dagger = imitate_with_error(mdp, pi_expert, EPSILON, np.arange(mdp.n_states))
    eps_own = th.per_step_error(mdp, pi_dagger, pi_expert, 200, under="learner")
    assert eps_own == pytest.approx(EPSILON)
    assert J_dagger[-1] <= th.dagger_bound(200, eps_own, th.recoverability(mdp, 200))


def test_input_errors():
    mdp = random_mdp(0)
    good = np.full((S, A), 0.5)
    with pytest.raises(TypeError, match="mdp must be a TabularMDP, got str"):
        th.expected_cost("cliff", good)
    with pytest.raises(ValueError, match=r"pi must have shape \(S, A\) = \(3, 2\) or "
                       r"\(T, S, A\) = \(3, 3, 2\), got shape \(2, 2\)"):
        th.expected_cost(mdp, np.full((2, 2), 0.5))
    with pytest.raises(ValueError, match="pi must hold probabilities"):
        th.state_distributions(mdp, np.full((S, A), 0.4))
    with pytest.raises(TypeError, match=r"horizon must be an int >= 1, got float \(2.0\)"):
        th.expected_cost(mdp, good, 2.0)
    with pytest.raises(ValueError, match="horizon must be an int >= 1, got 0"):
        th.expected_cost(mdp, good, 0)
    with pytest.raises(ValueError, match="pi_expert must be deterministic"):
        th.per_step_error(mdp, good, good)
    with pytest.raises(ValueError, match=r"pi_expert must have shape"):
        th.per_step_error(mdp, good, np.eye(2))
    with pytest.raises(ValueError, match="under must be 'expert' or 'learner', got 'both'"):
        th.per_step_error(mdp, good, np.eye(A)[[0, 0, 0]], under="both")
    with pytest.raises(ValueError, match=r"cost must be finite with shape \(S,\) = \(3,\)"):
        th.expected_cost(mdp, good, cost=np.zeros(4))
    with pytest.raises(ValueError, match=r"reward must be finite with shape"):
        dp.soft_optimal_policy(mdp, np.zeros((S, A + 1)))


def test_objects_with_a_probs_table_are_policies():
    from ilcourse.envs.tabular import TabularPolicy

    mdp, pi = random_mdp(8), random_policy(9, time_dependent=False)
    assert th.expected_cost(mdp, TabularPolicy(pi)) == th.expected_cost(mdp, pi)


# ---------------------------------------------------------------------------------------------
# Per-step errors, the gap decomposition of the T^2 epsilon bound, "any mistake is fatal" (03)
# ---------------------------------------------------------------------------------------------


def bc_on(mdp, epsilon):
    expert = optimal_expert(mdp)
    return imitate_with_error(mdp, expert, epsilon, th.visited_states(mdp, expert)), expert


def random_case(seed, S=4, A=3, T=6):
    rng = np.random.default_rng(seed)
    mdp = TabularMDP(rng.dirichlet(np.ones(S), size=(S, A)), rng.random((S, A)),
                     rng.dirichlet(np.ones(S)), T)
    expert = np.eye(A)[rng.integers(A, size=S)]
    return mdp, rng.dirichlet(np.ones(A), size=(T, S)), expert


def test_per_step_errors_on_the_cliff_are_epsilon_until_the_fall():
    # Under the expert's distribution the learner is always on the track: eps_t = eps exactly.
    mdp = cliff_chain(5)
    pi, expert = bc_on(mdp, 0.1)
    np.testing.assert_allclose(th.per_step_errors(mdp, pi, expert), [0.1] * 5)
    # Under its own distribution it has fallen with prob 1 - 0.9^t; there (unseen state,
    # uniform default over 2 actions) it disagrees with the expert half the time.
    t = np.arange(5)
    expected = 0.9**t * 0.1 + (1 - 0.9**t) * 0.5
    np.testing.assert_allclose(th.per_step_errors(mdp, pi, expert, under="learner"), expected)


@pytest.mark.parametrize("under", ["expert", "learner"])
def test_per_step_errors_average_to_per_step_error(under):
    mdp, pi, expert = random_case(0)
    eps_t = th.per_step_errors(mdp, pi, expert, under=under)
    assert eps_t.shape == (6,)
    assert eps_t.mean() == pytest.approx(th.per_step_error(mdp, pi, expert, under=under))


def test_per_step_errors_errors():
    mdp, pi, expert = random_case(0)
    with pytest.raises(ValueError, match="under must be 'expert' or 'learner', got 'both'"):
        th.per_step_errors(mdp, pi, expert, under="both")
    with pytest.raises(ValueError, match="pi_expert must be deterministic"):
        th.per_step_errors(mdp, pi, pi[0])


def test_decomposition_on_the_cliff_chain_exact_values():
    # T = 3, eps = 0.1: P(fallen at t) = 1 - 0.9^t = 0, 0.1, 0.19, so gap = 0.29; all of it is
    # "shift" (the track costs 0 whatever the action), and it equals sum_t TV_t.
    mdp = cliff_chain(3)
    pi, expert = bc_on(mdp, 0.1)
    terms = th.bc_gap_decomposition(mdp, pi, expert)
    assert terms["gap"] == pytest.approx(0.29)
    assert terms["shift"] == pytest.approx(0.29) and terms["sum_tv"] == pytest.approx(0.29)
    assert terms["on_expert"] == pytest.approx(0.0)
    assert terms["T_eps"] == pytest.approx(0.3) and terms["epsilon"] == pytest.approx(0.1)
    # eps_0 bounds TV at t = 1 and 2, eps_1 at t = 2, eps_2 at none: 0.1 * (2 + 1 + 0)
    assert terms["coupling"] == pytest.approx(0.3)
    assert terms["bound"] == pytest.approx(0.9)


@pytest.mark.parametrize("seed", range(5))
def test_decomposition_inequalities_on_random_mdps(seed):
    mdp, pi, expert = random_case(seed)
    terms = th.bc_gap_decomposition(mdp, pi, expert)
    J_gap = th.expected_cost(mdp, pi) - th.expected_cost(mdp, expert)
    assert terms["gap"] == pytest.approx(J_gap)
    assert terms["shift"] + terms["on_expert"] == pytest.approx(terms["gap"])
    tol = 1e-12
    assert terms["shift"] <= terms["sum_tv"] + tol
    assert terms["sum_tv"] <= terms["coupling"] + tol
    assert terms["on_expert"] <= terms["T_eps"] + tol
    assert terms["T_eps"] + terms["coupling"] <= terms["bound"] + tol


def test_decomposition_self_correcting_is_far_below_the_bound():
    mdp = self_correcting_chain(100)
    pi, expert = bc_on(mdp, 0.01)
    terms = th.bc_gap_decomposition(mdp, pi, expert)
    # Each mistake costs 1 / p_return = 2 steps: about 2 T eps = 2, far below T^2 eps = 100.
    assert 1.8 < terms["gap"] < 2.0
    assert terms["bound"] == pytest.approx(100.0)


def test_no_mistake_probability_and_union_bound_values():
    # The lecture's question 1: 98% per step, 150 steps.
    assert th.no_mistake_probability(0.02, 150) == pytest.approx(0.98**150)
    assert th.no_mistake_probability(0.02, 150) == pytest.approx(0.0483, abs=1e-4)
    assert th.success_lower_bound(0.02, 150) == 0.0  # 1 - T eps = -2: vacuous
    assert th.success_lower_bound(0.1 / 150, 150) == pytest.approx(0.9)
    assert isinstance(th.success_lower_bound(0.001, 10), float)
    np.testing.assert_allclose(th.success_lower_bound(0.01, np.array([0, 50, 200])), [1, 0.5, 0])
    np.testing.assert_allclose(th.no_mistake_probability([0.0, 0.5], 2), [1.0, 0.25])


@pytest.mark.parametrize("epsilon", [0.001, 0.02, 0.3])
@pytest.mark.parametrize("T", [1, 10, 150])
def test_union_bound_is_below_the_exact_cliff_success(epsilon, T):
    mdp = cliff_chain(T)
    pi, _ = bc_on(mdp, epsilon)
    # Success = still on the track after the T actions: d^{T}(track), one step past d^{T-1}.
    d_last = th.state_distributions(mdp, pi)[-1]
    exact = float(np.einsum("s,sa,sa->", d_last, pi, mdp.P[:, :, 0]))
    assert exact == pytest.approx(th.no_mistake_probability(epsilon, T))
    assert th.success_lower_bound(epsilon, T) <= exact + 1e-12


def test_epsilon_and_T_errors():
    with pytest.raises(ValueError, match=r"epsilon must be in \[0, 1\], got 1.5"):
        th.success_lower_bound(1.5, 10)
    with pytest.raises(ValueError, match=r"T must be a whole number of steps >= 0, got 2.5"):
        th.no_mistake_probability(0.1, 2.5)
    with pytest.raises(ValueError, match=r"T must be a whole number of steps >= 0, got -1"):
        th.success_lower_bound(0.1, -1)


def test_sample_visited_states_converges_to_the_exact_support():
    mdp = cliff_chain(30, recoverable=True, depth=4)
    pi = th.imitate_with_error(mdp, optimal_expert(mdp), 0.1, [0])  # uniform in the ditch
    exact = np.isin(np.arange(mdp.n_states), th.visited_states(mdp, pi))
    np.testing.assert_array_equal(th.sample_visited_states(mdp, pi, 2000, seed=0), exact)
    one = th.sample_visited_states(mdp, optimal_expert(mdp), 1, seed=0)
    np.testing.assert_array_equal(one, np.arange(mdp.n_states) == 0)  # the expert never falls


def test_tabular_dagger_with_finite_rollouts_separates_the_beta_schedules():
    """Exact (every reachable state labelled): any beta_2 < 1 labels the whole ditch in round 2, so
    the schedules coincide. With a few rollouts per round a large beta_n keeps the mixture on the
    track, the ditch is reached less often, and its labels (and DAgger's gain) come later."""
    mdp = cliff_chain(160, recoverable=True, depth=8)
    expert = optimal_expert(mdp)
    schedules = {"pure": "pure", "linear": "linear"}  # beta_2 = 0 vs beta_2 = 0.8
    exact = {k: th.tabular_dagger(mdp, expert, 0.002, n_rounds=6, beta=b)[1]["J"]
             for k, b in schedules.items()}
    assert exact["pure"] == exact["linear"]
    sampled = {k: np.mean([th.tabular_dagger(mdp, expert, 0.002, n_rounds=6, beta=b,
                                             episodes_per_round=5, seed=s)[1]["J"]
                           for s in range(0, 2000, 100)], axis=0)
               for k, b in schedules.items()}
    assert sampled["linear"][1] > sampled["pure"][1] + 3.0  # round 2: measured 14.6 vs 8.5 above J*
    assert sampled["linear"][2] > sampled["pure"][2] + 2.0  # round 3: 9.0 vs 4.5
    # and with many rollouts the sampled run tends to the exact one
    _, many = th.tabular_dagger(mdp, expert, 0.002, n_rounds=3, episodes_per_round=2000, seed=0)
    assert many["J"] == exact["pure"][:3]
    with pytest.raises(ValueError, match="episodes_per_round must be an int >= 1, got 0"):
        th.tabular_dagger(mdp, expert, 0.002, episodes_per_round=0)
