"""3D replays (ilcourse.viz.replay, .scene; ilcourse.envs.shapes): MuJoCo geoms -> shapes, each
task's own shapes, the offline page and the matplotlib fallback (ilcourse.viz.plots.replay_page)."""

import base64
import html
import re

import mujoco
import numpy as np
import pytest
import umsgpack

from ilcourse.envs.pushbox import PushBoxEnv
from ilcourse.envs.reacher import OBS_LAYOUT
from ilcourse.envs.shapes import Shape, mujoco_shapes
from ilcourse.envs.steer import SteerEnv
from ilcourse.envs.tabular import gridworld
from ilcourse.viz import replay as rp
from ilcourse.viz.scene import GHOST_RGBA

TINY_MJCF = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.25 0.1" rgba="1 1 1 1"/>
    <geom name="hidden" type="sphere" size="0.1" rgba="1 1 1 0"/>
    <body name="arm" pos="0 0 0.1">
      <joint name="hinge" type="hinge" axis="0 0 1"/>
      <geom name="link" type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" rgba="1 0 0 1"/>
      <geom name="tip" type="box" pos="0.2 0 0" size="0.01 0.02 0.03"/>
      <geom name="post" type="cylinder" pos="0 0 0" size="0.005 0.04"/>
    </body>
  </worldbody>
</mujoco>
"""


def _commands(page: str) -> list[dict]:
    """Decode the meshcat commands that the page replays (base64 msgpack data: URLs)."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def _clips(page: str) -> dict:
    (anim,) = [c for c in _commands(page) if c["type"] == "set_animation"]
    return {
        a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]} for a in anim["animations"]
    }


# ------------------------------------------------------------------ MuJoCo geoms -> shapes


