"""Maximum-entropy IRL (ilcourse.algos.maxent_irl): the passes, the gradient and the learned reward,
exactly on gridworlds, each to a stated tolerance."""

import numpy as np
import pytest

from ilcourse import theory
from ilcourse.algos import irl_common, maxent_irl
from ilcourse.data import Trajectory
from ilcourse.envs import gridworlds
from ilcourse.envs.dp import optimal_policy, soft_optimal_policy
from ilcourse.envs.tabular import gridworld
from ilcourse.evaluation import bootstrap_ci


def central_difference(f, theta, h=1e-5):
    grad = np.zeros_like(theta)
    for i in range(len(theta)):
        e = np.zeros_like(theta)
        e[i] = h
        grad[i] = (f(theta + e) - f(theta - e)) / (2 * h)
    return grad


def relative_error(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12)


def test_backward_pass_is_the_soft_optimal_policy_and_forward_pass_the_state_distribution():
    mdp = gridworld()
    rng = np.random.default_rng(0)
    P = maxent_irl.transition_matrix(mdp)
    for reward in [mdp.features @ mdp.theta_true, rng.normal(size=(mdp.n_states, mdp.n_actions))]:
        pi, V = maxent_irl.soft_backward_pass(P, reward, mdp.horizon)
        pi_dp, V_dp = soft_optimal_policy(mdp, reward)
        assert np.max(np.abs(pi - pi_dp)) < 1e-12 and np.max(np.abs(V - V_dp)) < 1e-12
        rho = maxent_irl.forward_pass(P, mdp.mu0, pi)
        assert np.allclose(rho.sum(axis=(1, 2)), 1.0, atol=1e-12)  # a distribution at every step
        assert np.max(np.abs(rho.sum(axis=2) - theory.state_distributions(mdp, pi_dp))) < 1e-12
        assert np.max(np.abs(rho - theory.policy_occupancy(mdp, pi_dp))) < 1e-12  # the theory's occupancy
        assert np.allclose(theory.occupancy_features(rho, irl_common.check_features(mdp)),
                           theory.feature_expectations(mdp, pi_dp), atol=1e-12)


def test_sparse_and_dense_transitions_give_the_same_passes():
    mdp = gridworlds.sized_gridworld(15)  # 225 states > SPARSE_ABOVE: sparse
    P = maxent_irl.transition_matrix(mdp)
    assert hasattr(P, "nnz")
    dense = mdp.P.reshape(-1, mdp.n_states)
    r = mdp.features @ mdp.theta_true
    pi_s, V_s = maxent_irl.soft_backward_pass(P, r, mdp.horizon)
    pi_d, V_d = maxent_irl.soft_backward_pass(dense, r, mdp.horizon)
    assert np.max(np.abs(V_s - V_d)) < 1e-10
    rho_s, rho_d = maxent_irl.forward_pass(P, mdp.mu0, pi_s), maxent_irl.forward_pass(dense, mdp.mu0, pi_d)
    assert np.max(np.abs(rho_s - rho_d)) < 1e-12


@pytest.mark.parametrize("features", ["state", "state-action"])
def test_gradient_matches_finite_differences_of_the_exact_log_likelihood(features):
    mdp = gridworld()  # stochastic (slip 0.1): the exact expert occupancy is consistent with P
    rng = np.random.default_rng(1)
    phi = None if features == "state" else rng.normal(size=(mdp.n_states, mdp.n_actions, 3))
    k = 2 if phi is None else 3
    pi_E, _ = soft_optimal_policy(mdp, rng.normal(size=(mdp.n_states, mdp.n_actions)))
    theta = rng.normal(size=k)

    def L(th):
        return maxent_irl.log_likelihood(mdp, th, expert_policy=pi_E, features=phi)

    grad = maxent_irl.gradient(mdp, theta, expert_policy=pi_E, features=phi)
    assert relative_error(grad, central_difference(L, theta)) <= 1e-6
    # with an exact occupancy, the log-likelihood IS the dual theta . mu_E - log Z
    assert abs(L(theta) - maxent_irl.log_likelihood(mdp, theta, expert_policy=pi_E, features=phi,
                                                    form="dual")) < 1e-10


