"""Steer: a point mass steers to a goal, top-down 2D, simulated with pymunk. The course's FAST task.

PushBox's pusher without the box. It exists so that on-policy RL (PPO, and GAIL, which runs PPO
in its inner loop) learns a continuous task in seconds on a laptop CPU: episodes are short (about
15-25 steps), the observation is small and the dynamics are simple, yet it keeps what the
adversarial-imitation experiments need: continuous states and actions, random goals, an obstacle
that can be passed on either side, and a wall that can block one side (the lecture's question 3).

World (arena units, y points UP, the arena is the square [-1, 1] x [-1, 1]):

- the agent is a disk of radius ``agent_radius``, velocity-controlled: the action ``a`` in
  [-1, 1]^2 is the commanded velocity ``max_speed * a`` (out-of-range components are CLIPPED;
  wrong shape, NaN or inf raise ValueError);
- it starts in the left part (x in [-0.8, -0.5], y in [-0.5, 0.5]); the goal lies in the right
  part (x in [0.5, 0.8], y in [-0.5, 0.5]);
- ``obstacle=True`` puts a static disk (radius ``obstacle_radius``) at the midpoint of start
  and goal (jittered by up to 0.03 across the line), so the agent must go round one side;
- ``blocked_side='left'`` (or ``'right'``) adds a wall from the obstacle to the arena edge on
  that side (left = counter-clockwise of the direction obstacle -> goal, as in PushBox:
  ``ilcourse.envs.arena.blocked_wall``), so only the other side is open;
- ``crash_on_contact=True`` makes touching the obstacle a failure that ends the episode (a robot
  that must not bump into things): the episode TERMINATES at the contact with
  ``info['crashed'] = True`` and no success. By default the agent slides along the obstacle.

Episode: ``reset(seed=s)`` draws the layout from ``s`` (same seed, same episode, bit for bit).
The reward is ``r_t = -||agent_{t+1} - goal||``. ``info['is_success']`` is set on every step
(agent within ``goal_tolerance`` of the goal). Two ways for an episode to end:

- ``absorbing_goal=False`` (default): the episode TERMINATES on success and is TRUNCATED after
  ``horizon`` steps. Episodes have different lengths, which biases adversarial imitation
  (Kostrikov et al. 2019; notebook 06): a reward that is always positive pays for staying in
  the episode, one that is always negative pays for ending it.
- ``absorbing_goal=True``: success never terminates. The agent enters an ABSORBING state
  (observation flag ``absorbing`` = 1, the agent frozen where it reached the goal, reward 0,
  actions ignored) and every episode lasts exactly ``horizon`` steps, then is truncated. The
  task is the same (the absorbing reward 0 is the best there is), but an episode's length no
  longer depends on the policy, and the discriminator can see the absorbing state as a state.

Observation (float32, 14 numbers; ``SteerEnv.OBS_LAYOUT`` maps names to slices):

    agent_xy (2) | agent_vel (2, in units of max_speed) | goal_xy (2) | obstacle_xy (2, zeros
    without obstacle) | obstacle_flag (1) | goal_minus_agent (2) | obstacle_minus_agent (2,
    zeros without obstacle) | absorbing (1, 1.0 once absorbed)

The differences add no information, only a better basis for a small network (as PushBox's
``relative_obs``). The blocked side is a property of the env, not of the observation.
"""

from __future__ import annotations

import math
import zlib

import gymnasium as gym
import numpy as np
import pymunk

from ilcourse.envs.arena import (
    SIDES,
    add_static_arena,
    add_velocity_drive,
    draw_arena,
    draw_disk,
    edge_shapes,
    flat_poses,
    floor_shape,
    goal_and_obstacle_shapes,
    track_space,
)
from ilcourse.envs.shapes import Shape
from ilcourse.utils import check_finite_array


