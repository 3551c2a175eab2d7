"""PushBox env and its scripted expert: API, reproducibility, physics, expert quality."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ilcourse  # noqa: F401  (registers ilcourse/PushBox-v0)
from ilcourse.envs.pushbox import PushBoxEnv, PushBoxExpert, blocked_wall

L = PushBoxEnv.OBS_LAYOUT


def run_episode(env, policy, seed):
    """Roll out one episode; return the list of observations and the last info."""
    obs, info = env.reset(seed=seed)
    observations = [obs]
    for _ in range(env.horizon):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        if terminated or truncated:
            break
    return observations, info


def success_rate(env, policy, seeds):
    return np.mean([run_episode(env, policy, s)[1]["is_success"] for s in seeds])


# ---------------------------------------------------------------- Gymnasium API
@pytest.mark.parametrize(
    "kwargs", [{}, {"obstacle": True}, {"obstacle": True, "blocked_side": "left"}]
)
def test_check_env(kwargs):
    # Through gymnasium.make, so the env has a spec and the checker also tries other render modes.
    env = gym.make("ilcourse/PushBox-v0", render_mode="rgb_array", **kwargs)
    check_env(env.unwrapped, skip_render_check=False)


def test_make_passes_kwargs():
    env = gym.make("ilcourse/PushBox-v0", obstacle=True, horizon=300)
    assert env.unwrapped.horizon == 300 and env.unwrapped.obstacle
    obs, _ = env.reset(seed=0)
    assert obs.shape == (13,) and obs.dtype == np.float32
    assert obs[L["obstacle_flag"]][0] == 1.0


def test_obs_layout_covers_the_vector_once():
    covered = np.concatenate([np.arange(13)[s] for s in L.values()])
    assert sorted(covered) == list(range(PushBoxEnv.OBS_DIM))


def test_obs_layout_matches_simulator():
    env = PushBoxEnv()
    obs, _ = env.reset(seed=3)
    np.testing.assert_allclose(obs[L["agent_xy"]], env.agent.position, atol=1e-6)
    np.testing.assert_allclose(obs[L["box_xy"]], env.box.position, atol=1e-6)
    np.testing.assert_allclose(
        obs[L["box_rot"]], [np.cos(env.box.angle), np.sin(env.box.angle)], atol=1e-6
    )
    np.testing.assert_allclose(obs[L["goal_xy"]], env.goal, atol=1e-6)
    assert np.all(obs[L["obstacle_xy"]] == 0) and obs[L["obstacle_flag"]][0] == 0.0


def test_reset_reproduces_episodes_bit_for_bit():
    env_a, env_b = PushBoxEnv(obstacle=True), PushBoxEnv(obstacle=True)
    pi = PushBoxExpert(env_a)
    first, _ = run_episode(env_a, pi, seed=7)
    again, _ = run_episode(env_a, pi, seed=7)  # same env, after other episodes
    other_env, _ = run_episode(env_b, pi, seed=7)
    assert len(first) == len(again) == len(other_env) > 10
    for x, y, z in zip(first, again, other_env):
        assert x.tobytes() == y.tobytes() == z.tobytes()
    different, _ = run_episode(env_a, pi, seed=8)
    assert not np.array_equal(first[0], different[0])


def test_truncation_at_horizon_and_info_every_step():
    env = PushBoxEnv(horizon=5)
    env.reset(seed=0)
    for t in range(5):
        _, reward, terminated, truncated, info = env.step(np.zeros(2))
        assert isinstance(info["is_success"], bool) and not info["is_success"]
        assert reward == pytest.approx(-info["distance"])
        assert not terminated and truncated == (t == 4)


def test_termination_on_success():
    env = PushBoxEnv()
    observations, info = run_episode(env, PushBoxExpert(env), seed=0)
    assert info["is_success"] and len(observations) < env.horizon + 1
    box, goal = observations[-1][L["box_xy"]], observations[-1][L["goal_xy"]]
    assert np.linalg.norm(box - goal) <= env.goal_tolerance + 1e-6


# ---------------------------------------------------------------- actions
@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(3), r"action must have shape \(2,\), got shape \(3,\)"),
        (np.zeros((1, 2)), r"action must have shape \(2,\), got shape \(1, 2\)"),
        (0.5, r"action must have shape \(2,\), got shape \(\)"),
        (np.array([np.nan, 0.0]), r"action must be finite \(no NaN or inf\), got \[nan"),
        ([0.0, -np.inf], r"action must be finite \(no NaN or inf\), got \[ *0\.0?,? +-inf\]"),
    ],
)
def test_bad_actions_raise(action, match):
    env = PushBoxEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_range_actions_are_clipped():
    env_a, env_b = PushBoxEnv(), PushBoxEnv()
    env_a.reset(seed=1)
    env_b.reset(seed=1)
    for _ in range(5):
        obs_a, *_ = env_a.step(np.array([7.0, -3.0]))
        obs_b, *_ = env_b.step(np.array([1.0, -1.0]))
        assert obs_a.tobytes() == obs_b.tobytes()
    # Free motion at full speed: the drive joint brings the agent to the commanded velocity in
    # one physics step (pymunk moves bodies before it solves the joints: that step moves it by 0),
    # so the first env step covers (substeps - 1) / substeps of max_speed * dt, later ones all of it.
    env = PushBoxEnv()
    obs0, _ = env.reset(seed=2)
    obs1, *_ = env.step(np.array([0.0, 1.0]))
    obs2, *_ = env.step(np.array([0.0, 1.0]))
    step = env.max_speed * env.dt
    first = step * (env.substeps - 1) / env.substeps
    np.testing.assert_allclose(obs1[L["agent_xy"]] - obs0[L["agent_xy"]], [0, first], atol=1e-6)
    np.testing.assert_allclose(obs2[L["agent_xy"]] - obs1[L["agent_xy"]], [0, step], atol=1e-6)
    np.testing.assert_allclose(obs2[L["agent_vel"]], [0, 1], atol=1e-6)


@pytest.mark.parametrize("target", ["arena edge", "obstacle", "blocking wall"])
def test_static_shapes_stop_the_agent(target):
    """Driven straight at a static shape for 10 s, the disk sinks less than 0.02 into it (measured:
    at most 0.008): the walls hold. (When the velocity was imposed on the body directly, the disk
    went 0.05-0.09 into the wall and the obstacle and through the arena's edge, out of the arena.)"""
    env = PushBoxEnv(obstacle=True, blocked_side="left")
    worst = -np.inf
    for seed in range(5):
        env.reset(seed=seed)
        for _ in range(100):
            p = np.array(env.agent.position)
            if target == "arena edge":
                aim = np.array([p[0], 2.0])
            elif target == "obstacle":
                aim = env.obstacle_xy
            else:  # the point of the wall segment nearest to the agent
                a, b = env.wall
                u = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
                aim = a + u * (b - a)
            env.step((aim - p) / np.linalg.norm(aim - p))
            p = np.array(env.agent.position)
            if target == "arena edge":
                depth = p[1] + env.agent_radius - env.arena_bounds[1]
            elif target == "obstacle":
                depth = env.obstacle_radius + env.agent_radius - np.linalg.norm(p - env.obstacle_xy)
            else:
                u = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
                depth = env.wall_radius + env.agent_radius - np.linalg.norm(p - (a + u * (b - a)))
            worst = max(worst, depth)
    assert worst < 0.02, f"the agent sank {worst:.3f} arena units into the {target}"
    assert worst > -0.01, f"the agent never reached the {target} (closest gap {-worst:.3f}): test is wrong"


def test_constructor_errors():
    with pytest.raises(ValueError, match=r"blocked_side='left' needs obstacle=True"):
        PushBoxEnv(blocked_side="left")
    with pytest.raises(ValueError, match=r"blocked_side must be None, 'left' or 'right', got 'up'"):
        PushBoxEnv(obstacle=True, blocked_side="up")
    with pytest.raises(ValueError, match=r"horizon must be >= 1, got 0"):
        PushBoxEnv(horizon=0)
    with pytest.raises(ValueError, match=r"render_mode must be None or 'rgb_array', got 'human'"):
        PushBoxEnv(render_mode="human")
    with pytest.raises(ValueError, match=r"side must be 'left', 'right' or 'random', got 'up'"):
        PushBoxExpert(PushBoxEnv(), side="up")
    with pytest.raises(TypeError, match=r"env must be a PushBoxEnv, got CartPoleEnv"):
        PushBoxExpert(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match=r"obs must have shape \(13,\), got shape \(12,\)"):
        PushBoxExpert(PushBoxEnv())(np.zeros(12))


# ---------------------------------------------------------------- expert
@pytest.mark.parametrize("obstacle", [False, True])
def test_expert_succeeds_on_200_seeded_episodes(obstacle):
    env = PushBoxEnv(obstacle=obstacle)
    assert success_rate(env, PushBoxExpert(env), range(200)) >= 0.98


def lateral_when_passing(observations):
    """Signed offset of the box to the LEFT of the line obstacle -> goal, at the steps where the
    box is level with the obstacle."""
    offsets = []
    for obs in observations:
        o, goal = obs[L["obstacle_xy"]], obs[L["goal_xy"]]
        u = (goal - o) / np.linalg.norm(goal - o)
        rel = obs[L["box_xy"]] - o
        if abs(rel @ u) < 0.05:
            offsets.append(rel @ np.array([-u[1], u[0]]))
    return np.array(offsets)


@pytest.mark.parametrize("side, sign", [("left", 1.0), ("right", -1.0)])
def test_expert_goes_round_the_chosen_side(side, sign):
    env = PushBoxEnv(obstacle=True)
    pi = PushBoxExpert(env, side=side)
    for seed in range(10):
        observations, info = run_episode(env, pi, seed)
        offsets = lateral_when_passing(observations)
        assert info["is_success"] and len(offsets) > 0
        assert np.all(sign * offsets > env.obstacle_radius + env.box_size / 2)


def test_random_side_is_fixed_per_episode_and_uses_both():
    env = PushBoxEnv(obstacle=True)
    pi = PushBoxExpert(env, side="random", seed=0)
    sides = []
    for seed in range(20):
        observations, info = run_episode(env, pi, seed)
        side = pi.side_for(observations[0])
        assert all(pi.side_for(obs) == side for obs in observations)
        assert info["is_success"]
        offsets = lateral_when_passing(observations)
        assert len(offsets) > 0  # it did pass the obstacle (else the next line checks nothing)
        assert np.all(np.sign(offsets) == (1.0 if side == "left" else -1.0))
        sides.append(side)
    assert 5 <= sides.count("left") <= 15


def test_blocked_side_defeats_the_expert_that_always_takes_it():
    """The lecture's question: the expert always goes left, and the left is blocked."""
    env = PushBoxEnv(obstacle=True, blocked_side="left")
    assert success_rate(env, PushBoxExpert(env, side="left"), range(20)) <= 0.1
    assert success_rate(env, PushBoxExpert(env, side="right"), range(20)) >= 0.95


def test_blocked_wall_reaches_the_arena_edge_on_its_side():
    start, end = blocked_wall([0.0, 0.1], [0.5, 0.1], "left")  # obstacle -> goal is +x
    np.testing.assert_allclose(start, [0.0, 0.1])
    np.testing.assert_allclose(end, [0.0, 1.0])
    _, end = blocked_wall([0.0, 0.1], [0.5, 0.1], "right")
    np.testing.assert_allclose(end, [0.0, -1.0])


def test_expert_answers_at_states_it_never_visits():
    """DAgger asks the expert about the learner's states: at random (box, agent) placements it
    pushes when it is behind the box, heads for the pre-push point when it is not, and its
    answer depends on the observation alone (not on the state the env happens to be in)."""
    env = PushBoxEnv()
    pi = PushBoxExpert(env)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        probe = obs.copy()
        box = rng.uniform(-0.6, 0.6, size=2)
        probe[L["box_xy"]] = box
        d = (probe[L["goal_xy"]] - box) / np.linalg.norm(probe[L["goal_xy"]] - box)
        # Behind the box, on the line goal -> box: it pushes toward the goal.
        probe[L["agent_xy"]] = box - pi.r_pre * d
        push = pi(probe)
        assert push.shape == (2,) and push.dtype == np.float32
        assert push @ d > 0.15
        # Far behind it with a clear path: it heads straight for the pre-push point.
        probe[L["agent_xy"]] = box - 3 * pi.r_pre * d + rng.uniform(-0.02, 0.02, size=2)
        to_pre = (box - pi.r_pre * d) - probe[L["agent_xy"]]
        action = pi(probe)
        assert action @ to_pre / (np.linalg.norm(action) * np.linalg.norm(to_pre)) > 0.99
        # The env's own state does not enter: same observation, same action.
        env.set_state({**env.get_state(), "box_xy": rng.uniform(-0.5, 0.5, size=2)})
        np.testing.assert_array_equal(pi(probe), action)


# ---------------------------------------------------------------- render
def test_render_shape_and_box_pixels_move():
    env = PushBoxEnv(render_mode="rgb_array", render_size=96)
    obs, _ = env.reset(seed=0)
    pi = PushBoxExpert(env)

    def box_pixels_centre(img):
        rows, cols = np.nonzero(np.all(img == (70, 110, 210), axis=-1))
        assert len(rows) > 10
        return np.array([cols.mean(), rows.mean()])

    before = env.render()
    assert before.shape == (96, 96, 3) and before.dtype == np.uint8
    for _ in range(30):
        obs, *_ = env.step(pi(obs))
    moved = box_pixels_centre(env.render()) - box_pixels_centre(before)
    assert np.linalg.norm(moved) > 3  # pixels
    assert PushBoxEnv().render() is None  # no render_mode: nothing drawn


# ---------------------------------------------------------------- opt-in learner options
def test_relative_obs_appends_the_documented_differences():
    plain, rel = PushBoxEnv(), PushBoxEnv(relative_obs=True)
    check_env(rel)
    assert rel.OBS_DIM == 19 and PushBoxEnv.OBS_DIM == 13 and plain.OBS_DIM == 13
    expert_plain, expert_rel = PushBoxExpert(plain), PushBoxExpert(rel)
    o13, _ = plain.reset(seed=4)
    o19, _ = rel.reset(seed=4)
    for _ in range(15):
        assert o19.shape == (19,) and o19.dtype == np.float32
        np.testing.assert_array_equal(o19[:13], o13)  # the first 13 numbers keep their slices
        R = rel.OBS_LAYOUT
        np.testing.assert_allclose(o19[R["box_minus_agent"]], o13[L["box_xy"]] - o13[L["agent_xy"]],
                                   atol=1e-6)
        np.testing.assert_allclose(o19[R["goal_minus_box"]], o13[L["goal_xy"]] - o13[L["box_xy"]],
                                   atol=1e-6)
        np.testing.assert_allclose(o19[R["goal_box_distance"]],
                                   [np.linalg.norm(o13[L["goal_xy"]] - o13[L["box_xy"]])], atol=1e-6)
        a = expert_plain(o13)
        np.testing.assert_array_equal(expert_rel(o19), a)  # the expert ignores the extras
        o13, *_ = plain.step(a)
        o19, *_ = rel.step(a)
    with pytest.raises(TypeError, match="relative_obs must be a bool, got int"):
        PushBoxEnv(relative_obs=1)


def test_goal_tolerance_changes_when_the_episode_succeeds():
    tight, loose = PushBoxEnv(), PushBoxEnv(goal_tolerance=0.15)
    assert tight.goal_tolerance == PushBoxEnv.goal_tolerance == 0.05
    expert = PushBoxExpert(tight)
    lengths = []
    for env in (tight, loose):
        obs, _ = env.reset(seed=2)
        steps, done = 0, False
        while not done:
            obs, _, done, _, info = env.step(expert(obs))
            steps += 1
        dist = np.linalg.norm(obs[L["box_xy"]] - obs[L["goal_xy"]])
        assert info["is_success"] and dist < env.goal_tolerance
        lengths.append(steps)
    assert lengths[1] < lengths[0]  # the looser goal is reached earlier
    with pytest.raises(ValueError, match=r"goal_tolerance must be in \(0, 1\), got 0"):
        PushBoxEnv(goal_tolerance=0)
    with pytest.raises(TypeError, match="goal_tolerance must be a number or None, got str"):
        PushBoxEnv(goal_tolerance="0.1")


# ---------------------------------------------------------------- state API
def _touching_box(env) -> bool:
    """True when pymunk holds a contact between the box and anything (agent, wall, obstacle)."""
    contacts = []
    env.box.each_arbiter(lambda arbiter: contacts.append(arbiter))
    return len(contacts) > 0


def _continue(env, actions):
    """Observations (as bytes) and rewards of ``actions`` from the env's current state."""
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs.tobytes(), reward, terminated, truncated, info["is_success"]))
    return out