def test_gradient_of_sampled_demonstrations():
    # Deterministic dynamics: the demonstrations' own log-likelihood has gradient mu_D - mu(theta).
    mdp = gridworld(slip=0.0)
    pi_E, _ = soft_optimal_policy(mdp, 3 * mdp.features @ mdp.theta_true)
    demos = irl_common.sample_demonstrations(mdp, pi_E, 40, seed=0)
    theta = np.array([-0.5, -1.0])
    grad = maxent_irl.gradient(mdp, theta, demonstrations=demos)
    fd = central_difference(lambda th: maxent_irl.log_likelihood(mdp, th, demonstrations=demos), theta)
    assert relative_error(grad, fd) <= 1e-6
    # mean over demonstrations of sum_t log pi_t(a_t | s_t), computed by hand
    pi, _ = soft_optimal_policy(mdp, mdp.features @ theta)
    by_hand = np.mean([np.log(pi[np.arange(mdp.horizon), d.obs[:-1], d.acts]).sum() for d in demos])
    assert abs(by_hand - maxent_irl.log_likelihood(mdp, theta, demonstrations=demos)) < 1e-10
    # Stochastic dynamics: the dual's gradient is still exactly mu_D - mu(theta).
    mdp = gridworld(slip=0.2)
    demos = irl_common.sample_demonstrations(mdp, pi_E, 40, seed=0)
    grad = maxent_irl.gradient(mdp, theta, demonstrations=demos)
    fd = central_difference(lambda th: maxent_irl.log_likelihood(mdp, th, demonstrations=demos, form="dual"),
                            theta)
    assert relative_error(grad, fd) <= 1e-6


def test_recovers_the_soft_optimal_expert_exactly():
    mdp = gridworld()
    theta_true = 3 * mdp.theta_true  # the expert's rationality sets the reward's scale
    pi_E, _ = soft_optimal_policy(mdp, mdp.features @ theta_true)
    reward, pi, history = maxent_irl.train(mdp, expert_policy=pi_E)
    assert history["converged"]
    mu_learned = theory.feature_expectations(mdp, pi)
    assert np.max(np.abs(mu_learned - theory.feature_expectations(mdp, pi_E))) <= 1e-3
    occupancy = theory.state_distributions(mdp, pi).sum(axis=0)
    assert np.max(np.abs(occupancy - theory.state_distributions(mdp, pi_E).sum(axis=0))) <= 1e-3
    assert np.allclose(history["theta"][-1], theta_true, atol=1e-3)
    assert reward.shape == (mdp.n_states,) and np.allclose(reward, mdp.features @ history["theta"][-1])
    # the log-likelihood never decreases by much along the run (concave objective, small steps)
    assert history["log_likelihood"][-1] >= max(history["log_likelihood"]) - 1e-6


def test_one_hot_reward_is_identified_up_to_a_constant_on_reachable_states():
    mdp = gridworld()
    r_true = 3 * mdp.features @ mdp.theta_true
    pi_E, _ = soft_optimal_policy(mdp, r_true)
    reward, _, history = maxent_irl.train(mdp, expert_policy=pi_E, features=np.eye(mdp.n_states))
    assert history["converged"]
    reach = theory.state_distributions(mdp, pi_E).sum(axis=0) > 0
    diff = reward - r_true
    assert np.ptp(diff[reach]) < 1e-3  # equal up to one constant where the expert goes
    assert np.allclose(reward[~reach], 0.0)  # never reached (walls): the gradient is 0, theta stays at 0
    # adding a constant to every state's reward changes nothing the data can see
    one_hot, theta = np.eye(mdp.n_states), history["theta"][-1]
    shifted = maxent_irl.log_likelihood(mdp, theta + 5.0, expert_policy=pi_E, features=one_hot)
    same = maxent_irl.log_likelihood(mdp, theta, expert_policy=pi_E, features=one_hot)
    assert abs(shifted - same) < 1e-9


