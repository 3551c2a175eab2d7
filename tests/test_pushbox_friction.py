"""PushBox's ``box_friction`` option: the default unchanged, bad values refused, a slippery box
slides off an off-centre push that a grippy box follows, and the expert still pushes it home."""

import numpy as np
import pytest
from test_pushbox import run_episode

from ilcourse.envs.pushbox import PushBoxEnv, PushBoxExpert


def expert_episode(env, seed):
    """The expert's episode: its observations as one array, and the last info."""
    observations, info = run_episode(env, PushBoxExpert(env), seed)
    return np.array(observations), info


def test_default_friction_is_the_class_constant_bit_for_bit():
    default, explicit = PushBoxEnv(relative_obs=True), PushBoxEnv(relative_obs=True, box_friction=0.8)
    assert default.box_friction == PushBoxEnv.box_friction == 0.8
    for seed in (0, 7):
        a, _ = expert_episode(default, seed)
        b, _ = expert_episode(explicit, seed)
        np.testing.assert_array_equal(a, b)


def test_the_option_reaches_the_box_shape_and_changes_the_physics():
    env = PushBoxEnv(box_friction=0.05)
    env.reset(seed=0)
    assert [s.friction for s in env.box.shapes] == [0.05]
    grippy, _ = expert_episode(PushBoxEnv(start="behind"), 3)
    slippery, _ = expert_episode(PushBoxEnv(start="behind", box_friction=0.05), 3)
    assert grippy.shape != slippery.shape or not np.array_equal(grippy, slippery)


def off_centre_push(box_friction, offset=0.02, steps=16):
    """The pusher touches the box's back face ``offset`` off its centre line and drives straight on."""
    env = PushBoxEnv(box_friction=box_friction)
    env.reset(seed=0)
    state = env.get_state()
    state.update(t=0, agent_xy=np.array([-0.5, offset]), agent_velocity=np.zeros(2),
                 box_xy=np.array([-0.39, 0.0]), box_angle=0.0, box_velocity=np.zeros(2),
                 box_angular_velocity=0.0, goal_xy=np.array([0.5, 0.0]))
    env.set_state(state)
    for _ in range(steps):
        env.step(np.array([1.0, 0.0]))
    end = env.get_state()
    return abs(end["box_angle"]), float(np.linalg.norm(end["agent_xy"] - end["box_xy"]))


def test_a_slippery_box_turns_away_and_loses_the_pusher_a_grippy_box_follows():
    reach = PushBoxEnv.box_size / 2 + PushBoxEnv.agent_radius  # centre gap while touching a face
    angle, gap = off_centre_push(0.8)
    assert angle < 0.6 and gap < reach + 0.01, (angle, gap)  # friction holds the face: still pushing
    angle, gap = off_centre_push(0.05)
    assert angle > 1.0 and gap > reach + 0.04, (angle, gap)  # turned away and left behind


def test_the_expert_pushes_a_slippery_box_home_from_behind():
    env = PushBoxEnv(horizon=100, start="behind", box_friction=0.05)
    assert all(expert_episode(env, seed)[1]["is_success"] for seed in range(20))


@pytest.mark.parametrize("value", [-0.1, 2.5, float("nan"), float("inf")])
def test_out_of_range_friction_is_a_value_error_naming_it(value):
    with pytest.raises(ValueError, match=r"box_friction must be a number in \[0, 2\]"):
        PushBoxEnv(box_friction=value)


@pytest.mark.parametrize("value", ["0.1", True, [0.1]])
def test_non_number_friction_is_a_type_error_naming_it(value):
    with pytest.raises(TypeError, match="box_friction must be a number in"):
        PushBoxEnv(box_friction=value)
