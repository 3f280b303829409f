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

1. lead-in: slerp/lerp from the ready-pose hand to the first exploration target;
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
   T_G(t) = T_obj(t) T_obj(k)^-1 T_G, t = k..T;  7. hold.

Joint trajectory: `ag2jax.retarget.ik.FrankaIK` (mink, DAQP). The base placement is
searched over ``PlacementConfig`` candidates (reach, drop) whose key poses (pre-grasp, grasp
at init, grasp at the goal state) are reachable, in order: the first whose whole path is
reachable, else the one with the fewest unreachable targets.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ag2jax import tasks as tasks_lib
from ag2jax.checks import is_positive_int
from ag2jax.retarget.grasp import ParallelGrasp
from ag2jax.retarget.hand import grasp_at, presses
from ag2jax.retarget.ik import (
    FrankaIK,
    IKConfig,
    IKError,
    IKResult,
    interp_poses,
    pose,
    upsample_poses,
)
from ag2jax.retarget.retime import retime_plan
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
    pregrasp: float = 0.08  # m back along the outward normal
    squeeze: float = R.GRIPPER_MAX_WIDTH  # m the closed target is narrower than the handle
    # The solved joint path is retimed so no joint target moves faster than the Panda's joint
    # speed limits (`retime_plan`); False (a labelled option) keeps the proxy's timing.
    retime: bool = True
    free_from_above: bool = True  # free bodies grasped from above at their centre (grasp_at)
    ik: IKConfig = IKConfig()

    def __post_init__(self):
        for k in ("time_scale", "slowdown"):
            v = getattr(self, k)
            if not is_positive_int(v):
                raise ValueError(f"RetargetConfig.{k} must be a positive int, got {v!r}")
        if not self.horizon_scale > 0:
            raise ValueError(f"RetargetConfig.horizon_scale must be > 0, got {self.horizon_scale}")


@dataclasses.dataclass(frozen=True)
class PlacementConfig:
    """Base placement candidates (`robot.placement_for` reach / drop), tried in order."""

    candidates: tuple[tuple[float, float], ...] = (
        (0.65, 0.7),
        (0.55, 0.7),
        (0.65, 0.6),
        (0.55, 0.6),
        (0.75, 0.7),
        (0.55, 0.5),  # low objects (the dishwasher door): the base stays above the floor
        (0.55, 0.4),
    )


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


def as_task(task: TaskConfig | str) -> TaskConfig:
    """``task`` itself, or the registered task of that name."""
    return task if isinstance(task, TaskConfig) else tasks_lib.get(task)


@functools.lru_cache(maxsize=16)
def scene_model(task: TaskConfig | str, placement: R.RobotPlacement) -> mujoco.MjModel:
    """The replay scene: primitive colliders, the arm colliding with the whole scene."""
    task = as_task(task)
    return R.robot_scene_spec(task, placement, visual_meshes=False, arm_collides=True).compile()


def _object_pose(traj: ProxyTrajectory, t: int) -> np.ndarray:
    q = traj.object_quat[t]
    return pose(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(), traj.object_pos[t])


def _ready_hand(m, task) -> tuple[np.ndarray, np.ndarray]:
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, task)
    mujoco.mj_kinematics(m, d)
    ix = R.robot_index(m)
    return d.qpos.copy(), pose(d.site_xmat[ix.grasp_site].reshape(3, 3), d.site_xpos[ix.grasp_site])


@functools.lru_cache(maxsize=64)
def _key_poses_reachable(
    task: TaskConfig, reach: float, drop: float, pregrasp: float, from_above: bool
) -> tuple[R.RobotPlacement | None, int | str]:
    """(the placement of candidate (reach, drop), or None, and why: the number of its
    unreachable key poses, or why it has no base)."""
    try:
        pl = R.placement_for(task, reach=reach, drop=drop)
    except ValueError as e:  # the base would be below the floor
        return None, str(e)
    m = scene_model(task, pl)
    q0, T0 = _ready_hand(m, task)
    g0 = grasp_at(task, m, task.init, 0, T0[:3, :3], pregrasp, from_above)
    g1 = grasp_at(task, m, task.goal, 0, g0.rot, pregrasp, from_above)
    keys = interp_poses(T0, pose(g0.rot, g0.pregrasp_pos), 20) + [pose(g0.rot, g0.pos)]
    keys += interp_poses(keys[-1], pose(g1.rot, g1.pos), 10)
    res = FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS).solve_trajectory(q0, np.stack(keys))
    return (pl if res.ok else None), len(res.failures)


