"""Rendering one demo clip: a capsule hand (not the robot, not the proxy) doing a task's
manipulation in a procedurally varied scene, with our MJX ray renderer.

Per clip (``T`` frames, time fraction u = t/(T-1), timing (u_r, u_g, u_m), smoothstep S):

    object:  q(u) = q0 + s (q1 - q0) + 4 s (1 - s) h e_z,  s = S((u - u_g)/(u_m - u_g))
             (kinematic; the lift h > 0 only for carried free bodies)
    grip:    p(u) = handle(q0) - 0.35 a + S(u/u_r) 0.35 a        for u < u_r  (reach along a)
                  = handle(q(u))                                  for u_r <= u <= u_m
                  = handle(q1) - 0.25 S((u - u_m)/(1 - u_m)) a    after      (release)
    curl:    open 0.15 -> closed (wrap 1.1 / poke 0.25) during [u_r, u_g], open again after u_m
    hand:    R(u) = hand_rotation(R_obj(u) R_obj(0)^T a, R_obj(u) k),  wrist = p - R g_H

where ``handle(q)`` is the mean attach point of the task (`compile_task`) in world coordinates,
``a`` the sampled pointing direction and ``k`` the handle's long axis (or the demo task's
knuckle axis, `demo_tasks.knuckle_axis`). Joints may be hinges or slides about any axis, or a
free body (its position moves, its orientation stays). Tasks are benchmark tasks (in-domain
demos) or demo-only tasks (`demo_tasks.lookup`). Frames come from
`RayRenderer.render_pose` (jittered camera); per-clip colours and lighting are traced inputs
(effective ambient A and diffuse D: albedo x A/a0, light x D/((1-a0) A/a0), a0 = renderer
ambient), so one compile per family serves every clip. Masks = pixels whose geom id is an
avatar geom.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ag2jax.data import avatar as A
from ag2jax.data import demo_scenes as S
from ag2jax.data import demo_tasks
from ag2jax.render.raycast import RayRenderer, RenderConfig
from ag2jax.tasks.model import build_spec, compile_task

BASE_AMBIENT = 0.35


@dataclasses.dataclass
class SceneVariant:
    """One compiled demo scene: model, mjx model, static indices."""

    m: mujoco.MjModel
    mx: Any
    object_body: int
    object_qadr: int
    kind: str
    attach_local: np.ndarray
    handle_axis: np.ndarray  # long axis of the handle geom in the object frame
    avatar_qadr: np.ndarray  # qpos index of each avatar hinge
    avatar_geoms: np.ndarray
    grip_local: np.ndarray
    qpos0: np.ndarray


def build_variant(sample: S.DemoSample) -> SceneVariant:
    """Compiles the task scene with ``sample.params`` plus the avatar."""
    task = demo_tasks.lookup(sample.task)
    spec = build_spec(task, params=sample.params)
    geo = A.AvatarGeometry(scale=sample.hand_scale)
    joints = A.add_avatar(spec, geo)
    # one model name per family: twin tasks (open/close, ...) then share one pytree structure
    # (MJX keeps the names blob as static data), hence one compiled clip renderer
    spec.modelname = f"demo_{sample.family}"
    m = spec.compile()
    # attach points of the object alone; the demo's own start/goal (inside the variant's range)
    _, tm = compile_task(
        dataclasses.replace(task, init=sample.q_start, goal=sample.q_end), params=sample.params
    )
    hid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, task.attach[0].geom)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[hid])
    # a cube's equal half-sizes give its x axis (argmax picks the first)
    axis = rot.reshape(3, 3)[:, int(np.argmax(m.geom_size[hid]))]
    knuckle = demo_tasks.knuckle_axis(task)
    axis = axis if knuckle is None else knuckle
    qadr = np.array(
        [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
    )
    qpos0 = m.qpos0.copy()
    qpos0[: tm.qpos0.size] = tm.qpos0  # the avatar's joints come last in qpos
    return SceneVariant(
        m,
        mjx.put_model(m, impl="jax"),
        tm.object_body,
        tm.object_qadr,
        task.kind,
        tm.attach_local,
        axis,
        qadr,
        A.avatar_geom_ids(m),
        geo.grip_point(S.GRIP_STYLE[sample.family]),
        qpos0,
    )


def same_structure(mx: Any, template: Any) -> Any:
    """``mx`` with the hfield broad-phase bound (collision only) taken from ``template``, so
    models that differ only in sizes share one pytree structure (and one compile)."""
    impl = dataclasses.replace(mx._impl, geom_rbound_hfield=template._impl.geom_rbound_hfield)
    return dataclasses.replace(mx, _impl=impl)


def _smooth(x: jax.Array) -> jax.Array:
    """Smoothstep ``S(x) = 3x^2 - 2x^3`` of ``x`` clipped to [0, 1]."""
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def clip_inputs(v: SceneVariant, s: S.DemoSample, frames: int) -> dict[str, np.ndarray]:
    """The traced per-clip inputs (arrays only) of the renderer function."""
    albedo = np.zeros((v.m.ngeom, 3), np.float32)
    for g in range(v.m.ngeom):
        mid = v.m.geom_matid[g]
        name = mujoco.mj_id2name(v.m, mujoco.mjtObj.mjOBJ_MATERIAL, mid) if mid >= 0 else None
        albedo[g] = s.colors.get(name, v.m.geom_rgba[g, :3]) if name else v.m.geom_rgba[g, :3]
    c = s.ambient / BASE_AMBIENT
    k = s.diffuse / ((1 - BASE_AMBIENT) * c)
    u = np.linspace(0.0, 1.0, frames)
    rng = np.random.default_rng(s.seed)
    phase = rng.uniform(0, 2 * np.pi, (3,))
    tremor = s.tremor * np.sin(2 * np.pi * 1.7 * u[:, None] * 3 + phase[None])
    lift = np.array([0.0, 0.0, s.lift]) if v.kind == "free" else np.zeros(1)
    f = np.float32
    return dict(
        albedo=(albedo * c).astype(f),
        gsize=v.m.geom_size.astype(f),
        light=(np.asarray(s.light_dir) * k).astype(f),
        cam_pos=np.asarray(s.cam_pos, f),
        cam_lookat=np.asarray(s.cam_lookat, f),
        fovy=np.asarray(s.fovy, f),
        q_start=np.asarray(s.q_start, f),
        q_end=np.asarray(s.q_end, f),
        lift=lift.astype(f),
        approach=np.asarray(s.approach, f),
        timing=np.asarray(s.timing, f),
        tremor=tremor.astype(f),
        attach_local=v.attach_local.mean(0).astype(f),
        handle_axis=v.handle_axis.astype(f),
        grip_local=v.grip_local.astype(f),
        qpos0=v.qpos0.astype(f),
        u=u.astype(f),
        curl_closed=np.asarray(1.1 if S.GRIP_STYLE[s.family] == "wrap" else 0.25, f),
    )


def _object_qpos(x: dict[str, jax.Array], qadr: int, n: int) -> jax.Array:
    """qpos [T, nq] of every frame: ``qpos0`` with the object's ``n`` coordinates at ``q(u)``."""
    u, (t_g, t_m) = x["u"], (x["timing"][1], x["timing"][2])
    s_obj = _smooth((u - t_g) / (t_m - t_g))
    q = x["q_start"][None] + s_obj[:, None] * (x["q_end"] - x["q_start"])[None]
    q = q + (4 * s_obj * (1 - s_obj))[:, None] * x["lift"][None]
    qpos = jnp.broadcast_to(x["qpos0"], (u.shape[0], x["qpos0"].shape[0]))
    return qpos.at[:, qadr : qadr + n].set(q)


