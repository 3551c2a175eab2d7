"""AIRL (Fu, Luo & Levine 2018), exactly on gridworlds: the identities of their Theorem C.1 where its
assumptions hold (deterministic dynamics, a soft-optimal expert for a state-only reward, gamma < 1),
their failure where they do not, and the reward's transfer to changed dynamics."""

import numpy as np
import pytest

from ilcourse.algos import airl, gail, tabular_gail
from ilcourse.algos.maxent_irl import reward_transfer
from ilcourse.envs.gridworlds import transfer_pairs

GAMMA, BETA = 0.9, 10.0  # discount; expert rationality (the expert is soft-optimal for BETA * r)


def _expert(mdp):
    r = BETA * -mdp.cost[:, 0]  # the state-only true reward (cost is the same for every action)
    pi_e, Q, V = airl.soft_value_iteration(mdp, r, gamma=GAMMA)
    rho = airl.discounted_occupancy(mdp, pi_e, gamma=GAMMA)
    return r, pi_e, Q, V, rho


@pytest.fixture(scope="module")
def new_wall_airl():
    mdp, _ = transfer_pairs()["new wall"]
    r, pi_e, *_ = _expert(mdp)
    return airl.train(mdp, pi_e, gamma=GAMMA)


def test_soft_value_iteration_is_the_soft_bellman_fixed_point():
    mdp, _ = transfer_pairs()["new wall"]
    r, pi_e, Q, V, rho = _expert(mdp)
    assert np.allclose(Q, r[:, None] + GAMMA * mdp.P @ V, atol=1e-10)
    assert np.allclose(V, np.log(np.exp(Q).sum(1)), atol=1e-10)
    assert np.allclose(pi_e.sum(1), 1.0) and abs(rho.sum() - 1.0) < 1e-9


def test_at_the_optimum_f_is_the_soft_advantage_and_g_the_true_reward_up_to_a_constant():
    # Discriminator fitted with pi = pi_E on a deterministic map: D = 1/2, i.e. f = log pi_E.
    mdp, _ = transfer_pairs()["new wall"]
    r, pi_e, Q, V, rho = _expert(mdp)
    g, h, _ = airl.fit_airl_discriminator(rho, rho, pi_e, gamma=GAMMA, n_steps=500)
    seen = rho > 0
    f = np.broadcast_to(airl.airl_f(g, h, GAMMA), rho.shape)
    advantage = np.broadcast_to((Q - V[:, None])[:, :, None], rho.shape)
    assert np.max(np.abs(f - advantage)[seen]) < 1e-6
    reachable = rho.sum((1, 2)) > 0
    assert np.ptp((g - r)[reachable]) < 1e-5  # g = r + const on every state the expert reaches
    assert np.ptp((h - V)[reachable]) < 1e-5  # and h = V* + const (the shaping term)


def test_the_identity_needs_deterministic_dynamics():
    # The default map slips (0.1): log pi_E is not of the form g(s) + gamma h(s') - h(s), and the
    # best fit's g is far from r + const.
    mdp, _ = transfer_pairs()["more slip"]
    r, pi_e, _, _, rho = _expert(mdp)
    g, _, _ = airl.fit_airl_discriminator(rho, rho, pi_e, gamma=GAMMA, n_steps=500)
    assert np.ptp((g - r)[rho.sum((1, 2)) > 0]) > 1.0


def test_the_game_matches_the_expert_and_recovers_the_reward(new_wall_airl):
    mdp, _ = transfer_pairs()["new wall"]
    r, pi_e, _, _, rho = _expert(mdp)
    g, pi, history = new_wall_airl
    assert history["tv"][-1] < 1e-4 and history["tv"][-1] < history["tv"][0] / 1000
    assert np.ptp((g - r)[rho.sum((1, 2)) > 0]) < 1e-3


def test_transfer_new_wall_airl_g_reoptimised_is_optimal_gail_d_is_not(new_wall_airl):
    mdp, mdp_new = transfer_pairs()["new wall"]
    _, pi_e, *_ = _expert(mdp)
    g, _, _ = new_wall_airl
    out = reward_transfer(mdp_new, g, pi_e)
    assert out["success_optimal"] > 0.999 and out["success_irl"] > 0.999
    assert abs(out["return_irl"] - out["return_optimal"]) < 1e-9
    # GAIL: D is ~1/2 on every visited pair at its equilibrium, so as a reward it carries nothing.
    rho_e = tabular_gail.occupancy(mdp, pi_e)
    pi_gail, hist = tabular_gail.train(mdp, rho_e)
    assert hist["js"][-1] < 1e-6
    rho_gail = tabular_gail.occupancy(mdp, pi_gail)
    D = np.clip(tabular_gail.optimal_discriminator(rho_e, rho_gail), 1e-8, 1 - 1e-8)
    out_gail = reward_transfer(mdp_new, gail.reward_from_d(D, "-log(1-D)"), pi_gail)
    assert out_gail["success_irl"] < 0.05
    assert out_gail["return_irl"] < out["return_irl"] - 0.3


def test_shortcut_fails_because_the_opened_cell_was_never_visited():
    # The shortcut opens a former wall cell: the expert never visited it, so g there keeps its
    # initial 0, above every reachable g (all < 0): the re-optimised policy parks in the new cell.
    mdp, mdp_new = transfer_pairs()["shortcut"]
    r, pi_e, _, _, rho = _expert(mdp)
    g, _, _ = airl.train(mdp, pi_e, gamma=GAMMA)
    unseen = rho.sum((1, 2)) == 0
    stays = np.einsum("sas->s", mdp_new.P)  # sum_a P(s | s, a): n_actions for a wall (or the goal)
    opened = unseen & (stays < mdp_new.n_actions)  # never visited, and a free cell now
    assert opened.any() and np.all(g[opened] == 0.0) and g[~unseen].max() < 0.0
    assert reward_transfer(mdp_new, g, pi_e)["success_irl"] < 0.05
    g_pessimistic = g.copy()
    g_pessimistic[unseen] = g[~unseen].min()  # the mechanism: an unseen cell no longer looks best
    assert reward_transfer(mdp_new, g_pessimistic, pi_e)["success_irl"] > 0.99


def test_bad_input():
    mdp, _ = transfer_pairs()["new wall"]
    pi = np.full((mdp.n_states, mdp.n_actions), 0.25)
    with pytest.raises(ValueError, match="gamma"):
        airl.soft_value_iteration(mdp, np.zeros(mdp.n_states), gamma=1.0)
    with pytest.raises(ValueError, match="reward"):
        airl.soft_value_iteration(mdp, np.zeros(3))
    with pytest.raises(ValueError, match="pi"):
        airl.discounted_occupancy(mdp, pi[:3])
    with pytest.raises(ValueError, match="pi_expert"):
        airl.train(mdp, pi[:, :2])
    rho = airl.discounted_occupancy(mdp, pi)
    with pytest.raises(ValueError, match="rho_expert"):
        airl.fit_airl_discriminator(rho, rho[:, :, :3], pi)
