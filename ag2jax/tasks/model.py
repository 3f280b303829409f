"""From a `TaskConfig` to a compiled MuJoCo model plus the static indices the env needs.

Attach points are computed from the compiled grasp geoms (their pose in the object body's
frame and their half-sizes), never typed in by hand.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ag2jax.scenes import builder as B
from ag2jax.scenes import objects as O
from ag2jax.tasks.config import AttachSpec, TaskConfig

PROXY_RADIUS = 0.02  # m, the paper's proxy sphere
_GEOM = mujoco.mjtGeom


@dataclasses.dataclass(frozen=True)
class ProxyGains:
    """PD position servo of the proxy: force = kp (target - x) - kv x_dot on each axis (N)."""

    kp: float = 400.0
    kv: float = 40.0
    mass: float = 1.0


@dataclasses.dataclass(frozen=True)
class TaskModel:
    """Static (numpy) facts about a compiled task model, used inside jitted code as constants."""

    proxy_qadr: int  # qpos index of proxy x (y, z follow)
    proxy_dadr: int  # dof index of proxy x
    object_body: int
    object_qadr: int  # qpos index of the object joint (free: of its position)
    object_dadr: int
    object_joint: int
    kind: str
    attach_local: np.ndarray  # [P, 3] attach points in the object body frame
    qpos0: np.ndarray  # [nq] start state (object at init, proxy at proxy_start)


def build_spec(
    task: TaskConfig, gains: ProxyGains = ProxyGains(), params: object | None = None
) -> mujoco.MjSpec:
    """The task's scene (floor, object family, proxy colliding with the scene) as an `MjSpec`.

    ``params`` replaces the family parameters (procedural variants for demo videos).
    """
    spec = B.new_spec(task.physics_dt, task.name)
    B.floor(spec)
    O.build_family(spec, task.family, task.params if params is None else params)
    B.let_proxy_collide(spec)
    B.add_proxy(
        spec, PROXY_RADIUS, task.workspace[0], task.workspace[1], gains.kp, gains.kv, gains.mass
    )
    return spec


def _geom_local_pose(m: mujoco.MjModel, gid: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """Pose (pos, 3x3 rot) of geom ``gid`` in the frame of ``body`` (its own body)."""
    if m.geom_bodyid[gid] != body:
        raise ValueError(
            f"grasp geom {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid)!r} "
            "is not on the object body"
        )
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[gid])
    return m.geom_pos[gid].copy(), rot.reshape(3, 3)


def geom_box(m: mujoco.MjModel, gid: int) -> tuple[np.ndarray, np.ndarray]:
    """(centre offset, half-sizes), both in the geom frame, of the box a geom fills: a box
    itself; a cylinder (r, h) or capsule (r, h): (0, (r, r, h)) / (0, (r, r, h + r)), the
    axis local z; a sphere r: (0, (r, r, r)); a mesh: its bounding box (``geom_aabb``)."""
    t, size = mujoco.mjtGeom(int(m.geom_type[gid])), m.geom_size[gid]
    if t == _GEOM.mjGEOM_BOX:
        return np.zeros(3), size.copy()
    if t in (_GEOM.mjGEOM_CYLINDER, _GEOM.mjGEOM_CAPSULE):
        h = size[1] + (size[0] if t == _GEOM.mjGEOM_CAPSULE else 0.0)
        return np.zeros(3), np.array([size[0], size[0], h])
    if t == _GEOM.mjGEOM_SPHERE:
        return np.zeros(3), np.full(3, size[0])
    if t == _GEOM.mjGEOM_MESH:
        return m.geom_aabb[gid, :3].copy(), m.geom_aabb[gid, 3:].copy()
    raise ValueError(
        f"attach geom {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid)!r} has type "
        f"{int(t)}; valid: box, cylinder, capsule, sphere, mesh"
    )


def attach_points(m: mujoco.MjModel, body: int, specs: tuple[AttachSpec, ...]) -> np.ndarray:
    """Attach points [P, 3] in the body frame, derived from each spec's geom as the box it
    fills (:func:`geom_box`; a bar: along its longest axis, a cylinder's or capsule's own)."""
    pts = []
    for spec in specs:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, spec.geom)
        if gid < 0:
            raise ValueError(f"attach geom {spec.geom!r} not found in the scene")
        pos, rot = _geom_local_pose(m, gid, body)
        offset, half = geom_box(m, gid)
        pos = pos + rot @ offset
        if spec.mode == "bar":
            axis = int(np.argmax(half))
            pts.append(pos)
            for s in (-1.0, 1.0):
                pts.append(pos + rot[:, axis] * s * spec.spread * half[axis])
        else:
            for face in spec.faces:
                axis = "xyz".index(face[1])
                sign = 1.0 if face[0] == "+" else -1.0
                pts.append(pos + rot[:, axis] * sign * half[axis])
    return np.asarray(pts, dtype=np.float64)


def compile_task(
    task: TaskConfig, gains: ProxyGains = ProxyGains(), params: object | None = None
) -> tuple[mujoco.MjModel, TaskModel]:
    """Compiles the scene and returns (MjModel, TaskModel)."""
    spec = build_spec(task, gains, params)
    m = spec.compile()
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, task.object_body)
    jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, task.object_joint)
    px = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "proxy_x")
    if body < 0 or jnt < 0:
        raise ValueError(
            f"task {task.name!r}: object body/joint "
            f"{task.object_body!r}/{task.object_joint!r} not in the scene"
        )
    expected = mujoco.mjtJoint.mjJNT_FREE if task.kind == "free" else None
    if expected is not None and m.jnt_type[jnt] != expected:
        raise ValueError(f"task {task.name!r}: kind 'free' needs a free joint")
    qpos0 = m.qpos0.copy()
    qadr = int(m.jnt_qposadr[jnt])
    if task.kind == "joint":
        lo, hi = m.jnt_range[jnt]
        for label, v in (("init", task.init[0]), ("goal", task.goal[0])):
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise ValueError(
                    f"task {task.name!r}: {label} {v} outside joint range [{lo}, {hi}]"
                )
        qpos0[qadr] = task.init[0]
    else:
        qpos0[qadr : qadr + 3] = task.init
        qpos0[qadr + 3 : qadr + 7] = task.init_quat
    pq = int(m.jnt_qposadr[px])
    qpos0[pq : pq + 3] = task.proxy_start
    tm = TaskModel(
        proxy_qadr=pq,
        proxy_dadr=int(m.jnt_dofadr[px]),
        object_body=body,
        object_qadr=qadr,
        object_dadr=int(m.jnt_dofadr[jnt]),
        object_joint=jnt,
        kind=task.kind,
        attach_local=attach_points(m, body, task.attach),
        qpos0=qpos0,
    )
    return m, tm


def object_state_np(task: TaskConfig, tm: TaskModel, qpos: np.ndarray) -> np.ndarray:
    """The object state used by progress/success: (q,), the free body's position, or its
    position and quaternion (``task.state_size``)."""
    return np.asarray(qpos[tm.object_qadr : tm.object_qadr + task.state_size])


def goal_qpos(task: TaskConfig, tm: TaskModel) -> np.ndarray:
    """qpos with the object at its goal state (the proxy where it starts; it is not rendered);
    a free body keeps its start orientation unless the task has a goal one."""
    q = tm.qpos0.copy()
    q[tm.object_qadr : tm.object_qadr + task.state_size] = task.goal_state
    return q
