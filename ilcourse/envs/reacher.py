"""Reacher: a MuJoCo 2-link planar arm that must touch a target, and its scripted expert.

The arm (``assets/reacher.xml``) is Gymnasium's Reacher arm: a shoulder joint ``q[0]`` and
an elbow joint ``q[1]`` (limited to [-3, 3] rad), links of 0.1 m and 0.11 m, two torque
motors. One env step applies the torques for ``frame_skip = 2`` physics steps of 0.01 s,
so ``dt = 0.02`` s, as in Gymnasium's Reacher-v5 (which integrates with RK4; we use
MuJoCo's Euler, about 3x cheaper per step: see the notes at the top of the MJCF).

Observation (10 floats, see ``OBS_LAYOUT``), as in Reacher-v5::

    [cos q0, cos q1, sin q0, sin q1, target_x, target_y, dq0, dq1,
     fingertip_x - target_x, fingertip_y - target_y]

Action: two torques in [-1, 1] (scaled by the motors' gear of 200). Larger values are
clipped to [-1, 1]; the reward is computed on the clipped torques. An action of the wrong
shape, or with NaN or inf, raises ValueError.

Reward (Reacher-v5): ``r_t = -||fingertip - target|| - 0.1 * ||a_t||^2``.

Episodes last ``horizon`` steps (default 100 = 2 s; ``truncated`` is True at the last step,
``terminated`` is always False: touching the target does not end the episode).
With ``n_targets = k`` the target jumps to a new random place every ``horizon / k`` steps,
so a policy must keep making correct moves for the whole horizon: this is where the
compounding errors of behaviour cloning show.

Success: a target counts as *reached* when the fingertip comes within ``tolerance``
(default 0.01 m) of it while it is the current target. ``info['is_success']`` is True at a
step when the fingertip is within ``tolerance`` of the target it is aiming at and every
earlier target was reached in its own time window. Read it at the last step: it then means
"reached every target in turn, and is on the final one" (touching a target by chance and
flailing on does not count). ``info`` also holds ``distance`` (to the target the step aimed
at), ``target_index`` (of the target in the returned observation) and ``n_reached``.

Targets are drawn uniformly in the annulus 0.02 m <= ||target|| <= 0.2 m. Gymnasium draws
them in the disc of radius 0.2 m; we leave out the 2 cm around the shoulder because the
elbow limit keeps the fingertip at least 1.8 cm from it, and every target should be
reachable.

State: ``state = env.get_state()`` is a dict (time step, joint angles and velocities, MuJoCo's
solver warm start, the episode's targets and which were reached); ``obs = env.set_state(state)``
restores it exactly, changed or not, without taking a step.

The expert ``ReacherExpert`` reads only the observation and the arm's fixed geometry:
inverse kinematics for the joint angles that put the fingertip on the target, then a PD
controller on the joint angles.
"""

from __future__ import annotations

import math
import os
from importlib import resources

import gymnasium as gym
import numpy as np

from ilcourse.envs import check_state
from ilcourse.envs.shapes import Shape, mujoco_shapes
from ilcourse.utils import choose_mujoco_gl  # noqa: E402

choose_mujoco_gl()  # also done by `import ilcourse`; repeated for `import ilcourse.envs.reacher`
import mujoco  # noqa: E402  (MUJOCO_GL must be set before this import)


def gl_backend() -> str:
    """The OpenGL backend MuJoCo loaded when it was first imported: 'egl', 'osmesa', 'glfw'
    ..., or 'none' if the one MUJOCO_GL asked for could not be loaded."""
    name = getattr(mujoco, "GLContext", type(None)).__module__.split(".")[-1]
    # A backend that fails to load is replaced by a placeholder defined in gl_context.
    return "none" if name in ("gl_context", "builtins") else name


OBS_LAYOUT = {
    "cos_q": slice(0, 2),
    "sin_q": slice(2, 4),
    "target": slice(4, 6),
    "qvel": slice(6, 8),
    "fingertip_minus_target": slice(8, 10),
}
OBS_DIM = 10
CONTROL_COST_WEIGHT = 0.1  # Reacher-v5's reward_control_weight
TARGET_RADIUS_RANGE = (0.02, 0.2)  # targets are drawn uniformly in this annulus (m)