def _pushing_state(kwargs, seed=0, noise=0.3):
    """An env mid-push: the expert (with noise, so the push is contact-rich and off-centre) has
    the box in contact. Returns the env and 60 more actions (noisy expert, computed in advance)."""
    env = PushBoxEnv(horizon=400, **kwargs)
    pi, rng = PushBoxExpert(env), np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for _ in range(200):
        obs, *_ = env.step(pi(obs) + rng.normal(0.0, noise, size=2))
        if env.t >= 12 and _touching_box(env):
            break
    assert _touching_box(env), "no contact with the box: the test would not test contacts"
    return env, [rng.uniform(-1, 1, size=2) * 0.3 + pi(obs) for _ in range(60)]


@pytest.mark.parametrize(
    "kwargs", [{}, {"obstacle": True}, {"obstacle": True, "blocked_side": "left"}]
)
def test_set_state_of_get_state_continues_identically_in_contact(kwargs):
    env, actions = _pushing_state(kwargs)
    state = env.get_state()
    obs = env.set_state(state)
    fresh = PushBoxEnv(horizon=400, **kwargs)  # never reset: set_state builds the episode
    other = PushBoxEnv(horizon=400, **kwargs)
    other.reset(seed=123)  # a different episode first: nothing of it may survive
    assert fresh.set_state(state).tobytes() == obs.tobytes() == other.set_state(state).tobytes()
    runs = [_continue(e, actions) for e in (env, fresh, other)]
    assert runs[0] == runs[1] == runs[2]
    # The 60 steps did push: the box is touched at some of them and moved.
    env.set_state(state)
    touched, start = 0, state["box_xy"]
    for a in actions:
        env.step(a)
        touched += _touching_box(env)
    assert touched >= 5 and np.linalg.norm(env.get_state()["box_xy"] - start) > 0.02


