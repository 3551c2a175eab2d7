"""3D replays of rollouts: the learner solid, the expert beside it as a translucent ghost.

    from ilcourse.viz.meshcat import replay
    replay(learner_traj, env, expert=expert_traj)      # shows inline in a notebook
    replay(learner_traj, env, html_path="artifacts/reacher.html")   # plays offline in a browser

How it works, in three layers a student can read one at a time:

1. A task turns observations into ``Shape``s: a box, sphere, cylinder or capsule with one
   world pose per frame (``reacher_shapes`` asks MuJoCo for the geom poses, ``pushbox_shapes``
   reads positions straight from the observation).
2. ``replay_shapes`` draws those shapes with meshcat and adds an animation timeline. The
   drawing commands are recorded, not sent anywhere, and packed into ONE self-contained HTML
   page (meshcat's JavaScript inlined): it plays offline, with no server, and a notebook
   shows it in an ``<iframe srcdoc=...>`` that still works when the saved notebook is opened
   elsewhere. ``backend="matplotlib"`` draws the same shapes top-down with FuncAnimation.
3. ``live=True`` also sends the scene to a live meshcat viewer (``get_viewer()``): one server
   per kernel whose sockets listen on 127.0.0.1 only (meshcat's own server listens on every
   network interface), stopped when Python exits.
"""

from __future__ import annotations

import atexit
import base64
import html
import os
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from IPython.display import HTML

LOOPBACK = "127.0.0.1"
GHOST_RGBA = (0.55, 0.7, 1.0, 0.35)  # the expert: pale blue, see-through
KINDS = ("box", "sphere", "cylinder", "capsule")


# ---------------------------------------------------------------------------------------------
# 1. Shapes: what to draw, and where it is at every frame
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Shape:
    """A solid with one world pose per frame, sized like MuJoCo sizes its geoms.

    ``size``: box (half x, half y, half z); sphere (radius,); cylinder and capsule
    (radius, half length) along the shape's local z axis. ``poses``: (F, 4, 4) world-from-shape
    transforms, F=1 for a shape that does not move. ``shared``: scenery that is the same in
    every episode (floor, walls); drawn once, not once per trajectory.
    """

    name: str
    kind: str
    size: tuple
    rgba: tuple
    poses: np.ndarray
    shared: bool = False


def pose(xyz=(0.0, 0.0, 0.0), rotation=None) -> np.ndarray:
    """The 4x4 homogeneous transform [[R, p], [0, 1]]."""
    T = np.eye(4)
    T[:3, 3] = xyz
    if rotation is not None:
        T[:3, :3] = rotation
    return T


