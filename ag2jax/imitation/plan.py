"""The nominal Franka demonstration of a task: a scripted path, retargeted to joint targets.

A scripted "operator" path is written directly in task space (no proxy rollout, no learning):

    reach     the contact point moves in a straight line from the task's proxy start to the
              attach point c_0 of the object at its start state, in ``reach_steps`` steps;
              c_0 is the attach point on the handle face the grasp approaches (the one
              furthest along the face's outward normal n towards ``task.front``, the first
              of equals: a bar's centre; a cube's front face, not its +x face);
    move      the object state x (joint q, or a free body's position p) follows the smooth
              profile x(s) = x_0 + (x* - x_0) (1 - cos(pi s)) / 2, s = 0 .. 1 over
              ``move_steps`` steps, then holds at x* (the task's goal);

recorded as a `ProxyTrajectory` (object poses from MuJoCo kinematics of the task scene).
`ag2jax.retarget.retarget` turns it into grasp-site poses (lead-in from the ready pose,
pre-grasp, approach, close, the object's motion carrying the grasp frame rigidly, hold) and
mink IK into arm joint targets q_k with commanded jaw widths w_k, one per control step of the
native env (``time_scale = 1``). Three adjustments make the plan one the arm can follow:

    depth     from the approach on, every grasp-site target moves d further along the grasp's
              approach axis (ramped in over the approach), d = the grasp point's height
              above the handle box's centre along n (0 for a bar's centre, half the cube
              for a cube's face): the fingertips close across the handle's centre, not in
              front of a cube;
    grip      after the jaw's closing ramp, ``grip_steps`` more steps at the closed width
              before the object moves (the fingers lag their commanded width by several
              control steps; moving earlier drags the object with a half-closed jaw);
    retime    between consecutive steps k, k+1 the plan inserts
              n_k = ceil(max_j |q_{k+1,j} - q_{k,j}| / ``max_joint_step``) steps, q and w
              linear in between (labels of k+1), so no joint target moves more than
              ``max_joint_step`` rad per control step (the env's joint-delta actions move the
              targets at most ``FrankaEnvConfig.max_joint_delta`` = 0.05 rad per step).

The result is the :class:`NominalPlan` that `ag2jax.imitation.script` perturbs into noisy
demonstrations.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ag2jax.retarget import retarget as RT
from ag2jax.retarget.grasp import handle_normal
from ag2jax.retarget.retime import retiming
from ag2jax.retarget.trajectory import ProxyTrajectory
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import compile_task

# Plan segment labels (`ag2jax.retarget.retarget`): the interaction starts at INTERACT.
LEAD, EXPLORE, PRE, APPROACH, CLOSE, INTERACT, HOLD = RT.LEAD, *range(1, 7)


@dataclasses.dataclass(frozen=True)
class PlanConfig:
    """Durations (control steps of the native env, 60 Hz) of the scripted path."""

    reach_steps: int = 24
    move_steps: int = 45
    hold_steps: int = 6
    lead_steps: int = 14
    pre_steps: int = 8
    approach_steps: int = 8
    settle_steps: int = 3
    close_steps: int = 8
    grip_steps: int = 6
    pregrasp: float = 0.08  # m, as retarget's default (the base placement was searched with it)
    max_joint_step: float = 0.04  # rad per control step (retime; the env allows 0.05)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("pregrasp", "max_joint_step"):
                if not v > 0:
                    raise ValueError(f"PlanConfig.{f.name} must be > 0, got {v!r}")
            elif not isinstance(v, int) or v < 1:
                raise ValueError(f"PlanConfig.{f.name} must be an int >= 1, got {v!r}")

    def retarget_config(self) -> RT.RetargetConfig:
        return RT.RetargetConfig(
            time_scale=1,
            free_from_above=False,  # the front-face grasp with depth (module docstring)
            lead_steps=self.lead_steps,
            pre_steps=self.pre_steps,
            approach_steps=self.approach_steps,
            settle_steps=self.settle_steps,
            close_steps=self.close_steps,
            hold_steps=self.hold_steps,
            pregrasp=self.pregrasp,
        )


@dataclasses.dataclass(frozen=True)
class NominalPlan:
    """Per control step k: arm joint targets ``q`` [K, 7], jaw width ``width`` [K] (m) and the
    segment label ``segment`` [K]; ``placement``: the robot base it was solved for;
    ``unreachable``: steps whose IK target was missed."""

    task: TaskConfig
    placement: R.RobotPlacement
    q: np.ndarray
    width: np.ndarray
    segment: np.ndarray
    unreachable: int = 0  # plan steps whose IK target was missed (best-effort joints kept)

    def __len__(self) -> int:
        return len(self.q)

    @property
    def interact_start(self) -> int:
        """First step of the interaction (the object starts to move)."""
        return int(np.flatnonzero(self.segment == INTERACT)[0])


def scripted_path(task: TaskConfig, cfg: PlanConfig = PlanConfig()) -> ProxyTrajectory:
    """The scripted task-space path of the module docstring as a `ProxyTrajectory`."""
    m, tm = compile_task(task)
    d = mujoco.MjData(m)
    x0, x1 = np.asarray(task.init, float), np.asarray(task.goal, float)
    qadr = tm.object_qadr
    n = 1 if task.kind == "joint" else 7

    def at(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        d.qpos[:] = tm.qpos0
        d.qpos[qadr : qadr + len(x)] = x
        mujoco.mj_kinematics(m, d)
        b = tm.object_body
        att = d.xpos[b] + tm.attach_local @ d.xmat[b].reshape(3, 3).T  # every attach point
        return d.qpos[qadr : qadr + n].copy(), d.xpos[b].copy(), d.xquat[b].copy(), att

    c0 = at(x0)[3]
    i = front_attach(task, m, d, tm.attach_local, tm.object_body)
    c0 = c0[i]
    start = np.asarray(task.proxy_start, float)
    s = np.linspace(0.0, 1.0, cfg.reach_steps + 1)
    reach = [start + a * (c0 - start) for a in s]
    prof = (1 - np.cos(np.pi * np.linspace(0.0, 1.0, cfg.move_steps + 1))) / 2
    xs = [x0 + p * (x1 - x0) for p in prof] + [x1] * cfg.hold_steps
    rows = [at(x) for x in xs]
    pos = np.stack(reach[:-1] + [r[3][i] for r in rows])
    k = len(reach) - 1
    first = [at(x0)] * k
    allrows = first + rows
    phase = np.r_[np.zeros(k), np.ones(len(rows))]
    success = np.asarray([float(task.success(np.asarray(x)[:3])) for x in [x0] * k + xs])
    return ProxyTrajectory(
        task=task.name,
        control_dt=task.control_dt,
        proxy_pos=pos,
        phase=phase,
        attach_idx=np.full(len(pos), i, np.int32),
        object_qpos=np.stack([r[0] for r in allrows]),
        object_pos=np.stack([r[1] for r in allrows]),
        object_quat=np.stack([r[2] for r in allrows]),
        success=np.maximum.accumulate(success),
    )


def front_attach(
    task: TaskConfig, m: mujoco.MjModel, d: mujoco.MjData, attach_local: np.ndarray, body: int
) -> int:
    """Index of the attach point furthest along the handle's outward normal towards
    ``task.front`` (kinematics of ``d`` done; the first within 1e-6 m of the furthest)."""
    _, normal = _handle_normal(task, m, d)
    reach = (np.asarray(attach_local) @ d.xmat[body].reshape(3, 3).T) @ normal
    return int(np.flatnonzero(reach >= reach.max() - 1e-6)[0])


MAX_UNREACHABLE = 0.25  # fraction of plan steps whose IK target may be missed (best effort)


def nominal_plan(task: TaskConfig, cfg: PlanConfig = PlanConfig()) -> NominalPlan:
    """The scripted path retargeted to joint targets. An unreachable IK target keeps mink's
    best-effort joints (the env then decides whether the demonstration succeeds, as for
    every demonstration); a ValueError when more than ``MAX_UNREACHABLE`` of the steps are."""
    placement = RT.choose_placement(task, pregrasp=cfg.pregrasp)
    p = RT.plan(scripted_path(task, cfg), cfg.retarget_config(), placement, task)
    p = RT.solve(dataclasses.replace(p, targets=deepen(p, grasp_depth(task, placement))))
    missed = len(p.ik.failures)
    if missed > MAX_UNREACHABLE * len(p.targets):
        raise ValueError(
            f"task {task.name!r}: {missed} of {len(p.targets)} IK targets of the scripted "
            "demonstration are unreachable (change PlanConfig or the task)"
        )
    j = p.joints
    q, width, seg = j[:, :7], j[:, 7] + j[:, 8], p.segment.copy()
    k = int(np.flatnonzero(seg == INTERACT)[0])  # hold the closed jaw before the object moves
    rep = np.r_[np.arange(k), np.full(cfg.grip_steps, k - 1), np.arange(k, len(q))]
    q, width, seg = retime(q[rep], width[rep], seg[rep], cfg.max_joint_step)
    return NominalPlan(task, placement, q, width, seg, unreachable=missed)


def grasp_depth(task: TaskConfig, placement: R.RobotPlacement) -> float:
    """d of the module docstring (m): how far the grasp point (the front attach point, the
    object at its start) lies above the handle box's centre along the outward normal n."""
    m = RT.scene_model(task, placement)
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, task)
    mujoco.mj_kinematics(m, d)
    local = compile_task(task)[1].attach_local
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, task.object_body)
    point = d.xpos[b] + d.xmat[b].reshape(3, 3) @ local[front_attach(task, m, d, local, b)]
    centre, normal = _handle_normal(task, m, d)
    return max(0.0, float((point - centre) @ normal))