def test_mujoco_shapes_sizes_kinds_and_poses():
    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    shapes = {s.name: s for s in mujoco_shapes(model, [[0.0], [np.pi / 2]])}
    assert sorted(shapes) == ["floor", "link", "post", "tip"]  # alpha 0 is not drawn
    floor, link, tip, post = (shapes[n] for n in ("floor", "link", "tip", "post"))
    # The plane is a thin slab whose top face is z = 0; world geoms are drawn once.
    assert floor.kind == "box" and floor.shared and floor.poses.shape == (1, 4, 4)
    assert floor.size[:2] == (0.5, 0.25)
    np.testing.assert_allclose(floor.poses[0, 2, 3], -floor.size[2])
    assert link.kind == "capsule" and link.size == pytest.approx((0.01, 0.1))
    assert link.rgba == (1.0, 0.0, 0.0, 1.0) and not link.shared
    assert tip.kind == "box" and tip.size == pytest.approx((0.01, 0.02, 0.03))
    assert post.kind == "cylinder" and post.size == pytest.approx((0.005, 0.04))
    # Forward kinematics: at q = pi/2 the tip at 0.2 along x has swung onto the y axis.
    np.testing.assert_allclose(tip.poses[0, :3, 3], [0.2, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(tip.poses[1, :3, 3], [0.0, 0.2, 0.1], atol=1e-12)
    # The capsule's axis (local z) points along the link: x at q = 0, y at q = pi/2.
    np.testing.assert_allclose(np.abs(link.poses[0, :3, 2]), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.abs(link.poses[1, :3, 2]), [0, 1, 0], atol=1e-12)


def test_mujoco_shapes_rejects_wrong_qpos_shape():
    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    with pytest.raises(ValueError, match=r"qpos_seq must have shape \(F, 1\), got \(3, 2\)"):
        mujoco_shapes(model, np.zeros((3, 2)))


def test_cylinder_turned_from_threejs_y_onto_mujoco_z():
    shape = Shape("c", "capsule", (0.01, 0.05), (1, 1, 1, 1), np.eye(4)[None])
    (_, offset), (_, cap_a), (_, cap_b) = rp._geometry(shape)
    np.testing.assert_allclose(offset[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose([cap_a[2, 3], cap_b[2, 3]], [0.05, -0.05])


# ------------------------------------------------------------------ the offline page


def test_reacher_replay_animates_learner_and_ghost_expert(reacher_pair):
    env, learner, expert = reacher_pair
    page = rp.replay(learner, env, expert=expert).page
    clips = _clips(page)
    moving = ["link0", "link1", "fingertip", "target"]
    assert sorted(clips) == sorted(
        f"/meshcat/{role}/{n}" for role in ("learner", "expert") for n in moving
    )
    # One key per observation; the fingertip's world position is the one in the observation.
    keys = clips["/meshcat/learner/fingertip"][".position"]
    assert len(keys) == 21
    obs = learner.obs
    tip = obs[:, OBS_LAYOUT["fingertip_minus_target"]] + obs[:, OBS_LAYOUT["target"]]
    np.testing.assert_allclose([k["value"][:2] for k in keys], tip, atol=1e-6)
    # The expert is the translucent ghost; the learner keeps the model's colours.
    materials = {
        c["path"]: c["object"]["materials"][0]
        for c in _commands(page)
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/")
    }
    ghost = materials["/meshcat/expert/link0/part0"]
    assert ghost["transparent"] and ghost["opacity"] == pytest.approx(GHOST_RGBA[3])
    solid = materials["/meshcat/learner/link0/part0"]
    assert not solid["transparent"] and solid["color"] == rp._hex((0.0, 0.4, 0.6))
    # Scenery (floor, walls) is drawn once, not once per trajectory.
    assert "/meshcat/scene/ground/part0" in materials
    assert not any(p.startswith("/meshcat/expert/ground") for p in materials)


def test_page_is_self_contained_and_fetches_nothing_from_the_network(reacher_pair):
    env, learner, _ = reacher_pair
    page = rp.replay(learner.obs, env).page
    assert "MeshCat.Viewer" in page and len(page) > 800_000  # meshcat's JS is inlined
    assert not re.search(r"<(script|link|img|iframe)[^>]*(src|href)=", page)
    urls = set(re.findall(r"https?://[^\s\"')]+", page))
    assert urls <= {"http://www.w3.org/1999/xhtml"}  # an XML namespace name, never fetched


def test_replay_displays_inline_as_escaped_srcdoc_and_exports(reacher_pair, tmp_path):
    env, learner, expert = reacher_pair
    path = tmp_path / "sub" / "reacher.html"
    result = rp.replay(learner, env, expert=expert, html_path=path)
    from IPython.display import HTML

    assert isinstance(result, HTML)
    srcdoc = re.fullmatch(
        r'<div><iframe srcdoc="([^"]*)" style=.*</iframe></div>', result._repr_html_(), flags=re.S
    ).group(1)
    assert html.unescape(srcdoc) == result.page
    assert path.read_text(encoding="utf-8") == result.page
    assert result.export_html(tmp_path / "again.html").read_text(encoding="utf-8") == result.page


def test_matplotlib_fallback_is_a_top_down_jshtml_animation(reacher_pair):
    env, learner, expert = reacher_pair
    page = rp.replay(learner, env, expert=expert, backend="matplotlib").page
    assert "new Array(21)" in page and page.count("data:image/png") == 21
    assert not re.search(r"https?://", page)  # to_jshtml's CDN icon font is removed
    assert "fa fa-" not in page and "&#9654;" in page


def test_pushbox_replay_reads_positions_from_the_observation():
    env = PushBoxEnv(horizon=5, obstacle=True, blocked_side="left")
    obs, _ = env.reset(seed=1)
    obs_seq = [obs] + [env.step(np.array([1.0, 0.0]))[0] for _ in range(5)]
    obs_seq = np.array(obs_seq, dtype=np.float64)
    shapes = {s.name: s for s in env.replay_shapes(obs_seq)}
    L = PushBoxEnv.OBS_LAYOUT
    np.testing.assert_allclose(shapes["agent"].poses[:, :2, 3], obs_seq[:, L["agent_xy"]])
    np.testing.assert_allclose(shapes["box"].poses[:, :2, 3], obs_seq[:, L["box_xy"]])
    np.testing.assert_allclose(shapes["box"].poses[:, :2, 0], obs_seq[:, L["box_rot"]], atol=1e-6)
    assert shapes["agent"].size[0] == env.agent_radius
    assert shapes["box"].size[:2] == (env.box_size / 2, env.box_size / 2)
    assert shapes["goal"].size[0] == env.goal_tolerance
    assert shapes["obstacle"].size[0] == env.obstacle_radius
    assert "blocked_wall" in shapes and {"edge0", "edge3"} <= set(shapes)
    page = rp.replay(obs_seq, env, expert=obs_seq).page
    assert "/meshcat/expert/box" in _clips(page)


def test_replay_errors_name_the_argument(reacher_pair):
    env, learner, _ = reacher_pair
    with pytest.raises(
        ValueError,
        match=r"learner must be a Trajectory or an obs array of shape "
        r"\(T\+1, 10\), got shape \(21, 3\)",
    ):
        rp.replay(learner.obs[:, :3], env)
    with pytest.raises(ValueError, match=r"expert must be .* got shape \(10,\)"):
        rp.replay(learner, env, expert=learner.obs[0])
    with pytest.raises(ValueError, match="backend must be 'meshcat' or 'matplotlib', got 'vtk'"):
        rp.replay(learner, env, backend="vtk")
    with pytest.raises(ValueError, match=r"learner_color must be 3 or 4 numbers in \[0, 1\]"):
        rp.replay(learner, env, learner_color=(255, 0, 255))
    with pytest.raises(TypeError, match=r"env must be an ilcourse task that draws itself .*builtins\.dict"):
        rp.replay(learner, {})
    with pytest.raises(TypeError, match="env must be a task whose bodies have positions .*got a TabularMDP"):
        rp.replay(np.zeros((3, 1)), gridworld())


def test_steer_replay_reads_positions_from_the_observation_and_draws_the_obstacle_once():
    env = SteerEnv(obstacle=True)
    obs, _ = env.reset(seed=2)
    obs_seq = np.array([obs] + [env.step(np.array([0.5, 0.5]))[0] for _ in range(4)], dtype=np.float64)
    shapes = {s.name: s for s in env.replay_shapes(obs_seq)}
    L = SteerEnv.OBS_LAYOUT
    np.testing.assert_allclose(shapes["agent"].poses[:, :2, 3], obs_seq[:, L["agent_xy"]])
    np.testing.assert_allclose(shapes["goal"].poses[:, :2, 3], obs_seq[:1, L["goal_xy"]])
    assert shapes["obstacle"].poses.shape == (1, 4, 4) and shapes["obstacle"].size[0] == env.obstacle_radius
    assert shapes["floor"].shared and {f"edge{i}" for i in range(4)} <= set(shapes)
    open_env = SteerEnv()
    open_obs, _ = open_env.reset(seed=2)
    assert "obstacle" not in {s.name for s in open_env.replay_shapes(open_obs[None])}
    # A Gymnasium id works as the env, and the page animates the agent of both roles.
    clips = _clips(rp.replay(obs_seq, "ilcourse/Steer-v0", expert=obs_seq[::-1]).page)
    assert {"/meshcat/learner/agent", "/meshcat/expert/agent"} <= set(clips)

