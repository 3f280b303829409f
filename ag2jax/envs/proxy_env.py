"""The proxy-agent environment (MJX): Ag2Manip's agent-agnostic action representation.

One control step (``control_dt`` = 1/60 s, ``substeps`` physics steps), action a in [-1, 1]^3:

- exploration (phase 0): the PD target moves, ``target <- clip(target + v_max dt a, workspace)``;
  the sphere follows through its position servos. If the sphere ends the step within
  ``interact_radius`` of one of the object's attach points, it attaches to the nearest one
  (phase 1, for the rest of the episode).
- interaction (phase 1): the action is a force at the attach point c,
  ``F = f_max a / max(1, |a|)``, applied to the object body through ``xfrc_applied`` as the
  wrench (F, (c - com) x F); the sphere is carried with c (it never collides).

State is a Brax ``State``; ``info`` holds ``step``, ``target``, ``phase``, ``attach_idx``,
``success`` (latched), ``truncation`` (1 at the horizon or after a NaN reset) and the reward
function's own entries. Observation (float32), in order:

    proxy position (3), proxy velocity (3), nearest attach point - proxy (3), phase (1),
    object state: joint q, q_dot (2) | free body position (3), quaternion (4), linear and
    angular velocity (6), time t/T in [0, 1] (1).

A NaN in the physics resets that env to its start state (reward 0, done, counted in
``metrics['nan_reset']``) so it never spreads through the batch.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx

from ag2jax import tasks as tasks_lib
from ag2jax.envs.base import RewardBuilder, RewardFn, TaskEnv, start_data
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import ProxyGains, compile_task


@dataclasses.dataclass(frozen=True)
class ProxyEnvConfig:
    """Settings of the proxy agent. ``max_force=None`` takes the task's own limit."""

    # the paper's text; Ag2Manip's code (which produced its results) uses 0.2 m, and so do
    # the training profiles (experiments/defaults.json)
    interact_radius: float = 0.10
    max_speed: float = 1.5  # m/s of the PD target at |a| = 1
    max_force: float | None = None  # N
    gains: ProxyGains = ProxyGains()

    def __post_init__(self):
        if self.interact_radius <= 0 or self.max_speed <= 0:
            raise ValueError("ProxyEnvConfig: interact_radius and max_speed must be > 0")
        if self.max_force is not None and self.max_force <= 0:
            raise ValueError("ProxyEnvConfig: max_force must be > 0 (or None for the task's)")


class ProxyEnv(TaskEnv):
    """A functional MJX env: ``reset(rng) -> State``, ``step(state, action) -> State``."""

    def __init__(
        self,
        task: TaskConfig | str,
        config: ProxyEnvConfig = ProxyEnvConfig(),
        reward: RewardFn | RewardBuilder | None = None,
    ):
        self.task = tasks_lib.get(task) if isinstance(task, str) else task
        self.config = config
        self.mj_model, self.tm = compile_task(self.task, config.gains)
        self.mjx_model = mjx.put_model(self.mj_model, impl="jax")
        self._data0 = start_data(self.mj_model, self.tm.qpos0)
        self._attach_local = jnp.asarray(self.tm.attach_local, jnp.float32)
        self._lo = jnp.asarray(self.task.workspace[0], jnp.float32)
        self._hi = jnp.asarray(self.task.workspace[1], jnp.float32)
        self._start = jnp.asarray(self.task.proxy_start, jnp.float32)
        self.max_force = float(config.max_force or self.task.max_force)
        self._install_reward(reward)

    # ----------------------------------------------------------------- brax Env interface
    @property
    def observation_size(self) -> int:
        return 11 + (2 if self.task.kind == "joint" else 13)

    @property
    def action_size(self) -> int:
        return 3

    # ----------------------------------------------------------------- state helpers
    def proxy_pos(self, d: mjx.Data) -> jax.Array:
        a = self.tm.proxy_qadr
        return d.qpos[a : a + 3]

    def proxy_vel(self, d: mjx.Data) -> jax.Array:
        a = self.tm.proxy_dadr
        return d.qvel[a : a + 3]

    def observation(self, d: mjx.Data, info: dict[str, jax.Array]) -> jax.Array:
        p = self.proxy_pos(d)
        return jnp.concatenate(
            [
                p,
                self.proxy_vel(d),
                self.nearest_attach(d) - p,
                info["phase"][None],
                self.object_obs(d),
                self.time_feature(info),
            ]
        ).astype(jnp.float32)

    def initial_info(self) -> dict[str, jax.Array]:
        zero = jnp.zeros((), jnp.float32)
        return {
            "step": jnp.zeros((), jnp.int32),
            "target": self._start,
            "phase": zero,
            "attach_idx": jnp.zeros((), jnp.int32),
            "success": zero,
            "truncation": zero,
        }

    def _with_proxy_at(self, d: mjx.Data, pos: jax.Array, where: jax.Array) -> mjx.Data:
        a, v = self.tm.proxy_qadr, self.tm.proxy_dadr
        qpos = d.qpos.at[a : a + 3].set(jnp.where(where, pos, d.qpos[a : a + 3]))
        qvel = d.qvel.at[v : v + 3].set(jnp.where(where, 0.0, d.qvel[v : v + 3]))
        return d.replace(qpos=qpos, qvel=qvel)

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        d = state.pipeline_state
        a = jnp.clip(action, -1.0, 1.0)
        interacting = info["phase"] > 0.5
        idx = info["attach_idx"]

        # Exploration moves the PD target; interaction pushes on the object.
        explore_target = jnp.clip(
            info["target"] + self.config.max_speed * self.dt * a, self._lo, self._hi
        )
        c = self.attach_world(d)[idx]
        force = self.max_force * a / jnp.maximum(1.0, jnp.linalg.norm(a))
        force = jnp.where(interacting, force, 0.0)
        b = self.tm.object_body
        torque = jnp.cross(c - d.xipos[b], force)
        xfrc = jnp.zeros_like(d.xfrc_applied).at[b].set(jnp.concatenate([force, torque]))
        target = jnp.where(interacting, c, explore_target)
        d = self._physics(d.replace(ctrl=target, xfrc_applied=xfrc), self.task.substeps)

        # Attach (exploration only) to the nearest point within reach; ride along after.
        att = self.attach_world(d)
        dist = jnp.linalg.norm(att - self.proxy_pos(d)[None], axis=-1)
        nearest = jnp.argmin(dist)
        attach_now = (~interacting) & (dist[nearest] < self.config.interact_radius)
        idx = jnp.where(attach_now, nearest, idx)
        phase = jnp.where(interacting | attach_now, 1.0, 0.0)
        d = self._with_proxy_at(d, att[idx], phase > 0.5)

        return self._finish(
            d, info, target=jnp.where(phase > 0.5, att[idx], target), phase=phase, attach_idx=idx
        )


def make(
    task: TaskConfig | str, reward: RewardFn | RewardBuilder | None = None, **config_overrides: Any
) -> ProxyEnv:
    """``make('pull_drawer', interact_radius=0.1)``: an env with config fields overridden."""
    valid = {f.name for f in dataclasses.fields(ProxyEnvConfig)}
    bad = sorted(set(config_overrides) - valid)
    if bad:
        raise ValueError(f"unknown ProxyEnvConfig field(s) {bad}; valid: {sorted(valid)}")
    return ProxyEnv(task, ProxyEnvConfig(**config_overrides), reward)


__all__ = ["ProxyEnv", "ProxyEnvConfig", "make"]