def reachable_placements(
    task: TaskConfig | str,
    cfg: PlacementConfig = PlacementConfig(),
    pregrasp: float = 0.08,
    from_above: bool = False,
) -> Iterator[R.RobotPlacement]:
    """The candidate placements, in order, whose key grasp poses (pre-grasp, grasp at the
    init and at the goal state) are reachable by IK, checked as they are asked for;
    ValueError once the candidates are exhausted without one."""
    task = as_task(task)
    found, tried = False, []
    for reach, drop in cfg.candidates:
        pl, why = _key_poses_reachable(task, reach, drop, pregrasp, from_above)
        tried.append((reach, drop, why))
        if pl is not None:
            found = True
            yield pl
    if not found:
        raise ValueError(
            f"task {task.name!r}: no reachable base placement among (reach, drop, "
            f"#unreachable) = {tried}"
        )


def from_above(task: TaskConfig, cfg: RetargetConfig) -> bool:
    """Whether ``grasp_at`` grasps ``task``'s object from above (a free body, unless the
    config says otherwise)."""
    return cfg.free_from_above and task.kind == "free"


def choose_placement(
    task: TaskConfig | str,
    cfg: PlacementConfig = PlacementConfig(),
    pregrasp: float = 0.08,
    from_above: bool = False,
) -> R.RobotPlacement:
    """The first candidate placement whose key grasp poses are reachable by IK."""
    return next(reachable_placements(task, cfg, pregrasp, from_above))


def plan(
    traj: ProxyTrajectory,
    cfg: RetargetConfig = RetargetConfig(),
    placement: R.RobotPlacement | None = None,
    task: TaskConfig | None = None,
) -> RobotPlan:
    """Grasp-site targets, gripper widths and segment labels for a proxy trajectory of
    ``task`` (default: the registered task the trajectory names; a run's own task, e.g. a
    perturbed camera or a variant, comes from its ``config.json``)."""
    task = task or as_task(traj.task)
    if task.name != traj.task:
        raise ValueError(f"the trajectory is of task {traj.task!r}, not {task.name!r}")
    k = traj.switch_step
    if k is None:
        raise ValueError(
            f"proxy trajectory of {traj.task!r} never attaches (phase stays 0): nothing to retarget"
        )
    above = from_above(task, cfg)
    placement = placement or choose_placement(task, pregrasp=cfg.pregrasp, from_above=above)
    m = scene_model(task, placement)
    _, T_ready = _ready_hand(m, task)
    g0 = grasp_at(task, m, task.init, 0, T_ready[:3, :3], cfg.pregrasp, above)
    g = grasp_at(task, m, traj.object_qpos[k], int(traj.attach_idx[k]), g0.rot, cfg.pregrasp, above)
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
    add(upsample_poses(inter, cfg.time_scale)[1:], INTERACT, closed)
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
    """Fills ``p.ik`` with the joint trajectory (unreachable targets reported in it)."""
    task = as_task(p.task)
    m = scene_model(task, p.placement)
    q0, _ = _ready_hand(m, task)
    p.ik = FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS, cfg).solve_trajectory(
        q0, p.targets, posture=q0, strict=strict
    )
    return p


def retarget(
    traj: ProxyTrajectory,
    cfg: RetargetConfig = RetargetConfig(),
    strict: bool = False,
    task: TaskConfig | None = None,
) -> RobotPlan:
    """``plan`` + ``solve`` (+ ``retime_plan`` unless ``cfg.retime`` is False): the robot plan
    with its joint trajectory. The placements of `reachable_placements` are tried in order
    until the whole path is reachable; otherwise the one with the fewest unreachable targets
    is kept (``strict``: IKError then)."""
    task = task or as_task(traj.task)
    best = None
    for pl in reachable_placements(task, pregrasp=cfg.pregrasp, from_above=from_above(task, cfg)):
        p = solve(plan(traj, cfg, pl, task), cfg.ik)
        if best is None or len(p.ik.failures) < len(best.ik.failures):
            best = p
        if p.ik.ok:
            break
    if strict and best.ik.failures:
        raise IKError(best.ik.failures)
    return retime_plan(best) if cfg.retime else best
