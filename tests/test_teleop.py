"""Teleoperation without a browser: the input mapping, the session's recording and the scripted
operator, all through the message handler the page uses (``TeleopSession.handle_message``)."""

import json
import math

import numpy as np
import pytest

from ilcourse.data import load
from ilcourse.envs.steer import SteerEnv, SteerExpert
from ilcourse.viz import teleop
from ilcourse.viz.teleop import (
    KEY_DIRECTIONS,
    NO_WIDGETS,
    OperatorInput,
    ScriptedOperator,
    TeleopSession,
    drive,
    input_to_action,
    keys_for_action,
    operator_transitions,
    parse_message,
)


def step_msg(*keys, target=None) -> dict:
    return {"kind": "step", "keys": list(keys), "target": target}


@pytest.fixture
def env():
    return SteerEnv(obstacle=True)


# ------------------------------------------------------------------ the input mapping


@pytest.mark.parametrize("key", sorted(KEY_DIRECTIONS))
def test_each_driving_key_is_a_full_speed_unit_direction(env, key):
    a = input_to_action(parse_message(step_msg(key)), np.zeros(2), env)
    assert a.dtype == np.float32
    np.testing.assert_allclose(a, KEY_DIRECTIONS[key])


def test_diagonal_is_not_faster_and_opposite_keys_cancel(env):
    a = input_to_action(parse_message(step_msg("ArrowUp", "d")), np.zeros(2), env)
    np.testing.assert_allclose(a, [math.sqrt(0.5), math.sqrt(0.5)], rtol=1e-6)
    a = input_to_action(parse_message(step_msg("a", "ArrowRight")), np.zeros(2), env)
    np.testing.assert_array_equal(a, [0.0, 0.0])


def test_letters_are_read_in_any_case_and_other_keys_do_nothing(env):
    assert parse_message(step_msg("W", "D")).keys == {"w", "d"}
    np.testing.assert_array_equal(input_to_action(parse_message(step_msg("q", "Shift")), np.zeros(2), env),
                                  [0.0, 0.0])


def test_mouse_target_far_is_full_speed_towards_it_and_keys_win(env):
    a = input_to_action(parse_message(step_msg(target=[0.3, 0.4])), np.zeros(2), env)
    np.testing.assert_allclose(a, [0.6, 0.8], rtol=1e-6)
    a = input_to_action(parse_message(step_msg("ArrowDown", target=[0.3, 0.4])), np.zeros(2), env)
    np.testing.assert_allclose(a, [0.0, -1.0])


def test_mouse_target_within_one_step_commands_the_speed_that_covers_it_and_stops_there(env):
    obs, _ = env.reset(seed=3)
    start = obs[:2].astype(np.float64)
    target = start + np.array([0.03, -0.02])  # closer than one step at full speed (0.08)
    a = input_to_action(OperatorInput(target=tuple(target)), start, env)
    np.testing.assert_allclose(a * env.max_speed * env.dt, target - start, rtol=1e-5)
    for _ in range(8):  # holding the mouse there: the agent settles on the target
        obs, *_ = env.step(input_to_action(OperatorInput(target=tuple(target)), obs[:2], env))
    np.testing.assert_allclose(obs[:2], target, atol=5e-3)


def test_no_input_stands_still(env):
    np.testing.assert_array_equal(input_to_action(OperatorInput(), np.zeros(2), env), [0.0, 0.0])


@pytest.mark.parametrize("octant", range(8))
def test_keys_for_action_inverts_the_mapping_on_the_eight_directions(env, octant):
    d = np.array([math.cos(octant * math.pi / 4), math.sin(octant * math.pi / 4)])
    a = input_to_action(OperatorInput(keys=frozenset(keys_for_action(0.9 * d))), np.zeros(2), env)
    np.testing.assert_allclose(a, d, atol=1e-6)


def test_keys_for_action_rounds_to_the_nearest_direction():
    assert keys_for_action([1.0, 0.3]) == ["ArrowRight"]  # 17 degrees: nearer 0 than 45
    assert sorted(keys_for_action([1.0, 0.6])) == ["ArrowRight", "ArrowUp"]  # 31 degrees
    assert keys_for_action([0.01, 0.0]) == []


