"""What every agent's task env shares (proxy sphere or robot): object state, reward hook,
latched success, horizon truncation, the NaN guard and the Brax `State` it returns.

An env is built whole and never changed afterwards. A subclass's ``__init__`` sets ``task``,
``config``, ``mj_model``, ``mjx_model``, ``tm`` (`TaskModel`), ``_data0`` (start state) and
``_attach_local``, then calls ``self._install_reward(reward)`` last; it implements the
abstract methods below (``proxy_pos``: the agent's contact point; ``initial_info``;
``observation``; ``step``, which runs the physics and ends with ``_finish``).

Rewards (``RewardFn``) are given to the constructor either as a reward object or as a
builder ``env -> RewardFn`` (a visual reward needs the env's renderer, so it is built from
the env under construction). The default is :class:`OracleReward`.
"""

from __future__ import annotations

import abc
import copy
import functools
from collections.abc import Callable
from typing import Protocol

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from ag2jax.eager import now, traced
from ag2jax.render.raycast import RayRenderer, RenderConfig


class RewardFn(Protocol):
    """Pluggable reward. ``reset`` returns extra info entries; ``__call__`` the step reward.

    ``inputs()`` = (per-run, shared) pytrees of the arrays a compiled training program takes
    as arguments rather than constants (a visual reward's camera pose and goal embedding;
    its encoder weights), ``bind(per_run, shared)`` the same reward on those (traced) arrays,
    and ``structure()`` a hashable key: two rewards of equal key give the same program.
    """

    def reset(self, env: TaskEnv, data: mjx.Data) -> dict[str, jax.Array]: ...

    def __call__(
        self, env: TaskEnv, data: mjx.Data, info: dict[str, jax.Array]
    ) -> tuple[jax.Array, dict[str, jax.Array]]: ...

    def inputs(self) -> tuple[dict, dict]: ...

    def bind(self, per_run: dict, shared: dict) -> RewardFn: ...

    def structure(self) -> tuple: ...


class OracleReward:
    """ORACLE (privileged simulator state): ``progress(x) + w (1 if attached else exp(-d / d0))``
    with d the agent's distance to the nearest attach point.

    Task progress alone is zero until the agent attaches and moves the object; the reach term
    makes it dense. For sanity checks and upper bounds only, never a result of the method.
    """

    name = "oracle"

    def __init__(self, reach_weight: float = 0.5, reach_scale: float = 0.1):
        self.reach_weight, self.reach_scale = float(reach_weight), float(reach_scale)

    def reset(self, env: TaskEnv, data: mjx.Data) -> dict[str, jax.Array]:
        return {}

    def inputs(self) -> tuple[dict, dict]:
        return {}, {}

    def bind(self, per_run: dict, shared: dict) -> OracleReward:
        return self

    def structure(self) -> tuple:
        return ("oracle", self.reach_weight, self.reach_scale)

    def __call__(self, env: TaskEnv, data: mjx.Data, info: dict[str, jax.Array]):
        d = jnp.min(jnp.linalg.norm(env.attach_world(data) - env.proxy_pos(data)[None], axis=-1))
        reach = jnp.where(info["phase"] > 0.5, 1.0, jnp.exp(-d / self.reach_scale))
        return env.task.progress(env.object_state(data)) + self.reach_weight * reach, {}


