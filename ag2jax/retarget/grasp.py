"""Parallel-jaw grasps from the handle's box geometry (round bars as their bounding box).

Frames: the handle box has world centre c, rotation R = [r_x r_y r_z] and half-sizes h.
The outward normal n is the face normal +-r_i most aligned with the task's front direction
f (``TaskConfig.front``; -y for `ag2jax.scenes.objects`' scenes, the default here). A grasp
frame G at point p (the attach point) has columns

    z_G = -n                    (approach: out of the palm, into the handle)
    y_G = +-r_j, j != i         (finger closing axis), width w = 2 h_j <= w_max - clearance
    x_G = y_G x z_G

Among the feasible (j, sign) the grasp nearest to a reference hand rotation R_ref is chosen,
by the geodesic angle |log(R_ref^T R_G)|. The pre-grasp pose is G translated by
``pregrasp * n`` (backed off along the normal).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import compile_task

FRONT = np.array([0.0, -1.0, 0.0])
BOX, CYLINDER, CAPSULE = (
    int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
)


class GraspInfeasible(ValueError):
    """No parallel grasp of the handle fits the gripper."""


@dataclasses.dataclass(frozen=True)
class ParallelGrasp:
    """A grasp: position (3,), rotation (3, 3) world, jaw width (m), outward normal (3,)."""

    pos: np.ndarray
    rot: np.ndarray
    width: float
    normal: np.ndarray
    pregrasp: float = 0.08

    @property
    def pregrasp_pos(self) -> np.ndarray:
        return self.pos + self.pregrasp * self.normal


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle (rad) between rotations a and b: arccos((tr(a^T b) - 1) / 2)."""
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def handle_box(
    m: mujoco.MjModel, d: mujoco.MjData, geom: str = "handle", front: np.ndarray = FRONT
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (3,), rotation (3, 3), half-sizes (3,)) in world of the box that geom ``geom``
    is grasped as.

    A box is itself. A round bar (cylinder of radius r and half-height h, or capsule of
    half-length h) is its bounding box h = (r, r, h) (capsule: h + r) in the frame
    R = [x y a]: a the bar's axis, x = the unit projection of ``front`` (of the mean of
    ``front``'s rows, when it holds several) onto the plane normal to a, y = a x x; so the
    outward normal is the bar's side facing ``front`` and the jaw closes across its diameter 2r.
    """
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
    kind = int(m.geom_type[gid]) if gid >= 0 else None
    if kind not in (BOX, CYLINDER, CAPSULE):
        raise ValueError(
            f"grasp geom {geom!r} is not a box, cylinder or capsule in the model"
            + ("" if gid >= 0 else " (no such geom)")
        )
    c, rot, size = d.geom_xpos[gid].copy(), d.geom_xmat[gid].reshape(3, 3).copy(), m.geom_size[gid]
    if kind == BOX:
        return c, rot, size.copy()
    r, h = float(size[0]), float(size[1])
    a = rot[:, 2]
    front = np.atleast_2d(np.asarray(front, float)).mean(axis=0)
    x = front - np.dot(front, a) * a
    if np.linalg.norm(x) < 1e-6:
        raise ValueError(f"grasp geom {geom!r}: its axis is the front direction {front}")
    x /= np.linalg.norm(x)
    frame = np.stack([x, np.cross(a, x), a], axis=1)
    return c, frame, np.array([r, r, h + r if kind == CAPSULE else h])


def outward_normal(rot: np.ndarray, front: np.ndarray = FRONT) -> tuple[np.ndarray, int]:
    """(n, i): the face normal n = s r_i (s = +-1) of the box most aligned with ``front``.

    ``front`` (3,) or (K, 3): with K directions f_k (the directions, in this state's frame,
    that face the front at K states along a path) the face maximising min_k n . f_k, the face
    that stays facing the front best along the path; K = 1 is argmax |r_i . f|."""
    dots = rot.T @ np.atleast_2d(np.asarray(front, float)).T  # [3, K]
    worst = np.stack([dots.min(axis=1), (-dots).min(axis=1)], axis=1)  # [3, 2]: s = +1, -1
    i, k = np.unravel_index(int(np.argmax(worst)), worst.shape)
    return rot[:, i] * (1.0 if k == 0 else -1.0), int(i)


def handle_normal(
    m: mujoco.MjModel, d: mujoco.MjData, geom: str, front: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(centre, outward normal towards ``front``) of the grasp geom (kinematics done)."""
    centre, rot, _ = handle_box(m, d, geom, front)
    return centre, outward_normal(rot, front)[0]


def parallel_grasp(
    point: np.ndarray,
    rot: np.ndarray,
    half: np.ndarray,
    ref_rot: np.ndarray,
    max_width: float = 0.08,
    clearance: float = 0.01,
    pregrasp: float = 0.08,
    geom: str = "handle",
    front: np.ndarray = FRONT,
) -> ParallelGrasp:
    """The nearest feasible grasp at ``point`` of a box (rot, half) facing ``front``; raises
    GraspInfeasible."""
    n, i = outward_normal(rot, front)
    z = -n
    best, best_angle = None, np.inf
    for j in range(3):
        if j == i or 2 * half[j] > max_width - clearance:
            continue
        for s in (1.0, -1.0):
            y = s * rot[:, j]
            g = np.stack([np.cross(y, z), y, z], axis=1)
            ang = rotation_angle(ref_rot, g)
            if ang < best_angle - 1e-9:
                best, best_angle = (g, 2 * half[j]), ang
    if best is None:
        raise GraspInfeasible(
            f"geom {geom!r}: no parallel grasp fits (cross-section widths "
            f"{[round(2 * float(half[j]), 3) for j in range(3) if j != i]} m, gripper "
            f"{max_width} m minus {clearance} m clearance)"
        )
    return ParallelGrasp(np.asarray(point, float), best[0], float(best[1]), n, pregrasp)


def handle_frames_at(
    task: TaskConfig, x: np.ndarray | tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """(main attach point (world), outward normal) with the object at state ``x``."""
    m, tm = compile_task(task)
    d = mujoco.MjData(m)
    d.qpos[:] = tm.qpos0
    n = 1 if task.kind == "joint" else 3
    d.qpos[tm.object_qadr : tm.object_qadr + n] = x
    mujoco.mj_kinematics(m, d)
    b = tm.object_body
    c = d.xpos[b] + d.xmat[b].reshape(3, 3) @ tm.attach_local[0]
    return c, handle_normal(m, d, task.attach[0].geom, np.asarray(task.front))[1]