@pytest.mark.parametrize("msg, error", [
    ("ArrowUp", TypeError),
    ({"keys": "ArrowUp"}, TypeError),
    ({"keys": [1]}, TypeError),
    ({"keys": [], "target": [0.1]}, ValueError),
    ({"keys": [], "target": [0.1, float("nan")]}, ValueError),
    ({"keys": [], "target": ["0", "1"]}, ValueError),
])
def test_malformed_messages_raise(msg, error):
    with pytest.raises(error, match="msg"):
        parse_message(msg)


# ------------------------------------------------------------------ the session


def test_record_session_steps_once_per_message_and_saves_on_enter(env, tmp_path):
    path = tmp_path / "demos.npz"
    s = TeleopSession(env, seed=5, save_path=path)
    start = s.agent_xy.copy()
    for _ in range(4):
        frame = s.handle_message(step_msg("ArrowRight"))
    assert frame["t"] == 4 and frame["seq"] == 4 and not path.exists()
    json.dumps(frame)  # the page gets it as JSON
    s.handle_message(step_msg("Enter"))
    (traj,) = load(path)
    assert len(traj) == 4 and not traj.terminal
    np.testing.assert_allclose(traj.obs[0, :2], start)
    np.testing.assert_allclose(traj.acts, np.tile([1.0, 0.0], (4, 1)))
    assert traj.obs[-1, 0] > start[0] + 0.25  # 4 steps of at most 0.08 to the right
    assert [p.name for p in tmp_path.iterdir()] == ["demos.npz"]  # no partial file left
    assert s.t == 0 and len(s.episodes) == 1  # a new episode has begun
    s.handle_message(step_msg("Enter"))  # an empty episode is not saved
    assert len(load(path)) == 1


def test_session_ends_and_saves_the_episode_at_the_goal(env, tmp_path):
    s = TeleopSession(env, seed=0, save_path=tmp_path / "d.npz")
    drive(s, ScriptedOperator(SteerExpert(env), delay=0, noise=0.0, device="mouse"), 1)
    (traj,) = load(tmp_path / "d.npz")
    assert traj.terminal and traj.is_success and len(traj) < env.horizon


def test_hg_session_learner_drives_until_the_takeover_key_is_held(env):
    up = lambda obs: np.array([0.0, 1.0], dtype=np.float32)  # noqa: E731
    s = TeleopSession(env, mode="hg", learner=up, seed=1)
    s.handle_message(step_msg("ArrowLeft"))  # keys without the take-over key: the learner drives
    s.handle_message(step_msg(" ", "ArrowLeft"))
    s.handle_message(step_msg(" "))  # taken over, nothing pressed: the operator stands still
    s.handle_message(step_msg())
    s.handle_message(step_msg("Enter"))
    (traj,) = s.episodes
    assert [i["operator"] for i in traj.infos] == [False, True, True, False]
    np.testing.assert_allclose(traj.acts, [[0, 1], [-1, 0], [0, 0], [0, 1]])
    assert s.steps_watched == 4 and s.labels() == 2
    d = operator_transitions(s.episodes)
    assert len(d) == 2
    np.testing.assert_allclose(d.obs, traj.obs[1:3])


def test_session_validates_its_arguments(env):
    with pytest.raises(ValueError, match="mode"):
        TeleopSession(env, mode="watch")
    with pytest.raises(TypeError, match="learner"):
        TeleopSession(env, mode="hg")
    with pytest.raises(TypeError, match="SteerEnv"):
        TeleopSession(object())


def test_operator_transitions_of_nothing_is_none(env):
    s = TeleopSession(env, mode="hg", learner=lambda o: np.zeros(2), seed=0)
    s.handle_message(step_msg())
    s.handle_message(step_msg("Enter"))
    assert operator_transitions(s.episodes) is None and operator_transitions([]) is None


# ------------------------------------------------------------------ the scripted operator


