"""Steer env (the fast task) and its scripted expert: API, reproducibility, walls, expert quality."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ilcourse  # noqa: F401  (registers ilcourse/Steer-v0)
from ilcourse.envs.steer import SteerEnv, SteerExpert
from ilcourse.experts import expert_for

L = SteerEnv.OBS_LAYOUT


def run_episode(env, policy, seed):
    obs, info = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(env.horizon):
        obs, r, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return observations, rewards, info, terminated


@pytest.mark.parametrize("kwargs", [{}, {"obstacle": True}, {"obstacle": True, "blocked_side": "left"},
                                    {"absorbing_goal": True}])
def test_check_env(kwargs):
    env = gym.make("ilcourse/Steer-v0", render_mode="rgb_array", **kwargs)
    check_env(env.unwrapped, skip_render_check=False)


def test_obs_layout_covers_the_vector_once_and_matches_the_simulator():
    covered = np.concatenate([np.arange(SteerEnv.OBS_DIM)[s] for s in L.values()])
    assert sorted(covered) == list(range(SteerEnv.OBS_DIM))
    env = SteerEnv(obstacle=True)
    obs, _ = env.reset(seed=3)
    np.testing.assert_allclose(obs[L["agent_xy"]], env.agent.position, atol=1e-6)
    np.testing.assert_allclose(obs[L["goal_xy"]], env.goal, atol=1e-6)
    np.testing.assert_allclose(obs[L["goal_minus_agent"]], env.goal - np.array(env.agent.position), atol=1e-6)
    np.testing.assert_allclose(obs[L["obstacle_xy"]], env.obstacle_xy, atol=1e-6)


def test_reset_reproduces_episodes_bit_for_bit():
    env_a, env_b = SteerEnv(obstacle=True), SteerEnv(obstacle=True)
    pi = SteerExpert(env_a)
    first = run_episode(env_a, pi, 7)[0]
    again = run_episode(env_a, pi, 7)[0]
    other = run_episode(env_b, pi, 7)[0]
    assert len(first) == len(again) == len(other) > 5
    assert all(x.tobytes() == y.tobytes() == z.tobytes() for x, y, z in zip(first, again, other))


@pytest.mark.parametrize("side", ["left", "right"])
def test_expert_succeeds_open_and_fails_on_its_blocked_side(side):
    seeds = range(30)
    open_env = SteerEnv(obstacle=True)
    blocked_own = SteerEnv(obstacle=True, blocked_side=side)
    blocked_other = SteerEnv(obstacle=True, blocked_side="right" if side == "left" else "left")
    for env, want in [(open_env, 1.0), (blocked_own, 0.0), (blocked_other, 1.0)]:
        pi = expert_for(env, side=side)
        assert np.mean([run_episode(env, pi, s)[2]["is_success"] for s in seeds]) == want


def test_walls_are_solid():
    # Steering straight at the obstacle stops at contact: the disk never overlaps it.
    env = SteerEnv(obstacle=True)
    obs, _ = env.reset(seed=0)
    for _ in range(40):
        d = obs[L["obstacle_minus_agent"]]
        obs, *_ = env.step(d / np.linalg.norm(d))
    assert np.linalg.norm(obs[L["obstacle_minus_agent"]]) > env.obstacle_radius + env.agent_radius - 0.01


def test_termination_and_absorbing_goal():
    env = SteerEnv()
    _, rewards, info, terminated = run_episode(env, SteerExpert(env), 0)
    assert terminated and info["is_success"] and len(rewards) < env.horizon
    env = SteerEnv(absorbing_goal=True)
    obs_list, rewards, info, terminated = run_episode(env, SteerExpert(env), 0)
    assert not terminated and len(rewards) == env.horizon and info["is_success"]
    flags = np.array([o[L["absorbing"]][0] for o in obs_list])
    first = int(np.argmax(flags))
    assert 0 < first < env.horizon and np.all(flags[first:] == 1.0)
    assert np.all(np.array(rewards[first:]) == 0.0) and np.all(np.array(rewards[:first]) < 0)
    # frozen in the absorbing state, whatever the action
    env.step(np.ones(2))
    assert np.allclose(env.get_state()["agent_xy"], obs_list[-1][L["agent_xy"]], atol=1e-6)


def test_get_state_set_state_round_trip():
    env = SteerEnv(obstacle=True, blocked_side="left")
    pi = SteerExpert(env, side="right")
    obs, _ = env.reset(seed=4)
    for _ in range(5):
        obs, *_ = env.step(pi(obs))
    state = env.get_state()
    future = env.step(pi(obs))[0]
    obs2 = env.set_state(state)
    np.testing.assert_allclose(obs2, obs, atol=1e-6)
    np.testing.assert_allclose(env.step(pi(obs2))[0], future, atol=1e-5)
    other = SteerEnv()  # no obstacle: a state with one does not fit
    other.reset(seed=0)
    with pytest.raises(ValueError, match="obstacle_xy"):
        other.set_state(state)


def test_bad_arguments():
    with pytest.raises(ValueError, match="horizon"):
        SteerEnv(horizon=0)
    with pytest.raises(ValueError, match="blocked_side"):
        SteerEnv(blocked_side="left")
    with pytest.raises(ValueError, match="side"):
        SteerExpert(SteerEnv(), side="up")
    env = SteerEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0.0]))


def test_controlled_features_are_what_the_agent_changes():
    """GAIL's discriminator inputs on Steer: velocity, goal - position, absorbing (and obstacle -
    position); never the absolute goal or obstacle, which the policy cannot change."""
    L = SteerEnv.OBS_LAYOUT
    index = np.arange(SteerEnv.OBS_DIM)
    assert SteerEnv.controlled_features().tolist() == [*index[L["agent_vel"]], *index[L["goal_minus_agent"]],
                                                       *index[L["absorbing"]]]
    with_obstacle = set(SteerEnv.controlled_features(obstacle=True).tolist())
    open_task = set(SteerEnv.controlled_features().tolist())
    assert with_obstacle == open_task | set(index[L["obstacle_minus_agent"]])
    assert not with_obstacle & set(index[L["goal_xy"]]) and not with_obstacle & set(index[L["obstacle_xy"]])


@pytest.mark.parametrize("side", ["left", "right"])
def test_late_split_expert_succeeds_passes_its_side_and_never_switches(side):
    from ilcourse.envs.steer import mode_switches, passed_side
    from ilcourse.evaluation import evaluate

    env = SteerEnv(obstacle=True, crash_on_contact=True)
    runs = evaluate(env, SteerExpert(env, side=side, split_distance=0.4), range(40), keep_trajectories=True)
    assert runs.success.all()
    assert all(passed_side(t) == side and mode_switches(t) == 0 for t in runs.trajectories)


def test_crash_on_contact_ends_the_episode_without_success():
    env = SteerEnv(obstacle=True, crash_on_contact=True)
    obs, _ = env.reset(seed=0)
    for _ in range(env.horizon):  # head straight for the obstacle's centre
        to = obs[L["obstacle_minus_agent"]]
        obs, _, terminated, truncated, info = env.step(to / np.linalg.norm(to))
        if terminated or truncated:
            break
    assert terminated and info["crashed"] and not info["is_success"]
    assert env.touches_obstacle(env.agent.position)
    slide = SteerEnv(obstacle=True)  # the default: contact does not end the episode
    obs, _ = slide.reset(seed=0)
    to = obs[L["obstacle_minus_agent"]]
    for _ in range(12):
        obs, _, terminated, _, info = slide.step(to / np.linalg.norm(to))
        assert not terminated and "crashed" not in info


def test_mode_switches_counts_side_changes_in_front_of_the_obstacle():
    from ilcourse.data import Trajectory
    from ilcourse.envs.steer import mode_switches

    obs = np.zeros((4, SteerEnv.OBS_DIM), np.float32)
    obs[:, L["obstacle_flag"]] = 1.0
    obs[:, L["obstacle_xy"]] = (0.0, 0.0)
    obs[:, L["goal_xy"]] = (1.0, 0.0)   # obstacle -> goal along +x: left is +y
    obs[:, L["agent_xy"]] = [(-0.4, 0.0), (-0.35, 0.05), (-0.3, -0.05), (-0.25, 0.05)]
    acts = np.array([[0.5, 0.8], [0.5, -0.8], [0.5, 0.8]], np.float32)
    assert mode_switches(Trajectory(obs, acts, np.zeros(3))) == 2
    assert mode_switches(Trajectory(obs, np.abs(acts), np.zeros(3))) == 0


def test_bad_new_arguments():
    with pytest.raises(ValueError, match="crash_on_contact"):
        SteerEnv(crash_on_contact=True)
    with pytest.raises(ValueError, match="split_distance"):
        SteerExpert(SteerEnv(obstacle=True), split_distance=0.05)