def _hand_motion(
    x: dict[str, jax.Array], xmat: jax.Array, xpos: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(wrist [T,3], R [T,3,3], curl [T])`` of the hand following the object pose
    ``(xmat, xpos)`` per frame: the grip, curl and hand equations of the module docstring."""
    u = x["u"]
    t_r, t_g, t_m = x["timing"][0], x["timing"][1], x["timing"][2]
    handle = xpos + jnp.einsum("tij,j->ti", xmat, x["attach_local"])
    rel = jnp.einsum("tij,kj->tik", xmat, xmat[0])  # R_obj(u) R_obj(0)^T
    a = jnp.einsum("tij,j->ti", rel, x["approach"])
    knuckle = jnp.einsum("tij,j->ti", xmat, x["handle_axis"])
    R = A.hand_rotation(a, knuckle)
    reach = _smooth(u / t_r)[:, None]
    release = _smooth((u - t_m) / (1 - t_m))[:, None]
    grip = jnp.where((u < t_r)[:, None], handle[0] - 0.35 * (1 - reach) * a[0], handle)
    grip = jnp.where((u > t_m)[:, None], handle[-1] - 0.25 * release * a[-1], grip)
    grip = grip + x["tremor"]
    wrist = A.wrist_from_grip(grip, R, x["grip_local"])
    closing = _smooth((u - t_r) / (t_g - t_r)) * (1 - release[:, 0])
    curl = 0.15 + closing * (x["curl_closed"] - 0.15)
    return wrist, R, curl


def make_clip_fn(
    v: SceneVariant, height: int, width: int, frame_batch: int = 8, hidden: bool = False
) -> Callable:
    """jit(fn(mx, inputs) -> (rgb uint8 [T,H,W,3], mask bool [T,H,W])) for ``v``'s family;
    with ``hidden``, also (rgb, geom id [T,H,W]) of the same frames rendered without the
    avatar (its geoms transparent: neither seen nor casting shadows), the ground truth an agent
    removal should reach (`benchmarks/mask_coverage.py`)."""
    cfg = RenderConfig(height=height, width=width, ambient=BASE_AMBIENT)
    base = RayRenderer(v.m, v.mx, cfg)
    if hidden:
        m_hidden = copy.deepcopy(v.m)
        m_hidden.geom_rgba[v.avatar_geoms, 3] = 0.0
        m_hidden.geom_matid[v.avatar_geoms] = -1
        no_avatar = RayRenderer(m_hidden, v.mx, cfg)
    ob, oq, free = v.object_body, v.object_qadr, v.kind == "free"
    aq = jnp.asarray(v.avatar_qadr)
    av_ids = jnp.asarray(v.avatar_geoms)
    mocap_id = int(
        v.m.body_mocapid[mujoco.mj_name2id(v.m, mujoco.mjtObj.mjOBJ_BODY, A.AVATAR_BODY)]
    )

    def fn(mx, x):
        arrays = dict(mx=mx, albedo=x["albedo"], geom_size=x["gsize"], light=x["light"])
        r = base.with_arrays(**arrays)
        qpos = _object_qpos(x, oq, 3 if free else 1)
        d0 = mjx.make_data(mx, impl="jax")
        kin = jax.vmap(lambda qp: mjx.kinematics(mx, d0.replace(qpos=qp)))(qpos)
        wrist, R, curl = _hand_motion(x, kin.xmat[:, ob], kin.xpos[:, ob])
        qpos = qpos.at[:, aq].set(A.curl_qpos(curl, aq.shape[0]))

        def one(args):
            qp, w, rq = args
            d = d0.replace(
                qpos=qp,
                mocap_pos=d0.mocap_pos.at[mocap_id].set(w),
                mocap_quat=d0.mocap_quat.at[mocap_id].set(rq),
            )
            d = mjx.kinematics(mx, d)
            fr = r.render_pose(d, x["cam_pos"], x["cam_lookat"], x["fovy"])
            out = (fr.rgb, jnp.isin(fr.geom_id, av_ids))
            if hidden:
                h = no_avatar.with_arrays(**arrays)
                h = h.render_pose(d, x["cam_pos"], x["cam_lookat"], x["fovy"])
                out = out + (h.rgb, h.geom_id)
            return out

        return jax.lax.map(one, (qpos, wrist, A.mat_to_quat(R)), batch_size=frame_batch)

    return jax.jit(fn)