class SteerEnv(gym.Env):
    """Steer a velocity-controlled disk to a goal (see the module docstring).

    Args:
        horizon: steps before truncation (T in the lecture), default 50.
        obstacle: put an obstacle between start and goal.
        blocked_side: None, 'left' or 'right'; adds a wall on that side of the obstacle
            (needs ``obstacle=True``).
        absorbing_goal: success leads to an absorbing state instead of ending the episode, so
            every episode lasts ``horizon`` steps (see the module docstring).
        render_mode: None or 'rgb_array' (a ``render_size`` x ``render_size`` uint8 image).
        render_size: image side in pixels.
        crash_on_contact: touching the obstacle ends the episode as a failure (see the module
            docstring); needs ``obstacle=True``.

    Attributes for the expert and replays: the geometry constants below and, for the current
    episode, ``goal``, ``obstacle_xy`` (None without obstacle) and ``wall`` ((start, end) or None).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    OBS_LAYOUT = {
        "agent_xy": slice(0, 2),
        "agent_vel": slice(2, 4),
        "goal_xy": slice(4, 6),
        "obstacle_xy": slice(6, 8),
        "obstacle_flag": slice(8, 9),
        "goal_minus_agent": slice(9, 11),
        "obstacle_minus_agent": slice(11, 13),
        "absorbing": slice(13, 14),
    }
    OBS_DIM = 14

    @property
    def terminates_early(self) -> bool:
        """True when an episode can end (``terminated``) before ``horizon`` steps: on success,
        unless ``absorbing_goal``. ``ilcourse.algos.gail.train`` reads it to refuse the
        termination bias."""
        return not self.absorbing_goal

    @classmethod
    def controlled_features(cls, obstacle: bool = False) -> np.ndarray:
        """Indices of the observation the agent's actions change: its velocity, goal minus position
        (with ``obstacle``: also obstacle minus position) and the absorbing flag. GAIL's
        discriminator on Steer sees only these: from a few demonstrations, one that sees the goal's
        ABSOLUTE position tells expert from policy by the goal, which the policy cannot change."""
        index = np.arange(cls.OBS_DIM)
        names = ["agent_vel", "goal_minus_agent", "absorbing"]
        names += ["obstacle_minus_agent"] if obstacle else []
        return np.concatenate([index[cls.OBS_LAYOUT[name]] for name in names])

    arena_bounds = (-1.0, 1.0)
    agent_radius = 0.04
    obstacle_radius = 0.15
    wall_radius = 0.01
    goal_tolerance = 0.08
    max_speed = 0.8  # arena units per second at |action| = 1: 0.08 per step
    dt = 0.1
    substeps = 2
    agent_mass = 1.0
    drive_force = 50.0  # enough to reach any commanded velocity within one physics step

    observation_space: gym.spaces.Box
    action_space: gym.spaces.Box

    def __init__(
        self,
        horizon: int = 50,
        obstacle: bool = False,
        blocked_side: str | None = None,
        absorbing_goal: bool = False,
        render_mode: str | None = None,
        render_size: int = 128,
        crash_on_contact: bool = False,
    ):
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)):
            raise TypeError(f"horizon must be an int, got {type(horizon).__name__}")
        if horizon < 1:
            raise ValueError(f"horizon must be an int >= 1, got {horizon}")
        if blocked_side not in (None, *SIDES):
            raise ValueError(f"blocked_side must be None, 'left' or 'right', got {blocked_side!r}")
        if blocked_side is not None and not obstacle:
            raise ValueError(f"blocked_side={blocked_side!r} needs obstacle=True, got False")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not isinstance(absorbing_goal, (bool, np.bool_)):
            raise TypeError(f"absorbing_goal must be a bool, got {type(absorbing_goal).__name__}")
        if not isinstance(crash_on_contact, (bool, np.bool_)):
            raise TypeError(f"crash_on_contact must be a bool, got {type(crash_on_contact).__name__}")
        if crash_on_contact and not obstacle:
            raise ValueError("crash_on_contact=True needs obstacle=True, got obstacle=False")
        self.crash_on_contact = bool(crash_on_contact)
        self.horizon = int(horizon)
        self.obstacle = bool(obstacle)
        self.blocked_side = blocked_side
        self.absorbing_goal = bool(absorbing_goal)
        self.render_mode = render_mode
        self.render_size = int(render_size)

        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        high = np.ones(self.OBS_DIM, dtype=np.float32)
        high[self.OBS_LAYOUT["agent_vel"]] = 2.0
        high[9:13] = 2.0  # differences of two points in [-1, 1]^2
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.space = None  # built by reset()

    # ------------------------------------------------------------------ physics set-up
    def _build_space(self, agent_xy, agent_vel=(0.0, 0.0)):
        """A fresh pymunk space per episode (no contact cache survives a reset)."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = 0.001
        self.wall = add_static_arena(space, self, self.obstacle_xy, self.goal)
        self.agent = pymunk.Body(self.agent_mass, math.inf)  # a disk that does not spin
        self.agent.position = tuple(float(x) for x in agent_xy)
        self.agent.velocity = tuple(float(v) for v in agent_vel)
        space.add(self.agent, pymunk.Circle(self.agent, self.agent_radius))
        self.control = add_velocity_drive(space, self.agent, self.drive_force)  # walls stop the disk
        self.space = space
        track_space(self)

    def _sample_layout(self):
        rng = self.np_random
        agent_xy = np.array([rng.uniform(-0.8, -0.5), rng.uniform(-0.5, 0.5)])
        goal_xy = np.array([rng.uniform(0.5, 0.8), rng.uniform(-0.5, 0.5)])
        obstacle_xy = None
        if self.obstacle:
            u = (goal_xy - agent_xy) / np.linalg.norm(goal_xy - agent_xy)
            across = np.array([-u[1], u[0]])
            obstacle_xy = (agent_xy + goal_xy) / 2 + rng.uniform(-0.03, 0.03) * across
        return agent_xy, goal_xy, obstacle_xy

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        agent_xy, self.goal, self.obstacle_xy = self._sample_layout()
        self._build_space(agent_xy)
        self.t = 0
        self.absorbed = False
        return self._obs(), self._info()

    def step(self, action):
        if self.space is None:
            raise RuntimeError("call reset() before step()")
        action = check_finite_array("action", action, (2,))
        action = np.clip(action, -1.0, 1.0)
        self.t += 1
        if self.absorbed:
            # The absorbing state: nothing moves, nothing is paid, until the fixed horizon.
            return self._obs(), 0.0, False, self.t >= self.horizon, self._info()
        velocity = (self.max_speed * float(action[0]), self.max_speed * float(action[1]))
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            self.control.velocity = velocity  # the joint drags the agent at this velocity
            self.space.step(h)
        info = self._info()
        reward = -info["distance"]
        if info["is_success"] and self.absorbing_goal:
            self.absorbed = True
            self.agent.velocity = self.control.velocity = (0.0, 0.0)
            info["absorbed_at"] = self.t
        terminated = bool(info["is_success"]) and not self.absorbing_goal
        if self.crash_on_contact:
            info["crashed"] = self.touches_obstacle(self.agent.position)
            terminated = terminated or info["crashed"]
        truncated = self.t >= self.horizon and not terminated
        return self._obs(), reward, terminated, truncated, info

    def _obs(self) -> np.ndarray:
        x, y = self.agent.position
        vx, vy = self.agent.velocity
        gx, gy = self.goal
        if self.obstacle_xy is None:
            obstacle = (0.0, 0.0, 0.0)
            rel_obstacle = (0.0, 0.0)
        else:
            ox, oy = self.obstacle_xy
            obstacle = (ox, oy, 1.0)
            rel_obstacle = (ox - x, oy - y)
        obs = np.array(
            [x, y, vx / self.max_speed, vy / self.max_speed, gx, gy, *obstacle,
             gx - x, gy - y, *rel_obstacle, 1.0 if self.absorbed else 0.0],
            dtype=np.float32,
        )
        return np.clip(obs, self.observation_space.low, self.observation_space.high, out=obs)

    def touches_obstacle(self, agent_xy, margin: float = 0.005) -> bool:
        """True when a disk at ``agent_xy`` touches the obstacle (within ``margin``: the physics keeps
        the two disks from overlapping, so a contact shows as a centre distance of about the sum of
        the radii)."""
        if self.obstacle_xy is None:
            return False
        gap = np.linalg.norm(np.asarray(agent_xy, dtype=np.float64) - self.obstacle_xy)
        return bool(gap <= self.obstacle_radius + self.agent_radius + margin)

    def _info(self) -> dict:
        x, y = self.agent.position
        distance = math.hypot(x - self.goal[0], y - self.goal[1])
        return {"is_success": bool(self.absorbed or distance <= self.goal_tolerance),
                "distance": distance}

    # ------------------------------------------------------------------ state access
    def get_state(self) -> dict:
        """Everything that determines the future: positions, velocity, layout, time, absorption."""
        if self.space is None:
            raise RuntimeError("call reset() before get_state()")
        return {
            "agent_xy": np.array(self.agent.position, dtype=np.float64),
            "agent_vel": np.array(self.agent.velocity, dtype=np.float64),
            "goal_xy": np.array(self.goal, dtype=np.float64),
            "obstacle_xy": None if self.obstacle_xy is None else np.array(self.obstacle_xy),
            "t": int(self.t),
            "absorbed": bool(self.absorbed),
        }

    def set_state(self, state: dict) -> np.ndarray:
        """Put the env in ``state`` (from ``get_state``) and return its observation."""
        if not isinstance(state, dict):
            raise TypeError(f"state must be a dict from get_state(), got {type(state).__name__}")
        missing = {"agent_xy", "agent_vel", "goal_xy", "obstacle_xy", "t", "absorbed"} - set(state)
        if missing:
            raise ValueError(f"state must have the keys of get_state(), missing {sorted(missing)}")
        if (state["obstacle_xy"] is None) == self.obstacle:
            raise ValueError(f"state['obstacle_xy'] must be {'given' if self.obstacle else 'None'} "
                             f"for obstacle={self.obstacle}, got {state['obstacle_xy']!r}")
        self.goal = check_finite_array("state['goal_xy']", state["goal_xy"], (2,))
        self.obstacle_xy = (None if state["obstacle_xy"] is None else
                            check_finite_array("state['obstacle_xy']", state["obstacle_xy"], (2,)))
        self._build_space(check_finite_array("state['agent_xy']", state["agent_xy"], (2,)),
                          check_finite_array("state['agent_vel']", state["agent_vel"], (2,)))
        self.t = int(state["t"])
        self.absorbed = bool(state["absorbed"])
        return self._obs()

    def release_physics(self) -> None:
        """Drop the pymunk objects (the env needs ``reset`` again); ``ilcourse.envs.arena`` calls it
        at interpreter exit so that pymunk can free them cleanly."""
        self.space = self.agent = self.control = None

    def close(self) -> None:
        self.release_physics()

    # ------------------------------------------------------------------ rendering
    def render(self):
        """An RGB image, top of the image is y = +1. Goal green, obstacle and wall grey, agent red."""
        if self.render_mode != "rgb_array" or self.space is None:
            return None
        img, x, y = draw_arena(self)
        draw_disk(img, x, y, self.agent.position, self.agent_radius, (220, 60, 60))
        return img

    # ------------------------------------------------------------------ what the package asks a task
    def make_expert(self, side: str = "left", seed: int = 0,
                    split_distance: float | None = None) -> SteerExpert:
        """The scripted expert of this task (``SteerExpert``; ``ilcourse.experts.expert_for``)."""
        return SteerExpert(self, side=side, seed=seed, split_distance=split_distance)

    def replay_shapes(self, obs) -> list[Shape]:
        """Steer seen from above, for a replay: the agent, the goal, the obstacle, the floor and the
        arena's edges, at each row of the observations ``obs`` (F, obs_dim) (``OBS_LAYOUT``)."""
        L = self.OBS_LAYOUT
        obs = np.asarray(obs, dtype=np.float64)
        h = 0.4 * self.agent_radius
        shapes = [
            floor_shape(self, h),
            Shape("agent", "cylinder", (float(self.agent_radius), h), (0.85, 0.25, 0.25, 1.0),
                  flat_poses(obs[:, L["agent_xy"]], h)),
            *goal_and_obstacle_shapes(self, obs, h),
        ]
        return shapes + edge_shapes(self, h)


