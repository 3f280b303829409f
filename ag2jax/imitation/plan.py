"""The nominal Franka demonstration of a task: a scripted path, retargeted to joint targets.

A scripted "operator" path is written directly in task space (no proxy rollout, no learning):

    reach     the contact point moves in a straight line from the task's proxy start to the
              attach point c_0 of the object at its start state, in ``reach_steps`` steps;
    move      the object state x (joint q, or a free body's position p) follows the smooth
              profile x(s) = x_0 + (x* - x_0) (1 - cos(pi s)) / 2, s = 0 .. 1 over
              ``move_steps`` steps, then holds at x* (the task's goal);

recorded as a `ProxyTrajectory` (object poses from MuJoCo kinematics of the task scene).
`ag2jax.retarget.retarget` turns it into grasp-site poses (lead-in from the ready pose,
pre-grasp, approach, close, the object's motion carrying the grasp frame rigidly, hold) and
mink IK into arm joint targets q_k with commanded jaw widths w_k, one per control step of the
native env (``time_scale = 1``): the :class:`NominalPlan` that `ag2jax.imitation.script`
perturbs into noisy demonstrations.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ag2jax.retarget import retarget as RT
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
    pregrasp: float = 0.08  # m, as retarget's default (the base placement was searched with it)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name != "pregrasp" and (not isinstance(v, int) or v < 1):
                raise ValueError(f"PlanConfig.{f.name} must be an int >= 1, got {v!r}")

    def retarget_config(self) -> RT.RetargetConfig:
        return RT.RetargetConfig(
            time_scale=1,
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
        att = d.xpos[b] + d.xmat[b].reshape(3, 3) @ tm.attach_local[0]
        return d.qpos[qadr : qadr + n].copy(), d.xpos[b].copy(), d.xquat[b].copy(), att

    _, _, _, c0 = at(x0)
    start = np.asarray(task.proxy_start, float)
    s = np.linspace(0.0, 1.0, cfg.reach_steps + 1)
    reach = [start + a * (c0 - start) for a in s]
    prof = (1 - np.cos(np.pi * np.linspace(0.0, 1.0, cfg.move_steps + 1))) / 2
    xs = [x0 + p * (x1 - x0) for p in prof] + [x1] * cfg.hold_steps
    rows = [at(x) for x in xs]
    pos = np.stack(reach[:-1] + [r[3] for r in rows])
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
        attach_idx=np.zeros(len(pos), np.int32),
        object_qpos=np.stack([r[0] for r in allrows]),
        object_pos=np.stack([r[1] for r in allrows]),
        object_quat=np.stack([r[2] for r in allrows]),
        success=np.maximum.accumulate(success),
    )


MAX_UNREACHABLE = 0.25  # fraction of plan steps whose IK target may be missed (best effort)


def nominal_plan(task: TaskConfig, cfg: PlanConfig = PlanConfig()) -> NominalPlan:
    """The scripted path retargeted to joint targets. An unreachable IK target keeps mink's
    best-effort joints (the env then decides whether the demonstration succeeds, as for
    every demonstration); a ValueError when more than ``MAX_UNREACHABLE`` of the steps are."""
    placement = RT.choose_placement(task, pregrasp=cfg.pregrasp)
    p = RT.plan(scripted_path(task, cfg), cfg.retarget_config(), placement, task)
    p = RT.solve(p)
    missed = len(p.ik.failures)
    if missed > MAX_UNREACHABLE * len(p.targets):
        raise ValueError(
            f"task {task.name!r}: {missed} of {len(p.targets)} IK targets of the scripted "
            "demonstration are unreachable (change PlanConfig or the task)"
        )
    j = p.joints
    return NominalPlan(
        task, placement, j[:, :7], j[:, 7] + j[:, 8], p.segment.copy(), unreachable=missed
    )