def test_scripted_operator_without_delay_or_noise_presses_the_experts_direction(env):
    expert = SteerExpert(env)
    s = TeleopSession(env, seed=2)
    (traj,) = drive(s, ScriptedOperator(expert, delay=0, noise=0.0), 1)
    for obs, a in zip(traj.obs[:-1], traj.acts):
        want = input_to_action(OperatorInput(keys=frozenset(keys_for_action(expert(obs)))), obs[:2], env)
        np.testing.assert_array_equal(a, want)
    assert traj.is_success


def test_scripted_operator_reacts_to_what_it_saw_delay_steps_ago(env):
    expert = SteerExpert(env)
    op = ScriptedOperator(expert, delay=3, noise=0.0, device="mouse")
    obs_seen = [env.reset(seed=s)[0] for s in range(8)]  # eight unrelated states, one per step
    targets = [op.message(o)["target"] for o in obs_seen]
    for t in range(8):
        np.testing.assert_allclose(targets[t], expert.target(obs_seen[max(t - 3, 0)]), rtol=1e-6)


def test_scripted_operator_noise_is_seeded_and_changes_the_keys(env):
    expert = SteerExpert(env)

    def keys(seed, noise):
        op = ScriptedOperator(expert, delay=0, noise=noise, seed=seed)
        obs, _ = env.reset(seed=0)
        return [tuple(op.message(obs)["keys"]) for _ in range(200)]

    assert keys(0, 0.5) == keys(0, 0.5)
    assert len(set(keys(0, 0.0))) == 1 and len(set(keys(0, 0.5))) > 1


def test_scripted_gate_takes_over_delay_steps_after_the_risk_and_hands_back(env):
    expert = SteerExpert(env)
    op = ScriptedOperator(expert, delay=2, noise=0.0, threshold=0.5, release_steps=2)
    obs, _ = env.reset(seed=0)
    good, bad = expert(obs), -expert(obs)
    learner = [good, bad, good, good, good, good, good, good]  # one risky step, at t = 1
    held = [" " in op.message(obs, a)["keys"] for a in learner]
    # perceived at t = 3; two calm perceived steps (t = 4, 5) hand back from t = 5
    assert held == [False, False, False, True, True, False, False, False]


def test_drive_in_hg_mode_labels_only_the_taken_over_steps(env):
    expert = SteerExpert(env)
    wrong = lambda obs: -expert(obs)  # noqa: E731  (always far from the expert)
    s = TeleopSession(env, mode="hg", learner=wrong, seed=0)
    trajs = drive(s, ScriptedOperator(expert, delay=1, noise=0.0), 2)
    masks = [[i["operator"] for i in t.infos] for t in trajs]
    assert all(m[0] is False and all(m[1:]) for m in masks)  # reacts one step late, then keeps control
    assert s.labels() == sum(map(sum, masks)) and s.steps_watched == sum(map(len, trajs))


def test_scripted_operator_validates_its_arguments(env):
    with pytest.raises(ValueError, match="device"):
        ScriptedOperator(SteerExpert(env), device="gamepad")
    with pytest.raises(ValueError, match="delay"):
        ScriptedOperator(SteerExpert(env), delay=-1)
    with pytest.raises(TypeError, match="pi_expert"):
        ScriptedOperator("expert")


# ------------------------------------------------------------------ the widget, without a front end


def test_without_a_kernel_the_widget_says_why_and_returns_none(env, capsys):
    assert teleop.teleop_widget(TeleopSession(env)) is None
    assert NO_WIDGETS in capsys.readouterr().out


def test_widget_messages_go_through_the_same_handler(env):
    pytest.importorskip("anywidget")
    w = teleop._widget_class()(TeleopSession(env, seed=0), clock="key")
    w._on_msg(w, step_msg("ArrowUp"), [])
    assert w.frame["seq"] == 1 and w.frame["t"] == 1
    np.testing.assert_allclose(w.session._acts[0], [0.0, 1.0])
    bundle = w._repr_mimebundle_()
    data = bundle[0] if isinstance(bundle, tuple) else bundle
    assert data["text/plain"] == NO_WIDGETS
