"""Goal images of all 24 tasks: for every scene (tasks that share one model, e.g. open and
close of one door, are rendered in the same compile), the three cameras render the start and
the goal, the agent-hidden frame is identical while only the proxy moves, and the goal frames'
geom ids and depths match MuJoCo's C ray caster (`mj_ray`; `mjx.ray` skips cylinders).

The goal must differ from the start in at least one camera. Per camera it need not at 16 px:
press_button's 2 cm button travel (shared/facts: init -0.01, success 0 < q < 0.02) changes 1-3
pixels of a 64 px frame and none in two of the three 16 px cameras. The microwave and the
clutter scenes are checked in tests/test_kitchen.py and tests/test_new_tasks.py (each with a
scene-specific check as well), so they are not compiled twice.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from proxy_cpu import check_goal_frames, mj_ray_frame

from ag2jax import envs, tasks
from ag2jax.render.raycast import RenderConfig
from ag2jax.tasks.model import goal_qpos

CHECKED_ELSEWHERE = {"open_microwave", "pick_up_clutter"}


def _scenes() -> dict[str, list[str]]:
    """First task name -> the tasks of that scene (the same family and scene parameters)."""
    groups: dict[tuple, list[str]] = {}
    for n in tasks.names():
        t = tasks.get(n)
        groups.setdefault((t.family, repr(t.params)), []).append(n)
    return {g[0]: g for g in groups.values()}


SCENES = _scenes()


def test_every_task_is_in_exactly_one_scene():
    listed = [n for g in SCENES.values() for n in g]
    assert sorted(listed) == sorted(tasks.names()) and len(listed) == 24
    assert sum(any(n in CHECKED_ELSEWHERE for n in g) for g in SCENES.values()) == 2


@pytest.mark.slow
@pytest.mark.parametrize("first", [f for f, g in SCENES.items() if not set(g) & CHECKED_ELSEWHERE])
def test_goal_images_render_and_hide_the_agent(first):
    group = [envs.make(n) for n in SCENES[first]]
    env = group[0]
    r = env.renderer(RenderConfig(height=16, width=16))
    views = [r.view(c) for c in env.task.cameras]
    assert len(views) == 3
    changed, (depth, gid) = check_goal_frames(
        env, views, others=tuple(group[1:]), every_camera=False
    )
    assert changed.shape == (len(group), 3)
    for k, e in enumerate(group):  # the goal frames against MuJoCo's C ray caster
        _matches_mj_ray(e, r, depth[k], gid[k])


def _mj_ray(env, groups, cam, res):
    """(geom id, z-depth) [res, res] of `mujoco.mj_ray` through each pixel at the task's goal."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = goal_qpos(env.task, env.tm)
    mujoco.mj_kinematics(m, d)
    return mj_ray_frame(m, d, cam, res, groups)


def _matches_mj_ray(env, renderer, depth, gid):
    """Every camera: the same geom in >= 97% of the pixels, depths within 1e-3 where they
    agree, except on moving meshes, which the caster (and MJX's collider) takes as their
    convex hulls: there the hull may be hit first (never behind the exact mesh)."""
    m = env.mj_model
    mesh = m.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    moving_mesh = mesh & (m.body_weldid[m.geom_bodyid] != 0)
    for c, cam in enumerate(env.task.cameras):
        ref_id, ref_depth = _mj_ray(env, renderer.groups, cam, depth.shape[-1])
        same = gid[c] == ref_id
        hull = moving_mesh[np.maximum(gid[c], 0)] & (gid[c] >= 0)
        assert same.mean() >= 0.97, (env.task.name, cam.name, same.mean())
        exact = same & (gid[c] >= 0) & ~hull
        np.testing.assert_allclose(depth[c][exact], ref_depth[exact], rtol=1e-3)
        assert np.all(depth[c][hull] <= ref_depth[hull] + 1e-3)