def test_sample_size_shrinks_the_mismatch_to_the_true_expert():
    # The mechanism: IRL matches ITS data's feature average mu_D (exactly, up to the optimiser), so
    # its error to the expert's mu_E is the data's sampling error, which shrinks like 1/sqrt(N).
    mdp = gridworld()
    pi_E, _ = soft_optimal_policy(mdp, 3 * mdp.features @ mdp.theta_true)
    mu_E = theory.feature_expectations(mdp, pi_E)
    errors = {n: [] for n in (20, 2000)}
    for n in errors:
        for seed in range(5):
            demos = irl_common.sample_demonstrations(mdp, pi_E, n, seed=seed)
            _, pi, history = maxent_irl.train(mdp, demos, n_iters=400)
            mu = theory.feature_expectations(mdp, pi)
            error, data_error = np.max(np.abs(mu - mu_E)), np.max(np.abs(history["mu_expert"] - mu_E))
            if n == 2000:  # matches its data (with 20 demonstrations the data can sit on the boundary:
                # e.g. no demonstration touches the hazard, which no finite theta matches)
                assert np.max(np.abs(mu - history["mu_expert"])) <= 1e-3, seed
                assert abs(error - data_error) <= 1e-3, seed  # so its error IS the data's error
            errors[n].append(error)
    # 100x the data: ~10x less error in expectation (less at N = 20, where the boundary adds bias);
    # asserted on the 95% intervals over the 5 seeds, which do not overlap
    assert bootstrap_ci(errors[2000]).high < bootstrap_ci(errors[20]).low


def test_constant_reward_and_potential_shaping_are_exactly_uninformative():
    mdp = gridworld()
    T, S, A = mdp.horizon, mdp.n_states, mdp.n_actions
    Q = irl_common.optimal_q_time(mdp, np.full(S, -0.3))
    assert irl_common.optimal_action_sets(Q).all()  # a constant reward: every action optimal
    pi_const, _ = soft_optimal_policy(mdp, np.full(S, -0.3))
    assert np.allclose(pi_const, 1.0 / A)
    r = -mdp.cost
    potential = np.random.default_rng(0).normal(size=S) * 3
    r_shaped = irl_common.shaped_reward(mdp, r, potential)
    assert r_shaped.shape == (T, S, A) and np.mean(np.abs(r_shaped - r) > 0.1) > 0.5
    Q, Q_shaped = irl_common.optimal_q_time(mdp, r), irl_common.optimal_q_time(mdp, r_shaped)
    assert np.max(np.abs(Q_shaped - (Q - potential[None, :, None]))) < 1e-10  # Q' = Q - Phi
    assert np.array_equal(irl_common.optimal_action_sets(Q), irl_common.optimal_action_sets(Q_shaped))
    P = maxent_irl.transition_matrix(mdp)
    pi, _ = maxent_irl.soft_backward_pass(P, r, T)
    pi_shaped, _ = maxent_irl.soft_backward_pass(P, r_shaped, T)
    assert np.max(np.abs(pi - pi_shaped)) < 1e-10  # the soft-optimal policy too: the likelihood can't tell


def test_two_routes_bc_copies_the_frequencies_irl_makes_both_optimal_and_transfers():
    mdp, blocked = gridworlds.transfer_pairs()["new wall"]
    Q_true = irl_common.optimal_q_time(mdp, -mdp.cost)
    right, down = 1, 2
    # two equally optimal routes (two DP sums of the same costs: equal up to rounding)
    assert Q_true[0, 0, right] == pytest.approx(Q_true[0, 0, down], abs=1e-9)
    pi_star, _ = optimal_policy(mdp)
    expert = pi_star[0].copy()
    expert[0] = [0.0, 0.8, 0.2, 0.0]  # a preference among optimal routes: not part of the task
    rho_E = theory.policy_occupancy(mdp, expert)
    bc = irl_common.tabular_bc(rho_E)
    assert np.allclose(bc[0], [0.0, 0.8, 0.2, 0.0])
    reward, pi, _ = maxent_irl.train(mdp, expert_policy=expert, n_iters=500)
    Q = irl_common.optimal_q_time(mdp, reward)
    # A tie is automatic for ANY reward of these features (the routes have the same feature counts);
    # what IRL adds is that both first moves are OPTIMAL (e.g. a reward for staying away from the
    # goal would tie them too, with neither optimal).
    assert abs(Q[0, 0, right] - Q[0, 0, down]) < 1e-9
    assert irl_common.optimal_action_sets(Q)[0, 0, [right, down]].all()
    assert abs(pi[0, 0, right] - pi[0, 0, down]) < 1e-9
    out = maxent_irl.reward_transfer(blocked, reward, bc)
    assert abs(out["regret_irl"]) < 1e-9 and out["success_irl"] == pytest.approx(1.0)
    assert out["regret_bc"] > 0.3 and out["success_bc"] < 0.25


