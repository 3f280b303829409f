"""Robot-scene contacts: which geoms are the robot's colliders and which the static scene,
the first contact between them in a state, at one configuration, and the first along a planned
path.

The roles come from the contact bits ``robot_scene_spec(arm_collides=True)`` sets: the robot's
colliders carry ``ARM_BIT`` in contype, the static scene in conaffinity; the object body (touched
through the grasp) and the pedestal carry none. `path_contact` poses the arm kinematically along
a solved plan, the object at its recorded state, so a planner can reject a path that would put
the arm into the scene before any simulation.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ag2jax.scenes import panda as R


def geom_roles(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Masks [ngeom] of the robot's colliders and of the static scene, read from the contact
    bits ``robot_scene_spec(arm_collides=True)`` set (``ARM_BIT``: robot contype, static
    scene conaffinity; the object body and the pedestal carry none)."""
    robot = (np.asarray(m.geom_contype) & R.ARM_BIT) != 0
    return robot, ((np.asarray(m.geom_conaffinity) & R.ARM_BIT) != 0) & ~robot


def first_contact(
    m: mujoco.MjModel, d: mujoco.MjData, robot: np.ndarray, static: np.ndarray, step: int
) -> str | None:
    """The first robot-static contact as "robot geom ~ scene geom @ step", else None."""
    if d.ncon == 0:
        return None
    g1, g2 = np.asarray(d.contact.geom1), np.asarray(d.contact.geom2)
    hit = (robot[g1] & static[g2]) | (robot[g2] & static[g1])
    if not hit.any():
        return None
    k = int(np.argmax(hit))
    a, b = (g1[k], g2[k]) if robot[g1[k]] else (g2[k], g1[k])
    name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"  # noqa: E731
    return f"{name(a)} ~ {name(b)} @ robot step {step}"


def _posed_contact(
    m: mujoco.MjModel, d: mujoco.MjData, robot: np.ndarray, static: np.ndarray, step: int
) -> str | None:
    """`first_contact` of the scene posed kinematically at ``d.qpos`` (positions only)."""
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    return first_contact(m, d, robot, static, step)


def pose_contact(m: mujoco.MjModel, q: np.ndarray) -> str | None:
    """The first robot-static contact with the scene posed kinematically at qpos ``q`` (a base
    placement's ready pose), as "robot geom ~ scene geom @ robot step 0", else None."""
    d = mujoco.MjData(m)
    d.qpos[:] = q
    return _posed_contact(m, d, *geom_roles(m), 0)


def path_contact(
    m: mujoco.MjModel, q: np.ndarray, width: np.ndarray, object_qpos: np.ndarray, object_joint: str
) -> str | None:
    """The first robot-static contact along the configurations ``q`` [N, nq] (arm and rest of
    the scene as solved), the jaw at ``width`` [N] and the object at ``object_qpos`` [N, k]
    (the qpos of joint ``object_joint``), as "robot geom ~ scene geom @ robot step", else
    None. Kinematic: positions only, no dynamics."""
    ix = R.robot_index(m)
    robot, static = geom_roles(m)
    a = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, object_joint)]
    d = mujoco.MjData(m)
    for i in range(len(q)):
        d.qpos[:] = q[i]
        d.qpos[ix.finger_qadr] = width[i] / 2
        d.qpos[a : a + object_qpos.shape[1]] = object_qpos[i]
        hit = _posed_contact(m, d, robot, static, i)
        if hit is not None:
            return hit
    return None