class SteerExpert:
    """Scripted controller ``pi_expert(obs) -> action`` for SteerEnv; reads ONLY the observation.

    Without obstacle it heads straight for the goal. With one, it first heads for a waypoint
    beside the obstacle on ``side``, then for one past it, then for the goal: with
    ``side='left'`` it ALWAYS passes on the left, the systematic bias of the lecture's
    question 3; with the left blocked by a wall it runs into the wall and never arrives.
    It slows down within ``slow_radius`` of the goal and plays 0 in the absorbing state.

    With ``split_distance=d`` the expert first heads for the point ``d`` in front of the obstacle
    (on the line goal -> obstacle) and turns to its side only there: left and right demonstrations
    then share their approach and part at one place, straight in front of the obstacle, where
    their average points at it (notebook 02b). ``None`` (default) turns from the start.

    Args:
        env: a SteerEnv (wrapped or not); its geometry constants are read once.
        side: 'left', 'right' (relative to the direction obstacle -> goal) or 'random' (per
            episode, from a hash of the goal and obstacle in the observation mixed with ``seed``).
        seed: mixed into the hash of ``side='random'`` (another seed, another draw of sides).
        split_distance: None or a distance > the obstacle's radius + ``across``'s clearance: where
            the approach ends and the turn to ``side`` begins (see above).
    """

    def __init__(self, env, side: str = "left", seed: int = 0, split_distance: float | None = None):
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, SteerEnv):
            raise TypeError(f"env must be a SteerEnv, got {type(base).__name__}")
        if side not in (*SIDES, "random"):
            raise ValueError(f"side must be 'left', 'right' or 'random', got {side!r}")
        self.side, self.seed = side, int(seed)
        self.L = base.OBS_LAYOUT
        self.across = base.obstacle_radius + base.agent_radius + 0.06  # waypoint beside it
        self.ahead = 0.12  # waypoints this far before / past the obstacle, along obstacle -> goal
        self.slow_radius = 0.2
        self.goal_tolerance = base.goal_tolerance
        if split_distance is not None:
            ok = (isinstance(split_distance, (int, float, np.floating))
                  and not isinstance(split_distance, bool))
            if not (ok and math.isfinite(split_distance) and split_distance > self.ahead):
                raise ValueError(f"split_distance must be None or a number > {self.ahead} (the waypoints' "
                                 f"distance before the obstacle), got {split_distance!r}")
            split_distance = float(split_distance)
        self.split_distance = split_distance

    def side_for(self, obs) -> str:
        if self.side != "random":
            return self.side
        obs = np.asarray(obs, dtype=np.float32)
        fixed = np.concatenate([obs[self.L["goal_xy"]], obs[self.L["obstacle_xy"]]])
        return SIDES[(zlib.crc32(fixed.tobytes()) + self.seed) % 2]

    def target(self, obs) -> np.ndarray:
        """Where to head next: the goal, or a waypoint beside the obstacle."""
        L = self.L
        agent, goal = obs[L["agent_xy"]], obs[L["goal_xy"]]
        if obs[L["obstacle_flag"]][0] < 0.5:
            return goal
        o = obs[L["obstacle_xy"]]
        u = (goal - o) / np.linalg.norm(goal - o)
        n = np.array([-u[1], u[0]]) * (1.0 if self.side_for(obs) == "left" else -1.0)
        along, beside = (agent - o) @ u, (agent - o) @ n
        if along > 0.0:
            return goal
        if self.split_distance is not None and along < -self.split_distance:
            return o - self.split_distance * u  # the shared approach, straight at the obstacle
        if along > -self.ahead or beside > 0.7 * self.across:
            return o + self.across * n + self.ahead * u
        return o + self.across * n - self.ahead * u

    def __call__(self, obs) -> np.ndarray:
        obs = check_finite_array("obs", obs, (SteerEnv.OBS_DIM,))
        if obs[self.L["absorbing"]][0] > 0.5:
            return np.zeros(2, dtype=np.float32)
        agent, goal = obs[self.L["agent_xy"]], obs[self.L["goal_xy"]]
        to = self.target(obs) - agent
        dist = max(np.linalg.norm(to), 1e-9)
        # Slow down near the goal (not near a waypoint) so the last step lands inside it.
        speed = float(np.clip(np.linalg.norm(goal - agent) / self.slow_radius, 0.5, 1.0))
        return np.clip(speed * to / dist, -1.0, 1.0).astype(np.float32)