def test_state_at_reset_continues_like_the_episode_itself():
    """At t = 0 pymunk has no cached contact impulses, so the restored env and the episode it
    was taken from continue identically (bit for bit) over the expert's whole episode."""
    env = PushBoxEnv(obstacle=True)
    pi = PushBoxExpert(env)
    obs, _ = env.reset(seed=5)
    restored = PushBoxEnv(obstacle=True)
    assert restored.set_state(env.get_state()).tobytes() == obs.tobytes()
    for _ in range(env.horizon):
        a = pi(obs)
        obs, reward, terminated, truncated, _ = env.step(a)
        obs_r, reward_r, terminated_r, truncated_r, _ = restored.step(a)
        assert obs.tobytes() == obs_r.tobytes() and reward == reward_r
        assert (terminated, truncated) == (terminated_r, truncated_r)
        if terminated or truncated:
            break
    assert terminated  # the expert pushed the box in


def test_get_state_round_trip_and_documented_fields():
    env = PushBoxEnv(obstacle=True, relative_obs=True)
    obs, _ = env.reset(seed=2)
    for _ in range(7):
        obs, *_ = env.step(np.array([0.4, -0.2]))
    state = env.get_state()
    assert list(state) == ["t", "agent_xy", "agent_velocity", "box_xy", "box_angle", "box_velocity",
                           "box_angular_velocity", "goal_xy", "obstacle_xy"]
    assert state["t"] == 7 and isinstance(state["box_angle"], float)
    again = env.set_state(state)
    assert again.tobytes() == obs.tobytes()  # the observation of the state: no step taken
    restored = env.get_state()
    assert restored.keys() == state.keys()
    for name in state:
        np.testing.assert_array_equal(restored[name], state[name])
    # The observation shows the state: positions, velocity / max_speed, rotation, layout.
    np.testing.assert_allclose(obs[L["agent_xy"]], state["agent_xy"], atol=1e-6)
    np.testing.assert_allclose(obs[L["agent_vel"]], state["agent_velocity"] / env.max_speed,
                               atol=1e-6)
    np.testing.assert_allclose(obs[L["box_xy"]], state["box_xy"], atol=1e-6)
    np.testing.assert_allclose(obs[L["box_rot"]], [np.cos(state["box_angle"]),
                                                   np.sin(state["box_angle"])], atol=1e-6)
    np.testing.assert_allclose(obs[L["obstacle_xy"]], state["obstacle_xy"], atol=1e-6)
    # Copies both ways: editing the dict changes neither the env nor a later get_state.
    state["box_xy"][0] = 0.9
    assert env.get_state()["box_xy"][0] != 0.9
    plain = PushBoxEnv()
    plain.reset(seed=0)
    assert "obstacle_xy" not in plain.get_state()  # no obstacle, no field


