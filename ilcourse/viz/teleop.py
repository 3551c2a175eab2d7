"""Teleoperation: you are the expert. Drive Steer from the keyboard or the mouse, record the
episodes as demonstrations, and gate HG-DAgger yourself (the learner drives, you hold the space
bar to take over).

One code path, whoever operates::

    browser keys / mouse  --\\
                             >-- message {"kind": "step", "keys": [...], "target": [x, y] | None}
    ScriptedOperator -------/        |
                                 parse_message -> OperatorInput -> input_to_action -> env.step

The page (``teleop_assets/teleop.js``) sends ONE message per control step and draws the frame it
gets back, so the simulation advances exactly one step per message (a test presses a key five
times and gets five steps, however slow the machine). ``TeleopWidget`` (an anywidget) carries the
messages through the Jupyter kernel; ``ilcourse.viz.teleop_server`` serves the same page over HTTP
for a lecture. Where no browser is attached (nbval, a script), ``ScriptedOperator`` writes the same
messages from the scripted expert, with a reaction delay and noise, into the same handler.

Keys (``event.key`` in the browser): arrows or W A S D move at full speed (two at once: a
diagonal); holding the mouse button on the canvas sets a target point the agent steers to (keys win
when both are given); Enter ends the episode early; in HG-DAgger mode ``n`` lets the learner take
one step (clock ``"key"``) and holding the space bar hands control to you on the next step.

Every finished episode is a ``Trajectory`` whose ``acts`` are the executed actions and whose
``infos[t]["operator"]`` says whether the operator chose action t; after every episode all of them
are saved with ``ilcourse.data.save`` (written atomically, ``ilcourse.utils.atomic_write``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ilcourse.data import Trajectory, Transitions, load, save
from ilcourse.envs.steer import SteerEnv
from ilcourse.utils import check_int, check_number, check_positive_int

ASSETS = Path(__file__).with_name("teleop_assets")

# event.key -> direction (x right, y UP, as in the arena). Letters are compared in lower case.
KEY_DIRECTIONS = {
    "ArrowUp": (0.0, 1.0), "w": (0.0, 1.0),
    "ArrowDown": (0.0, -1.0), "s": (0.0, -1.0),
    "ArrowLeft": (-1.0, 0.0), "a": (-1.0, 0.0),
    "ArrowRight": (1.0, 0.0), "d": (1.0, 0.0),
}
TAKEOVER_KEY = " "  # the space bar: held, the operator drives (HG-DAgger's gate)
STEP_KEY = "n"  # with clock "key" in HG-DAgger mode: let the learner take one step
END_KEY = "Enter"  # end the episode now (it is saved as truncated)
MODES = ("record", "hg")
CLOCKS = ("realtime", "key")


def normalise_key(key: str) -> str:
    """Browser ``event.key`` as the mapping reads it: single letters in lower case (Shift, Caps)."""
    return key.lower() if len(key) == 1 else key


@dataclass(frozen=True)
class OperatorInput:
    """What the operator is doing at one control step.

    keys: the keys held (``event.key`` names). target: the mouse target point (arena units) or
    None. takeover: the take-over key is held (HG-DAgger: the operator drives this step).
    """

    keys: frozenset = field(default_factory=frozenset)
    target: tuple | None = None
    takeover: bool = False

    @property
    def drives(self) -> bool:
        """True when the input commands a motion (a driving key or a mouse target)."""
        return self.target is not None or any(k in KEY_DIRECTIONS for k in self.keys)


def parse_message(msg) -> OperatorInput:
    """The page's step message ``{"kind": "step", "keys": [...], "target": [x, y] | None}`` as an
    ``OperatorInput``; a malformed message raises ValueError or TypeError naming the field."""
    if not isinstance(msg, dict):
        raise TypeError(f"msg must be a dict, got {type(msg).__name__}")
    keys = msg.get("keys", [])
    if not isinstance(keys, (list, tuple)) or not all(isinstance(k, str) for k in keys):
        raise TypeError(f"msg['keys'] must be a list of key names (strings), got {keys!r}")
    keys = frozenset(normalise_key(k) for k in keys)
    target = msg.get("target")
    if target is not None:
        if (not isinstance(target, (list, tuple)) or len(target) != 2
                or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in target)):
            raise ValueError(f"msg['target'] must be None or two finite numbers [x, y], got {target!r}")
        target = (float(target[0]), float(target[1]))
    return OperatorInput(keys=keys, target=target, takeover=TAKEOVER_KEY in keys)


def input_to_action(inp: OperatorInput, agent_xy, env: SteerEnv) -> np.ndarray:
    """The operator's action a in [-1, 1]^2 (Steer's commanded velocity, in units of max_speed).

    - Driving keys: the sum of their directions, scaled to length 1 (a diagonal is not faster).
      Opposite keys cancel.
    - Otherwise a mouse target: head for it at full speed, slowing so as to stop on it (the
      speed that covers the remaining distance in one control step, at most 1).
    - Nothing held: stand still (0, 0).
    """
    if not isinstance(inp, OperatorInput):
        raise TypeError(f"inp must be an OperatorInput, got {type(inp).__name__}")
    direction = np.zeros(2)
    for key in inp.keys:
        direction += KEY_DIRECTIONS.get(key, (0.0, 0.0))
    norm = np.linalg.norm(direction)
    if any(k in KEY_DIRECTIONS for k in inp.keys):
        return (direction / norm if norm > 0 else direction).astype(np.float32)
    if inp.target is not None:
        to = np.asarray(inp.target, dtype=np.float64) - np.asarray(agent_xy, dtype=np.float64)
        dist = np.linalg.norm(to)
        step = env.max_speed * env.dt  # distance covered in one control step at |a| = 1
        if dist < 1e-9:
            return np.zeros(2, dtype=np.float32)
        return (to / dist * min(1.0, dist / step)).astype(np.float32)
    return np.zeros(2, dtype=np.float32)


def keys_for_action(action) -> list[str]:
    """The arrow keys a person would hold for ``action``: its direction rounded to the nearest of
    the 8 the keyboard can give (the inverse of ``input_to_action`` up to that rounding); [] for a
    (near) zero action."""
    a = np.asarray(action, dtype=np.float64)
    if np.linalg.norm(a) < 0.1:
        return []
    octant = int(round(math.atan2(a[1], a[0]) / (math.pi / 4))) % 8
    dx, dy = round(math.cos(octant * math.pi / 4)), round(math.sin(octant * math.pi / 4))
    keys = []
    keys += ["ArrowRight"] if dx > 0 else ["ArrowLeft"] if dx < 0 else []
    keys += ["ArrowUp"] if dy > 0 else ["ArrowDown"] if dy < 0 else []
    return keys


# ---------------------------------------------------------------------------------------------
# The session: one env, the episodes recorded so far, one step per operator input
# ---------------------------------------------------------------------------------------------


def steer_scene(env: SteerEnv) -> dict:
    """The static drawing of the current episode (JSON numbers): arena, goal, obstacle, wall."""
    base = env.unwrapped
    assert isinstance(base, SteerEnv), f"steer_scene draws a SteerEnv, got {type(base).__name__}"
    wall = None if base.wall is None else [list(map(float, p)) for p in base.wall]
    return {
        "bounds": list(base.arena_bounds),
        "goal": [float(v) for v in base.goal],
        "goal_tolerance": base.goal_tolerance,
        "agent_radius": base.agent_radius,
        "obstacle": None if base.obstacle_xy is None else [float(v) for v in base.obstacle_xy],
        "obstacle_radius": base.obstacle_radius,
        "wall": wall,
    }


class TeleopSession:
    """Steer driven one step per ``OperatorInput``; records and saves every episode.

    Args:
        env: a SteerEnv (wrapped or not).
        mode: ``"record"`` (the operator drives every step: demonstrations) or ``"hg"`` (HG-DAgger:
            ``learner`` drives unless the take-over key is held; every step is watched).
        learner: the policy ``obs -> action`` that drives in ``"hg"`` mode.
        seed: episode i starts from ``env.reset(seed=seed + i)``.
        save_path: the ``.npz`` file all finished episodes are (re)written to, atomically, after
            each episode; None to keep them in memory only.
        episodes: episodes recorded earlier, to add to (``load_recorded(save_path)`` resumes).
    """

    def __init__(self, env, *, mode: str = "record", learner: Callable | None = None, seed: int = 0,
                 save_path: str | Path | None = None, episodes=()):
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, SteerEnv):
            raise TypeError(f"env must be a SteerEnv (PushBox is not supported yet), "
                            f"got {type(base).__name__}")
        if mode not in MODES:
            raise ValueError(f"mode must be 'record' or 'hg', got {mode!r}")
        if mode == "hg" and not callable(learner):
            raise TypeError(f"mode='hg' needs a callable learner obs -> action, got {learner!r}")
        self.env, self.mode, self.learner = env, mode, learner
        self.seed = check_int("seed", seed)
        self.save_path = None if save_path is None else Path(save_path)
        self.episodes: list[Trajectory] = list(episodes)
        self.steps_watched = 0  # HG-DAgger: every step of an hg episode is watched by the operator
        self.seq = 0  # the number of messages handled (the page matches replies to key presses)
        self._new_episode()

    # -- episode bookkeeping
    def _new_episode(self):
        self.obs, _ = self.env.reset(seed=self.seed + len(self.episodes))
        self._obs, self._acts, self._rews, self._infos = [self.obs], [], [], []
        self.last = {"done": False, "success": False, "human": False}

    def _finish(self, terminal: bool):
        traj = Trajectory(np.asarray(self._obs), np.asarray(self._acts, dtype=np.float32).reshape(-1, 2),
                          np.asarray(self._rews, dtype=np.float64), self._infos, terminal=terminal)
        self.episodes.append(traj)
        if self.save_path is not None:
            save(self.save_path, self.episodes)
        self._new_episode()
        return traj

    @property
    def agent_xy(self) -> np.ndarray:
        return np.asarray(self.obs[SteerEnv.OBS_LAYOUT["agent_xy"]], dtype=np.float64)

    @property
    def t(self) -> int:
        return len(self._acts)

    # -- one control step
    def step(self, inp: OperatorInput) -> dict:
        """Advance one control step (or end the episode on Enter); return the frame to draw."""
        if not isinstance(inp, OperatorInput):
            raise TypeError(f"inp must be an OperatorInput, got {type(inp).__name__}")
        self.seq += 1
        if END_KEY in inp.keys:
            if self._acts:  # an empty episode is not saved
                self._finish(terminal=False)
            return self.frame(status="episode ended")
        human = self.mode == "record" or inp.takeover
        if human:
            action = input_to_action(inp, self.agent_xy, self.env.unwrapped)
        else:
            assert self.learner is not None  # "hg" mode has a learner (checked in __init__)
            action = np.asarray(self.learner(self.obs), dtype=np.float32).reshape(2)
        if self.mode == "hg":
            self.steps_watched += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = {"operator": bool(human), "is_success": bool(info["is_success"])}
        self._obs.append(obs)
        self._acts.append(action)
        self._rews.append(float(reward))
        self._infos.append(info)
        self.obs = obs
        done = bool(terminated or truncated)
        status = "operator drives" if human else "learner drives"
        if done:
            outcome = "success" if info["is_success"] else "no success"
            status = f"episode {len(self.episodes) + 1} saved ({outcome})"
            self._finish(terminal=bool(terminated))
        return self.frame(status=status, human=human)

    def frame(self, status: str = "", human: bool = False) -> dict:
        """Everything the page draws (JSON numbers): the scene, the agent, its trail, counters."""
        trail = [[float(o[0]), float(o[1])] for o in self._obs]
        return {
            "seq": self.seq, "mode": self.mode, "episode": len(self.episodes), "t": self.t,
            "agent": [float(v) for v in self.agent_xy], "trail": trail, "human": bool(human),
            "scene": steer_scene(self.env), "status": status,
            "labels": self.labels(), "watched": self.steps_watched,
        }

    # -- what was recorded
    def labels(self) -> int:
        """Operator-chosen actions in the finished episodes (HG-DAgger's labels)."""
        return sum(int(i["operator"]) for t in self.episodes for i in (t.infos or []))

    def handle_message(self, msg) -> dict:
        """The page's (or a ScriptedOperator's) message -> one step -> the frame."""
        return self.step(parse_message(msg))


def operator_transitions(trajectories) -> Transitions | None:
    """The (s_t, a_t) pairs the operator chose (``infos[t]["operator"]``), or None if there are
    none: a demonstration contributes all its steps, an HG-DAgger episode only the taken-over ones."""
    obs, acts = [], []
    for t in trajectories:
        mask = np.array([i.get("operator", True) for i in t.infos], dtype=bool)
        obs.append(t.obs[:-1][mask])
        acts.append(t.acts[mask])
    if not obs or sum(len(o) for o in obs) == 0:
        return None
    return Transitions(np.concatenate(obs), np.concatenate(acts).astype(np.float32))


def load_recorded(path) -> list[Trajectory]:
    """The episodes saved at ``path`` ([] when there is no file yet)."""
    path = Path(path)
    return load(path) if path.exists() else []


# ---------------------------------------------------------------------------------------------
# The scripted operator: the expert at a keyboard, late and imprecise
# ---------------------------------------------------------------------------------------------


class ScriptedOperator:
    """Writes the page's step messages from the scripted expert, as a person at the keyboard would.

    It sees the world ``delay`` control steps late (its keys at step t follow the expert's action at
    s_{t - delay}), aims with angular noise (``noise`` radians, N(0, noise^2) per step) and can press
    only 8 directions at full speed (``device="keys"``), or points the mouse at the expert's next
    waypoint, misplaced by N(0, noise^2 / 10) per axis (``device="mouse"``).

    In HG-DAgger mode it gates like ``ilcourse.algos.hg_dagger.SimulatedHuman`` (takes over when the
    learner's action is more than ``threshold`` from the expert's, hands back after calm steps, with
    the same delay): its decision becomes the take-over key held in the message.
    """

    def __init__(self, pi_expert, *, delay: int = 2, noise: float = 0.3, device: str = "keys",
                 threshold: float = 0.5, release_steps: int = 3, seed: int = 0):
        if not callable(pi_expert):
            raise TypeError(f"pi_expert must be callable obs -> action, got {type(pi_expert).__name__}")
        if device not in ("keys", "mouse"):
            raise ValueError(f"device must be 'keys' or 'mouse', got {device!r}")
        self.pi_expert, self.device = pi_expert, device
        self.delay = check_int("delay", delay, low=0)
        self.noise = check_number("noise", noise, 0.0)
        self.threshold = check_number("threshold", threshold, 0.0)
        self.release_steps = check_positive_int("release_steps", release_steps)
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self):
        """A new episode: nothing seen yet, the learner in control."""
        self._seen = deque(maxlen=self.delay + 1)  # (obs, risk) of the last delay + 1 steps
        self.in_control, self.calm = False, 0

    def message(self, obs, learner_action=None) -> dict:
        """The step message for this control step (what the browser would send)."""
        intended = np.asarray(self.pi_expert(obs), dtype=np.float64)
        risk = 0.0 if learner_action is None else float(np.linalg.norm(np.asarray(learner_action) - intended))
        self._seen.append((np.asarray(obs), risk))
        seen_obs, seen_risk = self._seen[0]  # what the operator perceives now: delay steps ago
        if learner_action is not None and len(self._seen) > self.delay:
            if not self.in_control and seen_risk > self.threshold:
                self.in_control, self.calm = True, 0
            elif self.in_control:
                self.calm = self.calm + 1 if seen_risk <= self.threshold / 2 else 0
                self.in_control = self.calm < self.release_steps
        a = np.asarray(self.pi_expert(seen_obs), dtype=np.float64)
        keys, target = [], None
        if self.device == "keys":
            angle = math.atan2(a[1], a[0]) + self.noise * self.rng.normal()
            keys = keys_for_action(np.linalg.norm(a) * np.array([math.cos(angle), math.sin(angle)]))
        else:
            waypoint = getattr(self.pi_expert, "target", None)
            point = (np.asarray(waypoint(seen_obs)) if waypoint is not None
                     else seen_obs[SteerEnv.OBS_LAYOUT["agent_xy"]] + 0.08 * a)
            target = [float(v) for v in point + self.noise / math.sqrt(10) * self.rng.normal(size=2)]
        if learner_action is not None and self.in_control:
            keys = [*keys, TAKEOVER_KEY]
        return {"kind": "step", "keys": keys, "target": target}