@pytest.mark.parametrize("name", ["new wall", "shortcut", "new hazard"])
def test_reward_transfer_irl_reoptimised_is_optimal_bc_is_not(name):
    train, new = gridworlds.transfer_pairs()[name]
    pi_star, _ = optimal_policy(train)
    _, _, history = maxent_irl.train(train, expert_policy=pi_star, n_iters=500)
    out = maxent_irl.reward_transfer(new, new.features @ history["theta"][-1],
                                     irl_common.tabular_bc(theory.policy_occupancy(train, pi_star)))
    assert out["regret_irl"] < 0.01 and out["regret_bc"] > 0.3
    assert out["return_optimal"] >= max(out["return_irl"], out["return_bc"]) - 1e-12


def test_inner_loop_counts():
    mdp = gridworld()
    pi_E, _ = soft_optimal_policy(mdp, mdp.features @ mdp.theta_true)
    _, _, history = maxent_irl.train(mdp, expert_policy=pi_E, n_iters=7, tol=1e-12)
    assert history["n_backward"] == list(range(1, 8)) and history["n_forward"] == list(range(1, 8))
    nnz = np.count_nonzero(mdp.P)
    assert history["work"] == [2 * mdp.horizon * nnz * n for n in range(1, 8)]
    assert not history["converged"] and len(history["theta"]) == 7


def test_bad_input():
    mdp = gridworld()
    pi_E, _ = soft_optimal_policy(mdp, mdp.features @ mdp.theta_true)
    demos = irl_common.sample_demonstrations(mdp, pi_E, 3, seed=0)
    states = np.stack([d.obs for d in demos])
    actions = np.stack([d.acts for d in demos])
    with pytest.raises(ValueError, match="features"):
        maxent_irl.train(mdp, expert_policy=pi_E, features=np.ones((3, 2)))
    with pytest.raises(ValueError, match="features"):
        maxent_irl.train(mdp, expert_policy=pi_E, features=np.full((mdp.n_states, 2), np.nan))
    with pytest.raises(ValueError, match="theta_init"):
        maxent_irl.train(mdp, expert_policy=pi_E, theta_init=[np.inf, 0.0])
    with pytest.raises(ValueError, match="states"):
        maxent_irl.train(mdp, (states + 100, actions))
    with pytest.raises(ValueError, match="actions"):
        maxent_irl.train(mdp, (states, actions + 4))
    with pytest.raises(ValueError, match="demonstrations"):
        maxent_irl.train(mdp, (states, actions[:, :-1]))  # T - 1 actions
    with pytest.raises(ValueError, match="horizon"):
        maxent_irl.train(mdp, expert_policy=pi_E, horizon=0)
    with pytest.raises(ValueError, match="lr"):
        maxent_irl.train(mdp, expert_policy=pi_E, lr=0.0)
    with pytest.raises(ValueError, match="exactly one"):
        maxent_irl.train(mdp, demos, expert_policy=pi_E)
    with pytest.raises(ValueError, match="exactly one"):
        maxent_irl.train(mdp)
    with pytest.raises(ValueError, match="reward"):
        maxent_irl.reward_transfer(mdp, np.full(mdp.n_states, np.nan), pi_E)
    with pytest.raises(TypeError):
        maxent_irl.train("gridworld", expert_policy=pi_E)
    # the remaining wrong inputs: each a ValueError naming the argument
    P = maxent_irl.transition_matrix(mdp)
    for bad_reward in [np.full(mdp.n_states, np.nan), np.full(mdp.n_states, np.inf), np.zeros(3)]:
        with pytest.raises(ValueError, match="reward"):
            maxent_irl.soft_backward_pass(P, bad_reward, mdp.horizon)
    with pytest.raises(ValueError, match="horizon"):
        maxent_irl.soft_backward_pass(P, np.zeros(mdp.n_states), 0)
    with pytest.raises(ValueError, match="features"):
        maxent_irl.gradient(mdp, [0.0, 0.0], expert_policy=pi_E, features=np.ones((mdp.n_states, 2, 2)))
    with pytest.raises(ValueError, match="theta"):
        maxent_irl.gradient(mdp, [0.0, 0.0, 0.0], expert_policy=pi_E)  # k = 2 features, 3 weights
    with pytest.raises(ValueError, match="horizon"):
        maxent_irl.log_likelihood(mdp, [0.0, 0.0], expert_policy=pi_E, horizon=-1)
    with pytest.raises(ValueError, match="states"):
        maxent_irl.train(mdp, (states + 0.5, actions))  # not integers
    short = Trajectory(obs=demos[0].obs[:-1], acts=demos[0].acts[:-1], rews=demos[0].rews[:-1])
    with pytest.raises(ValueError, match="demonstrations"):
        maxent_irl.train(mdp, [demos[0], short])
    with pytest.raises(ValueError, match="demonstrations"):
        maxent_irl.train(mdp, [])
    with pytest.raises(ValueError, match="n_iters"):
        maxent_irl.train(mdp, expert_policy=pi_E, n_iters=0)
    with pytest.raises(ValueError, match="l2"):
        maxent_irl.train(mdp, expert_policy=pi_E, l2=-1.0)
    with pytest.raises(ValueError, match="form"):
        maxent_irl.log_likelihood(mdp, [0.0, 0.0], expert_policy=pi_E, form="primal")
    with pytest.raises(ValueError, match="bc_policy"):
        maxent_irl.reward_transfer(mdp, np.zeros(mdp.n_states), np.zeros((mdp.n_states, 4)))
    with pytest.raises(ValueError, match="potential"):
        irl_common.shaped_reward(mdp, -mdp.cost, np.zeros(3))
    with pytest.raises(ValueError, match="potential"):
        irl_common.shaped_reward(mdp, -mdp.cost, np.full(mdp.n_states, np.nan))
    with pytest.raises(ValueError, match="n_demos"):
        irl_common.sample_demonstrations(mdp, pi_E, 0)
    with pytest.raises(ValueError, match="rho_expert"):
        irl_common.tabular_bc(-theory.policy_occupancy(mdp, pi_E))