def _vector(name: str, value, size: int) -> np.ndarray:
    """``value`` as a float array of shape ``(size,)``; ValueError naming ``name`` otherwise.

    Kept to plain numpy and ``math`` calls because ``step`` runs it at every step.
    """
    values = np.asarray(value, dtype=np.float64)
    if values.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {values.shape}")
    if not all(math.isfinite(v) for v in values.tolist()):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {values!r}")
    return values


def model_xml_path() -> str:
    """Path of the arm's MJCF file (``ilcourse/envs/assets/reacher.xml``); every ``ReacherEnv``
    loads it into ``env.model`` (a ``mujoco.MjModel``), which 3D replays draw."""
    return str(resources.files("ilcourse.envs").joinpath("assets", "reacher.xml"))


def qpos_from_obs(obs) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(q, target)`` from an observation: joint angles ``q = atan2(sin q, cos q)``
    in (-pi, pi] and the target's ``(x, y)``."""
    obs = _vector("obs", obs, OBS_DIM)
    q = np.arctan2(obs[OBS_LAYOUT["sin_q"]], obs[OBS_LAYOUT["cos_q"]])
    return q, obs[OBS_LAYOUT["target"]].copy()


def forward_kinematics(q, link_lengths) -> np.ndarray:
    """Fingertip ``(x, y)`` for joint angles ``q``:
    ``p = l1 (cos q0, sin q0) + l2 (cos(q0 + q1), sin(q0 + q1))``."""
    q = _vector("q", q, 2)
    l1, l2 = link_lengths
    return np.array(
        [
            l1 * math.cos(q[0]) + l2 * math.cos(q[0] + q[1]),
            l1 * math.sin(q[0]) + l2 * math.sin(q[0] + q[1]),
        ]
    )


