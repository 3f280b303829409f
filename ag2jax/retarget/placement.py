"""Where the Panda's base stands for a task: the replay scene it is solved in, and the base
placements whose key grasp poses its IK reaches.

A placement candidate (reach, drop, side) puts the base ``reach`` m back from the handle along
the task's front, ``side`` m to its side and ``drop`` m below it, facing the handle
(`ag2jax.scenes.panda.placement_for`). A candidate is
reachable when the arm at its ready pose touches no static scene (`collide.pose_contact`: a
base beside pick_up_cube's table put link 1 into a table leg, a replay failed at robot step
0) and the pre-grasp, the grasp at the initial state and the grasp at the goal state are
reachable by IK (the approach interpolated in between), checked lazily, one candidate at a
time and cached per candidate.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator

import mujoco
import numpy as np

from ag2jax import tasks as tasks_lib
from ag2jax.retarget.collide import pose_contact
from ag2jax.retarget.hand import grasp_at
from ag2jax.retarget.ik import FrankaIK, interp_poses, pose
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig


@dataclasses.dataclass(frozen=True)
class PlacementConfig:
    """Base placement candidates (`robot.placement_for` reach / drop / side), tried in order."""

    candidates: tuple[tuple[float, float, float], ...] = (
        (0.65, 0.7, 0.0),
        (0.55, 0.7, 0.0),
        (0.65, 0.6, 0.0),
        (0.55, 0.6, 0.0),
        (0.75, 0.7, 0.0),
        (0.55, 0.5, 0.0),  # low objects: the base stays above the floor
        (0.55, 0.4, 0.0),
        # beside the handle's path, for a handle that sweeps towards the front (a door opening
        # downwards): the base in front stands where the handle ends, or out of reach of its start
        (0.2, 0.5, 0.4),
        (0.2, 0.5, -0.4),
        (0.2, 0.35, 0.55),
        (0.2, 0.35, -0.55),
    )


def as_task(task: TaskConfig | str) -> TaskConfig:
    """``task`` itself, or the registered task of that name."""
    return task if isinstance(task, TaskConfig) else tasks_lib.get(task)


@functools.lru_cache(maxsize=16)
def scene_model(task: TaskConfig | str, placement: R.RobotPlacement) -> mujoco.MjModel:
    """The replay scene: primitive colliders, the arm colliding with the whole scene."""
    task = as_task(task)
    return R.robot_scene_spec(task, placement, visual_meshes=False, arm_collides=True).compile()


def ready_hand(m: mujoco.MjModel, task: TaskConfig) -> tuple[np.ndarray, np.ndarray]:
    """(qpos at the ready pose, the grasp site's pose [4, 4] there)."""
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, task)
    mujoco.mj_kinematics(m, d)
    ix = R.robot_index(m)
    return d.qpos.copy(), pose(d.site_xmat[ix.grasp_site].reshape(3, 3), d.site_xpos[ix.grasp_site])


@functools.lru_cache(maxsize=64)
def _key_poses_reachable(
    task: TaskConfig, reach: float, drop: float, side: float, pregrasp: float, from_above: bool
) -> tuple[R.RobotPlacement | None, int | str]:
    """(the placement of candidate (reach, drop, side), or None, and why: the number of its
    unreachable key poses, or why it has no base or is in the scene at the ready pose)."""
    try:
        pl = R.placement_for(task, reach=reach, drop=drop, side=side)
    except ValueError as e:  # the base would be below the floor
        return None, str(e)
    m = scene_model(task, pl)
    q0, T0 = ready_hand(m, task)
    hit = pose_contact(m, q0)
    if hit is not None:
        return None, f"the arm touches the scene at the ready pose: {hit}"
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
    for reach, drop, side in cfg.candidates:
        pl, why = _key_poses_reachable(task, reach, drop, side, pregrasp, from_above)
        tried.append((reach, drop, side, why))
        if pl is not None:
            found = True
            yield pl
    if not found:
        raise ValueError(
            f"task {task.name!r}: no reachable base placement among (reach, drop, "
            f"side, #unreachable) = {tried}"
        )


def choose_placement(
    task: TaskConfig | str,
    cfg: PlacementConfig = PlacementConfig(),
    pregrasp: float = 0.08,
    from_above: bool = False,
) -> R.RobotPlacement:
    """The first candidate placement whose key grasp poses are reachable by IK."""
    return next(reachable_placements(task, cfg, pregrasp, from_above))