def rotation_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mujoco_shapes(model, qpos_seq, mocap_pos_seq=None, plane_size: float = 1.0) -> list[Shape]:
    """The visible geoms of a MuJoCo ``model`` at each configuration of ``qpos_seq`` (F, nq)
    and, if the model has mocap bodies, their positions ``mocap_pos_seq`` (F, nmocap, 3).

    For every frame: ``data.qpos = q``, ``mj_forward`` (forward kinematics), then read the
    world pose of each geom (``geom_xpos``, ``geom_xmat``). Planes become thin boxes
    (an infinite plane, size 0, is drawn ``plane_size`` wide). Geoms of the world body are
    ``shared`` scenery. Meshes and height fields are skipped.
    """
    import mujoco

    qpos_seq = np.asarray(qpos_seq, dtype=np.float64)
    if qpos_seq.ndim != 2 or qpos_seq.shape[1] != model.nq:
        raise ValueError(f"qpos_seq must have shape (F, {model.nq}), got {qpos_seq.shape}")
    F, G = len(qpos_seq), model.ngeom
    if mocap_pos_seq is not None:
        mocap_pos_seq = np.asarray(mocap_pos_seq, dtype=np.float64)
        if mocap_pos_seq.shape != (F, model.nmocap, 3):
            raise ValueError(
                f"mocap_pos_seq must have shape ({F}, {model.nmocap}, 3), got {mocap_pos_seq.shape}"
            )
    data = mujoco.MjData(model)
    xpos, xmat = np.zeros((F, G, 3)), np.zeros((F, G, 3, 3))
    for f, q in enumerate(qpos_seq):
        data.qpos[:] = q
        if mocap_pos_seq is not None:
            data.mocap_pos[:] = mocap_pos_seq[f]
        mujoco.mj_forward(model, data)
        xpos[f], xmat[f] = data.geom_xpos, data.geom_xmat.reshape(G, 3, 3)

    G_ = mujoco.mjtGeom
    kinds = {
        int(G_.mjGEOM_BOX): "box",
        int(G_.mjGEOM_SPHERE): "sphere",
        int(G_.mjGEOM_CYLINDER): "cylinder",
        int(G_.mjGEOM_CAPSULE): "capsule",
    }
    shapes = []
    for g in range(G):
        rgba = model.geom_rgba[g]
        if model.geom_matid[g] >= 0:  # a material's colour wins over the geom's own
            rgba = model.mat_rgba[model.geom_matid[g]]
        if rgba[3] == 0:
            continue  # invisible in MuJoCo too
        gtype, size = int(model.geom_type[g]), model.geom_size[g]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        poses = np.array([pose(xpos[f, g], xmat[f, g]) for f in range(F)])
        if gtype == int(G_.mjGEOM_PLANE):
            half = [s if s > 0 else plane_size / 2 for s in size[:2]]
            thickness = 0.005 * max(half)
            # Lower the slab by its half thickness so that its top face is the plane.
            poses = poses @ pose((0.0, 0.0, -thickness))
            kind, size = "box", (half[0], half[1], thickness)
        elif gtype in kinds:
            kind = kinds[gtype]
            size = {"box": size[:3], "sphere": size[:1]}.get(kind, size[:2])
        else:
            continue
        shared = model.geom_bodyid[g] == 0
        shapes.append(
            Shape(
                name,
                kind,
                tuple(float(s) for s in size),
                tuple(float(c) for c in rgba),
                poses[:1] if shared else poses,
                shared,
            )
        )
    return shapes


def reacher_shapes(env, obs) -> list[Shape]:
    """The Reacher arm and target for each observation row: obs -> qpos -> MuJoCo geom poses."""
    from ilcourse.envs import reacher

    model = env.unwrapped.model  # the env's own MjModel (loaded from reacher.model_xml_path())
    q_and_target = [reacher.qpos_from_obs(o) for o in obs]
    qpos = np.array([q for q, _ in q_and_target])
    # The target is a mocap body: its (x, y) from the observation, its height from the model.
    target_z = model.body_pos[model.body("target").id, 2]
    mocap = np.array([[[x, y, target_z]] for _, (x, y) in q_and_target])
    return mujoco_shapes(model, qpos, mocap)


