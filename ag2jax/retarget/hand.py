"""Where the Panda's hand grasps a task's handle: the grasp at an object state, and how far
its fingers reach beyond the grasp site (`ag2jax.retarget.grasp` has the geometry)."""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np

from ag2jax.retarget.grasp import ParallelGrasp, handle_box, parallel_grasp
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import compile_task

UP = np.array([0.0, 0.0, 1.0])
TIP_CLEARANCE = 0.02  # m: the servos overshoot the end of the approach by up to 1.4 cm
PRESS_PRELOAD = 0.005  # m: a press target puts the closed fingertips this far into the face
SLIDE_MARGIN = 0.005  # m: a grasp from above slid along the box keeps the fingers this far inside


def presses(task: TaskConfig) -> bool:
    """Whether the robot presses ``task``'s handle instead of grasping it: a one-dof object
    the proxy attaches to by a face (a button). The closed fingertips push the face; an open
    hand straddling a handle shallower than the fingers would put them into what is behind."""
    return task.kind == "joint" and task.attach[0].mode == "faces"


@functools.cache
def finger_extent(axis: int) -> tuple[float, float]:
    """(min, max) over the Panda's finger colliders of their reach (m) along axis ``axis``
    (0 x, 1 y closing, 2 z approach) of the grasp site's frame, measured from the site, at
    the ready pose with the jaw open: (centre - site) . e -+ the geom's extent along e."""
    m = R.franka_spec(0.002, visual_meshes=False).compile()
    d = mujoco.MjData(m)
    d.qpos[: len(R.READY_Q)] = R.READY_Q
    mujoco.mj_kinematics(m, d)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "grasp")
    e, p = d.site_xmat[sid].reshape(3, 3)[:, axis], d.site_xpos[sid]
    lo, hi = [], []
    for g in range(m.ngeom):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
        if "finger" not in body or m.geom_contype[g] == 0:
            continue
        rot, size = d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            ext = float(np.abs(rot.T @ e) @ size)
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            ext = abs(float(rot[:, 2] @ e)) * size[1] + size[0]
        else:
            raise ValueError(f"finger geom {g}: unexpected type {m.geom_type[g]}")
        c = float((d.geom_xpos[g] - p) @ e)
        lo.append(c - ext)
        hi.append(c + ext)
    return min(lo), max(hi)


def fingertip_depth() -> float:
    """How far (m) the finger colliders reach beyond the grasp site along its approach axis z."""
    return finger_extent(2)[1]


def finger_half_width() -> float:
    """Half the fingers' extent (m) across the grasp frame's x (normal to closing and approach)."""
    lo, hi = finger_extent(0)
    return max(-lo, hi)


def _set_object(m, d, task: TaskConfig, x) -> None:
    jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, task.object_joint)
    a = m.jnt_qposadr[jnt]
    d.qpos[a : a + len(x)] = x
    mujoco.mj_kinematics(m, d)


def grasp_at(
    task: TaskConfig,
    m: mujoco.MjModel,
    object_qpos: np.ndarray | tuple[float, ...],
    attach_idx: int,
    ref_rot: np.ndarray,
    pregrasp: float,
    from_above: bool = False,
    path: np.ndarray | None = None,
) -> ParallelGrasp:
    """The grasp at attach point ``attach_idx`` with the object at ``object_qpos``, facing
    ``task.front``, with t = `fingertip_depth`. A task the robot `presses`: the grasp site
    t - PRESS_PRELOAD out from the face of c (jaw width 0), so the closed fingertips press
    it. ``from_above`` (a free body on a table, where a horizontal approach puts a finger or
    the palm into the table; a handle whose front approach puts the hand into the scene):
    approached straight down at the handle box's centre c raised by
    max(0, t + min(TIP_CLEARANCE, e) - e), e the box's extent below c, so the fingertips stay
    TIP_CLEARANCE above its bottom, and reach at least its centre; then slid along the grasp's
    x (across the fingers) towards the attach point a by clip((a - c) . x, -s, s),
    s = max(0, h_x - `finger_half_width` - SLIDE_MARGIN), h_x the box's half extent along x:
    the hand holds a long box (a peg) near where the proxy held it, fingers on the box.
    ``path`` [K, k]: object states the grasp is carried through (the interaction); the face
    grasped is the one that stays facing the front best along them (`outward_normal` with
    f_k = R R_k^T f, R_k the handle's rotation at state k, R at ``object_qpos``): a door that
    opens downwards is held by its front face, not by the face that faces the front only at
    one end."""
    _, tm = compile_task(task)
    if not 0 <= attach_idx < len(tm.attach_local):
        raise ValueError(f"attach index {attach_idx} out of range [0, {len(tm.attach_local)})")
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, task)
    _set_object(m, d, task, np.atleast_1d(object_qpos))
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, task.object_body)
    c = d.xpos[b] + d.xmat[b].reshape(3, 3) @ tm.attach_local[attach_idx]
    front = UP if from_above else np.asarray(task.front)
    centre, rot, half = handle_box(m, d, task.attach[0].geom, front)
    if path is not None and len(path):
        fronts = []
        for x in path:
            _set_object(m, d, task, np.atleast_1d(x))
            fronts.append(rot @ handle_box(m, d, task.attach[0].geom, front)[1].T @ front)
        _set_object(m, d, task, np.atleast_1d(object_qpos))
        front = np.stack(fronts)
        centre, rot, half = handle_box(m, d, task.attach[0].geom, front)
    point = c
    if from_above:
        below = float(np.abs(rot.T @ UP) @ half)
        point = centre + UP * max(0.0, fingertip_depth() + min(TIP_CLEARANCE, below) - below)
    g = parallel_grasp(
        point, rot, half, ref_rot, R.GRIPPER_MAX_WIDTH, pregrasp=pregrasp, front=front
    )
    if from_above:
        x = g.rot[:, 0]
        slack = max(0.0, float(np.abs(rot.T @ x) @ half) - finger_half_width() - SLIDE_MARGIN)
        g = dataclasses.replace(g, pos=point + x * np.clip((c - point) @ x, -slack, slack))
    if presses(task):  # closed fingertips on the face of c, PRESS_PRELOAD into it
        n = g.normal
        face = c + n * (float(np.abs(rot.T @ n) @ half) - float((c - centre) @ n))
        g = dataclasses.replace(g, pos=face + n * (fingertip_depth() - PRESS_PRELOAD), width=0.0)
    return g
