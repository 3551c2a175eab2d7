"""The helpers added to ilcourse.theory for notebook 03: per-step errors, the gap decomposition
of the T^2 epsilon bound, and the numbers of "any mistake is fatal"."""

import numpy as np
import pytest

from ilcourse import theory as th
from ilcourse.envs.dp import optimal_expert
from ilcourse.envs.tabular import (
    TabularMDP,
    cliff_chain,
    self_correcting_chain,
)
from ilcourse.theory import imitate_with_error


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