def _handle_normal(task: TaskConfig, m: mujoco.MjModel, d: mujoco.MjData) -> tuple:
    """(centre, outward normal n towards ``task.front``) of the handle box (kinematics done)."""
    return handle_normal(m, d, task.attach[0].geom, np.asarray(task.front))


def deepen(p: RT.RobotPlan, depth: float) -> np.ndarray:
    """The plan's targets [K, 4, 4] moved ``depth`` along their approach (local z) axis from
    the approach on: ramped with the approach's progress from the pre-grasp, then in full."""
    T = p.targets.copy()
    pre = p.grasp.pregrasp_pos
    for k in np.flatnonzero(np.isin(p.segment, (APPROACH, CLOSE, INTERACT, HOLD))):
        s = 1.0
        if p.segment[k] == APPROACH:
            s = float(np.clip((pre - T[k, :3, 3]) @ p.grasp.normal / p.grasp.pregrasp, 0, 1))
        T[k, :3, 3] += s * depth * T[k, :3, 2]
    return T


def retime(
    q: np.ndarray, width: np.ndarray, segment: np.ndarray, max_step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The module docstring's retime (`ag2jax.retarget.retime`): (q [K', 7], width [K'],
    segment [K']) with at most ``max_step`` rad per step and joint, the original steps kept."""
    r = retiming(q, max_step)
    return r.lerp(q), r.lerp(width), r.take(segment)