def _wrap(angle: float) -> float:
    """Angle in [-pi, pi): the shoulder turns freely, so q and q + 2 pi are the same pose."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def inverse_kinematics(target, link_lengths, elbow_limit: float = 3.0, q_current=None):
    """Joint angles ``q`` whose fingertip ``forward_kinematics(q)`` is on ``target``.

    Law of cosines for the elbow, then the shoulder angle that turns the arm onto the target:

        cos q1 = (r^2 - l1^2 - l2^2) / (2 l1 l2),    r = ||target||
        q0     = atan2(y, x) - atan2(l2 sin q1, l1 + l2 cos q1)

    Two elbow branches, ``+q1`` and ``-q1``, reach the same point: we return the one
    nearest to ``q_current`` (shoulder distance measured modulo 2 pi), or ``q1 >= 0`` when
    ``q_current`` is None. A target out of reach (too far, or closer to the shoulder than
    the elbow limit allows) gets the reachable point nearest to it: ``cos q1`` is clipped to
    ``[cos(elbow_limit), 1]`` and the arm still points at the target.
    """
    x, y = _vector("target", target, 2).tolist()
    if q_current is None:
        q0, q1 = None, None
    else:
        q0, q1 = _vector("q_current", q_current, 2).tolist()
    l1, l2 = link_lengths
    return np.array(_ik(x, y, l1, l2, elbow_limit, q0, q1))


def _ik(x, y, l1, l2, elbow_limit, q0=None, q1=None) -> tuple[float, float]:
    """``inverse_kinematics`` on plain floats (the expert calls it at every step)."""
    cos_elbow = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    elbow = math.acos(min(max(cos_elbow, math.cos(elbow_limit)), 1.0))
    direction = math.atan2(y, x)
    best: tuple[float, float] | None = None
    best_distance = math.inf
    for branch in (elbow, -elbow):
        shoulder = _wrap(direction - math.atan2(l2 * math.sin(branch), l1 + l2 * math.cos(branch)))
        if q0 is None:
            return shoulder, branch
        distance = abs(_wrap(shoulder - q0)) + abs(branch - q1)
        if distance < best_distance:
            best, best_distance = (shoulder, branch), distance
    assert best is not None, "q_current must be finite"  # a finite distance beats math.inf
    return best


class ReacherEnv(gym.Env):
    """MuJoCo 2-link arm reaching ``n_targets`` targets in turn within ``horizon`` steps.

    Args:
        horizon: episode length T in steps (dt = 0.02 s); default 100 (Gymnasium uses 50).
        n_targets: number of targets per episode; the target jumps every horizon / n_targets
            steps (horizon must be a multiple of n_targets).
        tolerance: distance (m) between fingertip and target centres that counts as reached.
        render_mode: None or ``"rgb_array"`` (a top-down ``(240, 320, 3)`` uint8 image).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    OBS_LAYOUT = OBS_LAYOUT  # name -> slice of the observation (module docstring)
    OBS_DIM = OBS_DIM

    def __init__(self, horizon=100, n_targets=1, tolerance=0.01, render_mode=None):
        for name, value in (("horizon", horizon), ("n_targets", n_targets)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise TypeError(f"{name} must be an int, got {type(value).__name__} ({value!r})")
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if horizon % n_targets != 0:
            raise ValueError(
                f"horizon must be a multiple of n_targets, got horizon={horizon}, "
                f"n_targets={n_targets}"
            )
        if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a finite number > 0, got {tolerance!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.horizon = int(horizon)
        self.n_targets = int(n_targets)
        self.steps_per_target = self.horizon // self.n_targets
        self.tolerance = float(tolerance)
        self.render_mode = render_mode

        self.model = mujoco.MjModel.from_xml_path(model_xml_path())
        self.data = mujoco.MjData(self.model)
        self.frame_skip = 2
        self.dt = self.frame_skip * self.model.opt.timestep

        # The arm's fixed geometry, read from the MJCF (the expert and 3D replays use it).
        self.link_lengths = (
            float(self.model.body("body1").pos[0]),  # shoulder -> elbow
            float(self.model.body("fingertip").pos[0]),  # elbow -> fingertip
        )
        self.elbow_limit = float(self.model.jnt_range[self.model.joint("joint1").id][1])
        self.geom_sizes = {
            name: float(self.model.geom(name).size[0])  # radius of each capsule / sphere
            for name in ("root", "link0", "link1", "fingertip", "target")
        }

        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64)
        self._renderer = None
        self._targets = np.zeros((self.n_targets, 2))
        self._target, self._target_index = (0.0, 0.0), 0
        self._reached = [False] * self.n_targets
        self._t = 0

    # ---------------------------------------------------------------- helpers
    def forward_kinematics(self, q) -> np.ndarray:
        """Fingertip ``(x, y)`` of this arm at joint angles ``q``."""
        return forward_kinematics(q, self.link_lengths)

    def _sample_targets(self) -> np.ndarray:
        # Uniform in the annulus: radius^2 uniform, angle uniform.
        r_min, r_max = TARGET_RADIUS_RANGE
        radius = np.sqrt(self.np_random.uniform(r_min**2, r_max**2, size=self.n_targets))
        angle = self.np_random.uniform(-np.pi, np.pi, size=self.n_targets)
        return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)

    def _obs(self) -> np.ndarray:
        # Fingertip by analytic forward kinematics of the current joint angles: after mj_step
        # MuJoCo's site positions still describe the state *before* the last physics step.
        q0, q1 = self.data.qpos.tolist()
        dq0, dq1 = self.data.qvel.tolist()
        l1, l2 = self.link_lengths
        tx, ty = self._target
        dx = l1 * math.cos(q0) + l2 * math.cos(q0 + q1) - tx
        dy = l1 * math.sin(q0) + l2 * math.sin(q0 + q1) - ty
        return np.array(
            [math.cos(q0), math.cos(q1), math.sin(q0), math.sin(q1), tx, ty, dq0, dq1, dx, dy]
        )

    def _set_target(self, index: int) -> None:
        self._target_index = index
        self._target = tuple(self._targets[index].tolist())
        self.data.mocap_pos[0, :2] = self._target  # moves the red sphere in renders

    # ---------------------------------------------------------------- Gymnasium API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        # Same start distribution as Reacher-v5: joints near 0, almost at rest.
        qpos = self.np_random.uniform(-0.1, 0.1, size=2)
        qvel = self.np_random.uniform(-0.005, 0.005, size=2)
        obs = self._restore({
            "t": 0,
            "qpos": qpos,
            "qvel": qvel,
            "qacc_warmstart": np.zeros(2),
            "targets": self._sample_targets(),
            "reached": np.zeros(self.n_targets, dtype=bool),
        })
        distance = math.hypot(obs[8], obs[9])
        return obs, {"distance": distance, "target_index": 0, "n_reached": 0, "is_success": False}

    # ---------------------------------------------------------------- state API
    def state_fields(self) -> dict:
        """The fields of ``get_state()`` and their shapes."""
        return {
            "t": ("int", 0, self.horizon),
            "qpos": (2,),
            "qvel": (2,),
            "qacc_warmstart": (2,),
            "targets": (self.n_targets, 2),
            "reached": ("bool", self.n_targets),
        }

    def get_state(self) -> dict:
        """The complete state of the episode, as a plain dict (copies, safe to modify):

        - ``t`` (int): env steps taken in this episode. The current target is
          ``targets[min(t // (horizon // n_targets), n_targets - 1)]``;
        - ``qpos`` (2,): joint angles (shoulder, elbow) in rad; ``qvel`` (2,): their velocities;
        - ``qacc_warmstart`` (2,): MuJoCo's warm start for its constraint solver (the joint
          accelerations of the last physics step). It only matters while the elbow presses on
          its limit; when you build a state by hand, zeros are fine;
        - ``targets`` (n_targets, 2): every target of the episode, in order (x, y in m);
        - ``reached`` (n_targets,) bool: which targets were reached in their own time window.

        ``set_state(get_state())`` is an exact restore: MuJoCo's state is all in these fields.
        """
        return {
            "t": self._t,
            "qpos": self.data.qpos.copy(),
            "qvel": self.data.qvel.copy(),
            "qacc_warmstart": self.data.qacc_warmstart.copy(),
            "targets": self._targets.copy(),
            "reached": np.array(self._reached, dtype=bool),
        }

    def set_state(self, state: dict) -> np.ndarray:
        """Put the arm in ``state`` (a ``get_state()`` dict) and return its observation.

        No step is taken: the observation is that of ``state`` itself. From the same state the
        same actions give the same observations and rewards, bit for bit, whether the env was
        restored or not. Raises ValueError naming the field for an unknown or missing field, a
        wrong shape, a non-finite number or ``t`` outside [0, horizon].
        """
        return self._restore(check_state(state, self.state_fields()))

    def _restore(self, state: dict) -> np.ndarray:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = state["qpos"]
        self.data.qvel[:] = state["qvel"]
        self.data.qacc_warmstart[:] = state["qacc_warmstart"]
        self._targets = np.array(state["targets"], dtype=np.float64)
        self._reached = [bool(r) for r in state["reached"]]
        self._t = int(state["t"])
        self._set_target(min(self._t // self.steps_per_target, self.n_targets - 1))
        mujoco.mj_forward(self.model, self.data)
        return self._obs()

    def step(self, action):
        u0, u1 = _vector("action", action, 2).tolist()
        # Torques are clipped to the motors' range [-1, 1]; the reward sees the clipped ones.
        u0, u1 = min(max(u0, -1.0), 1.0), min(max(u1, -1.0), 1.0)
        self.data.ctrl[:] = (u0, u1)
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self._t += 1

        # Reward and success are measured against the target the action was aimed at.
        obs = self._obs()
        distance = math.hypot(obs[8], obs[9])
        reward = -distance - CONTROL_COST_WEIGHT * (u0 * u0 + u1 * u1)
        on_target = distance < self.tolerance
        if on_target:
            self._reached[self._target_index] = True
        is_success = on_target and all(self._reached[: self._target_index])
        next_index = min(self._t // self.steps_per_target, self.n_targets - 1)
        if next_index != self._target_index:  # the target jumps to its next place
            self._set_target(next_index)
            obs = self._obs()

        info = {
            "distance": distance,
            "target_index": self._target_index,
            "n_reached": sum(self._reached),
            "is_success": is_success,
        }
        truncated = self._t >= self.horizon
        return obs, reward, False, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None  # Gymnasium convention: render() does nothing without a render_mode
        if self._renderer is None:
            # Shadows cost ~10x in software rendering and add nothing to a top-down view.
            self.model.vis.quality.shadowsize = 0
            try:
                self._renderer = mujoco.Renderer(self.model, height=240, width=320)
            except Exception as err:
                raise RuntimeError(
                    f"MuJoCo could not open an OpenGL context (backend {gl_backend()}, "
                    f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {err}. Headless Linux "
                    "needs EGL or OSMesa (Debian: apt-get install libegl1 or libosmesa6), "
                    "and MUJOCO_GL=egl (or osmesa) set before mujoco is first imported: "
                    "import ilcourse.envs.reacher before mujoco."
                ) from err
        # Positions only (no dynamics), so rendering never changes the trajectory.
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self._renderer.update_scene(self.data, camera="top")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ what the package asks a task
    def make_expert(self, kp: float = 2.0, kd: float = 0.15) -> ReacherExpert:
        """The scripted expert of this task (``ReacherExpert``; ``ilcourse.experts.expert_for``)."""
        return ReacherExpert(self, kp=kp, kd=kd)

    def replay_shapes(self, obs) -> list[Shape]:
        """The arm and the target at each row of the observations ``obs`` (F, obs_dim), for a
        replay: obs -> joint angles (``qpos_from_obs``) -> MuJoCo's geom poses (``mujoco_shapes``)."""
        q_and_target = [qpos_from_obs(o) for o in obs]
        qpos = np.array([q for q, _ in q_and_target])
        # The target is a mocap body: its (x, y) from the observation, its height from the model.
        target_z = self.model.body_pos[self.model.body("target").id, 2]
        mocap = np.array([[[x, y, target_z]] for _, (x, y) in q_and_target])
        return mujoco_shapes(self.model, qpos, mocap)


class ReacherExpert:
    """Scripted expert ``pi_expert(s)``: inverse kinematics, then PD control on joint angles.

        q*  = inverse_kinematics(target, nearest elbow branch to q)
        a   = clip(k_p * (q* - q) - k_d * dq, -1, 1)        (shoulder error taken mod 2 pi)

    The plant is gravity-free and each joint is close to a unit inertia (armature 1)
    driven by 200 a with damping 1, so, while the torque is not clipped, each joint error e
    follows ``e'' = -200 k_p e - (200 k_d + 1) e'``. The defaults k_p = 2, k_d = 0.15 give a
    natural frequency of 20 rad/s and a damping ratio of 0.78: the fingertip reaches a
    target in 10 steps on average (at most 12 over 200 episodes). The velocity term
    ``k_d dq`` also brakes early when the torque saturates, so the arm does not overshoot.

    It reads only the observation and the arm's fixed geometry, so it can be asked for an
    action at any state, including states it would never visit itself (DAgger does that).
    """

    def __init__(self, env, kp: float = 2.0, kd: float = 0.15):
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, ReacherEnv):
            raise TypeError(f"env must be a ReacherEnv, got {type(base).__name__}")
        self.link_lengths: tuple[float, float] = base.link_lengths
        self.elbow_limit = base.elbow_limit
        self.kp = float(kp)
        self.kd = float(kd)

    def __call__(self, obs) -> np.ndarray:
        obs = _vector("obs", obs, OBS_DIM)
        cos0, cos1, sin0, sin1, tx, ty, dq0, dq1 = obs[:8].tolist()
        q0, q1 = math.atan2(sin0, cos0), math.atan2(sin1, cos1)
        q0_star, q1_star = _ik(tx, ty, *self.link_lengths, self.elbow_limit, q0, q1)
        a0 = self.kp * _wrap(q0_star - q0) - self.kd * dq0
        a1 = self.kp * (q1_star - q1) - self.kd * dq1
        return np.array([min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)], dtype=np.float32)