def test_set_state_puts_the_box_where_asked_and_counts_steps_from_t():
    """A perturbation: the box moved 0.1 to the right and turned; the next step starts there."""
    env = PushBoxEnv(horizon=50)
    env.reset(seed=0)
    state = env.get_state()
    state.update(box_xy=state["box_xy"] + [0.1, 0.0], box_angle=0.3, t=48)
    obs = env.set_state(state)
    np.testing.assert_allclose(obs[L["box_xy"]], state["box_xy"], atol=1e-6)
    np.testing.assert_allclose(obs[L["box_rot"]], [np.cos(0.3), np.sin(0.3)], atol=1e-6)
    assert env.step(np.zeros(2))[3] is False  # t = 49 < horizon
    assert env.step(np.zeros(2))[3] is True  # t = 50: truncated


def test_contact_physics_through_the_state_api():
    """Contact-rich: pushing +x at 0.4 of the half-width off-centre turns and shifts the box."""
    env = PushBoxEnv()
    env.reset(seed=0)
    half = env.box_size / 2
    state = env.get_state()
    state.update(box_xy=np.array([-0.3, 0.0]), box_angle=0.0,
                 agent_xy=np.array([-0.3 - half - env.agent_radius - 0.01, 0.4 * half]))
    env.set_state(state)
    for _ in range(6):
        obs, *_ = env.step(np.array([1.0, 0.0]))
    angle = np.arctan2(obs[L["box_rot"]][1], obs[L["box_rot"]][0])
    assert obs[L["box_xy"]][0] > -0.3 + 0.15  # it was pushed along x
    assert angle < -0.4  # pushed above its centre, it turns clockwise (measured -0.76 rad)
    assert obs[L["box_xy"]][1] < -0.02  # and slides off the line, to the right (measured -0.046)


