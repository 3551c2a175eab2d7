"""PushBox: a disk pushes a square box to a goal, top-down 2D, simulated with pymunk.

The task the course uses to watch small action errors compound: a push that is a little
off-centre rotates the box and sends it sideways, so a policy that copies the expert only
approximately drifts into states the expert never showed it (covariate shift).

World (units are arena units, y points UP, the arena is the square [-1, 1] x [-1, 1]):

- the agent is a disk of radius ``agent_radius``, velocity-controlled: the action ``a`` in
  [-1, 1]^2 is the commanded velocity ``max_speed * a`` (out-of-range components are CLIPPED
  to [-1, 1]; wrong shape, NaN or inf raise ValueError). A joint with a bounded force
  (``drive_force``) drags the disk at that velocity, so walls and the obstacle stop it;
- the box is a square of side ``box_size``; its friction against the floor is a pivot joint
  and a gear joint to the static floor with bounded force (pymunk's "tank" example), so the
  box stops as soon as nobody pushes it;
- the box starts in the left half (x in [-0.65, -0.35]) and the goal lies in the right half
  (x in [0.35, 0.65]); both y in [-0.35, 0.35]; the box angle is uniform;
- ``obstacle=True`` puts a static disk (radius ``obstacle_radius``) between box and goal (at
  the midpoint, jittered by up to 0.03 across the line), so the box must go round one side;
- ``blocked_side='left'`` (or ``'right'``) also adds a wall from the obstacle to the arena
  edge on that side (left = counter-clockwise of the direction obstacle -> goal), so only
  the other side is open. The wall is ``blocked_wall(obstacle_xy, goal_xy, side)``.
- ``start`` chooses where the agent starts: ``'random'`` (the default) anywhere on the box's
  side of the arena, clear of the box, so the expert's episodes open by re-positioning behind
  the box; ``'behind'`` (needs ``obstacle=False``) already behind the box, on the line
  goal -> box at ``BEHIND_DISTANCE`` from its centre, so the expert (almost) only ever pushes
  and its demonstrations show (almost) no re-positioning. The
  layout (box, goal, angle) is the same for a seed under both; only the agent's start differs.
- ``box_friction`` is the friction coefficient of the box's surface (default 0.8, the class
  constant). pymunk multiplies the two shapes' coefficients, so the pusher-box contact has
  ``0.8 * box_friction``. With friction the pusher grips the face it pushes and drags the box
  along even when it pushes a little off the face's normal; a slippery box (say 0.05) can only
  be pushed along the normal of its face, so a face that turns a little turns the push with it
  and the pusher slides along the face towards a corner and off: pushing becomes a balancing
  act that needs constant small corrections (notebook 04b).

Episode: ``reset(seed=s)`` draws the layout from ``s`` (same seed, same observation, bit for
bit). The reward is ``r_t = -||box_{t+1} - goal||`` (minus the distance left after the step).
The episode TERMINATES on success, when the box centre is within ``goal_tolerance`` of the
goal (``info['is_success']``, set on every step), and is TRUNCATED after ``horizon`` steps.

State: ``state = env.get_state()`` is a dict (time step, agent and box positions, velocities
and angle, goal, obstacle); ``obs = env.set_state(state)`` restores it, changed or not, without
taking a step. Two envs set to the same state continue bit for bit alike under the same
actions (``PushBoxEnv.set_state`` says what pymunk's contact cache does to this).

Observation (float32, 13 numbers; ``PushBoxEnv.OBS_LAYOUT`` maps names to slices):

    agent_xy (2) | agent_vel (2, in units of max_speed) | box_xy (2) | box_rot (cos, sin) (2)
    | goal_xy (2) | obstacle_xy (2, zeros without obstacle) | obstacle_flag (1, 1.0 or 0.0)

With ``relative_obs=True`` (opt-in, for learners) 6 numbers are APPENDED, so the 13 above keep
their slices (``PushBoxEnv.RELATIVE_LAYOUT`` names them):

    box_minus_agent (2) | goal_minus_box (2) | |box - agent| (1) | |goal - box| (1)

The expert's pushing action is a function of these differences (the arena is the same
everywhere), so a small network fits it far more easily from them than from absolute
coordinates, where it must learn to subtract. They add no information: only a better basis.
"""

