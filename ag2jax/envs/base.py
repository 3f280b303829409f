"""What every agent's task env shares (proxy sphere or robot): object state, reward hook,
latched success, horizon truncation, the NaN guard and the Brax `State` it returns.

A subclass builds ``mj_model``, ``mjx_model``, ``tm`` (`TaskModel`), ``_data0`` (start state),
``_attach_local`` and ``reward_fn``, and implements ``proxy_pos`` (the agent's contact point),
``_initial_info`` and ``_obs``; its ``step`` runs the physics and ends with ``_finish``.
"""

from __future__ import annotations

from typing import Protocol

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from ag2jax.render.raycast import RenderConfig, make_renderer


class RewardFn(Protocol):
    """Pluggable reward. ``reset`` returns extra info entries; ``__call__`` the step reward."""

    def reset(self, env: TaskEnv, data: mjx.Data) -> dict[str, jax.Array]: ...

    def __call__(
        self, env: TaskEnv, data: mjx.Data, info: dict[str, jax.Array]
    ) -> tuple[jax.Array, dict[str, jax.Array]]: ...


class ProgressReward:
    """Oracle reward: the task's state-based progress in [0, 1]. For sanity checks only."""

    name = "oracle"

    def reset(self, env, data):
        return {}

    def __call__(self, env, data, info):
        return env.task.progress(env.object_state(data)), {}


def start_data(m: mujoco.MjModel, qpos: np.ndarray, ctrl: np.ndarray | None = None) -> mjx.Data:
    """MJX data at ``qpos`` after forward kinematics, computed by MuJoCo C (an eager
    ``mjx.forward`` dispatches op by op and costs tens of seconds on CPU)."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    if ctrl is not None:
        d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)
    return mjx.put_data(m, d, impl="jax")


class TaskEnv(Env):
    """Base of `ProxyEnv` and `FrankaEnv`: see the module docstring."""

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        return self.task.control_dt

    @property
    def episode_length(self) -> int:
        return self.task.episode_length

    # ----------------------------------------------------------------- state helpers
    def proxy_pos(self, d: mjx.Data) -> jax.Array:
        raise NotImplementedError

    def attach_world(self, d: mjx.Data) -> jax.Array:
        """World positions [P, 3] of the attach points."""
        b = self.tm.object_body
        return d.xpos[b][None] + self._attach_local @ d.xmat[b].T

    def object_state(self, d: mjx.Data) -> jax.Array:
        """(q,) for joint tasks, the body position (3,) for free ones."""
        n = 1 if self.task.kind == "joint" else 3
        a = self.tm.object_qadr
        return d.qpos[a : a + n]

    def object_obs(self, d: mjx.Data) -> jax.Array:
        """Joint (q, q_dot), or free body (position, quaternion, linear + angular velocity)."""
        qa, da = self.tm.object_qadr, self.tm.object_dadr
        if self.task.kind == "joint":
            return jnp.stack([d.qpos[qa], d.qvel[da]])
        return jnp.concatenate([d.qpos[qa : qa + 7], d.qvel[da : da + 6]])

    def nearest_attach(self, d: mjx.Data) -> jax.Array:
        p = self.proxy_pos(d)
        att = self.attach_world(d)
        return att[jnp.argmin(jnp.linalg.norm(att - p[None], axis=-1))]

    def time_feature(self, info) -> jax.Array:
        """t / T in [0, 1]: grows to the very end of the episode."""
        return (info["step"].astype(jnp.float32) / self.episode_length)[None]

    def _metrics(self, d, info, nan_reset) -> dict[str, jax.Array]:
        return {
            "success": info["success"],
            "progress": self.task.progress(self.object_state(d)),
            "phase": info["phase"],
            "nan_reset": nan_reset,
        }

    def _physics(self, d: mjx.Data, n: int) -> mjx.Data:
        """``n`` MJX physics steps."""

        def body(dd, _):
            return mjx.step(self.mjx_model, dd), None

        return jax.lax.scan(body, d, None, length=n)[0]

    # ----------------------------------------------------------------- reset / step tail
    def _start_info(self) -> dict[str, jax.Array]:
        """Info of the start state: ``_initial_info()`` plus ``reward_fn.reset`` at ``_data0``.

        Every reset (and every NaN reset) starts from ``_data0``, so this is computed once per
        reward function, eagerly even when first asked for inside a trace (a visual reward
        would otherwise render and embed the start frame again in every step).
        """
        cached = getattr(self, "_start_info_cache", None)
        if cached is None or cached[0] is not self.reward_fn:
            with jax.ensure_compile_time_eval():
                info = self._initial_info()
                info.update(jax.jit(lambda d: self.reward_fn.reset(self, d))(self._data0))
            self._start_info_cache = cached = (self.reward_fn, info)
        return dict(cached[1])

    def reset(self, rng: jax.Array) -> State:
        del rng  # objects and agent start at fixed poses, as in Ag2Manip's code
        d = self._data0
        info = self._start_info()
        zero = jnp.zeros((), jnp.float32)
        return State(
            pipeline_state=d,
            obs=self._obs(d, info),
            reward=zero,
            done=zero,
            metrics=self._metrics(d, info, zero),
            info=info,
        )

    def _finish(self, d: mjx.Data, info: dict[str, jax.Array], **updates) -> State:
        """Latches success, computes the reward, guards NaNs and marks the horizon.

        A non-finite qpos/qvel swaps this env's data and info for the start state (reward 0,
        done, ``metrics['nan_reset'] = 1``). The horizon and NaN resets are truncations
        (``info['truncation'] = 1``), never task failures.
        """
        ok = jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel))
        step = info["step"] + 1
        success = jnp.maximum(
            info["success"], self.task.success(self.object_state(d)).astype(jnp.float32)
        )
        info.update(step=step, success=success, **updates)
        reward, extra = self.reward_fn(self, d, info)
        info.update(extra)
        fresh = self._start_info()
        d = jax.tree.map(lambda x0, x: jnp.where(ok, x, x0), self._data0, d)
        info = jax.tree.map(lambda x0, x: jnp.where(ok, x, x0), {k: fresh[k] for k in info}, info)
        reward = jnp.where(ok, reward, 0.0).astype(jnp.float32)
        nan_reset = (~ok).astype(jnp.float32)
        done = ((step >= self.episode_length) | ~ok).astype(jnp.float32)
        info["truncation"] = done
        return State(
            pipeline_state=d,
            obs=self._obs(d, info),
            reward=reward,
            done=done,
            metrics=self._metrics(d, info, nan_reset),
            info=info,
        )

    # ----------------------------------------------------------------- rendering
    def renderer(self, cfg: RenderConfig = RenderConfig()):
        """A renderer for this env's scene (agent hidden unless ``cfg.show_agent``)."""
        return make_renderer(self.mj_model, self.mjx_model, cfg)

    def state_at(self, qpos: np.ndarray) -> mjx.Data:
        """Data with the given qpos, zero velocity, forward kinematics done (e.g. the goal)."""
        return start_data(self.mj_model, np.asarray(qpos))
