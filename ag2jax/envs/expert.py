"""A scripted, state-based expert for every proxy task (tests, demos, Spearman evaluation).

Exploration: fly the sphere at the attach point ``c`` (a = clip(k_p (c - p), -1, 1)).
Interaction: push along the direction in which the attach point moves when the object
advances towards its goal, with a PD law on the object's error e:

    joint (slide axis s or hinge axis s through anchor o):  w = s | s x (c - o)
    free body:                                              w = goal - position
    a = clip(k_e e_n - k_d v_n, -1, 1) * w / |w|

where e_n and v_n are the error and velocity normalised by the task's travel |goal - init|.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State

from ag2jax.envs.proxy_env import ProxyEnv


def expert_action(
    env: ProxyEnv, state: State, k_p: float = 12.0, k_e: float = 4.0, k_d: float = 0.6
) -> jax.Array:
    d, info = state.pipeline_state, state.info
    task, tm = env.task, env.tm
    p = env.proxy_pos(d)
    att = env.attach_world(d)
    reach = jnp.clip(k_p * (att[0] - p), -1.0, 1.0)

    c = att[info["attach_idx"]]
    travel = max(task.goal_distance, 1e-6)
    if task.kind == "joint":
        j = tm.object_joint
        axis, anchor = d.xaxis[j], d.xanchor[j]
        hinge = env.mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        w = jnp.cross(axis, c - anchor) if hinge else axis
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
    push = u * w / (jnp.linalg.norm(w) + 1e-9)
    return jnp.where(info["phase"] > 0.5, push, reach)


def idle_action(env: ProxyEnv, state: State) -> jax.Array:
    """The do-nothing policy."""
    return jnp.zeros(env.action_size)