def test_box_stops_when_not_pushed():
    env = PushBoxEnv()
    env.reset(seed=0)
    state = env.get_state()
    start = state["box_xy"].copy()
    env.set_state({**state, "box_velocity": np.array([0.5, 0.0])})
    for _ in range(2):  # floor friction (decelerates at 4 units/s^2) stops it within 0.125 s
        env.step(np.zeros(2))
    before = env.get_state()
    env.step(np.zeros(2))
    after = env.get_state()
    assert before["box_xy"][0] > start[0] + 0.02  # it did slide
    np.testing.assert_array_equal(before["box_xy"], after["box_xy"])
    assert np.all(after["box_velocity"] == 0.0)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"box_xy": np.zeros(3)}, r"state\['box_xy'\] must have shape \(2,\), got shape \(3,\)"),
        ({"box_angle": [0.0, 1.0]}, r"state\['box_angle'\] must have shape \(\), got shape \(2,\)"),
        ({"agent_velocity": [np.nan, 0.0]},
         r"state\['agent_velocity'\] must be finite \(no NaN or inf\), got \[nan, 0.0\]"),
        ({"box_angular_velocity": np.inf},
         r"state\['box_angular_velocity'\] must be finite \(no NaN or inf\), got inf"),
        ({"goal_xy": "here"}, r"state\['goal_xy'\] must be a finite float array of shape \(2,\)"),
        ({"t": 201}, r"state\['t'\] must be an int in \[0, 200\], got 201"),
        ({"t": 3.0}, r"state\['t'\] must be an int in \[0, 200\], got 3.0"),
        ({"box_mass": 1.0}, r"state has an unknown field 'box_mass': expected exactly the fields "
                            r"\['t', 'agent_xy', .*'goal_xy'\], got \[.*'box_mass'\]"),
        ({"obstacle_xy": np.zeros(2)}, r"state has an unknown field 'obstacle_xy'"),
    ],
)
def test_bad_states_raise_naming_the_field(change, match):
    env = PushBoxEnv()
    env.reset(seed=0)
    before = env.get_state()
    with pytest.raises(ValueError, match=match):
        env.set_state({**before, **change})
    after = env.get_state()  # a rejected state changes nothing
    assert all(np.array_equal(after[k], before[k]) for k in before)


