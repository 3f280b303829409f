"""Proxy trajectory -> 6D grasp-site targets -> joint trajectory (paper: "Robot-Specific
Action Retargeting").

Robot control steps are ``slowdown * control_dt / time_scale`` long: the robot follows the
proxy's path ``slowdown`` times slower than the proxy moved (default 1: in the proxy's own
time; ``slowdown > 1`` is a labelled option), and the solved joint path is then retimed so
that no joint moves faster than the Panda's speed limits (`retime_plan`; ``retime=False`` is
the labelled option of keeping the proxy's timing). The replay counts a success only within
``time_limit = horizon_scale * slowdown * episode_length * control_dt``: the proxy's episode
time, scaled once for every task (``horizon_scale`` = 4) because the lead-in, pre-grasp,
approach and closing segments have no proxy counterpart and the retimed arm is slower than
the 1.5 m/s sphere. Segments, in order:

1. lead-in: from the ready pose to the first exploration target in joint space: that target
   solved from the ready pose, the joints interpolated linearly (a Cartesian lerp/slerp can
   pass where the arm cannot follow it; this segment has no proxy counterpart);
2. exploration: p_t^hand = p_t^proxy + d_pre n with the fixed approach rotation R_G of the
   grasp at the initial state (so the hand reaches the pre-grasp pose as the proxy reaches
   the attach point);
3. pre-grasp: to T_pre = (R_G, c + d_pre n) at the attach point c of the switch step k;
4. approach: T_pre -> T_G = (R_G, c); 5. close: the finger servos' target closes to
   ``max(w - squeeze, 0)`` (default 0: a force grasp, each finger pressing with the Hand's
   rated 70 N, `ag2jax.scenes.panda.GRIP_FORCE`); a task the robot presses
   (`ag2jax.retarget.hand.presses`: a button) keeps the jaw closed from the start, and T_G
   puts the fingertips on the pressed face;
6. interaction: the object's recorded motion drives the grasp frame rigidly,
   T_G(t) = T_obj(t) T_obj(k)^-1 T_G, t = k..T; a free body is carried ``carry_lift`` above
   that path (raised over the first and lowered over the last ``lift_steps`` robot steps):
   the proxy's force acts at the centre of mass and slides a body over its support, while a
   hand dragging it by a handle on top tips it (move_kettle tipped 50 degrees);  7. hold.

Joint trajectory: `ag2jax.retarget.ik.FrankaIK` (mink, DAQP). The approach (from the front,
or from above for a free body) and the base placement (`ag2jax.retarget.placement`: the
candidates whose key poses are reachable) are searched in order: the first plan whose whole
path is reachable, posed kinematically keeps the arm out of the static scene
(`ag2jax.retarget.collide.path_contact`, up to the proxy's success) and, retimed to the joint
speeds, reaches the proxy's success within the time limit (`retime.retimed_seconds`: a base
whose IK path swings the wrist through a 1.2-rad jump made open_hinge_cabinet's expert late);
a front approach all of whose plans put the arm into the scene is tried again from above
(``above_fallback``: a lever pointing at the robot over a spout, a lid's handle); else the
plan with the fewest unreachable targets, one without a contact, then one in time, first
among equals.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ag2jax.checks import is_positive_int
from ag2jax.retarget.collide import path_contact
from ag2jax.retarget.grasp import ParallelGrasp
from ag2jax.retarget.hand import grasp_at, presses
from ag2jax.retarget.ik import (
    FrankaIK,
    IKConfig,
    IKError,
    IKResult,
    interp_poses,
    lifted_poses,
    pose,
    upsample_poses,
)
from ag2jax.retarget.placement import (
    as_task,
    choose_placement,
    reachable_placements,
    ready_hand,
    scene_model,
)
from ag2jax.retarget.retime import retime_plan, retimed_seconds
from ag2jax.retarget.trajectory import ProxyTrajectory
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig

# Segment labels per robot step.
LEAD, EXPLORE, PRE, APPROACH, CLOSE, INTERACT, HOLD = range(7)


@dataclasses.dataclass(frozen=True)
class RetargetConfig:
    time_scale: int = 3  # robot steps per proxy step
    # Real-time replay of a fast proxy (PD target up to 1.5 m/s) can make the Panda's position
    # servos lag behind and miss the grasp. ``slowdown=4`` (a labelled option, "slowdown x4")
    # replays the same path 4x slower, with a 4x longer time limit.
    slowdown: int = 1
    # time limit = horizon_scale * slowdown * the proxy's episode time (1.25 s), every task; the
    # Panda retimed to its joint speed limits needs more than the 1.5 m/s sphere (README)
    horizon_scale: float = 4.0
    lead_steps: int = 40
    pre_steps: int = 20
    approach_steps: int = 20
    settle_steps: int = 10
    close_steps: int = 20
    hold_steps: int = 40
    carry_lift: float = 0.02  # m a free body is carried above its recorded path (0: dragged)
    lift_steps: int = 20
    pregrasp: float = 0.08  # m back along the outward normal
    squeeze: float = R.GRIPPER_MAX_WIDTH  # m the closed target is narrower than the handle
    # The solved joint path is retimed so no joint target moves faster than the Panda's joint
    # speed limits (`retime_plan`); False (a labelled option) keeps the proxy's timing.
    retime: bool = True
    free_from_above: bool = True  # free bodies grasped from above at their centre (grasp_at)
    above_fallback: bool = True  # a front grasp whose path hits the scene: try from above
    ik: IKConfig = IKConfig()

    def __post_init__(self):
        for k in ("time_scale", "slowdown", "lift_steps"):
            v = getattr(self, k)
            if not is_positive_int(v):
                raise ValueError(f"RetargetConfig.{k} must be a positive int, got {v!r}")
        if not self.horizon_scale > 0:
            raise ValueError(f"RetargetConfig.horizon_scale must be > 0, got {self.horizon_scale}")
        if not self.carry_lift >= 0:
            raise ValueError(f"RetargetConfig.carry_lift must be >= 0 m, got {self.carry_lift}")


@dataclasses.dataclass
class RobotPlan:
    task: TaskConfig  # the run's own task (a custom or perturbed one too)
    placement: R.RobotPlacement
    targets: np.ndarray  # [N, 4, 4] grasp-site poses
    gripper: np.ndarray  # [N] commanded jaw width (m)
    segment: np.ndarray  # [N] segment label
    grasp: ParallelGrasp
    weld_step: int  # robot step at which the grasp closes
    dt: float  # robot control step (s)
    time_limit: float  # s: a success after this does not count
    ik: IKResult | None = None

    @property
    def joints(self) -> np.ndarray:
        """[N, 9]: 7 arm joints + 2 finger joints."""
        if self.ik is None:
            raise ValueError("plan has no IK solution yet")
        m = scene_model(self.task, self.placement)
        ix = R.robot_index(m)
        fingers = np.repeat(self.gripper[:, None] / 2, 2, axis=1)
        return np.concatenate([self.ik.q[:, ix.arm_qadr], fingers], axis=1)


def _object_pose(traj: ProxyTrajectory, t: int) -> np.ndarray:
    q = traj.object_quat[t]
    return pose(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(), traj.object_pos[t])


def from_above(task: TaskConfig, cfg: RetargetConfig) -> bool:
    """Whether ``grasp_at`` grasps ``task``'s object from above (a free body, unless the
    config says otherwise)."""
    return cfg.free_from_above and task.kind == "free"


def plan(
    traj: ProxyTrajectory,
    cfg: RetargetConfig = RetargetConfig(),
    placement: R.RobotPlacement | None = None,
    task: TaskConfig | None = None,
    above: bool | None = None,
) -> RobotPlan:
    """Grasp-site targets, gripper widths and segment labels for a proxy trajectory of
    ``task`` (default: the registered task the trajectory names; a run's own task, e.g. a
    perturbed camera or a variant, comes from its ``config.json``); ``above``: grasp from
    above (default `from_above`)."""
    task = task or as_task(traj.task)
    if task.name != traj.task:
        raise ValueError(f"the trajectory is of task {traj.task!r}, not {task.name!r}")
    k = traj.switch_step
    if k is None:
        raise ValueError(
            f"proxy trajectory of {traj.task!r} never attaches (phase stays 0): nothing to retarget"
        )
    above = from_above(task, cfg) if above is None else above
    placement = placement or choose_placement(task, pregrasp=cfg.pregrasp, from_above=above)
    m = scene_model(task, placement)
    _, T_ready = ready_hand(m, task)
    g0 = grasp_at(task, m, task.init, 0, T_ready[:3, :3], cfg.pregrasp, above)
    path = traj.object_qpos[k :: max(1, (len(traj.object_qpos) - k) // 32)]
    g = grasp_at(
        task, m, traj.object_qpos[k], int(traj.attach_idx[k]), g0.rot, cfg.pregrasp, above, path
    )
    targets: list[np.ndarray] = []
    seg: list[int] = []
    width: list[float] = []

    def add(Ts, label, w):
        targets.extend(Ts)
        seg.extend([label] * len(Ts))
        width.extend([w] * len(Ts) if np.isscalar(w) else list(w))

    wmax = 0.0 if presses(task) else R.GRIPPER_MAX_WIDTH  # a press: closed all along
    explore = [pose(g.rot, traj.proxy_pos[t] + cfg.pregrasp * g.normal) for t in range(k)]
    add(interp_poses(T_ready, explore[0], cfg.lead_steps), LEAD, wmax)
    add(upsample_poses(explore, cfg.time_scale), EXPLORE, wmax)
    T_pre, T_g = pose(g.rot, g.pregrasp_pos), pose(g.rot, g.pos)
    add(interp_poses(targets[-1], T_pre, cfg.pre_steps) + [T_pre] * cfg.settle_steps, PRE, wmax)
    add(interp_poses(T_pre, T_g, cfg.approach_steps) + [T_g] * cfg.settle_steps, APPROACH, wmax)
    closed = max(g.width - cfg.squeeze, 0.0)
    add([T_g] * cfg.close_steps, CLOSE, np.linspace(wmax, closed, cfg.close_steps))
    weld_step = len(targets) - 1
    Tk_inv = np.linalg.inv(_object_pose(traj, k))
    inter = [_object_pose(traj, t) @ Tk_inv @ T_g for t in range(k, len(traj.proxy_pos))]
    carried = upsample_poses(inter, cfg.time_scale)[1:]
    if task.kind == "free" and cfg.carry_lift:
        carried = lifted_poses(carried, cfg.carry_lift, cfg.lift_steps)
    add(carried, INTERACT, closed)
    add([targets[-1]] * cfg.hold_steps, HOLD, closed)
    return RobotPlan(
        task,
        placement,
        np.stack(targets),
        np.asarray(width),
        np.asarray(seg),
        g,
        weld_step,
        traj.control_dt * cfg.slowdown / cfg.time_scale,
        cfg.horizon_scale * cfg.slowdown * task.episode_length * task.control_dt,
    )


def solve(p: RobotPlan, cfg: IKConfig = IKConfig(), strict: bool = False) -> RobotPlan:
    """Fills ``p.ik`` with the joint trajectory (unreachable targets reported in it). The
    lead-in's last target is solved from the ready pose q0 and the lead-in is the joints
    interpolated from q0 to it (its targets become their grasp-site poses); the rest is
    solved on from there."""
    task = as_task(p.task)
    m = scene_model(task, p.placement)
    q0, _ = ready_hand(m, task)
    ik = FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS, cfg)
    n = int(np.sum(p.segment == LEAD))
    if n < 1 or np.any(p.segment[:n] != LEAD):
        raise ValueError("a robot plan starts with its lead-in segment")
    end = ik.solve_trajectory(q0, p.targets[n - 1 : n], posture=q0)
    a = np.linspace(0.0, 1.0, n + 1)[1:, None]
    lead_q = (1.0 - a) * q0[None] + a * end.q[0][None]
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, R.GRASP_SITE)
    for i, q in enumerate(lead_q[:-1]):  # the last keeps its target (its residual is end's)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        p.targets[i] = pose(d.site_xmat[sid].reshape(3, 3), d.site_xpos[sid])
    rest = ik.solve_trajectory(end.q[0], p.targets[n:], posture=q0)
    zeros = np.zeros(n - 1)
    p.ik = IKResult(
        np.concatenate([lead_q, rest.q]),
        np.concatenate([zeros, end.pos_residual, rest.pos_residual]),
        np.concatenate([zeros, end.rot_residual, rest.rot_residual]),
        np.concatenate([zeros.astype(int), end.iterations, rest.iterations]),
        [dataclasses.replace(f, step=n - 1) for f in end.failures]
        + [dataclasses.replace(f, step=f.step + n) for f in rest.failures],
        end.seconds + rest.seconds,
    )
    if strict and p.ik.failures:
        raise IKError(p.ik.failures)
    return p


def _object_path(p: RobotPlan, traj: ProxyTrajectory, time_scale: int) -> np.ndarray:
    """[N, k] the object's recorded state at each robot step of an unretimed plan (nearest
    proxy step): the switch step's until the grasp, then the interaction's, then the last."""
    k, last = traj.switch_step, len(traj.object_qpos) - 1
    t = np.full(len(p.segment), float(k))
    inter = np.flatnonzero(p.segment == INTERACT)
    t[inter] = k + (np.arange(len(inter)) + 1) / time_scale
    t[p.segment == HOLD] = last
    return traj.object_qpos[np.clip(np.round(t).astype(int), 0, last)]


def _scored_steps(p: RobotPlan, traj: ProxyTrajectory, time_scale: int) -> int:
    """How many robot steps of an unretimed plan lead to the proxy's latched success (all
    without one): a contact after it would not count in the replay either."""
    hits = np.flatnonzero(traj.success > 0.5)
    if not len(hits) or hits[0] <= traj.switch_step:
        return len(p.segment)
    return min(len(p.segment), p.weld_step + (int(hits[0]) - traj.switch_step) * time_scale + 1)


def retarget(
    traj: ProxyTrajectory,
    cfg: RetargetConfig = RetargetConfig(),
    strict: bool = False,
    task: TaskConfig | None = None,
) -> RobotPlan:
    """``plan`` + ``solve`` (+ ``retime_plan`` unless ``cfg.retime`` is False): the robot plan
    with its joint trajectory. Approaches (`from_above`, then from above if
    ``cfg.above_fallback``) and their `reachable_placements` are tried in order until the
    whole path is reachable, posed kinematically (`collide.path_contact`) up to the proxy's
    success (`_scored_steps`) touches no static scene and, with ``cfg.retime``, reaches that
    success within the time limit (`retimed_seconds`); otherwise the plan with the fewest
    unreachable targets, then one without a contact, then one in time, is kept. The next
    approach is tried only when every plan of this one puts the arm into the scene
    (``strict``: IKError if the kept plan has unreachable targets)."""
    task = task or as_task(traj.task)
    first = from_above(task, cfg)
    best, key, errors = None, None, []
    for above in (first,) if first or not cfg.above_fallback else (False, True):
        try:
            for pl in reachable_placements(task, pregrasp=cfg.pregrasp, from_above=above):
                p = solve(plan(traj, cfg, pl, task, above), cfg.ik)
                n = _scored_steps(p, traj, cfg.time_scale)
                obj = _object_path(p, traj, cfg.time_scale)[:n]
                m = scene_model(task, pl)
                hit = path_contact(m, p.ik.q[:n], p.gripper[:n], obj, task.object_joint)
                late = cfg.retime and retimed_seconds(p, n) > p.time_limit
                k = (len(p.ik.failures), hit is not None, late)
                if best is None or k < key:
                    best, key = p, k
                if k == (0, False, False):
                    break
        except ValueError as e:  # no reachable placement for this approach
            errors.append(e)
        if key is not None and not key[1]:  # from above only for a path into the scene
            break
    if best is None:
        raise errors[0]
    if strict and best.ik.failures:
        raise IKError(best.ik.failures)
    return retime_plan(best) if cfg.retime else best
