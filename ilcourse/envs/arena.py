"""The top-down arena PushBox and Steer share: its walls, the obstacle, the wall that blocks one
side of it, the numpy drawing of all three, and the replay's floor and edges (both envs add their
own moving bodies).

Arena units, y points UP; the arena is the square ``[lo, hi]^2`` (``env.arena_bounds``).
"""

from __future__ import annotations

import atexit
import gc
import weakref

import numpy as np
import pymunk

from ilcourse.envs.shapes import Shape, pose, rotation_z, wall

SIDES = ("left", "right")

# pymunk frees a Space through a callback that needs pymunk's module globals; a Space still alive
# (or in a reference cycle) when the interpreter shuts down is freed after those are gone, and
# prints "Exception ignored ... AttributeError: 'NoneType' object has no attribute 'new_handle'"
# at the end of every script that used an env. So the envs are tracked, and at exit (before the
# modules are torn down) each drops its physics objects and the garbage is collected.
_ENVS_WITH_A_SPACE: weakref.WeakSet = weakref.WeakSet()


def track_space(env) -> None:
    """Register ``env`` (with ``space``, ``agent`` ... attributes) for ``_release_spaces`` at exit."""
    _ENVS_WITH_A_SPACE.add(env)


@atexit.register
def _release_spaces() -> None:
    for env in list(_ENVS_WITH_A_SPACE):
        env.release_physics()
    gc.collect()


def blocked_wall(obstacle_xy, goal_xy, side: str) -> tuple[np.ndarray, np.ndarray]:
    """The blocking wall's segment (start, end): from the obstacle centre to the arena edge,
    on ``side`` of the direction obstacle -> goal. A pure function of the observation, so a
    replay can redraw the wall from ``obs`` alone."""
    obstacle_xy = np.asarray(obstacle_xy, dtype=np.float64)
    u = np.asarray(goal_xy, dtype=np.float64) - obstacle_xy
    u /= np.linalg.norm(u)
    n = np.array([-u[1], u[0]]) * (1.0 if side == "left" else -1.0)
    # Distance along n to the arena edge |x| = 1 or |y| = 1, whichever comes first.
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.min(np.where(n != 0, (np.sign(n) - obstacle_xy) / n, np.inf))
    return obstacle_xy.copy(), obstacle_xy + t * n


def add_static_arena(space: pymunk.Space, env, obstacle_xy, goal_xy, friction: float = 0.0):
    """Add the four edges, the obstacle (if ``obstacle_xy`` is not None) and the blocking wall
    (if ``env.blocked_side`` is set) to ``space`` as static shapes with ``friction``; return the
    wall's segment (start, end) or None. ``env`` supplies the geometry: ``arena_bounds``,
    ``wall_radius``, ``obstacle_radius``, ``blocked_side``."""
    lo, hi = env.arena_bounds
    w = env.wall_radius
    static: list[pymunk.Shape] = []
    corners = [(lo - w, lo - w), (hi + w, lo - w), (hi + w, hi + w), (lo - w, hi + w)]
    for i in range(4):
        static.append(pymunk.Segment(space.static_body, corners[i], corners[(i + 1) % 4], w))
    wall = None
    if obstacle_xy is not None:
        static.append(pymunk.Circle(space.static_body, env.obstacle_radius, tuple(obstacle_xy)))
        if env.blocked_side is not None:
            wall = blocked_wall(obstacle_xy, goal_xy, env.blocked_side)
            static.append(pymunk.Segment(space.static_body, tuple(wall[0]), tuple(wall[1]), w))
    for shape in static:
        shape.friction = friction
        space.add(shape)
    return wall


def add_velocity_drive(space: pymunk.Space, agent: pymunk.Body, max_force: float) -> pymunk.Body:
    """Velocity control through a joint (pymunk's "tank" idiom): return a kinematic control body
    that the env moves at the commanded velocity; a pivot joint with no position correction
    (``max_bias = 0``) and a BOUNDED force (``max_force``) drags ``agent`` along, so contacts win
    and walls are solid. (Setting ``agent.velocity`` before every physics step instead overrides
    the contact impulses: the disk sinks into static shapes and can pass through a wall.)"""
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position = agent.position
    drive = pymunk.PivotJoint(control, agent, (0.0, 0.0), (0.0, 0.0))
    drive.max_bias, drive.max_force = 0.0, max_force
    space.add(control, drive)
    return control