def test_missing_fields_and_non_dicts_raise():
    env = PushBoxEnv(obstacle=True)
    env.reset(seed=0)
    state = env.get_state()
    del state["obstacle_xy"]  # an obstacle env needs its obstacle
    with pytest.raises(ValueError, match=r"state is missing the field 'obstacle_xy': expected "
                                         r"exactly the fields \[.*\], got \[.*'goal_xy'\]"):
        env.set_state(state)
    with pytest.raises(TypeError, match=r"state must be a dict as returned by get_state\(\), "
                                        r"got ndarray"):
        env.set_state(np.zeros(13))
    with pytest.raises(RuntimeError, match=r"call reset\(\) or set_state\(\) before get_state\(\)"):
        PushBoxEnv().get_state()


def test_a_script_using_the_envs_exits_without_pymunk_noise(tmp_path):
    """pymunk frees a Space with a callback that needs its module globals; a Space freed during
    interpreter shutdown used to print "Exception ignored ... 'NoneType' object has no attribute
    'new_handle'" at the end of every script (ilcourse.envs.arena releases them at exit)."""
    script = tmp_path / "uses_envs.py"
    # Whether the noise shows depends on the order modules are torn down: with the old env, this
    # script (an env alive at exit, torch imported after it) printed it every time.
    script.write_text(
        "from ilcourse.envs.pushbox import PushBoxEnv, PushBoxExpert\n"
        "from ilcourse.envs.steer import SteerEnv\n"
        "from ilcourse.evaluation import evaluate\n"
        "env, steer = PushBoxEnv(horizon=20), SteerEnv()\n"
        "env.reset(seed=0), steer.reset(seed=0)\n"
        "result = evaluate(env, PushBoxExpert(env), range(4))  # deep copies, freed later\n"
        "import ilcourse.algos.bc  # noqa: E402\n"
        "print('done')\n"
    )
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.strip() == "done", run.stderr
    assert "Exception ignored" not in run.stderr, run.stderr