from __future__ import annotations

import math
import zlib

import gymnasium as gym
import numpy as np
import pymunk

from ilcourse.envs import check_state
from ilcourse.envs.arena import (
    SIDES,
    add_static_arena,
    add_velocity_drive,
    blocked_wall,
    draw_arena,
    draw_disk,
    edge_shapes,
    flat_poses,
    floor_shape,
    goal_and_obstacle_shapes,
    track_space,
)
from ilcourse.envs.shapes import Shape, wall
from ilcourse.utils import check_finite_array, check_number


class PushBoxEnv(gym.Env):
    """Push a box to a goal with a velocity-controlled disk (see the module docstring).

    Args:
        horizon: steps before truncation (T in the lecture), default 200.
        obstacle: put an obstacle between box and goal.
        blocked_side: None, 'left' or 'right'; adds a wall on that side of the obstacle
            (needs ``obstacle=True``).
        render_mode: None or 'rgb_array' (a ``render_size`` x ``render_size`` uint8 image).
        render_size: image side in pixels.
        relative_obs: append the 6 relative features of ``RELATIVE_LAYOUT`` to the observation
            (then ``self.OBS_DIM`` is 19 and ``self.OBS_LAYOUT`` includes them).
        goal_tolerance: success radius (default: the class constant, 0.05).
        start: ``'random'`` (default) or ``'behind'``: the agent's start (module docstring).
        box_friction: friction coefficient of the box's surface, a number in [0, 2] (default:
            the class constant, 0.8); low values make a slippery box (module docstring).

    Attributes read by the expert and the 3D replay: the geometry constants below
    (``arena_bounds``, ``agent_radius``, ``box_size``, ``obstacle_radius``, ``wall_radius``,
    ``goal_tolerance``) and, for the current episode, ``goal``, ``obstacle_xy`` (None without
    obstacle) and ``wall`` (the blocking wall's (start, end), or None).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    OBS_LAYOUT = {
        "agent_xy": slice(0, 2),
        "agent_vel": slice(2, 4),
        "box_xy": slice(4, 6),
        "box_rot": slice(6, 8),
        "goal_xy": slice(8, 10),
        "obstacle_xy": slice(10, 12),
        "obstacle_flag": slice(12, 13),
    }
    OBS_DIM = 13
    # Appended after the 13 numbers above when relative_obs=True.
    RELATIVE_LAYOUT = {
        "box_minus_agent": slice(13, 15),
        "goal_minus_box": slice(15, 17),
        "box_agent_distance": slice(17, 18),
        "goal_box_distance": slice(18, 19),
    }

    # Geometry (arena units) and physics constants; the 3D replay and the expert read these.
    arena_bounds = (-1.0, 1.0)  # both x and y
    agent_radius = 0.04
    box_size = 0.14  # side of the square
    obstacle_radius = 0.08
    wall_radius = 0.01  # half-thickness of the blocking wall
    goal_tolerance = 0.05
    box_friction = 0.8  # the box's surface; the pusher's is 0.8 too (pymunk multiplies them)
    # start='behind': the agent's centre this far behind the box centre, on the line goal -> box
    # (just beyond the reach of a box corner, box_size / sqrt(2) + agent_radius = 0.139).
    BEHIND_DISTANCE = 0.16
    STARTS = ("random", "behind")
    max_speed = 0.5  # arena units per second at |action| = 1
    dt = 0.1  # seconds per env step
    substeps = 5  # physics steps per env step
    agent_mass = 10.0  # heavy, so the commanded velocity wins against the box
    # Reaching v_max from rest within one physics step needs agent_mass * max_speed / h = 250;
    # twice that drives the disk at the commanded velocity while it pushes the box (whose floor
    # friction is floor_force = 2), and stays finite so that static contacts win.
    drive_force = 500.0
    box_mass = 0.5
    floor_force = 2.0  # max friction force of the floor on the box
    floor_torque = 0.05  # max friction torque of the floor on the box

    observation_space: gym.spaces.Box
    action_space: gym.spaces.Box

    def __init__(
        self,
        horizon: int = 200,
        obstacle: bool = False,
        blocked_side: str | None = None,
        render_mode: str | None = None,
        render_size: int = 128,
        relative_obs: bool = False,
        goal_tolerance: float | None = None,
        start: str = "random",
        box_friction: float | None = None,
    ):
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)):
            raise TypeError(f"horizon must be an int, got {type(horizon).__name__}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if blocked_side not in (None, *SIDES):
            raise ValueError(f"blocked_side must be None, 'left' or 'right', got {blocked_side!r}")
        if blocked_side is not None and not obstacle:
            raise ValueError(f"blocked_side={blocked_side!r} needs obstacle=True, got False")
        if start not in self.STARTS:
            raise ValueError(f"start must be 'random' or 'behind', got {start!r}")
        if start == "behind" and obstacle:
            raise ValueError("start='behind' needs obstacle=False (behind means on the line goal -> box)")
        self.start = start
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not isinstance(relative_obs, (bool, np.bool_)):
            raise TypeError(f"relative_obs must be a bool, got {type(relative_obs).__name__}")
        if goal_tolerance is not None:
            if isinstance(goal_tolerance, bool) or not isinstance(goal_tolerance, (int, float)):
                raise TypeError(f"goal_tolerance must be a number or None, "
                                f"got {type(goal_tolerance).__name__}")
            if not 0 < goal_tolerance < 1:
                raise ValueError(f"goal_tolerance must be in (0, 1), got {goal_tolerance}")
            self.goal_tolerance = float(goal_tolerance)  # shadows the class constant
        if box_friction is not None:  # shadows the class constant, like goal_tolerance
            self.box_friction = check_number("box_friction", box_friction, 0.0, 2.0,
                                             expected="a number in [0, 2] or None")
        self.relative_obs = bool(relative_obs)
        if self.relative_obs:
            # Instance attributes shadow the class constants, so the expert (which reads
            # env.OBS_LAYOUT / env.OBS_DIM) accepts the longer observation.
            self.OBS_LAYOUT = {**PushBoxEnv.OBS_LAYOUT, **self.RELATIVE_LAYOUT}
            self.OBS_DIM = PushBoxEnv.OBS_DIM + 6
        self.horizon = int(horizon)
        self.obstacle = bool(obstacle)
        self.blocked_side = blocked_side
        self.render_mode = render_mode
        self.render_size = int(render_size)

        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        high = np.ones(self.OBS_DIM, dtype=np.float32)
        high[self.OBS_LAYOUT["agent_vel"]] = 2.0  # a shove can briefly exceed max_speed
        if self.relative_obs:
            high[13:17] = 2.0  # differences of two points in [-1, 1]^2
            high[17:19] = 2.0 * math.sqrt(2.0)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.space = None  # built by reset()

    # ------------------------------------------------------------------ physics set-up
    def _build_space(self, agent_xy, box_xy, box_angle, goal_xy, obstacle_xy):
        """A fresh pymunk space per episode: no contact cache survives a reset, which is what
        makes ``reset(seed=s)`` reproduce an episode exactly."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)  # top-down: the floor is the xy plane
        space.collision_slop = 0.001  # the default (0.1) is for pixel units, ours are ~1

        self.wall = add_static_arena(space, self, obstacle_xy, goal_xy, friction=0.5)

        # Infinite moment: the disk does not spin, so contact friction drags the box sideways.
        self.agent = pymunk.Body(self.agent_mass, math.inf)
        self.agent.position = tuple(float(v) for v in agent_xy)
        agent_shape = pymunk.Circle(self.agent, self.agent_radius)
        agent_shape.friction = 0.8
        space.add(self.agent, agent_shape)
        self.control = add_velocity_drive(space, self.agent, self.drive_force)  # walls stop the disk

        s = self.box_size
        self.box = pymunk.Body(self.box_mass, pymunk.moment_for_box(self.box_mass, (s, s)))
        self.box.position = tuple(float(v) for v in box_xy)
        self.box.angle = float(box_angle)
        box_shape = pymunk.Poly.create_box(self.box, (s, s))
        box_shape.friction = self.box_friction
        space.add(self.box, box_shape)

        # Floor friction (pymunk "tank" example): joints to the static floor with no
        # position correction (max_bias=0) and a bounded force act like Coulomb friction.
        pivot = pymunk.PivotJoint(space.static_body, self.box, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias, pivot.max_force = 0.0, self.floor_force
        gear = pymunk.GearJoint(space.static_body, self.box, 0.0, 1.0)
        gear.max_bias, gear.max_force = 0.0, self.floor_torque
        space.add(pivot, gear)
        self.space = space
        track_space(self)

    def _sample_layout(self):
        """Box, goal, obstacle and agent start, drawn from ``self.np_random``."""
        rng = self.np_random
        box_xy = np.array([rng.uniform(-0.65, -0.35), rng.uniform(-0.35, 0.35)])
        goal_xy = np.array([rng.uniform(0.35, 0.65), rng.uniform(-0.35, 0.35)])
        box_angle = rng.uniform(-np.pi, np.pi)
        obstacle_xy = None
        if self.obstacle:
            u = (goal_xy - box_xy) / np.linalg.norm(goal_xy - box_xy)
            across = np.array([-u[1], u[0]])
            obstacle_xy = (box_xy + goal_xy) / 2 + rng.uniform(-0.03, 0.03) * across
        if self.start == "behind":  # on the line goal -> box, behind the box: no draw needed
            d = (goal_xy - box_xy) / np.linalg.norm(goal_xy - box_xy)
            agent_xy = box_xy - self.BEHIND_DISTANCE * d
            return agent_xy, box_xy, box_angle, goal_xy, obstacle_xy
        # The agent starts on the box's side of the arena, clear of the box.
        while True:
            agent_xy = np.array([rng.uniform(-0.9, -0.2), rng.uniform(-0.9, 0.9)])
            if np.linalg.norm(agent_xy - box_xy) > 0.2:
                break
        return agent_xy, box_xy, box_angle, goal_xy, obstacle_xy

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        agent_xy, box_xy, box_angle, goal_xy, obstacle_xy = self._sample_layout()
        state = {
            "t": 0,
            "agent_xy": agent_xy,
            "agent_velocity": np.zeros(2),
            "box_xy": box_xy,
            "box_angle": box_angle,
            "box_velocity": np.zeros(2),
            "box_angular_velocity": 0.0,
            "goal_xy": goal_xy,
        }
        if obstacle_xy is not None:
            state["obstacle_xy"] = obstacle_xy
        self._restore(state)  # the same code path as set_state
        return self._obs(), self._info()

    # ------------------------------------------------------------------ state API
    def state_fields(self) -> dict:
        """The fields of ``get_state()`` and their shapes (``obstacle_xy`` only with obstacle)."""
        fields = {
            "t": ("int", 0, self.horizon),
            "agent_xy": (2,),
            "agent_velocity": (2,),
            "box_xy": (2,),
            "box_angle": (),
            "box_velocity": (2,),
            "box_angular_velocity": (),
            "goal_xy": (2,),
        }
        if self.obstacle:
            fields["obstacle_xy"] = (2,)
        return fields

    def get_state(self) -> dict:
        """The complete state of the episode, as a plain dict (copies, safe to modify):

        - ``t`` (int): env steps taken in this episode (the episode truncates at ``horizon``);
        - ``agent_xy``, ``agent_velocity`` (2,): the disk's position and velocity (arena units,
          units per second; the observation shows the velocity divided by ``max_speed``);
        - ``box_xy`` (2,), ``box_angle`` (float, radians), ``box_velocity`` (2,),
          ``box_angular_velocity`` (float, rad/s);
        - ``goal_xy`` (2,) and, only when ``obstacle=True``, ``obstacle_xy`` (2,). The
          blocking wall follows from these and the constructor's ``blocked_side``.

        Give it back to ``set_state``, changed or not. pymunk's contact solver also caches the
        impulses of the last physics step (its warm start), which it does not let us read or
        write; ``set_state`` starts that cache empty, as ``reset`` does (see ``set_state``).
        """
        self._require_episode("get_state")
        return {
            "t": self.t,
            "agent_xy": np.array(self.agent.position),
            "agent_velocity": np.array(self.agent.velocity),
            "box_xy": np.array(self.box.position),
            "box_angle": float(self.box.angle),
            "box_velocity": np.array(self.box.velocity),
            "box_angular_velocity": float(self.box.angular_velocity),
            "goal_xy": np.array(self.goal, dtype=np.float64),
            **({} if self.obstacle_xy is None else {"obstacle_xy": np.array(self.obstacle_xy)}),
        }

    def set_state(self, state: dict) -> np.ndarray:
        """Put the simulation in ``state`` (a ``get_state()`` dict) and return its observation.

        No step is taken: the returned observation is that of ``state`` itself. The pymunk space
        is rebuilt from the state, deterministically, with the solver's contact cache empty
        (exactly as ``reset`` builds it), so two envs made with the same arguments and set to
        the same state continue identically, bit for bit, under the same actions. An env that
        was NOT restored keeps its cached impulses (contacts, the floor-friction joints and the
        drive joint), so mid-push its continuation differs from the restored one: measured over
        20 noisy pushes (before the drive joint), by a median 0.0014 arena units after one step,
        growing as a chaotic push does (2026-12-15, 20 noisy expert pushes restored at step 12:
        at most 0.067 over the next 60 steps).
        At t = 0 (fresh from ``reset``) nothing is cached and the two are identical.

        Raises ValueError naming the field for an unknown or missing field, a wrong shape, a
        non-finite number or ``t`` outside [0, horizon].
        """
        self._restore(check_state(state, self.state_fields()))
        return self._obs()

    def _restore(self, state: dict) -> None:
        self.goal = np.array(state["goal_xy"], dtype=np.float64)
        self.obstacle_xy = None if "obstacle_xy" not in state else np.array(state["obstacle_xy"])
        self._build_space(state["agent_xy"], state["box_xy"], float(state["box_angle"]),
                          self.goal, self.obstacle_xy)
        self.agent.velocity = tuple(float(v) for v in state["agent_velocity"])
        self.box.velocity = tuple(float(v) for v in state["box_velocity"])
        self.box.angular_velocity = float(state["box_angular_velocity"])
        self.t = int(state["t"])

    def _require_episode(self, what: str) -> None:
        if self.space is None:
            raise RuntimeError(f"call reset() or set_state() before {what}()")

    def step(self, action):
        self._require_episode("step")
        action = check_finite_array("action", action, (2,))
        action = np.clip(action, -1.0, 1.0)  # documented: out-of-range actions are clipped
        velocity = (self.max_speed * action[0], self.max_speed * action[1])
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            self.control.velocity = velocity  # the drive joint drags the agent at this velocity
            self.space.step(h)
        self.t += 1

        info = self._info()
        reward = -info["distance"]
        terminated = info["is_success"]
        truncated = self.t >= self.horizon and not terminated
        return self._obs(), reward, terminated, truncated, info

    def _obs(self) -> np.ndarray:
        # One flat list in OBS_LAYOUT order (a single array build keeps env.step cheap).
        vx, vy = self.agent.velocity
        obstacle = (0.0, 0.0, 0.0) if self.obstacle_xy is None else (*self.obstacle_xy, 1.0)
        obs = np.array(
            [
                *self.agent.position,
                vx / self.max_speed,
                vy / self.max_speed,
                *self.box.position,
                math.cos(self.box.angle),
                math.sin(self.box.angle),
                *self.goal,
                *obstacle,
            ],
            dtype=np.float32,
        )
        if self.relative_obs:
            box_minus_agent = obs[4:6] - obs[0:2]
            goal_minus_box = obs[8:10] - obs[4:6]
            obs = np.concatenate([obs, box_minus_agent, goal_minus_box,
                                  [np.hypot(*box_minus_agent), np.hypot(*goal_minus_box)]],
                                 dtype=np.float32)
        # Bodies cannot leave the arena, so clipping only guards the space's bounds.
        return np.clip(obs, self.observation_space.low, self.observation_space.high, out=obs)

    def _info(self) -> dict:
        bx, by = self.box.position
        distance = math.hypot(bx - self.goal[0], by - self.goal[1])
        return {"is_success": distance <= self.goal_tolerance, "distance": distance}

    def release_physics(self) -> None:
        """Drop the pymunk objects (the env needs ``reset`` again); ``ilcourse.envs.arena`` calls it
        at interpreter exit so that pymunk can free them cleanly."""
        self.space = self.agent = self.box = self.control = None

    def close(self) -> None:
        self.release_physics()

    # ------------------------------------------------------------------ rendering
    def render(self):
        """An RGB image (uint8, render_size x render_size x 3), drawn with plain numpy: top
        of the image is y = +1. Goal green, obstacle and walls grey, box blue, agent red."""
        if self.render_mode != "rgb_array" or self.space is None:
            return None
        img, x, y = draw_arena(self)
        # Rotated square: a pixel is inside when its box-frame coordinates are within s/2.
        bx, by = self.box.position
        c, s_ = math.cos(self.box.angle), math.sin(self.box.angle)
        u = (x - bx) * c + (y - by) * s_
        v = -(x - bx) * s_ + (y - by) * c
        half = self.box_size / 2
        img[(np.abs(u) <= half) & (np.abs(v) <= half)] = (70, 110, 210)
        draw_disk(img, x, y, self.agent.position, self.agent_radius, (220, 60, 60))
        return img

    # ------------------------------------------------------------------ what the package asks a task
    def make_expert(self, side: str = "left", seed: int = 0) -> PushBoxExpert:
        """The scripted expert of this task (``PushBoxExpert``; ``ilcourse.experts.expert_for``)."""
        return PushBoxExpert(self, side=side, seed=seed)

    def replay_shapes(self, obs) -> list[Shape]:
        """PushBox seen from above, for a replay: the agent disk, the box, the goal marker, the
        obstacle and its blocking wall, the floor and the arena's edges, at each row of ``obs``.

        Positions come straight from the observations ``obs`` (F, obs_dim) (``OBS_LAYOUT``), sizes
        from the geometry constants. The 2D world is drawn as flat solids on the floor z = 0.
        """
        obs = np.asarray(obs, dtype=np.float64)

        def part(name):
            return obs[:, self.OBS_LAYOUT[name]]

        agent_xy, box_xy, goal_xy = part("agent_xy"), part("box_xy"), part("goal_xy")
        cos_sin = part("box_rot")
        angle = np.arctan2(cos_sin[:, 1], cos_sin[:, 0])

        r_agent = float(self.agent_radius)
        half_box = float(np.mean(self.box_size)) / 2  # box_size is the side length
        h = 0.4 * r_agent  # thickness of the flat solids

        shapes = [
            floor_shape(self, h),
            Shape("agent", "cylinder", (r_agent, h), (0.85, 0.35, 0.1, 1.0), flat_poses(agent_xy, h)),
            Shape("box", "box", (half_box, half_box, h), (0.45, 0.3, 0.15, 1.0),
                  flat_poses(box_xy, h, angle)),
            *goal_and_obstacle_shapes(self, obs, h),
        ]
        if part("obstacle_flag")[0, 0] > 0.5 and self.blocked_side is not None:
            start, end = blocked_wall(part("obstacle_xy")[0], goal_xy[0], self.blocked_side)
            shapes.append(wall("blocked_wall", start, end, self.wall_radius, h, shared=False))
        return shapes + edge_shapes(self, h)


class PushBoxExpert:
    """Scripted pushing controller ``pi_expert(obs) -> action``; reads ONLY the observation
    (plus the task's constants from ``env``), so DAgger can ask it about any state.

    The box's target is the goal, or, with an obstacle not yet passed, a waypoint beside the
    obstacle on ``side``. The agent then:

    1. if it is in the pushing cone behind the box (on the line target -> box, within 20
       degrees), pushes toward the target and steers back onto that line;
    2. otherwise re-positions to the pre-push point behind the box, going straight if that
       path clears the box and circling round the box (the shorter way) if not.

    Args:
        env: a PushBoxEnv (wrapped or not); its geometry constants are read once.
        side: 'left', 'right' (relative to the direction obstacle -> goal) or 'random'.
        seed: with side='random', picks the side per episode from a hash of the goal and
            obstacle in the observation mixed with ``seed``: the same episode always gets the
            same side, whoever asks and at whichever step.
    """

    def __init__(self, env, side: str = "left", seed: int = 0):
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, PushBoxEnv):
            raise TypeError(f"env must be a PushBoxEnv, got {type(base).__name__}")
        if side not in (*SIDES, "random"):
            raise ValueError(f"side must be 'left', 'right' or 'random', got {side!r}")
        self.side = side
        self.seed = int(seed)
        self.L = base.OBS_LAYOUT
        self.obs_dim = base.OBS_DIM
        half_diag = base.box_size / math.sqrt(2)
        self.r_clear = half_diag + base.agent_radius + 0.01  # agent centre never closer
        self.r_pre = half_diag + base.agent_radius + 0.02  # pre-push distance behind the box
        self.r_circle = self.r_pre + 0.01  # radius of the path round the box
        # Waypoints beside the obstacle: `ahead` before/after it, `across` to the side,
        # far enough that the circling agent clears the obstacle too.
        self.across = self.r_circle + base.obstacle_radius + base.agent_radius + 0.01
        self.ahead = half_diag + base.obstacle_radius + 0.07
        self.slow_radius = 0.15  # push slower within this distance of the goal

    def side_for(self, obs) -> str:
        """The side ('left' or 'right') this expert takes in the episode ``obs`` belongs to."""
        if self.side != "random":
            return self.side
        obs = np.asarray(obs, dtype=np.float32)  # hash the bits the env emitted
        fixed = np.concatenate([obs[self.L["goal_xy"]], obs[self.L["obstacle_xy"]]])
        return SIDES[(zlib.crc32(fixed.tobytes()) + self.seed) % 2]

    def box_target(self, obs) -> np.ndarray:
        """Where the box should go next: the goal, or a waypoint beside the obstacle."""
        L = self.L
        box, goal = obs[L["box_xy"]], obs[L["goal_xy"]]
        if obs[L["obstacle_flag"]][0] < 0.5:
            return goal
        o = obs[L["obstacle_xy"]]
        u = (goal - o) / np.linalg.norm(goal - o)  # obstacle -> goal
        n = np.array([-u[1], u[0]]) * (1.0 if self.side_for(obs) == "left" else -1.0)
        along, beside = (box - o) @ u, (box - o) @ n
        if along > 0.0:  # level with the obstacle or past it: straight to the goal
            return goal
        if along > -self.ahead or beside > 0.7 * self.across:  # beside it: go past
            return o + self.across * n + self.ahead * u
        return o + self.across * n - self.ahead * u  # before it: first move to its side

    def __call__(self, obs) -> np.ndarray:
        obs = check_finite_array("obs", obs, (self.obs_dim,))
        L = self.L
        agent, box = obs[L["agent_xy"]], obs[L["box_xy"]]
        to_target = self.box_target(obs) - box
        dist = np.linalg.norm(to_target)
        d = to_target / max(dist, 1e-9)  # push direction
        perp = np.array([-d[1], d[0]])
        rel = agent - box
        along, lateral = rel @ d, rel @ perp

        if along < 0 and abs(lateral) < math.tan(math.radians(20)) * -along:
            # 1. Push: forward along d, slower near the goal, and steer back onto the line.
            speed = float(np.clip(dist / self.slow_radius, 0.2, 1.0))
            velocity = speed * d - 5.0 * lateral * perp
        else:
            # 2. Re-position to the pre-push point behind the box.
            pre = box - self.r_pre * d
            if _segment_clear(agent, pre, box, self.r_clear):
                velocity = (pre - agent) / max(np.linalg.norm(pre - agent), 0.05)
            else:
                radial = rel / max(np.linalg.norm(rel), 1e-9)
                tangent = np.array([-radial[1], radial[0]])  # counter-clockwise
                # Circle the shorter way: counter-clockwise when the pre-push point is to the
                # left of the agent as seen from the box.
                if radial[0] * (-d[1]) - radial[1] * (-d[0]) < 0:
                    tangent = -tangent
                velocity = tangent + 5.0 * (self.r_circle - np.linalg.norm(rel)) * radial
        return np.clip(velocity, -1.0, 1.0).astype(np.float32)


def _segment_clear(p, q, centre, radius) -> bool:
    """True when the segment p -> q stays farther than ``radius`` from ``centre``."""
    d = q - p
    s = np.clip((centre - p) @ d / max(d @ d, 1e-12), 0.0, 1.0)
    return bool(np.linalg.norm(p + s * d - centre) > radius)
