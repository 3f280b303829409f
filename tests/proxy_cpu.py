"""A MuJoCo-C (CPU) replay of `ProxyEnv.step` for cheap per-task checks in tests.

Same control step as the MJX env (``ag2jax.envs.proxy_env``): the PD target moves with a[0:3]
while exploring, attaching within ``interact_radius`` of an attach point parks the sphere and
turns a[3:7] into a force on the object's centre of mass; success is latched. Physics is
MuJoCo C instead of MJX, so each task costs no XLA compile; the MJX env itself is compiled
for one task per kind of motion (tests/test_env.py: a drawer's slide, a door's hinge;
tests/test_kitchen.py: the kettle, a free body). :func:`cpu_trajectory` gives retargeting
tests a proxy trajectory the same way.
"""

from __future__ import annotations

import types

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ag2jax.envs.expert import expert_action
from ag2jax.envs.proxy_env import PARK_HEIGHT, ProxyEnv, push_force
from ag2jax.retarget.trajectory import ProxyTrajectory
from ag2jax.tasks.model import goal_qpos


def _as_mjx_like(m: mujoco.MjModel, d: mujoco.MjData) -> types.SimpleNamespace:
    """The MjData fields the expert and the env's helpers read, shaped as in `mjx.Data`."""
    return types.SimpleNamespace(
        qpos=d.qpos.copy(),
        qvel=d.qvel.copy(),
        xpos=d.xpos.copy(),
        xmat=d.xmat.reshape(-1, 3, 3).copy(),
        xipos=d.xipos.copy(),
        xaxis=d.xaxis.copy(),
        xanchor=d.xanchor.copy(),
    )


def cpu_episode(env: ProxyEnv, use_expert: bool) -> dict[str, np.ndarray]:
    """One episode with the scripted expert (or the do-nothing policy) on MuJoCo C.

    Returns per-step ``success`` (latched), ``phase``, ``attach_idx``, the object ``state``
    and ``qpos``."""
    m, tm, cfg, task = env.mj_model, env.tm, env.config, env.task
    d = mujoco.MjData(m)
    d.qpos[:] = tm.qpos0
    mujoco.mj_forward(m, d)
    lo, hi = np.asarray(task.workspace[0]), np.asarray(task.workspace[1])
    target = np.asarray(task.proxy_start, float)
    park = np.array([target[0], target[1], hi[2] + PARK_HEIGHT])
    phase, success, idx = 0.0, 0.0, 0
    att_local = np.asarray(tm.attach_local)
    pa = tm.proxy_qadr
    out = {k: [] for k in ("success", "phase", "attach_idx", "state", "qpos")}
    for _ in range(task.episode_length):
        if use_expert:
            state = types.SimpleNamespace(
                pipeline_state=_as_mjx_like(m, d), info={"phase": jnp.asarray(phase)}
            )
            a = np.clip(np.asarray(expert_action(env, state)), -1.0, 1.0)
        else:
            a = np.zeros(7)
        interacting = phase > 0.5
        if not interacting:
            target = np.clip(target + cfg.max_speed * task.control_dt * a[:3], lo, hi)
        d.xfrc_applied[:] = 0.0
        if interacting:
            d.xfrc_applied[tm.object_body, :3] = np.asarray(
                push_force(jnp.asarray(a), cfg.max_force)
            )
        d.ctrl[:3] = park if interacting else target
        for _ in range(task.substeps):
            mujoco.mj_step(m, d)
        b = tm.object_body
        att = d.xpos[b] + att_local @ d.xmat[b].reshape(3, 3).T
        dist = np.linalg.norm(att - d.qpos[pa : pa + 3], axis=-1)
        if not interacting and dist.min() < cfg.interact_radius:
            phase, idx = 1.0, int(np.argmin(dist))
        if phase > 0.5:
            d.qpos[pa : pa + 3] = park
            d.qvel[tm.proxy_dadr : tm.proxy_dadr + 3] = 0.0
            mujoco.mj_forward(m, d)
        x = d.qpos[tm.object_qadr : tm.object_qadr + task.state_size].copy()
        success = max(success, float(task.success(jnp.asarray(x))))
        out["success"].append(success)
        out["phase"].append(phase)
        out["attach_idx"].append(idx)
        out["state"].append(x)
        out["qpos"].append(d.qpos.copy())
    return {k: np.asarray(v) for k, v in out.items()}


def expert_and_idle(env: ProxyEnv) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The expert's and the do-nothing policy's :func:`cpu_episode`, checked: the expert
    succeeds, do-nothing never attaches nor succeeds."""
    expert, idle = cpu_episode(env, True), cpu_episode(env, False)
    assert expert["success"][-1] == 1.0, f"{env.task.name}: scripted expert failed"
    assert idle["success"][-1] == 0.0 and idle["phase"].max() == 0.0
    return expert, idle


def object_pose_fk(m: mujoco.MjModel, body: int, qpos: np.ndarray) -> np.ndarray:
    """[T, 7]: body ``body``'s (xpos, xquat) by forward kinematics of each row of ``qpos``."""
    d = mujoco.MjData(m)
    rows = []
    for q in qpos:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        rows.append(np.r_[d.xpos[body], d.xquat[body]])
    return np.asarray(rows)


