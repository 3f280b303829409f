"""Parallel-jaw grasps from the handle's box geometry.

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
    m: mujoco.MjModel, d: mujoco.MjData, geom: str = "handle"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (3,), rotation (3, 3), half-sizes (3,)) of box geom ``geom`` in world."""
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
    if gid < 0 or m.geom_type[gid] != mujoco.mjtGeom.mjGEOM_BOX:
        raise ValueError(f"grasp geom {geom!r} is not a box in the model")
    return d.geom_xpos[gid].copy(), d.geom_xmat[gid].reshape(3, 3).copy(), m.geom_size[gid].copy()


def outward_normal(rot: np.ndarray, front: np.ndarray = FRONT) -> tuple[np.ndarray, int]:
    """(n, i): the face normal +-r_i of the box most aligned with ``front``."""
    dots = rot.T @ front
    i = int(np.argmax(np.abs(dots)))
    return rot[:, i] * np.sign(dots[i]), i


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
    _, rot, _ = handle_box(m, d, task.attach[0].geom)
    return c, outward_normal(rot, np.asarray(task.front))[0]