def pushbox_shapes(env, obs) -> list[Shape]:
    """PushBox seen from above: the agent disk, the box, the goal marker and the obstacle.

    Positions come straight from the observation (``PushBoxEnv.OBS_LAYOUT``), sizes from the
    env's geometry attributes. The 2D world is drawn as flat solids on the floor z = 0.
    """
    base = env.unwrapped
    layout = type(base).OBS_LAYOUT
    obs = np.asarray(obs, dtype=np.float64)

    def part(name):
        return obs[:, layout[name]]

    agent_xy, box_xy, goal_xy = part("agent_xy"), part("box_xy"), part("goal_xy")
    cos_sin = part("box_rot")
    angle = np.arctan2(cos_sin[:, 1], cos_sin[:, 0])
    has_obstacle = part("obstacle_flag")[0, 0] > 0.5
    obstacle_xy = part("obstacle_xy")[:1]

    r_agent = float(base.agent_radius)
    half_box = float(np.mean(base.box_size)) / 2  # box_size is the side length
    h = 0.4 * r_agent  # thickness of the flat solids

    def at(xy, z, angles=None):
        return np.array(
            [
                pose((x, y, z), rotation_z(0.0 if angles is None else angles[i]))
                for i, (x, y) in enumerate(xy)
            ]
        )

    x0, y0, x1, y1 = _arena_bounds(base)
    floor = Shape(
        "floor",
        "box",
        ((x1 - x0) / 2, (y1 - y0) / 2, h / 4),
        (0.93, 0.93, 0.9, 1.0),
        pose(((x0 + x1) / 2, (y0 + y1) / 2, -h / 4))[None],
        shared=True,
    )
    shapes = [
        floor,
        Shape("agent", "cylinder", (r_agent, h), (0.85, 0.35, 0.1, 1.0), at(agent_xy, h)),
        Shape("box", "box", (half_box, half_box, h), (0.45, 0.3, 0.15, 1.0), at(box_xy, h, angle)),
    ]
    # The goal marker: a flat disk of radius goal_tolerance (box centre inside it = success).
    shapes.append(
        Shape(
            "goal",
            "cylinder",
            (float(base.goal_tolerance), h / 8),
            (0.2, 0.75, 0.3, 0.6),
            at(goal_xy[:1], h / 8),
        )
    )
    if has_obstacle:
        shapes.append(
            Shape(
                "obstacle",
                "cylinder",
                (float(base.obstacle_radius), h),
                (0.3, 0.3, 0.3, 1.0),
                at(obstacle_xy, h),
            )
        )
        if getattr(base, "blocked_side", None) is not None:
            from ilcourse.envs.arena import blocked_wall

            start, end = blocked_wall(obstacle_xy[0], goal_xy[0], base.blocked_side)
            shapes.append(_wall("blocked_wall", start, end, base.wall_radius, h, shared=False))
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    for i in range(4):  # the arena's edges
        shapes.append(_wall(f"edge{i}", corners[i], corners[(i + 1) % 4], base.wall_radius, h))
    return shapes


def _wall(name, start, end, half_width, height, shared=True) -> Shape:
    """A straight wall from ``start`` to ``end`` on the floor, as a box."""
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    d = end - start
    T = pose((*(start + end) / 2, height), rotation_z(np.arctan2(d[1], d[0])))
    return Shape(
        name,
        "box",
        (np.linalg.norm(d) / 2 + half_width, half_width, height),
        (0.35, 0.35, 0.4, 1.0),
        T[None],
        shared,
    )