RewardBuilder = Callable[["TaskEnv"], RewardFn]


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

    def _install_reward(self, reward: RewardFn | RewardBuilder | None) -> None:
        """Sets the env's reward once, at the end of construction (see the module docstring)."""
        if reward is None:
            reward = OracleReward()
        elif not hasattr(reward, "reset"):
            reward = reward(self)
        self._reward_fn = reward

    @property
    def reward_fn(self) -> RewardFn:
        return self._reward_fn

    def reward_inputs(self) -> tuple[dict, dict]:
        """The reward's (per-run, shared) input arrays (``RewardFn.inputs``)."""
        return self._reward_fn.inputs()

    def bind_reward(self, per_run: dict, shared: dict) -> TaskEnv:
        """This env with its reward on (traced) inputs, e.g. inside a jitted training program;
        the start state's reward entries are recomputed from them here, at the caller's trace
        level (once per program call, not per step)."""
        env = copy.copy(self)
        env._reward_fn = self._reward_fn.bind(per_run, shared)
        env.__dict__["_start_info0"] = (
            env._start_info_at(env._data0) if traced(per_run, shared) else env._start_info_now()
        )  # computed here, outside the caller's loops
        return env

    def structure(self) -> tuple:
        """Hashable key of what the env's compiled step depends on besides its reward inputs:
        equal keys (e.g. one task's runs of different seeds, cameras and goals) share one
        compiled training program."""
        return (type(self).__name__, self.task, self.config, self._reward_fn.structure())

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        return self.task.control_dt

    @property
    def episode_length(self) -> int:
        return self.task.episode_length

    # ----------------------------------------------------------------- the subclass contract
    @abc.abstractmethod
    def proxy_pos(self, d: mjx.Data) -> jax.Array:
        """The agent's contact point (world, [3])."""

    @abc.abstractmethod
    def initial_info(self) -> dict[str, jax.Array]:
        """The env's own ``info`` entries at the start state (``step``, ``target``, ``phase``,
        ``attach_idx``, ``success``, ``truncation``)."""

    @abc.abstractmethod
    def observation(self, d: mjx.Data, info: dict[str, jax.Array]) -> jax.Array:
        """The policy observation (float32 [observation_size])."""

    # ----------------------------------------------------------------- state helpers

    def attach_world(self, d: mjx.Data) -> jax.Array:
        """World positions [P, 3] of the attach points."""
        b = self.tm.object_body
        return d.xpos[b][None] + self._attach_local @ d.xmat[b].T

    def object_state(self, d: mjx.Data) -> jax.Array:
        """(q,) for joint tasks, the body position (3,) for free ones (and its quaternion,
        (7,), for tasks that succeed on pose: ``task.state_size``)."""
        a = self.tm.object_qadr
        return d.qpos[a : a + self.task.state_size]

    def object_lost(self, d: mjx.Data) -> jax.Array:
        """Whether the episode ends because the object left the scene (never, unless an env
        says otherwise: `ag2jax.envs.proxy_env` with ``end_lost_object``)."""
        return jnp.zeros((), bool)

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

    def time_feature(self, info: dict[str, jax.Array]) -> jax.Array:
        """t / T in [0, 1]: grows to the very end of the episode."""
        return (info["step"].astype(jnp.float32) / self.episode_length)[None]

    def _metrics(self, d, info, nan_reset) -> dict[str, jax.Array]:
        """Per step; ``embedded_per_step`` (a reward that skips still frames: whether this
        step's frame was embedded) becomes the episode's share of embedded frames."""
        still = {"embedded_per_step": info["embedded"]} if "embedded" in info else {}
        return {
            "success": info["success"],
            "progress": self.task.progress(self.object_state(d)),
            "phase": info["phase"],
            "nan_reset": nan_reset,
            **still,
        }

    def _physics(self, d: mjx.Data, n: int) -> mjx.Data:
        """``n`` MJX physics steps."""

        def body(dd, _):
            return mjx.step(self.mjx_model, dd), None

        return jax.lax.scan(body, d, None, length=n)[0]

    # ----------------------------------------------------------------- reset / step tail
    @functools.cached_property
    def _start_info0(self) -> dict[str, jax.Array]:
        """Info of the start state: ``initial_info()`` plus ``reward_fn.reset`` at ``_data0``.

        Every reset (and every NaN reset) starts from ``_data0``, so this is computed once per
        env, eagerly even when first asked for inside a trace (a visual reward would otherwise
        render and embed the start frame again in every step).
        """
        return self._start_info_now()

    def _start_info_at(self, d: mjx.Data) -> dict[str, jax.Array]:
        return {**self.initial_info(), **self.reward_fn.reset(self, d)}

    def _start_info_now(self) -> dict[str, jax.Array]:
        """The start info as one program run now (`ag2jax.eager`): a constant in any trace."""
        return now(self._start_info_at, self._data0)

    def _start_info(self) -> dict[str, jax.Array]:
        return dict(self._start_info0)

    def reset(self, rng: jax.Array) -> State:
        del rng  # objects and agent start at fixed poses, as in Ag2Manip's code
        d = self._data0
        zero = jnp.zeros((), jnp.float32)
        return self._state(d, self._start_info(), zero, zero, zero)

    def _state(self, d: mjx.Data, info, reward, done, nan_reset) -> State:
        return State(
            pipeline_state=d,
            obs=self.observation(d, info),
            reward=reward,
            done=done,
            metrics=self._metrics(d, info, nan_reset),
            info=info,
        )

    def _finish(self, d: mjx.Data, info: dict[str, jax.Array], **updates) -> State:
        """Latches success, computes the reward, guards NaNs and marks the horizon.

        A non-finite qpos/qvel swaps this env's data and info for the start state (reward 0,
        done, ``metrics['nan_reset'] = 1``). The horizon and NaN resets are truncations
        (``info['truncation'] = 1``), never task failures; an object that left the scene
        (:meth:`object_lost`) ends the episode as a termination (done, no truncation).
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
        truncation = (step >= self.episode_length) | ~ok
        info["truncation"] = truncation.astype(jnp.float32)
        done = (truncation | self.object_lost(d)).astype(jnp.float32)
        return self._state(d, info, reward, done, nan_reset)

    # ----------------------------------------------------------------- rendering
    def renderer(self, cfg: RenderConfig = RenderConfig()) -> RayRenderer:
        """A renderer for this env's scene (agent hidden unless ``cfg.show_agent``)."""
        return RayRenderer(self.mj_model, self.mjx_model, cfg)

    def state_at(self, qpos: np.ndarray) -> mjx.Data:
        """Data with the given qpos, zero velocity, forward kinematics done (e.g. the goal)."""
        return start_data(self.mj_model, np.asarray(qpos))
