"""A scripted, state-based expert for every proxy task (tests, demos, Spearman evaluation).

Exploration: fly the sphere at the attach point ``c`` (a[0:3] = clip(k_p (c - p) / v, -1, 1),
v the env's target speed, so the target approaches c at k_p |c - p| m/s).
Interaction: push along the direction in which the body's centre of mass x moves when the
object advances towards its goal (the env applies the force there), with a PD law on the
object's error e:

    joint (slide axis s or hinge axis s through anchor o):  w = s | s x (x - o)
    free body:                                              w = goal - position
    F = clip(k_e e_n - k_d v_n, -1, 1) * F_task * w / |w|

where e_n and v_n are the error and velocity normalised by the task's travel |goal - init|
and F_task the task's ``expert_force``. The env's forces have a floor (|F| >= F_min =
max_force sigmoid(-1)); a smaller push gets a component n the joint absorbs (slide: normal
to s; hinge: along s), F + sqrt(F_min^2 - |F|^2) n, so only F moves the object. A free body
absorbs nothing: it is pushed with at least F_min. a[3:7] = push_action(F).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State

from ag2jax.envs.proxy_env import ProxyEnv, push_action


def expert_action(
    env: ProxyEnv, state: State, k_p: float = 12.0, k_e: float = 4.0, k_d: float = 0.6
) -> jax.Array:
    d, info = state.pipeline_state, state.info
    task, tm = env.task, env.tm
    p = env.proxy_pos(d)
    att = env.attach_world(d)
    reach = jnp.clip(k_p * (att[0] - p) / env.config.max_speed, -1.0, 1.0)

    com = d.xipos[tm.object_body]
    travel = max(task.goal_distance, 1e-6)
    absorbed = jnp.zeros(3)
    if task.kind == "joint":
        j = tm.object_joint
        axis, anchor = d.xaxis[j], d.xanchor[j]
        hinge = env.mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        w = jnp.cross(axis, com - anchor) if hinge else axis
        absorbed = axis if hinge else _normal_to(axis)
        err = (task.goal[0] - d.qpos[tm.object_qadr]) / travel
        vel = d.qvel[tm.object_dadr] / travel
        u = jnp.clip(k_e * err - k_d * vel, -1.0, 1.0)
    else:
        pos = d.qpos[tm.object_qadr : tm.object_qadr + 3]
        delta = jnp.asarray(task.goal) - pos
        w = delta
        vel = d.qvel[tm.object_dadr : tm.object_dadr + 3]
        dist = jnp.linalg.norm(delta)
        u = jnp.clip(k_e * dist / travel - k_d * (vel @ delta) / (dist + 1e-6) / travel, -1.0, 1.0)
    force = u * task.expert_force * w / (jnp.linalg.norm(w) + 1e-9)
    f_min = env.config.max_force * jax.nn.sigmoid(-1.0)
    pad = jnp.sqrt(jnp.maximum(f_min**2 - force @ force, 0.0))
    push = push_action(force + pad * absorbed, env.config.max_force)
    zero4 = jnp.zeros(4)
    return jnp.where(
        info["phase"] > 0.5,
        jnp.concatenate([jnp.zeros(3), push]),
        jnp.concatenate([reach, zero4]),
    )


def _normal_to(v: jax.Array) -> jax.Array:
    """A unit vector normal to unit ``v``."""
    ref = jnp.where(jnp.abs(v[2]) < 0.9, jnp.array([0.0, 0.0, 1.0]), jnp.array([1.0, 0.0, 0.0]))
    n = jnp.cross(v, ref)
    return n / jnp.linalg.norm(n)


def idle_action(env: ProxyEnv, state: State) -> jax.Array:
    """The do-nothing policy."""
    return jnp.zeros(env.action_size)