def _arena_bounds(base) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max); PushBox gives (lo, hi) for both x and y."""
    b = np.asarray(base.arena_bounds, dtype=np.float64).ravel()
    x_min, y_min, x_max, y_max = (float(v) for v in (b if b.size == 4 else b[[0, 0, 1, 1]]))
    return x_min, y_min, x_max, y_max


def steer_shapes(env, obs):
    """Steer seen from above, for ``ilcourse.viz.meshcat.replay_shapes``: agent, goal, obstacle, walls."""
    base = getattr(env, "unwrapped", env)
    L = type(base).OBS_LAYOUT
    obs = np.asarray(getattr(obs, "obs", obs), dtype=np.float64)
    h = 0.4 * base.agent_radius

    def at(xy, z):
        return np.array([pose((x, y, z)) for x, y in xy])

    x0, y0, x1, y1 = _arena_bounds(base)
    shapes = [
        Shape("floor", "box", ((x1 - x0) / 2, (y1 - y0) / 2, h / 4), (0.93, 0.93, 0.9, 1.0),
              pose(((x0 + x1) / 2, (y0 + y1) / 2, -h / 4))[None], shared=True),
        Shape("agent", "cylinder", (float(base.agent_radius), h), (0.85, 0.25, 0.25, 1.0),
              at(obs[:, L["agent_xy"]], h)),
        Shape("goal", "cylinder", (float(base.goal_tolerance), h / 8), (0.2, 0.75, 0.3, 0.6),
              at(obs[:1, L["goal_xy"]], h / 8)),
    ]
    if obs[0, L["obstacle_flag"]][0] > 0.5:
        shapes.append(Shape("obstacle", "cylinder", (float(base.obstacle_radius), h), (0.3, 0.3, 0.3, 1.0),
                            at(obs[:1, L["obstacle_xy"]], h)))
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    shapes += [_wall(f"edge{i}", corners[i], corners[(i + 1) % 4], base.wall_radius, h) for i in range(4)]
    return shapes


def task_shapes(env):
    """The function ``(env, obs) -> shapes`` that draws ``env``'s task, or None for another env.

    Dispatch is on the env's class (``isinstance``: a subclass of a task is drawn like it).
    Each task's module is imported only here, on first use, so replaying PushBox never
    imports MuJoCo just to find out that the env is not a Reacher.
    """
    base = getattr(env, "unwrapped", env)
    from ilcourse.envs.pushbox import PushBoxEnv

    if isinstance(base, PushBoxEnv):
        return pushbox_shapes
    from ilcourse.envs.reacher import ReacherEnv

    if isinstance(base, ReacherEnv):
        return reacher_shapes
    from ilcourse.envs.steer import SteerEnv

    if isinstance(base, SteerEnv):
        return steer_shapes
    return None


# ---------------------------------------------------------------------------------------------
# 2. Drawing: shapes -> recorded meshcat commands -> one self-contained HTML page
# ---------------------------------------------------------------------------------------------


class Replay(HTML):
    """What ``replay`` returns: an ``IPython.display.HTML`` (an iframe holding the page, so it
    shows inline) that also keeps the standalone page in ``.page``."""

    def __init__(self, page: str, height: int = 400):
        self.page = page
        frame = (
            f'<div><iframe srcdoc="{html.escape(page, quote=True)}" style="width: 100%; '
            f'height: {int(height)}px; border: none"></iframe></div>'
        )
        super().__init__(frame)

    def export_html(self, path) -> Path:
        """Write the standalone page to ``path`` (open it in any browser, no server needed)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.page, encoding="utf-8")
        return path


