"""Replays a retargeted joint trajectory on the simulated Panda (MuJoCo C) and scores it.

Each robot control step (``plan.dt``) sets the position-servo targets of the 7 arm joints
and the 2 fingers (ctrl = q_t, w_t / 2) and runs ``round(dt / timestep)`` physics steps.
The links carry ideal gravity compensation; the arm's colliders touch the whole scene.

Grasping (default ``'friction'``): the object moves only through finger / hand contacts.
``grasp_mode='weld'`` (a labelled option: a friction grasp of a 2.4 cm primitive handle
through stiff position servos slips) holds the grasp by a weld equality activated at
closure (``grasp_weld``, hand <-> object, relative pose = the one at closure, so activation
moves nothing), only if the grasp site is within ``weld_tolerance`` of its grasp target.

Scoring, as the paper counts a robot success: the task's success predicate, latched, reached
within the plan's ``time_limit``; and a replay fails when an IK target was unreachable
(beyond the IK bound) or the arm touched the scene anywhere but the object body (a
collision) before the success (what follows a latched success does not count; without a
success every unreachable target is reported).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

from ag2jax.retarget.collide import first_contact, geom_roles
from ag2jax.retarget.retarget import RobotPlan, scene_model
from ag2jax.scenes import panda as R


@dataclasses.dataclass
class ReplayResult:
    success: bool  # task_success, no unreachable target, no collision before the success
    task_success: bool  # the object reached the success band within the time limit
    collision: str | None  # the first robot-scene contact: "robot geom ~ scene geom @ step"
    unreachable: int  # IK targets beyond the bound up to the success (all, without one)
    grasped: bool  # grasp site within tolerance at closure (weld engaged if 'weld')
    grasp_error: float  # m, grasp site - grasp target at closure
    band_time: float | None  # s: when the object first entered the success band (any time)
    object_state: np.ndarray  # [N] object joint position (or [N, 3] free body position)
    tracking_error: np.ndarray  # [N] m, grasp site - target
    qpos: np.ndarray  # [N, nq]


def _activate_weld(m: mujoco.MjModel, d: mujoco.MjData, eq: int) -> None:
    """Sets the weld's relative pose to the current one (body2 in body1's frame) and enables it."""
    b1, b2 = m.eq_obj1id[eq], m.eq_obj2id[eq]
    r1 = d.xmat[b1].reshape(3, 3)
    relpos = r1.T @ (d.xpos[b2] - d.xpos[b1])
    q1inv, relq = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(q1inv, d.xquat[b1])
    mujoco.mju_mulQuat(relq, q1inv, d.xquat[b2])
    m.eq_data[eq, :3] = 0.0
    m.eq_data[eq, 3:6] = relpos
    m.eq_data[eq, 6:10] = relq
    m.eq_data[eq, 10] = 1.0
    d.eq_active[eq] = 1


GRASP_MODES = ("weld", "friction")


def replay(
    p: RobotPlan,
    weld_tolerance: float = 0.02,
    every: int = 0,
    on_frame: Callable[[mujoco.MjData], None] | None = None,
    grasp_mode: str = "friction",
) -> ReplayResult:
    """Replays ``p`` (with its IK solution). ``on_frame(d)`` is called every ``every`` steps."""
    if grasp_mode not in GRASP_MODES:
        raise ValueError(f"grasp_mode {grasp_mode!r} unknown; valid: {list(GRASP_MODES)}")
    if p.ik is None:
        raise ValueError("replay needs a solved plan (call retarget.solve first)")
    task = p.task
    m = scene_model(task, p.placement)
    m = copy.copy(m)  # eq_data is edited at closure: never touch the cached model
    ix = R.robot_index(m)
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, task)
    d.ctrl[ix.arm_act] = d.qpos[ix.arm_qadr]
    d.ctrl[ix.finger_act] = R.GRIPPER_MAX_WIDTH / 2
    mujoco.mj_forward(m, d)
    sub = max(1, int(round(p.dt / m.opt.timestep)))
    jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, task.object_joint)
    qa, n_obj = m.jnt_qposadr[jnt], task.state_size
    joints = p.joints
    N = len(joints)
    obj, err, qs = np.zeros((N, n_obj)), np.zeros(N), np.zeros((N, m.nq))
    success, grasped, gerr, band_time, success_step = False, False, float("nan"), None, N
    robot, static = geom_roles(m)
    collision = None
    for i in range(N):
        d.ctrl[ix.arm_act] = joints[i, :7]
        d.ctrl[ix.finger_act] = joints[i, 7:]
        for _ in range(sub):
            mujoco.mj_step(m, d)
            if collision is None and not success:
                collision = first_contact(m, d, robot, static, i)
        if not np.all(np.isfinite(d.qpos)):
            raise FloatingPointError(
                f"replay of {task.name!r}: simulation diverged at robot step {i}"
            )
        err[i] = np.linalg.norm(d.site_xpos[ix.grasp_site] - p.targets[i, :3, 3])
        if i == p.weld_step:
            gerr = float(err[i])
            if gerr <= weld_tolerance:
                if grasp_mode == "weld":
                    _activate_weld(m, d, ix.weld)
                grasped = True
        x = d.qpos[qa : qa + n_obj].copy()
        obj[i], qs[i] = x, d.qpos
        in_band = bool(task.success(x))
        if in_band and band_time is None:
            band_time = (i + 1) * p.dt
        if not success and in_band and (i + 1) * p.dt <= p.time_limit + 1e-9:
            success, success_step = True, i
        if on_frame is not None and every and i % every == 0:
            on_frame(d)
    d.eq_active[ix.weld] = 0
    # as for collisions, only what came before the (latched) success counts
    unreachable = sum(f.step <= success_step for f in p.ik.failures)
    return ReplayResult(
        success and collision is None and unreachable == 0,
        success,
        collision,
        unreachable,
        grasped,
        gerr,
        band_time,
        obj[:, 0] if n_obj == 1 else obj,
        err,
        qs,
    )