def passed_side(obs, layout=None) -> str | None:
    """Which side of the obstacle an episode passed on: 'left', 'right' (as ``SteerExpert``'s
    ``side``: relative to the direction obstacle -> goal), or None if it never came level with
    the obstacle. ``obs`` is the episode's (T+1, obs_dim) observations (or a ``Trajectory``)."""
    L = SteerEnv.OBS_LAYOUT if layout is None else layout
    obs = np.asarray(getattr(obs, "obs", obs), dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != SteerEnv.OBS_DIM:
        raise ValueError(f"obs must have shape (T+1, {SteerEnv.OBS_DIM}), got {obs.shape}")
    if obs[0, L["obstacle_flag"]][0] < 0.5:
        return None
    o, goal = obs[0, L["obstacle_xy"]], obs[0, L["goal_xy"]]
    u = (goal - o) / np.linalg.norm(goal - o)
    n = np.array([-u[1], u[0]])
    rel = obs[:, L["agent_xy"]] - o
    level = np.abs(rel @ u) < SteerEnv.obstacle_radius  # the steps beside the obstacle
    if not level.any():
        return None
    return "left" if (rel[level] @ n).mean() > 0 else "right"


def mode_switches(trajectory, min_lateral: float = 0.4, reach: float = 0.6) -> int:
    """How often an episode changed sides in front of the obstacle: the number of sign changes of
    the actions' sideways component (along the normal of obstacle -> goal) over the steps where
    the agent is before the obstacle and within ``reach`` of it, counting only decisive sideways
    actions (|component| >= ``min_lateral``). An expert that picks a side scores 0."""
    L = SteerEnv.OBS_LAYOUT
    obs, acts = np.asarray(trajectory.obs, dtype=np.float64), np.asarray(trajectory.acts, dtype=np.float64)
    if obs[0, L["obstacle_flag"]][0] < 0.5 or len(acts) == 0:
        return 0
    o, goal = obs[0, L["obstacle_xy"]], obs[0, L["goal_xy"]]
    u = (goal - o) / np.linalg.norm(goal - o)
    n = np.array([-u[1], u[0]])
    rel = obs[:-1, L["agent_xy"]] - o
    sideways = acts @ n
    near = (rel @ u < 0) & (np.linalg.norm(rel, axis=1) < reach) & (np.abs(sideways) >= min_lateral)
    signs = np.sign(sideways[near])
    return int(np.sum(signs[1:] != signs[:-1]))