def test_close_releases_the_physics_and_step_then_asks_for_reset():
    env = PushBoxEnv()
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    obs, _ = env.reset(seed=0)  # usable again after a reset
    assert env.observation_space.contains(obs.astype(env.observation_space.dtype))


# ---------------------------------------------------------------- start distributions
def test_start_behind_keeps_the_layout_and_puts_the_agent_behind_the_box():
    default, behind = PushBoxEnv(), PushBoxEnv(start="behind")
    assert default.start == "random"
    for seed in range(20):
        a, _ = default.reset(seed=seed)
        b, _ = behind.reset(seed=seed)
        # the same box, angle and goal for a seed; only the agent's start differs
        np.testing.assert_array_equal(a[4:10], b[4:10])
        box, goal, agent = b[L["box_xy"]], b[L["goal_xy"]], b[L["agent_xy"]]
        d = (goal - box) / np.linalg.norm(goal - box)
        rel = agent - box
        assert np.isclose(rel @ d, -PushBoxEnv.BEHIND_DISTANCE, atol=1e-5)
        assert abs(rel @ np.array([-d[1], d[0]])) < 1e-5
        assert np.linalg.norm(rel) > behind.box_size / np.sqrt(2) + behind.agent_radius  # clear of the box


def test_explicit_random_start_is_the_default_bit_for_bit():
    a, b = PushBoxEnv(relative_obs=True), PushBoxEnv(relative_obs=True, start="random")
    expert = PushBoxExpert(a)
    for seed in (0, 7):
        obs_a, _ = run_episode(a, expert, seed)
        obs_b, _ = run_episode(b, expert, seed)
        np.testing.assert_array_equal(np.array(obs_a), np.array(obs_b))


def test_expert_from_behind_succeeds_and_hardly_repositions():
    env = PushBoxEnv(horizon=100, start="behind")
    expert = PushBoxExpert(env)
    in_cone, successes = [], []
    for seed in range(30):
        observations, info = run_episode(env, expert, seed)
        successes.append(info["is_success"])
        for obs in observations[:-1]:
            box = obs[L["box_xy"]]
            d = (obs[L["goal_xy"]] - box) / np.linalg.norm(obs[L["goal_xy"]] - box)
            along, lateral = (obs[L["agent_xy"]] - box) @ np.array([d, [-d[1], d[0]]]).T
            in_cone.append(along < 0 and abs(lateral) < np.tan(np.radians(20)) * -along)
    assert all(successes)
    assert np.mean(in_cone) > 0.9  # random starts: about a third of the steps re-position


def test_start_errors():
    with pytest.raises(ValueError, match="start"):
        PushBoxEnv(start="front")
    with pytest.raises(ValueError, match="obstacle"):
        PushBoxEnv(start="behind", obstacle=True)
    check_env(PushBoxEnv(start="behind"), skip_render_check=True)
