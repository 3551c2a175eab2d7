"""GAIL: the theory exactly on a tabular MDP (D*, 2 JS - log 4, tabular GAIL drives JS to 0), the
label convention, the reward forms' signs, bad input, and the continuous algorithm's plumbing."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from line_env import Line, line_expert
from scipy.spatial.distance import jensenshannon

from ilcourse import theory
from ilcourse.algos import gail, tabular_gail
from ilcourse.data import Transitions, rollout
from ilcourse.envs.dp import optimal_expert
from ilcourse.envs.steer import SteerEnv, SteerExpert
from ilcourse.envs.tabular import gridworld


@pytest.fixture(scope="module")
def occupancies():
    mdp = gridworld()
    rho_expert = tabular_gail.occupancy(mdp, optimal_expert(mdp).probs)
    pi = np.random.default_rng(0).dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)  # full support
    return mdp, rho_expert, tabular_gail.occupancy(mdp, pi)


def test_occupancies_are_distributions(occupancies):
    mdp, rho_expert, rho_policy = occupancies
    assert abs(rho_expert.sum() - 1) < 1e-12 and abs(rho_policy.sum() - 1) < 1e-12
    # (1/T) sum_t d^t(s) pi(a | s), from the state distributions alone
    pi = optimal_expert(mdp).probs
    d = theory.state_distributions(mdp, pi)
    np.testing.assert_allclose(rho_expert, d.mean(axis=0)[:, None] * pi, atol=1e-14)


def test_discriminator_trained_on_exact_occupancies_reaches_d_star(occupancies):
    _, rho_expert, rho_policy = occupancies
    D, curve = tabular_gail.fit_tabular_discriminator(rho_expert, rho_policy)
    with np.errstate(invalid="ignore"):  # 0 / 0 where neither visits: excluded below
        D_star = rho_expert / (rho_expert + rho_policy)  # written out here, independently
    seen = (rho_expert + rho_policy) > 0
    assert np.max(np.abs(D - D_star)[seen]) <= 1e-3
    # Its objective is 2 JS - log 4, JS computed independently (scipy returns sqrt(JS)).
    js = jensenshannon(rho_expert.ravel(), rho_policy.ravel()) ** 2
    assert abs(tabular_gail.gail_objective(D, rho_expert, rho_policy) - (2 * js - np.log(4))) <= 1e-6
    D_star = tabular_gail.optimal_discriminator(rho_expert, rho_policy)
    assert abs(tabular_gail.gail_objective(D_star, rho_expert, rho_policy) - (2 * js - np.log(4))) <= 1e-12
    assert abs(tabular_gail.js_divergence(rho_expert, rho_policy) - js) <= 1e-12
    assert curve[-1] < curve[0]


def test_tabular_gail_drives_js_to_zero_and_matches_the_occupancy(occupancies):
    mdp, rho_expert, _ = occupancies
    pi, history = tabular_gail.train(mdp, rho_expert, n_iterations=300)
    js = np.array(history["js"])
    assert js[0] > 0.3 and js[-1] < 2e-3
    assert np.all(np.diff(js[10:]) < 1e-9)  # monotone after the first Adam steps
    tv = 0.5 * np.abs(tabular_gail.occupancy(mdp, pi) - rho_expert).sum()
    assert tv < 0.01
    assert history["success"][-1] > 0.99


def test_label_convention_expert_is_one():
    # A discriminator that says "expert" (large logit) on expert pairs and "policy" on policy pairs
    # has a small loss; the swapped one a large loss.
    big = torch.full((10,), 8.0)
    assert gail.discriminator_loss(big, -big) < 1e-3
    assert gail.discriminator_loss(-big, big) > 15


def test_reward_forms_signs_and_values():
    z = np.linspace(-5, 5, 11)
    D = 1 / (1 + np.exp(-z))
    np.testing.assert_allclose(gail.reward_from_logits(z, "-log(1-D)"), -np.log(1 - D), atol=1e-10)
    np.testing.assert_allclose(gail.reward_from_logits(z, "log(D)"), np.log(D), atol=1e-10)
    np.testing.assert_allclose(gail.reward_from_logits(z, "log(D)-log(1-D)"), z, atol=1e-10)
    assert np.all(gail.reward_from_logits(z, "-log(1-D)") > 0)  # survival bonus
    assert np.all(gail.reward_from_logits(z, "log(D)") < 0)     # ending bonus
    np.testing.assert_allclose(gail.reward_from_d(D, "log(D)"), np.log(D), atol=1e-10)


def test_bad_input():
    with pytest.raises(ValueError, match="reward_form"):
        gail.reward_from_logits(np.zeros(3), "log(1-D)")
    with pytest.raises(ValueError, match="D must"):
        gail.reward_from_d(np.array([0.5, 1.0]))
    with pytest.raises(ValueError, match="rho_expert and rho_policy"):
        tabular_gail.optimal_discriminator(np.ones(4) / 4, np.ones(5) / 5)
    with pytest.raises(ValueError, match="rho_policy"):
        tabular_gail.optimal_discriminator(np.ones(4) / 4, np.ones(4))
    data = Transitions(np.zeros((5, SteerEnv.OBS_DIM)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="expert pairs must match"):
        gail.train(SteerEnv, data, total_steps=64)
    with pytest.raises(ValueError, match="reward_form"):
        gail.train(SteerEnv, data, reward_form="D")
    with pytest.raises(ValueError, match="gamma"):
        ok = Transitions(np.zeros((5, SteerEnv.OBS_DIM)), np.zeros((5, 2)))
        gail.train(lambda: SteerEnv(absorbing_goal=True), ok, total_steps=64, heldout_fraction=0.0,
                   ppo_kwargs={"gamma": 2.0})
    with pytest.raises(TypeError, match="Trajectory"):
        gail.train(SteerEnv, [np.zeros(3)])


def _absorbing_demos(n):
    env = SteerEnv(absorbing_goal=True)
    return rollout(env, SteerExpert(env), n, seed=0)


TINY = {"total_steps": 128, "disc_hidden": (8,), "ppo_kwargs": {"n_envs": 2, "n_steps": 32, "hidden": (8,)}}


def test_gail_refuses_an_env_that_terminates_before_its_horizon():
    demos = _absorbing_demos(2)
    assert SteerEnv().terminates_early and not SteerEnv(absorbing_goal=True).terminates_early
    assert gail.terminates_early(gym.wrappers.TimeLimit(SteerEnv(), 20)) is True  # read through wrappers
    # Declared: SteerEnv ends an episode on success unless absorbing_goal=True. The error names the fix.
    for env in (SteerEnv, lambda: gym.wrappers.TimeLimit(SteerEnv(), 30)):
        with pytest.raises(ValueError, match=r"absorbing_goal=True.*accept_termination_bias=True"):
            gail.train(env, demos, **TINY)
    # Demonstrations that end in a terminal state were recorded where episodes terminate.
    terminating = SteerEnv()
    ended = rollout(terminating, SteerExpert(terminating), 2, seed=0)
    assert all(t.terminal for t in ended)
    with pytest.raises(ValueError, match="terminal states"):
        gail.train(lambda: SteerEnv(absorbing_goal=True), ended, **TINY)
    # Undeclared: an env that says nothing is refused at its first rollout with a termination.
    assert gail.terminates_early(EndsEarly()) is None
    line = rollout(Line(), line_expert, 2, seed=0)
    with pytest.raises(ValueError, match="terminated before the horizon"):
        gail.train(EndsEarly, line, **TINY)


def test_gail_trains_on_a_terminating_env_when_the_bias_is_accepted():
    line = rollout(Line(), line_expert, 2, seed=0)
    _, history = gail.train(EndsEarly, line, accept_termination_bias=True, **TINY)
    assert len(history["disc_loss"]) == len(history["env_steps"]) == 2
    _, history = gail.train(SteerEnv, _absorbing_demos(2), accept_termination_bias=True, **TINY)
    assert np.all(np.isfinite(history["disc_loss"]))


class EndsEarly(Line):
    """Line, but every episode terminates after 3 steps, and the env declares nothing about it."""

    def step(self, action):
        obs, reward, _, _, info = super().step(action)
        return obs, reward, self.t >= 3, False, info


def test_held_out_demonstrations_are_whole_demonstrations():
    train_idx, held_idx = gail.split_demonstrations(5, 0.2, seed=0)
    assert len(held_idx) == 1 and sorted([*train_idx, *held_idx]) == list(range(5))
    assert len(gail.split_demonstrations(1, 0.2)[1]) == 0           # one demonstration: none held out
    assert len(gail.split_demonstrations(4, 0.9)[0]) == 1           # at least one left to train on
    assert len(gail.split_demonstrations(10, 0.0)[1]) == 0
    with pytest.raises(ValueError, match="heldout_fraction"):
        gail.split_demonstrations(4, 1.0)
    # Pairs cannot be split by demonstration once flattened: Transitions needs heldout_fraction=0.
    demos = _absorbing_demos(3)
    with pytest.raises(ValueError, match="list of Trajectory"):
        gail.train(lambda: SteerEnv(absorbing_goal=True), Transitions.from_trajectories(demos), **TINY)
    _, history = gail.train(lambda: SteerEnv(absorbing_goal=True), demos, heldout_fraction=0.34, **TINY)
    assert len(history["heldout_demos"]) == 1
    _, history = gail.train(lambda: SteerEnv(absorbing_goal=True), Transitions.from_trajectories(demos),
                            heldout_fraction=0.0, **TINY)
    assert history["heldout_demos"] == [] and np.all(np.isnan(history["heldout_expert_accuracy"]))


def test_gail_logs_the_discriminator_and_ignores_actions_in_absorbing_states():
    data = _absorbing_demos(3)
    policy, history = gail.train(lambda: SteerEnv(absorbing_goal=True), data, total_steps=1024,
                                 ppo_kwargs={"n_envs": 4, "n_steps": 64}, grad_penalty=1.0)
    assert len(history["heldout_demos"]) == 1  # of the 3 demonstrations, one held out
    for key in ("disc_loss", "d_expert", "d_policy", "heldout_expert_accuracy", "policy_accuracy"):
        assert len(history[key]) == len(history["env_steps"]) == 4
        assert np.all(np.isfinite(history[key]))
    disc = policy.discriminator
    assert disc.absorbing_index == SteerEnv.OBS_LAYOUT["absorbing"].start
    obs = torch.zeros(2, SteerEnv.OBS_DIM)
    obs[:, disc.absorbing_index] = 1.0
    acts = torch.tensor([[1.0, -1.0], [-1.0, 0.3]])
    with torch.no_grad():
        x = disc.inputs(obs, acts)
        out = disc(obs, acts)
        live = disc(torch.zeros(2, SteerEnv.OBS_DIM), acts)
    # The action is removed from D's input (bit for bit: both rows are the same vector) ...
    assert torch.equal(x[0], x[1]) and torch.all(x[:, -acts.shape[1]:] == 0)
    # ... so D's outputs agree; to a tolerance, since the rows of one matrix product may take
    # different vectorised paths on different CPUs. Outside the absorbing state they differ.
    torch.testing.assert_close(out[0], out[1], rtol=1e-5, atol=1e-6)
    assert abs(float(live[0] - live[1])) > 1e-3


def test_final_success_is_the_state_after_the_last_action():
    mdp = gridworld()
    pi = optimal_expert(mdp).probs
    d_last = theory.state_distributions(mdp, pi)[-1]
    s_T = sum(d_last[s] * pi[s, a] * mdp.P[s, a] for s in range(mdp.n_states) for a in range(mdp.n_actions))
    assert abs(tabular_gail.final_success(mdp, pi) - float(s_T @ mdp.success)) < 1e-12
    _, history = tabular_gail.train(mdp, tabular_gail.occupancy(mdp, pi), n_iterations=2)
    pi0 = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)  # the first iterate is ~uniform
    assert abs(history["success"][0] - tabular_gail.final_success(mdp, pi0)) < 0.05