def test_gridworld_variants():
    default, sized = gridworld(), gridworlds.sized_gridworld(5, horizon=25)
    assert np.array_equal(default.P, sized.P) and np.array_equal(default.cost, sized.cost)
    assert np.array_equal(default.features, sized.features)
    for name, (train, new) in gridworlds.transfer_pairs().items():
        assert train.n_states == new.n_states and train.features.shape == new.features.shape, name
    # the changed maps really change the dynamics (or, for the hazard, the features)
    pairs = gridworlds.transfer_pairs()
    assert not np.array_equal(*(m.P for m in pairs["new wall"]))
    assert not np.array_equal(*(m.features for m in pairs["new hazard"]))
    with pytest.raises(ValueError, match="size"):
        gridworlds.sized_gridworld(3)


def test_sized_gridworlds_make_one_inner_solve_cost_S_to_the_1_5():
    # One inner solve touches 2 T nnz(P) entries (test_inner_loop_counts); on sized_gridworld(n) the
    # horizon is 3n ~ sqrt(S) and a row of P has at most 5 non-zeros, so a solve costs ~ S^1.5.
    S_list, per_solve = [], []
    for n in (5, 8, 12, 16):
        mdp = gridworlds.sized_gridworld(n)
        assert mdp.n_states == n * n and mdp.horizon == 3 * n
        assert np.count_nonzero(mdp.P, axis=2).max() <= 5
        S_list.append(mdp.n_states)
        per_solve.append(2 * mdp.horizon * np.count_nonzero(mdp.P))
    assert 1.3 < theory.fit_exponent(S_list, per_solve) < 1.7


def test_sampled_demonstrations_follow_the_policy():
    mdp = gridworld()
    pi_E, _ = soft_optimal_policy(mdp, 3 * mdp.features @ mdp.theta_true)
    demos = irl_common.sample_demonstrations(mdp, pi_E, 4000, seed=0)
    assert len(demos) == 4000 and len(demos[0]) == mdp.horizon
    empirical, exact = irl_common.demo_occupancy(mdp, demos), theory.policy_occupancy(mdp, pi_E)
    assert np.max(np.abs(empirical - exact)) < 0.03  # ~ 4 standard errors of a frequency at N = 4000
    again = irl_common.sample_demonstrations(mdp, pi_E, 4000, seed=0)  # same seed, same demonstrations
    assert all(np.array_equal(a.obs, b.obs) and np.array_equal(a.acts, b.acts) for a, b in zip(again, demos))