class _Recorder:
    """Stands in for meshcat's ViewerWindow: keeps each drawing command instead of sending it,
    so a page can be built without any server. ``also`` is a live window to forward to."""

    def __init__(self, also=None):
        self.commands, self.also = [], also

    def send(self, command):
        import umsgpack

        self.commands.append(umsgpack.packb(command.lower()))
        if self.also is not None:
            self.also.send(command)

    def get_scene(self) -> str:
        """The page meshcat's server would build (``static_html``): its JavaScript inlined and
        each command a ``data:`` URL, so the page fetches nothing from the network."""
        import meshcat

        js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()
        # In order, one at a time (await): the animation needs the objects drawn before it.
        calls = "".join(
            'await fetch("data:application/octet-binary;base64,{}").then(r => r.arrayBuffer())'
            ".then(b => viewer.handle_command_bytearray(new Uint8Array(b)));\n".format(
                base64.b64encode(c).decode("ascii")
            )
            for c in self.commands
        )
        calls = "(async () => {\n" + calls + "})();"
        return _PAGE.format(title="ilcourse replay", js=js, commands=calls)


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
</body>
</html>
"""


def _geometry(shape: Shape):
    """The meshcat geometry of ``shape``, and the fixed offset from the shape's frame to it."""
    import meshcat.geometry as g

    # three.js builds cylinders along y; MuJoCo's axis is z: turn y onto z (+90 deg about x).
    y_to_z = pose(rotation=[[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    if shape.kind == "box":
        return [(g.Box([2 * s for s in shape.size]), np.eye(4))]
    if shape.kind == "sphere":
        return [(g.Sphere(shape.size[0]), np.eye(4))]
    r, half = shape.size
    parts = [(g.Cylinder(2 * half, r), y_to_z)]
    if shape.kind == "capsule":  # meshcat has no capsule: a cylinder with two sphere caps
        parts += [(g.Sphere(r), pose((0, 0, half))), (g.Sphere(r), pose((0, 0, -half)))]
    return parts


def _normalise(shapes: list[Shape]) -> np.ndarray:
    """A transform that centres the scene at the origin and scales it to about 1 unit, so one
    camera placement suits both the Reacher (0.2 m) and PushBox (whatever units it uses)."""
    # Centres of everything, but only the moving parts' sizes: a wide floor must not count.
    points = np.concatenate([s.poses[:, :3, 3] for s in shapes])
    reach = max([max(s.size) for s in shapes if len(s.poses) > 1] or [0.0])
    lo, hi = points.min(axis=0) - reach, points.max(axis=0) + reach
    centre, radius = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-9)
    centre[2] = 0.0
    T = np.diag([1 / radius] * 3 + [1.0])
    T[:3, 3] = -centre / radius
    return T


def _pad(poses: np.ndarray, n: int) -> np.ndarray:
    """Hold the last pose so that a shorter episode waits at its end for the longer one."""
    return np.concatenate([poses, np.repeat(poses[-1:], n - len(poses), axis=0)])


def _roles(learner: list[Shape], expert: list[Shape] | None, learner_color=None):
    """Prefix names by role; the expert becomes the ghost; shared scenery is kept once."""
    out = []
    for s in learner:
        rgba = s.rgba if (s.shared or learner_color is None) else _rgba(learner_color)
        out.append(replace(s, name=("scene/" if s.shared else "learner/") + s.name, rgba=rgba))
    for s in expert or []:
        if not s.shared:
            out.append(replace(s, name="expert/" + s.name, rgba=GHOST_RGBA))
    return out


def _rgba(color) -> tuple:
    c = tuple(float(v) for v in color)
    if len(c) not in (3, 4) or not all(0 <= v <= 1 for v in c):
        raise ValueError(f"learner_color must be 3 or 4 numbers in [0, 1], got {color!r}")
    return c if len(c) == 4 else c + (1.0,)


def replay_shapes(
    learner: list[Shape],
    expert: list[Shape] | None = None,
    *,
    fps: float = 30.0,
    backend: str = "meshcat",
    html_path=None,
    live: bool = False,
    height: int = 400,
    learner_color=None,
) -> Replay:
    """Animate shapes (see ``replay``, which builds them from trajectories)."""
    if backend not in ("meshcat", "matplotlib"):
        raise ValueError(f"backend must be 'meshcat' or 'matplotlib', got {backend!r}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    shapes = _roles(learner, expert, learner_color)
    n_frames = max(len(s.poses) for s in shapes)
    if backend == "meshcat":
        try:
            import meshcat  # noqa: F401
        except ImportError:
            backend = "matplotlib"
    if backend == "matplotlib":
        page = _matplotlib_page(shapes, n_frames, fps)
    else:
        page = _meshcat_page(shapes, n_frames, fps, live)
    result = Replay(page, height=height)
    if html_path is not None:
        result.export_html(html_path)
    return result


def _meshcat_page(shapes: list[Shape], n_frames: int, fps: float, live: bool) -> str:
    import meshcat
    import meshcat.geometry as g
    from meshcat.animation import Animation

    live_window = None
    if live:
        viewer = get_viewer()
        viewer.delete()  # a reused viewer shows only the newest replay
        live_window = viewer.window
    vis = meshcat.Visualizer(window=_Recorder(also=live_window))

    # The view: no grid or axes, a camera above and slightly in front, looking down.
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    # The camera node is y-up (three.js): [x, y, z] here is the world point (x, -z, y).
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 1.9, 0.9])
    vis.set_transform(_normalise(shapes))

    anim = Animation(default_framerate=fps)
    for s in shapes:
        material = g.MeshPhongMaterial(
            color=_hex(s.rgba), opacity=s.rgba[3], transparent=s.rgba[3] < 1
        )
        for i, (geometry, offset) in enumerate(_geometry(s)):
            vis[s.name][f"part{i}"].set_object(geometry, material)
            vis[s.name][f"part{i}"].set_transform(offset)
        vis[s.name].set_transform(s.poses[0])
        if len(s.poses) > 1:
            for f, T in enumerate(_pad(s.poses, n_frames)):
                with anim.at_frame(vis, f) as frame:
                    frame[s.name].set_transform(T)
    if anim.clips:
        # Loop for ever: a replay is watched more than once.
        vis.set_animation(anim, play=True, repetitions=float("inf"))
    return vis.window.get_scene()


def _hex(rgba) -> int:
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


def _footprint(shape: Shape, T: np.ndarray):
    """The shape seen from above, as a matplotlib patch (top-down projection onto z = 0)."""
    from matplotlib.patches import Circle, Patch, Polygon

    kw = dict(facecolor=shape.rgba[:3], alpha=shape.rgba[3], edgecolor="none")
    p, R = T[:3, 3], T[:3, :3]
    if shape.kind == "sphere":
        return [Circle((p[0], p[1]), shape.size[0], **kw)]
    if shape.kind == "box":
        hx, hy, _ = shape.size
        corners = [
            (p + R @ [sx * hx, sy * hy, 0])[:2] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
        return [Polygon(corners, closed=True, **kw)]
    r, half = shape.size
    axis = R[:, 2]
    if abs(axis[2]) > 0.9:  # standing up: a disk
        return [Circle((p[0], p[1]), r, **kw)]
    a, b = (p + half * axis)[:2], (p - half * axis)[:2]
    d = (a - b) / max(np.linalg.norm(a - b), 1e-12)
    n = np.array([-d[1], d[0]]) * r
    patches: list[Patch] = [Polygon([a + n, b + n, b - n, a - n], closed=True, **kw)]
    if shape.kind == "capsule":
        patches += [Circle((a[0], a[1]), r, **kw), Circle((b[0], b[1]), r, **kw)]
    return patches


_ICONS = {
    "fa-minus": "&minus;",
    "fa-plus": "+",
    "fa-fast-backward": "|&#9664;&#9664;",
    "fa-step-backward": "|&#9664;",
    "fa-play fa-flip-horizontal": "&#9664;",
    "fa-pause": "||",
    "fa-play": "&#9654;",
    "fa-step-forward": "&#9654;|",
    "fa-fast-forward": "&#9654;&#9654;|",
}


def _matplotlib_page(shapes: list[Shape], n_frames: int, fps: float, max_frames: int = 50):
    """Top-down view of the same scene, animated with FuncAnimation and saved as JS-HTML."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    stride = max(1, int(np.ceil(n_frames / max_frames)))  # few frames keep the page small
    frames = list(range(0, n_frames, stride))
    order = sorted(shapes, key=lambda s: s.poses[0, 2, 3])  # low things first (the floor)
    T_view = np.linalg.inv(_normalise(shapes))
    centre, radius = T_view[:2, 3], T_view[0, 0]

    fig, ax = plt.subplots(figsize=(4, 4), dpi=72)
    ax.set_xlim(centre[0] - radius, centre[0] + radius)
    ax.set_ylim(centre[1] - radius, centre[1] + radius)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.locator_params(nbins=4)  # few tick labels: text is most of the drawing time
    still = [s for s in order if len(s.poses) == 1]
    moving = [(i, s, _pad(s.poses, n_frames)) for i, s in enumerate(order) if len(s.poses) > 1]
    for s in still:  # drawn once; z-order keeps low things below
        for patch in _footprint(s, s.poses[0]):
            patch.set_zorder(order.index(s))
            ax.add_patch(patch)
    drawn: list = []  # the moving shapes' patches of the frame on screen

    def draw(f):
        while drawn:
            drawn.pop().remove()
        for i, s, poses in moving:
            for patch in _footprint(s, poses[f]):
                patch.set_zorder(i)
                drawn.append(ax.add_patch(patch))
        ax.set_title(f"frame {f}   (learner solid, expert ghost)", fontsize=9)

    anim = FuncAnimation(fig, draw, frames=frames, interval=1000 * stride / fps)
    body = anim.to_jshtml(default_mode="loop")
    plt.close(fig)
    # to_jshtml links its button icons from a CDN: drop the link, use plain text symbols, so
    # the page fetches nothing from the network.
    body = re.sub(r"<link[^>]*font-awesome[^>]*>", "", body)
    for icon, text in _ICONS.items():
        body = body.replace(f'<i class="fa {icon}"></i>', text)
    return (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>ilcourse replay</title>'
        f"</head><body>\n{body}\n</body></html>\n"
    )


# ---------------------------------------------------------------------------------------------
# The public door: trajectories in, a replay out
# ---------------------------------------------------------------------------------------------


def _obs_of(name: str, value, obs_dim: int | None) -> np.ndarray:
    obs = getattr(value, "obs", value)  # a Trajectory, or the raw (T+1, obs_dim) array
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 2 or (obs_dim is not None and obs.shape[1] != obs_dim):
        want = f"(T+1, {obs_dim})" if obs_dim is not None else "(T+1, obs_dim)"
        raise ValueError(
            f"{name} must be a Trajectory or an obs array of shape {want}, got shape {obs.shape}"
        )
    if len(obs) == 0:
        raise ValueError(f"{name} must have at least one observation, got 0 rows")
    return obs


def replay(
    learner,
    env,
    expert=None,
    *,
    fps: float | None = None,
    backend: str = "meshcat",
    html_path=None,
    live: bool = False,
    height: int = 400,
    learner_color=None,
) -> Replay:
    """Replay a rollout in 3D: the learner solid and, if given, the expert as a ghost.

    learner, expert: a ``Trajectory`` or its observations, an array of shape (T+1, obs_dim).
    env: the task (a ``ReacherEnv`` or ``PushBoxEnv``, wrapped or not, or its Gymnasium id).
    fps: playback speed; default the env's ``metadata["render_fps"]``, else 30.
    backend: ``"meshcat"`` (3D, falls back to matplotlib if meshcat is missing) or
    ``"matplotlib"`` (a top-down animation). html_path: also write the standalone page there.
    live: also draw in the live meshcat viewer (``get_viewer().url()`` to open it).
    learner_color: (r, g, b) in [0, 1] to paint the learner's moving parts one colour.

    Returns a ``Replay``: display it (last line of a cell) or ``.export_html(path)`` it.
    """
    if isinstance(env, str):
        import gymnasium as gym

        import ilcourse  # noqa: F401  (registers the ids)

        env = gym.make(env)
    base = getattr(env, "unwrapped", env)
    task = task_shapes(base)
    if task is None:
        raise TypeError(
            "env must be a PushBoxEnv or a ReacherEnv (wrapped or not, or its Gymnasium id), "
            f"got {type(base).__module__}.{type(base).__name__}"
        )
    shape = getattr(getattr(base, "observation_space", None), "shape", None)
    obs_dim = shape[0] if shape else None
    learner_shapes = task(base, _obs_of("learner", learner, obs_dim))
    expert_shapes = None if expert is None else task(base, _obs_of("expert", expert, obs_dim))
    if fps is None:
        fps = float(getattr(base, "metadata", {}).get("render_fps") or 30)
    return replay_shapes(
        learner_shapes,
        expert_shapes,
        fps=fps,
        backend=backend,
        html_path=html_path,
        live=live,
        height=height,
        learner_color=learner_color,
    )


# ---------------------------------------------------------------------------------------------
# 3. The live viewer: one meshcat server per kernel, on 127.0.0.1 only
# ---------------------------------------------------------------------------------------------

_viewer = None  # (process, Visualizer) of this kernel's server, started by get_viewer()


def get_viewer():
    """This kernel's live ``meshcat.Visualizer`` (started on first use, then reused).

    The server runs in a child process (``python -m ilcourse.viz.meshcat``) whose web and
    ZeroMQ sockets listen on 127.0.0.1 at free ports the system picks, so it works when
    meshcat's defaults (7000, 6000) are taken. It stops when Python exits. Open ``.url()``.
    """
    global _viewer
    if _viewer is not None and _viewer[0].poll() is None:
        return _viewer[1]
    import meshcat
    from meshcat.visualizer import ViewerWindow

    log = tempfile.TemporaryFile()  # the server's chatter; read back only if it fails
    env = dict(os.environ)
    # The child must import this package even when it was put on sys.path by hand (Colab).
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "ilcourse.viz.meshcat", "--parent", str(os.getpid())],
        stdout=subprocess.PIPE,
        stderr=log,
        stdin=subprocess.DEVNULL,
        env=env,
        # A new session: interrupting a notebook cell (SIGINT to the group) keeps the server.
        start_new_session=True,
    )
    urls = {}
    while len(urls) < 2:
        line = proc.stdout.readline().decode().strip()
        if not line:  # the child closed its output: it failed to start
            proc.wait()
            log.seek(0)
            raise RuntimeError("the meshcat server exited at start-up:\n" + log.read().decode())
        key, _, value = line.partition("=")
        urls[key] = value
    window = ViewerWindow(zmq_url=urls["zmq_url"], start_server=False, server_args=[])
    # ViewerWindow asked the server for its URL; keep the loopback one we were told.
    window.web_url = urls["web_url"]
    _viewer = (proc, meshcat.Visualizer(window=window))
    return _viewer[1]


def close_viewer() -> None:
    """Stop this kernel's live server (also done at exit). Safe to call twice.

    meshcat's own ``Visualizer.close()`` raises (its window has no ``close``), so the ZeroMQ
    socket is closed here and the server process is terminated, then killed if it lingers.
    """
    global _viewer
    if _viewer is None:
        return
    proc, vis = _viewer
    _viewer = None
    vis.window.zmq_socket.close(linger=0)
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    proc.stdout.close()


atexit.register(close_viewer)


def _serve(parent_pid: int) -> None:
    """The child: meshcat's ZeroMQ-to-WebSocket bridge, every socket on 127.0.0.1."""
    import tornado.httpserver
    import tornado.ioloop
    import tornado.netutil
    import tornado.web
    import zmq
    from meshcat.servers import zmqserver as zs
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackApp(tornado.web.Application):
        def listen(self, port, address="", **kwargs):
            # meshcat calls listen(port) with no address, which means every interface.
            sockets = tornado.netutil.bind_sockets(port, address=LOOPBACK)
            server = tornado.httpserver.HTTPServer(self, **kwargs)
            server.add_sockets(sockets)
            self.port = sockets[0].getsockname()[1]
            return server

    class LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self):  # meshcat's own routes, served by the loopback app
            return LoopbackApp(
                [
                    (
                        r"/static/(.*)",
                        zs.StaticFileHandlerNoCache,
                        {"path": zs.VIEWER_ROOT, "default_filename": zs.VIEWER_HTML},
                    ),
                    (r"/", zs.WebSocketHandler, {"bridge": self}),
                ]
            )

    # Port 0 and ":*": the system picks a free port, so taken defaults do not matter.
    bridge = LoopbackBridge(zmq_url=f"tcp://{LOOPBACK}:*", host=LOOPBACK, port=0)
    bridge.zmq_url = bridge.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
    bridge.fileserver_port = bridge.app.port
    bridge.web_url = f"http://{LOOPBACK}:{bridge.app.port}/static/"
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stdout = sys.stderr  # nobody reads our stdout any more: do not let it fill up

    def stop_if_orphaned():
        # If the kernel died without running atexit (killed), do not outlive it.
        if os.getppid() != parent_pid:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, 1000).start()
    bridge.run()


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="meshcat server on 127.0.0.1 (ilcourse)")
    parser.add_argument("--parent", type=int, required=True, help="pid of the kernel")
    _serve(parser.parse_args().parent)