def draw_arena(env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An RGB image (uint8, ``env.render_size`` square; row 0 is y = hi) of the goal (green), the
    obstacle and the blocking wall (greys), and the pixel-centre grids ``x``, ``y`` the caller
    draws its own bodies with. Plain numpy: no display or OpenGL needed."""
    n = env.render_size
    lo, hi = env.arena_bounds
    centres = lo + (np.arange(n) + 0.5) * (hi - lo) / n
    x, y = np.meshgrid(centres, centres[::-1])  # row 0 is the top of the arena
    img = np.full((n, n, 3), 235, dtype=np.uint8)
    draw_disk(img, x, y, env.goal, env.goal_tolerance, (120, 200, 120))
    if env.obstacle_xy is not None:
        draw_disk(img, x, y, env.obstacle_xy, env.obstacle_radius, (110, 110, 110))
    if env.wall is not None:
        p, q = env.wall
        d = q - p
        s = np.clip(((x - p[0]) * d[0] + (y - p[1]) * d[1]) / (d @ d), 0.0, 1.0)
        dist2 = (x - p[0] - s * d[0]) ** 2 + (y - p[1] - s * d[1]) ** 2
        img[dist2 <= max(env.wall_radius, (hi - lo) / n) ** 2] = (60, 60, 60)  # at least a pixel wide
    return img, x, y


def draw_disk(img, x, y, centre, radius, colour) -> None:
    """Colour the pixels of ``img`` whose centres (``x``, ``y``) lie within ``radius`` of ``centre``."""
    img[(x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius**2] = colour


# The 3D replay's scenery (``env.replay_shapes``): the 2D world as flat solids on the floor z = 0.


def arena_extent(env) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max); ``env.arena_bounds`` gives (lo, hi) for both x and y."""
    b = np.asarray(env.arena_bounds, dtype=np.float64).ravel()
    x_min, y_min, x_max, y_max = (float(v) for v in (b if b.size == 4 else b[[0, 0, 1, 1]]))
    return x_min, y_min, x_max, y_max


def floor_shape(env, h: float) -> Shape:
    """The arena's floor: a slab ``h / 2`` thick whose top face is z = 0 (shared scenery)."""
    x0, y0, x1, y1 = arena_extent(env)
    return Shape("floor", "box", ((x1 - x0) / 2, (y1 - y0) / 2, h / 4), (0.93, 0.93, 0.9, 1.0),
                 pose(((x0 + x1) / 2, (y0 + y1) / 2, -h / 4))[None], shared=True)


def flat_poses(xy, z: float, angles=None) -> np.ndarray:
    """One pose per row of ``xy`` (F, 2), at height ``z``, turned by ``angles`` (F,) about z."""
    if angles is None:  # no turn: the identity, exactly (rotation_z(0) would carry a -0.0)
        return np.array([pose((x, y, z)) for x, y in xy])
    return np.array([pose((x, y, z), rotation_z(a)) for (x, y), a in zip(xy, angles)])


def goal_and_obstacle_shapes(env, obs, h: float) -> list[Shape]:
    """The goal marker (a flat disk of radius ``goal_tolerance``: inside it is success) and, when
    the observations ``obs`` (F, obs_dim) flag one, the obstacle, both still, from the first row."""
    L = env.OBS_LAYOUT
    shapes = [Shape("goal", "cylinder", (float(env.goal_tolerance), h / 8), (0.2, 0.75, 0.3, 0.6),
                    flat_poses(obs[:1, L["goal_xy"]], h / 8))]
    if obs[0, L["obstacle_flag"]][0] > 0.5:
        shapes.append(Shape("obstacle", "cylinder", (float(env.obstacle_radius), h), (0.3, 0.3, 0.3, 1.0),
                            flat_poses(obs[:1, L["obstacle_xy"]], h)))
    return shapes


def edge_shapes(env, h: float) -> list[Shape]:
    """The arena's four edges, walls ``env.wall_radius`` wide and ``h`` high (shared scenery)."""
    x0, y0, x1, y1 = arena_extent(env)
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return [wall(f"edge{i}", corners[i], corners[(i + 1) % 4], env.wall_radius, h) for i in range(4)]