def cpu_trajectory(env: ProxyEnv, use_expert: bool = True) -> ProxyTrajectory:
    """:func:`cpu_episode` (the scripted expert, or do-nothing) as the `ProxyTrajectory` that
    ``record_proxy_trajectory`` keeps of the MJX env: row 0 the start state, then one row
    after each control step."""
    ep = cpu_episode(env, use_expert)
    m, tm, task = env.mj_model, env.tm, env.task
    qpos = np.concatenate([tm.qpos0[None], ep["qpos"]])
    pose = object_pose_fk(m, tm.object_body, qpos)
    a, n, pa = tm.object_qadr, (1 if task.kind == "joint" else 7), tm.proxy_qadr
    return ProxyTrajectory(
        task=task.name,
        control_dt=float(env.dt),
        proxy_pos=qpos[:, pa : pa + 3],
        phase=np.r_[0.0, ep["phase"]],
        attach_idx=np.r_[0, ep["attach_idx"]].astype(np.int32),
        object_qpos=qpos[:, a : a + n],
        object_pos=pose[:, :3],
        object_quat=pose[:, 3:],
        success=np.r_[0.0, ep["success"]],
    )


FIELDS = ("rgb", "depth", "geom_id")


def check_goal_frames(
    env: ProxyEnv, views: list, others: tuple = (), every_camera: bool = True
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Renders, for ``env`` (from ``views``, its cameras' views) and each env of ``others``
    (tasks of the same scene: the same model, another start, goal and cameras; from views of
    its own cameras on the same renderer), the start, the goal and the goal with the proxy
    moved onto the handle, in one compile. Checks: each goal frame is a real image (pixel std
    > 5), moving only the proxy (hidden in reward renders) changes no pixel, and the goal
    differs from the start in every camera (or, ``every_camera=False``, in one camera at
    least). Returns the changed pixels per (task, camera) [len(others) + 1, C] and the goal
    frames' (depth, geom id), each [len(others) + 1, C, H, W]."""
    group = (env, *others)
    renderer = views[0].renderer
    all_views = [views] + [[renderer.view(c) for c in e.task.cameras] for e in others]
    batches = []
    for e in group:
        goal = goal_qpos(e.task, e.tm)
        moved = goal.copy()
        a = e.tm.proxy_qadr
        moved[a : a + 3] = e.attach_world(e.state_at(goal))[0]  # the sphere on the handle
        batches.append(
            jax.tree.map(  # stacked by numpy: an eager jnp.stack compiles once per leaf shape
                lambda *x: np.stack([np.asarray(v) for v in x]),
                *[e.state_at(q) for q in (e.tm.qpos0, goal, moved)],
            )
        )

    def render_all(bs):
        return [
            jax.vmap(lambda d, vs=vs: [v.render(d) for v in vs])(b) for b, vs in zip(bs, all_views)
        ]

    changed, depth, gid = [], [], []
    for e, frames in zip(group, jax.jit(render_all)(batches)):
        img, dep, ids = (np.stack([np.asarray(getattr(f, k)) for f in frames], 1) for k in FIELDS)
        start, goal_img, with_proxy = img
        name = e.task.name
        assert np.array_equal(goal_img, with_proxy), name  # only the proxy moved: same frames
        assert all(goal_img[c].std() > 5 for c in range(len(goal_img))), name
        changed.append([int((goal_img[c] != start[c]).any(-1).sum()) for c in range(len(goal_img))])
        assert (min if every_camera else max)(changed[-1]) > 0, (name, changed[-1])
        depth.append(dep[1])
        gid.append(ids[1])
    return np.asarray(changed), (np.asarray(depth), np.asarray(gid))


def mj_ray_frame(m: mujoco.MjModel, d: mujoco.MjData, cam, res: int, groups=None) -> tuple:
    """(geom id, z-depth) [res, res] by MuJoCo's C `mj_ray` through each pixel of ``cam`` (the
    renderer's ray directions; ``groups``: the geom-group mask, default every group)."""
    from ag2jax.render.camera import camera_basis, ray_directions

    dirs = np.asarray(ray_directions(cam.pos, cam.lookat, cam.fovy, res, res), np.float64)
    fwd = np.asarray(camera_basis(cam.pos, cam.lookat)[0], np.float64)
    ids, depth, g = np.full(len(dirs), -1), np.full(len(dirs), np.inf), np.zeros(1, np.int32)
    mask = np.asarray(np.ones(mujoco.mjNGROUP) if groups is None else groups, np.uint8)
    for i, v in enumerate(dirs):
        t = mujoco.mj_ray(m, d, np.asarray(cam.pos, np.float64), v, mask, 1, -1, g)
        if t >= 0:
            ids[i], depth[i] = g[0], t * (v @ fwd)
    return ids.reshape(res, res), depth.reshape(res, res)
