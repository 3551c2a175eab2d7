"""The tabular MDPs: Gymnasium behaviour, the exact models of each task, the expert, the learner."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ilcourse import theory as th
from ilcourse.envs.dp import optimal_expert, optimal_policy, optimal_q
from ilcourse.envs.tabular import (
    ACTIONS,
    CLIMB,
    FORWARD,
    TabularMDP,
    TabularPolicy,
    cliff_chain,
    gridworld,
    self_correcting_chain,
)
from ilcourse.experts import expert_for
from ilcourse.theory import imitate_with_error


def tiny_mdp(horizon=6):
    P = np.array([[[0.5, 0.5, 0.0], [0.0, 0.2, 0.8]],
                  [[1.0, 0.0, 0.0], [0.3, 0.3, 0.4]],
                  [[0.0, 0.0, 1.0], [0.6, 0.0, 0.4]]])
    cost = np.array([[0.0, 0.5], [1.0, 0.25], [0.1, 0.9]])
    return TabularMDP(P, cost, [0.2, 0.3, 0.5], horizon, success=np.array([False, False, True]))


MAKERS = {
    "tiny": tiny_mdp,
    "cliff": cliff_chain,
    "cliff_recoverable": lambda: cliff_chain(recoverable=True),
    "self_correcting": self_correcting_chain,
    "gridworld": gridworld,
}


@pytest.mark.parametrize("name", list(MAKERS))
def test_check_env(name):
    check_env(MAKERS[name](), skip_render_check=True)


def run(mdp, seed, actions):
    obs, _ = mdp.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, *_ = mdp.step(a)
        out.append(obs)
    return out


def test_reset_seed_reproducibility():
    mdp, actions = tiny_mdp(horizon=20), [0, 1] * 10
    assert run(mdp, 0, actions) == run(mdp, 0, actions)
    assert run(mdp, 0, actions) != run(mdp, 1, actions)


def test_step_returns_minus_cost_truncates_at_horizon_and_reports_success():
    mdp = tiny_mdp(horizon=4)
    s, info = mdp.reset(seed=3)
    assert info == {"is_success": bool(mdp.success[s])}
    for t in range(4):
        c = mdp.cost[s, 1]
        s, r, terminated, truncated, info = mdp.step(1)
        assert r == -c and terminated is False and truncated is (t == 3)
        assert info["is_success"] is bool(s == 2)
    with pytest.raises(RuntimeError, match="call reset"):
        mdp.step(0)


def test_sampled_returns_match_exact_cost():
    mdp = self_correcting_chain(horizon=30, n_actions=3)
    pi = imitate_with_error(mdp, optimal_expert(mdp), 0.1, [0])
    J = th.expected_cost(mdp, pi)
    rng, costs = np.random.default_rng(0), []
    for episode in range(400):
        s, _ = mdp.reset(seed=episode)
        total, truncated = 0.0, False
        while not truncated:
            s, r, _, truncated, _ = mdp.step(int(rng.choice(3, p=pi[s])))
            total -= r
        costs.append(total)
    # 400 episodes: the standard error is about 0.2; allow 4 of them.
    assert abs(np.mean(costs) - J) < 4 * np.std(costs) / np.sqrt(400)


def test_step_rejects_bad_actions():
    mdp = tiny_mdp()
    mdp.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be in \[0, 2\), got 2"):
        mdp.step(2)
    with pytest.raises(TypeError, match=r"action must be an int in \[0, 2\), got float"):
        mdp.step(1.0)
    with pytest.raises(TypeError, match=r"action must be an int"):
        mdp.step(np.array([1]))
    mdp.step(np.int64(1))  # numpy integers, e.g. from action_space.sample(), are fine


def test_model_validation_errors():
    P, cost, mu0 = tiny_mdp().P, tiny_mdp().cost, [0.2, 0.3, 0.5]
    with pytest.raises(ValueError, match=r"P must have shape \(S, A, S\), got shape \(3, 2\)"):
        TabularMDP(P[:, :, 0], cost, mu0, 5)
    bad = P.copy()
    bad[1, 0] = [0.5, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"P\[1, 0, :\].sum\(\) = 0.5"):
        TabularMDP(bad, cost, mu0, 5)
    bad[1, 0] = [1.5, -0.5, 0.0]
    with pytest.raises(ValueError, match="P must be non-negative"):
        TabularMDP(bad, cost, mu0, 5)
    with pytest.raises(ValueError, match=r"cost must have shape \(3, 2\), got shape \(3,\)"):
        TabularMDP(P, cost[:, 0], mu0, 5)
    with pytest.raises(ValueError, match=r"cost must be in \[0, 1\], got min 0 and max 2"):
        TabularMDP(P, 2 * cost, mu0, 5)
    with pytest.raises(ValueError, match="mu0 must be a distribution .* sum 0.9"):
        TabularMDP(P, cost, [0.2, 0.2, 0.5], 5)
    with pytest.raises(TypeError, match=r"horizon must be an int >= 1, got float \(5.0\)"):
        TabularMDP(P, cost, mu0, 5.0)
    with pytest.raises(ValueError, match="horizon must be an int >= 1, got 0"):
        TabularMDP(P, cost, mu0, 0)
    with pytest.raises(ValueError, match=r"success must be a bool array of shape \(3,\)"):
        TabularMDP(P, cost, mu0, 5, success=[1, 0, 0])
    with pytest.raises(ValueError, match=r"features must have shape \(3, k\), got shape \(2, 2\)"):
        TabularMDP(P, cost, mu0, 5, features=np.eye(2))
    with pytest.raises(ValueError, match=r"theta_true must have shape \(3,\)"):
        TabularMDP(P, cost, mu0, 5, theta_true=[1.0])
    with pytest.raises(ValueError, match="state_names must have 3 entries, got 2"):
        TabularMDP(P, cost, mu0, 5, state_names=["a", "b"])


def test_cliff_chain_model():
    mdp = cliff_chain(horizon=10, n_actions=3)
    assert mdp.state_names == ("track", "fallen")
    np.testing.assert_array_equal(mdp.P[0], [[1, 0], [0, 1], [0, 1]])  # FORWARD stays
    np.testing.assert_array_equal(mdp.P[1], [[0, 1]] * 3)  # fallen is forever
    np.testing.assert_array_equal(mdp.cost, [[0, 0, 0], [1, 1, 1]])
    expert = optimal_expert(mdp)
    assert expert(0) == FORWARD and th.expected_cost(mdp, expert) == 0.0
    pi_star, _ = optimal_policy(mdp)
    assert np.all(pi_star == pi_star[0])  # stationary: the expert is exactly optimal


def test_recoverable_cliff_chain_model():
    mdp = cliff_chain(horizon=20, recoverable=True, depth=3)
    assert mdp.state_names == ("track", "ditch-1", "ditch-2", "ditch-3")
    np.testing.assert_array_equal(mdp.P[0, 1], [0, 0, 0, 1])  # a fall lands at the bottom
    np.testing.assert_array_equal(mdp.P[2, CLIMB], [0, 1, 0, 0])  # climb one level up
    np.testing.assert_array_equal(mdp.P[1, CLIMB], [1, 0, 0, 0])  # back on the track
    np.testing.assert_array_equal(mdp.P[1, FORWARD], [0, 0, 0, 1])  # slide back down
    expert = optimal_expert(mdp)
    np.testing.assert_array_equal(expert.actions, [FORWARD, CLIMB, CLIMB, CLIMB])
    # From the bottom the expert climbs out in `depth` steps, paying 1 per ditch step.
    assert optimal_q(mdp)[1][0, 3] == 3.0
    with pytest.raises(ValueError, match="depth must be < horizon .* depth=20 and horizon=20"):
        cliff_chain(horizon=20, recoverable=True, depth=20)


def test_self_correcting_chain_model():
    mdp = self_correcting_chain(p_return=0.3)
    np.testing.assert_allclose(mdp.P[1], [[0.3, 0.7], [0.3, 0.7]])  # whatever you do
    np.testing.assert_array_equal(mdp.P[0], [[1, 0], [0, 1]])
    with pytest.raises(ValueError, match=r"p_return must be > 0"):
        self_correcting_chain(p_return=0.0)
    with pytest.raises(ValueError, match=r"p_return must be a number in \[0, 1\], got 1.5"):
        self_correcting_chain(p_return=1.5)
    with pytest.raises(ValueError, match="n_actions must be an int >= 2, got 1"):
        self_correcting_chain(n_actions=1)


def test_gridworld_model():
    mdp = gridworld(slip=0.0)
    assert mdp.n_states == 25 and mdp.n_actions == len(ACTIONS) == 4
    s = lambda r, c: 5 * r + c  # noqa: E731
    assert mdp.P[s(0, 0), 0, s(0, 0)] == 1.0  # up from the top row: bumps, stays
    assert mdp.P[s(0, 0), 1, s(0, 1)] == 1.0  # right
    assert mdp.P[s(1, 0), 2, s(1, 0)] == 1.0  # down into the wall at (2, 0): stays
    assert np.all(mdp.P[s(4, 0), :, s(4, 0)] == 1.0)  # the goal is absorbing
    slippery = gridworld(slip=0.4)
    np.testing.assert_allclose(slippery.P[s(3, 2), 1, [s(2, 2), s(3, 3), s(4, 2), s(3, 1)]],
                               [0.1, 0.7, 0.1, 0.1])
    # Reward linear in features, cost = -reward: 0 at the goal, 0.1 free, 1 on the hazard.
    np.testing.assert_allclose(mdp.cost, -(mdp.features @ mdp.theta_true)[:, None] * np.ones(4))
    assert mdp.cost[s(4, 0), 0] == 0.0 and mdp.cost[s(2, 2), 0] == 1.0
    assert mdp.cost[s(0, 0), 0] == pytest.approx(0.1)
    assert mdp.success[s(4, 0)] and mdp.success.sum() == 1


def test_gridworld_expert_goes_round_the_hazard_and_reroutes_when_walls_change():
    mdp = gridworld()
    d = th.state_distributions(mdp, optimal_expert(mdp))
    assert d[-1, 20] > 0.99  # at the goal (4, 0) by the end
    assert d[:, 12].sum() < 0.02  # hardly ever on the hazard (2, 2): it takes the long way
    assert d[:, 14].sum() > 0.9  # through the gap at (2, 4)
    # Same task, new dynamics: close the gap and the expert must cross the hazard.
    closed = gridworld(walls=((2, 0), (2, 1), (2, 3), (2, 4)))
    np.testing.assert_array_equal(closed.features, mdp.features)
    np.testing.assert_array_equal(closed.cost, mdp.cost)
    assert not np.array_equal(closed.P, mdp.P)
    assert th.state_distributions(closed, optimal_expert(closed))[:, 12].sum() > 0.9
    # Walls are never visited, and the stationary expert is optimal to 1e-6.
    assert np.all(d[:, [10, 11, 13]] == 0)
    assert th.expected_cost(mdp, optimal_expert(mdp)) == pytest.approx(
        mdp.mu0 @ optimal_q(mdp)[1][0], abs=1e-6)


def test_with_dynamics_copies_everything_but_P():
    mdp = gridworld()
    other = mdp.with_dynamics(gridworld(slip=0.3).P)
    np.testing.assert_array_equal(other.P, gridworld(slip=0.3).P)
    for field in ("cost", "mu0", "features", "theta_true", "success"):
        np.testing.assert_array_equal(getattr(other, field), getattr(mdp, field))
    assert other.horizon == mdp.horizon and other.state_names == mdp.state_names


def test_gridworld_errors():
    with pytest.raises(ValueError, match=r"walls must be a \(row, col\) inside the 5x5 grid, "
                       r"got \(5, 0\)"):
        gridworld(walls=[(5, 0)])
    with pytest.raises(ValueError, match="start and goal must be two different free cells"):
        gridworld(start=(2, 0))
    with pytest.raises(ValueError, match=r"slip must be a number in \[0, 1\], got 2"):
        gridworld(slip=2)
    with pytest.raises(TypeError, match="size must be an int >= 2, got float"):
        gridworld(size=5.0)


def test_expert_callable_and_dispatch():
    mdp = cliff_chain(recoverable=True, depth=4)
    expert = optimal_expert(mdp)
    assert isinstance(expert, TabularPolicy)
    assert [expert(s) for s in range(5)] == [0, 1, 1, 1, 1]
    assert expert(np.int64(2)) == 1
    np.testing.assert_array_equal(expert.probs, np.eye(2)[[0, 1, 1, 1, 1]])
    np.testing.assert_array_equal(expert_for(mdp).actions, expert.actions)
    with pytest.raises(ValueError, match=r"obs must be in \[0, 5\), got 5"):
        expert(5)
    with pytest.raises(TypeError, match=r"obs must be an int state index .*got float \(1.0\)"):
        expert(1.0)


def test_imitate_with_error_is_the_idealised_learner():
    mdp = cliff_chain(n_actions=3)  # states: track, fallen
    expert = optimal_expert(mdp)
    pi = imitate_with_error(mdp, expert, 0.1, known_states=[0])
    np.testing.assert_allclose(pi, [[0.9, 0.05, 0.05], [1 / 3, 1 / 3, 1 / 3]])
    assert th.per_step_error(mdp, pi, expert) == pytest.approx(0.1)
    np.testing.assert_allclose(imitate_with_error(mdp, expert.probs, 0.0, [], default=2),
                               [[0, 0, 1], [0, 0, 1]])
    np.testing.assert_allclose(
        imitate_with_error(mdp, expert, 0.1, np.array([False, True]), default=[0.5, 0.5, 0]),
        [[0.5, 0.5, 0], [0.9, 0.05, 0.05]])


def test_imitate_with_error_errors():
    mdp = cliff_chain()
    expert = optimal_expert(mdp)
    with pytest.raises(ValueError, match=r"epsilon must be a number in \[0, 1\], got 1.5"):
        imitate_with_error(mdp, expert, 1.5, [0])
    with pytest.raises(ValueError, match=r"pi_expert must be a deterministic \(one-hot\) table "
                       r"of shape \(2, 2\)"):
        imitate_with_error(mdp, np.full((2, 2), 0.5), 0.1, [0])
    with pytest.raises(ValueError, match=r"known_states must be state indices in \[0, 2\)"):
        imitate_with_error(mdp, expert, 0.1, [2])
    with pytest.raises(ValueError, match=r"known_states as a mask must have shape \(2,\)"):
        imitate_with_error(mdp, expert, 0.1, np.array([True]))
    with pytest.raises(ValueError, match=r"default must be an action in \[0, 2\), got 3"):
        imitate_with_error(mdp, expert, 0.1, [0], default=3)
    with pytest.raises(ValueError, match="default must be 'uniform', an action index or a "):
        imitate_with_error(mdp, expert, 0.1, [0], default="greedy")
