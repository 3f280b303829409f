"""A scripted, state-based expert for every proxy task (tests, demos, Spearman evaluation).

Exploration: fly the sphere at the attach point ``c`` (a[0:3] = clip(k_p (c - p) / v, -1, 1),
v the env's target speed, so the target approaches c at k_p |c - p| m/s).
Interaction on a joint: push along the direction in which the body's centre of mass x moves
when the object advances towards its goal (the env applies the force there), with a PD law
on the object's error e:

    slide axis s or hinge axis s through anchor o:  w = s | s x (x - o)
    F = clip(k_e e_n - k_d v_n, -1, 1) * F_task * w / |w|

where e_n and v_n are the error and velocity normalised by the task's travel |goal - init|
and F_task the task's ``expert_force``. The env's forces have a floor (|F| >= F_min =
max_force sigmoid(-1)); a smaller push gets a component n the joint absorbs (slide: normal
to s; hinge: along s), F + sqrt(F_min^2 - |F|^2) n, so only F moves the object.

Interaction on a free body (mass m, position x, velocity v): it absorbs nothing, so a PD law
on force chatters at F_min's kick per step (and orbits the goal: a radial push keeps the
tangential velocity); instead the force tracks a velocity along the path init -> ``task.via``
-> goal. On the path segment nearest x (at a corner: the later one), with E its end point,
R the path length after E and C the carrot ``LOOKAHEAD`` ahead of x's projection:

    s = min(k_e (|E - x| + R), V_MAX, k_e |E - x| + V_CORNER),   v* = s (C - x) / |C - x|
    F = m (v* - v) / tau,   tau = 0.1 k_d s

(|F| below F_min becomes F_min: the velocity then overshoots v* by at most F_min dt / m and
is pulled back the next step; gravity is not compensated: F_min exceeds every body's weight,
and a body at rest on its support would be lifted by it). a[3:7] = push_action(F).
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
    """The expert's action a [7] at ``state`` (module docstring)."""
    d, info = state.pipeline_state, state.info
    p = env.proxy_pos(d)
    att = env.attach_world(d)
    reach = jnp.clip(k_p * (att[0] - p) / env.config.max_speed, -1.0, 1.0)
    if env.task.kind == "joint":
        push = _joint_push(env, d, k_e, k_d)
    else:
        push = _free_push(env, d, k_e, k_d)
    return jnp.where(
        info["phase"] > 0.5,
        jnp.concatenate([jnp.zeros(3), push]),
        jnp.concatenate([reach, jnp.zeros(4)]),
    )


def _joint_push(env: ProxyEnv, d, k_e: float, k_d: float) -> jax.Array:
    """a[3:7] that turns or slides a joint towards its goal (module docstring)."""
    task, tm = env.task, env.tm
    com = d.xipos[tm.object_body]
    travel = max(task.goal_distance, 1e-6)
    j = tm.object_joint
    axis, anchor = d.xaxis[j], d.xanchor[j]
    hinge = env.mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    w = jnp.cross(axis, com - anchor) if hinge else axis
    absorbed = axis if hinge else _normal_to(axis)
    err = (task.goal[0] - d.qpos[tm.object_qadr]) / travel
    vel = d.qvel[tm.object_dadr] / travel
    u = jnp.clip(k_e * err - k_d * vel, -1.0, 1.0)
    force = u * task.expert_force * w / (jnp.linalg.norm(w) + 1e-9)
    f_min = env.config.max_force * jax.nn.sigmoid(-1.0)
    pad = jnp.sqrt(jnp.maximum(f_min**2 - force @ force, 0.0))
    return push_action(force + pad * absorbed, env.config.max_force)


V_MAX = 1.0  # m/s, the free body's top speed along its path
V_CORNER = 0.2  # m/s, its speed through a via point
LOOKAHEAD = 0.03  # m, how far ahead on the path the free body is steered to


def _free_push(env: ProxyEnv, d, k_e: float, k_d: float) -> jax.Array:
    """a[3:7] that moves a free body along its path (module docstring)."""
    task, tm = env.task, env.tm
    pts = jnp.asarray((task.init, *task.via, task.goal), jnp.float32)
    x = d.qpos[tm.object_qadr : tm.object_qadr + 3]
    v = d.qvel[tm.object_dadr : tm.object_dadr + 3]
    a, seg = pts[:-1], pts[1:] - pts[:-1]
    t = jnp.clip(jnp.sum((x - a) * seg, -1) / jnp.maximum(jnp.sum(seg * seg, -1), 1e-12), 0, 1)
    off = jnp.linalg.norm(a + t[:, None] * seg - x, axis=-1)
    near = jnp.argmin(off - 1e-4 * jnp.arange(off.shape[0]))  # at a corner: the later one
    lengths = jnp.linalg.norm(seg, axis=-1)
    rest = jnp.sum(jnp.where(jnp.arange(lengths.shape[0]) > near, lengths, 0.0))  # beyond c
    ahead = jnp.minimum(t[near] + LOOKAHEAD / jnp.maximum(lengths[near], 1e-9), 1.0)
    to_c = a[near] + ahead * seg[near] - x  # to the carrot on the nearest segment
    dist = jnp.linalg.norm(to_c)
    end = jnp.linalg.norm(pts[near + 1] - x)
    speed = jnp.minimum(jnp.minimum(k_e * (end + rest), V_MAX), k_e * end + V_CORNER)
    v_star = speed * to_c / jnp.maximum(dist, 1e-6)
    mass = float(env.mj_model.body_subtreemass[tm.object_body])
    return push_action(mass * (v_star - v) / (0.1 * k_d), env.config.max_force)


def _normal_to(v: jax.Array) -> jax.Array:
    """A unit vector normal to unit ``v``."""
    ref = jnp.where(jnp.abs(v[2]) < 0.9, jnp.array([0.0, 0.0, 1.0]), jnp.array([1.0, 0.0, 0.0]))
    n = jnp.cross(v, ref)
    return n / jnp.linalg.norm(n)


def idle_action(env: ProxyEnv, state: State) -> jax.Array:
    """The do-nothing policy."""
    return jnp.zeros(env.action_size)
