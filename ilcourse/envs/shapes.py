"""What a replay draws, as plain data: each task turns its observations into ``Shape``s.

A task's ``env.replay_shapes(obs)`` returns a list of ``Shape`` records, one per solid of the
scene (a box, sphere, cylinder or capsule), each with its size, its colour and its world pose at
every frame, read from the observations ``obs`` of shape (F, obs_dim). ``ilcourse.viz`` draws
them (3D with meshcat, or top-down with matplotlib); a task never imports the drawing code.

- ``PushBoxEnv`` and ``SteerEnv`` read positions straight from the observation (their
  ``OBS_LAYOUT``); their flat arena (floor, edges, walls) comes from ``ilcourse.envs.arena``.
- ``ReacherEnv`` turns each observation into joint angles and asks MuJoCo where its geoms are
  (``mujoco_shapes``).

Nothing here imports a physics engine at import time (``mujoco_shapes`` imports MuJoCo when called).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("box", "sphere", "cylinder", "capsule")


@dataclass(frozen=True)
class Shape:
    """A solid with one world pose per frame, sized like MuJoCo sizes its geoms.

    ``size``: box (half x, half y, half z); sphere (radius,); cylinder and capsule
    (radius, half length) along the shape's local z axis. ``rgba``: colour and opacity in [0, 1].
    ``poses``: (F, 4, 4) world-from-shape transforms, F=1 for a shape that does not move.
    ``shared``: scenery that is the same in every episode (floor, walls); drawn once, not once
    per trajectory.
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
    """The rotation by ``angle`` (radians) about the z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wall(name, start, end, half_width, height, shared=True) -> Shape:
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


def mujoco_shapes(model, qpos_seq, mocap_pos_seq=None, plane_size: float = 1.0) -> list[Shape]:
    """The visible geoms of a MuJoCo ``model`` at each configuration of ``qpos_seq`` (F, nq)
    and, if the model has mocap bodies, their positions ``mocap_pos_seq`` (F, nmocap, 3).

    For every frame: ``data.qpos = q``, ``mj_forward`` (forward kinematics), then read the
    world pose of each geom (``geom_xpos``, ``geom_xmat``). Planes become thin boxes
    (an infinite plane, size 0, is drawn ``plane_size`` wide). Geoms of the world body are
    ``shared`` scenery. Meshes and height fields are skipped.
    """
    import mujoco  # here, not at the top: a tabular or pymunk task never loads MuJoCo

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