def drive(session: TeleopSession, operator: ScriptedOperator, n_episodes: int) -> list[Trajectory]:
    """Let ``operator`` drive ``session`` for ``n_episodes`` more episodes through the page's
    message handler (``session.handle_message``); return the new episodes."""
    n_episodes = check_positive_int("n_episodes", n_episodes)
    start = len(session.episodes)
    operator.reset()
    while len(session.episodes) < start + n_episodes:
        before = len(session.episodes)
        learner = session.learner if session.mode == "hg" else None
        learner_action = learner(session.obs) if learner is not None else None
        session.handle_message(operator.message(session.obs, learner_action))
        if len(session.episodes) > before:
            operator.reset()
    return session.episodes[start:]


# ---------------------------------------------------------------------------------------------
# The widget
# ---------------------------------------------------------------------------------------------

NO_WIDGETS = ("The teleoperation widget needs a live notebook front end (JupyterLab 4, Notebook 7 or "
              "Colab) with anywidget installed (pip install anywidget). Here it cannot be shown, so the "
              "cells below use the scripted operator's demonstrations.")


def widgets_available() -> bool:
    """True when anywidget imports and an IPython kernel is running (a front end may attach)."""
    try:
        import anywidget  # noqa: F401
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


def _widget_class():
    import anywidget
    import traitlets

    class TeleopWidget(anywidget.AnyWidget):
        """The canvas in the notebook; every step message goes to ``session.handle_message``."""

        _esm = ASSETS / "teleop.js"
        _css = ASSETS / "teleop.css"
        frame = traitlets.Dict().tag(sync=True)
        clock = traitlets.Unicode("realtime").tag(sync=True)
        fps = traitlets.Float(10.0).tag(sync=True)
        size = traitlets.Int(400).tag(sync=True)

        def __init__(self, session: TeleopSession, clock: str = "realtime", size: int = 400):
            if clock not in CLOCKS:
                raise ValueError(f"clock must be 'realtime' or 'key', got {clock!r}")
            super().__init__(clock=clock, size=check_positive_int("size", size),
                             fps=float(session.env.unwrapped.metadata["render_fps"]))
            self.session = session
            self.frame = session.frame(status="click the canvas, then drive")
            self.on_msg(self._on_msg)

        def _on_msg(self, widget, content, buffers):
            if isinstance(content, dict) and content.get("kind") == "step":
                self.frame = self.session.handle_message(content)

        def _repr_mimebundle_(self, **kwargs):
            bundle = super()._repr_mimebundle_(**kwargs)
            data = bundle[0] if isinstance(bundle, tuple) else bundle
            data["text/plain"] = NO_WIDGETS  # what a front end without widgets (or nbval) shows
            return bundle

    return TeleopWidget


def teleop_widget(session: TeleopSession, clock: str = "realtime", size: int = 400):
    """The widget for ``session``, or None (after printing why) where widgets cannot run."""
    if not widgets_available():
        print(NO_WIDGETS)
        return None
    return _widget_class()(session, clock=clock, size=size)


def page_html(title: str = "ilcourse teleop") -> str:
    """The stand-alone page ``ilcourse teleop`` serves: the same module, with a model that talks
    HTTP (POST /msg per step) instead of a kernel comm."""
    return (ASSETS / "page.html").read_text().replace("{{title}}", title)

