"""3D replays of rollouts: the learner solid, the expert beside it as a translucent ghost.

    from ilcourse.viz.replay import replay
    replay(learner_traj, env, expert=expert_traj)      # shows inline in a notebook
    replay(learner_traj, env, html_path="artifacts/reacher.html")   # plays offline in a browser

How it works, in three steps a student can read one at a time:

1. The task draws itself: ``env.replay_shapes(obs)`` turns observations into ``Shape``s, a box,
   sphere, cylinder or capsule with one world pose per frame (``ilcourse.envs.shapes``);
   ``ilcourse.viz.scene`` names them by role and makes the expert a ghost.
2. ``replay_scene`` draws those shapes with meshcat and adds an animation timeline. The drawing
   commands are recorded, not sent anywhere, and packed into ONE self-contained HTML page
   (meshcat's JavaScript inlined): it plays offline, with no server, and a notebook shows it in
   an ``<iframe srcdoc=...>`` that still works when the saved notebook is opened elsewhere.
   ``backend="matplotlib"`` draws the same shapes top-down (``ilcourse.viz.plots.replay_page``).
3. ``live=True`` also sends the scene to the live meshcat viewer (``ilcourse.viz.live``).
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np
from IPython.display import HTML

from ilcourse.envs.shapes import Shape, pose
from ilcourse.viz.scene import normalise, pad, roles, task_env, task_shapes

# ---------------------------------------------------------------------------------------------
# Recording: meshcat's drawing commands kept, then packed into one self-contained HTML page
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


def _hex(rgba) -> int:
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


def replay_scene(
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
    """Animate shapes (``env.replay_shapes(obs)``; see ``replay``, which builds them from trajectories)."""
    if backend not in ("meshcat", "matplotlib"):
        raise ValueError(f"backend must be 'meshcat' or 'matplotlib', got {backend!r}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    shapes = roles(learner, expert, learner_color)
    n_frames = max(len(s.poses) for s in shapes)
    if backend == "meshcat":
        try:
            import meshcat  # noqa: F401
        except ImportError:
            backend = "matplotlib"
    if backend == "matplotlib":
        from ilcourse.viz.plots import replay_page  # matplotlib only when asked for

        page = replay_page(shapes, n_frames, fps)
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
        from ilcourse.viz.live import get_viewer

        viewer = get_viewer()
        viewer.delete()  # a reused viewer shows only the newest replay
        live_window = viewer.window
    vis = meshcat.Visualizer(window=_Recorder(also=live_window))

    # The view: no grid or axes, a camera above and slightly in front, looking down.
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    # The camera node is y-up (three.js): [x, y, z] here is the world point (x, -z, y).
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 1.9, 0.9])
    vis.set_transform(normalise(shapes))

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
            for f, T in enumerate(pad(s.poses, n_frames)):
                with anim.at_frame(vis, f) as frame:
                    frame[s.name].set_transform(T)
    if anim.clips:
        # Loop for ever: a replay is watched more than once.
        vis.set_animation(anim, play=True, repetitions=float("inf"))
    return vis.window.get_scene()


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
    env: the task (an env with ``replay_shapes(obs)``: PushBox, Steer or Reacher; wrapped or not,
        or its Gymnasium id).
    fps: playback speed; default the env's ``metadata["render_fps"]``, else 30.
    backend: ``"meshcat"`` (3D, falls back to matplotlib if meshcat is missing) or
    ``"matplotlib"`` (a top-down animation). html_path: also write the standalone page there.
    live: also draw in the live meshcat viewer (``ilcourse.viz.live.get_viewer().url()`` to open it).
    learner_color: (r, g, b) in [0, 1] to paint the learner's moving parts one colour.

    Returns a ``Replay``: display it (last line of a cell) or ``.export_html(path)`` it.
    """
    base = task_env(env)
    learner_shapes, expert_shapes = task_shapes(base, learner, expert)
    if fps is None:
        fps = float(getattr(base, "metadata", {}).get("render_fps") or 30)
    return replay_scene(
        learner_shapes,
        expert_shapes,
        fps=fps,
        backend=backend,
        html_path=html_path,
        live=live,
        height=height,
        learner_color=learner_color,
    )
