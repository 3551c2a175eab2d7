"""Every task owns its knowledge: ``env.make_expert(**kwargs)`` is its scripted expert (what
``expert_for`` returns) and ``env.replay_shapes(obs)`` its replay geometry (what ``replay``
draws). A new task needs only its own class: no line of ``experts`` or ``viz`` changes."""

import re

import gymnasium as gym
import numpy as np
import pytest

import ilcourse.envs  # noqa: F401  (registers the ids)
from ilcourse.data import rollout
from ilcourse.envs.pushbox import PushBoxExpert
from ilcourse.envs.reacher import ReacherExpert
from ilcourse.envs.shapes import KINDS, Shape, pose
from ilcourse.envs.steer import SteerExpert
from ilcourse.envs.tabular import TabularPolicy, cliff_chain, gridworld
from ilcourse.experts import expert_for
from ilcourse.viz.replay import replay

TASK_IDS = sorted(k for k in gym.registry if k.startswith("ilcourse/"))
EXPERT_CLASS = {"ilcourse/PushBox-v0": PushBoxExpert, "ilcourse/Reacher-v0": ReacherExpert,
                "ilcourse/Steer-v0": SteerExpert}


def test_every_registered_task_is_listed_here():
    assert TASK_IDS == sorted(EXPERT_CLASS)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_expert_for_is_the_tasks_own_expert_and_its_shapes_are_plain_data(env_id):
    env = gym.make(env_id)  # wrapped: expert_for and replay unwrap it
    pi = expert_for(env)
    assert type(pi) is EXPERT_CLASS[env_id]
    (traj,) = rollout(env, pi, 1, seed=0, max_steps=6)
    twin = env.unwrapped.make_expert()
    np.testing.assert_array_equal(np.array([twin(o) for o in traj.obs[:-1]]), traj.acts)
    shapes = env.unwrapped.replay_shapes(traj.obs)
    assert shapes and all(isinstance(s, Shape) and s.kind in KINDS for s in shapes)
    for s in shapes:
        assert len(s.rgba) == 4 and all(0 <= c <= 1 for c in s.rgba)
        assert s.poses.shape in ((1, 4, 4), (len(traj.obs), 4, 4)), (s.name, s.poses.shape)
        assert not (s.shared and len(s.poses) > 1), s.name  # scenery does not move
    assert any(len(s.poses) == len(traj.obs) for s in shapes)  # something moves with the episode
    env.close()


def test_expert_keyword_arguments_reach_the_tasks_expert():
    pushbox = gym.make("ilcourse/PushBox-v0", obstacle=True)
    assert expert_for(pushbox, side="right").side == "right"
    assert expert_for(gym.make("ilcourse/Steer-v0"), split_distance=0.3).split_distance == 0.3
    assert expert_for(gym.make("ilcourse/Reacher-v0"), kp=1.5).kp == 1.5
    with pytest.raises(TypeError, match="side_of_the_road"):
        expert_for(pushbox, side_of_the_road="left")


def test_a_tabular_mdp_gives_its_dp_expert_and_has_no_replay_geometry():
    mdp = cliff_chain()
    pi = expert_for(mdp)
    assert isinstance(pi, TabularPolicy)
    np.testing.assert_array_equal(pi.actions, mdp.make_expert().actions)
    short = gridworld()
    np.testing.assert_array_equal(expert_for(short, horizon=1).probs, short.make_expert(horizon=1).probs)
    with pytest.raises(TypeError, match="got a TabularMDP, whose states are indices"):
        mdp.replay_shapes(np.zeros((2, 1)))


def test_expert_for_names_the_argument_what_it_expected_and_what_it_got():
    with pytest.raises(TypeError, match=r"env must be an ilcourse task \(an env with a make_expert\(\) "
                                        r"method.*got gymnasium\.envs\.classic_control\.cartpole\."):
        expert_for(gym.make("CartPole-v1"))
    with pytest.raises(TypeError, match=r"env must be an ilcourse task .*got builtins\.str"):
        expert_for("ilcourse/PushBox-v0")


def test_importing_the_tabular_tasks_and_their_expert_door_loads_no_physics_engine():
    import subprocess
    import sys

    code = ("import sys; import ilcourse.experts, ilcourse.envs.tabular, ilcourse.envs.shapes; "
            "from ilcourse.experts import expert_for; from ilcourse.envs.tabular import cliff_chain; "
            "expert_for(cliff_chain()); print(sorted(m for m in ('mujoco', 'pymunk') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


class Dot(gym.Env):
    """A task defined outside the package: a dot on a line that its expert walks home to 0."""

    observation_space = gym.spaces.Box(-2.0, 2.0, (1,), dtype=np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float64)
    metadata = {"render_fps": 5}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1, 1, size=1)
        return self.x.copy(), {}

    def step(self, action):
        self.x = np.clip(self.x + 0.5 * np.asarray(action, dtype=np.float64), -2, 2)
        return self.x.copy(), -abs(float(self.x[0])), False, False, {}

    def make_expert(self, gain: float = 1.0):
        return lambda obs: np.clip(-gain * np.asarray(obs, dtype=np.float64), -1, 1)

    def replay_shapes(self, obs):
        obs = np.asarray(obs, dtype=np.float64)
        return [Shape("dot", "sphere", (0.1,), (1.0, 0.0, 0.0, 1.0),
                      np.array([pose((o[0], 0.0, 0.1)) for o in obs]))]


def test_a_new_task_needs_only_its_own_class():
    env = Dot()
    pi = expert_for(env, gain=2.0)
    np.testing.assert_allclose(pi(np.array([0.25])), [-0.5])
    (traj,) = rollout(env, pi, 1, seed=0, max_steps=4)
    page = replay(traj, env, expert=traj.obs[::-1]).page
    assert "MeshCat.Viewer" in page
    top_down = replay(traj, env, backend="matplotlib").page
    assert top_down.count("data:image/png") == len(traj.obs)


def test_the_task_contracts_break_when_a_tabular_task_or_the_scene_reaches_up(tmp_path):
    """import-linter (pyproject.toml) catches expert_for importing a physics task and the scene
    importing the page recorder; run on a copy of the package, as tests/test_imports.py does."""
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        from conftest import skip_or_fail

        skip_or_fail("lint-imports (import-linter) is not installed: pip install import-linter")
    shutil.copytree(root / "ilcourse", tmp_path / "ilcourse",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "assets"))
    shutil.copy(root / "pyproject.toml", tmp_path / "pyproject.toml")
    for path, line in (("experts.py", "from ilcourse.envs import reacher"),
                       ("viz/scene.py", "from ilcourse.viz import replay")):
        file = tmp_path / "ilcourse" / path
        file.write_text(file.read_text() + f"\n{line}  # noqa: E402,F401\n")
    out = subprocess.run([str(exe), "--no-logo", "--no-cache", str(tmp_path / "pyproject.toml")],
                         cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(tmp_path)}, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode != 0
    assert re.search(r"\d+ kept, 2 broken", out.stdout), out.stdout  # these two contracts, no other
    assert "ilcourse.experts -> ilcourse.envs.reacher" in out.stdout, out.stdout
    assert "ilcourse.viz.scene -> ilcourse.viz.replay" in out.stdout, out.stdout
