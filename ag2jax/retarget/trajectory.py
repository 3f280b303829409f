"""`ProxyTrajectory`: what retargeting needs from one proxy rollout, as numpy arrays.

Row 0 is the reset state, rows 1..T the states after each control step. Per row:
proxy position p_t (world), phase (0 explore / 1 attached), attach index, the object's joint
qpos (1 value, or 7 for a free body) and the object body pose (x_t, q_t) in world
(quaternion w, x, y, z), and the latched success flag. Saved as ``proxy_trajectory.npz``.

The body pose of a row is the forward kinematics of that row's qpos. (``mjx.step`` computes
``xpos``/``xquat`` from the qpos *before* it integrates, so the data after a control step holds
the pose of one physics substep earlier; the recording recomputes it with ``mjx.kinematics``.)
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from collections.abc import Callable
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

if TYPE_CHECKING:
    from brax.envs.base import State

    from ag2jax.envs.base import TaskEnv

FILENAME = "proxy_trajectory.npz"


@dataclasses.dataclass(frozen=True)
class ProxyTrajectory:
    task: str
    control_dt: float
    proxy_pos: np.ndarray  # [T+1, 3]
    phase: np.ndarray  # [T+1]
    attach_idx: np.ndarray  # [T+1] int
    object_qpos: np.ndarray  # [T+1, 1 | 7]
    object_pos: np.ndarray  # [T+1, 3]
    object_quat: np.ndarray  # [T+1, 4]
    success: np.ndarray  # [T+1] latched

    def __post_init__(self):
        n = len(self.proxy_pos)
        for f in ("phase", "attach_idx", "object_qpos", "object_pos", "object_quat", "success"):
            if len(getattr(self, f)) != n:
                raise ValueError(f"ProxyTrajectory.{f}: {len(getattr(self, f))} rows, expected {n}")

    @property
    def switch_step(self) -> int | None:
        """First row with phase 1 (the attach step), or None if the proxy never attached."""
        idx = np.flatnonzero(self.phase > 0.5)
        return int(idx[0]) if len(idx) else None

    @property
    def proxy_success(self) -> bool:
        return bool(self.success[-1] > 0.5)

    def save(self, path: str | pathlib.Path) -> pathlib.Path:
        path = pathlib.Path(path)
        if path.is_dir():
            path = path / FILENAME
        arrays = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as f:  # written whole, then renamed: a kill keeps the old file
            np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | pathlib.Path) -> ProxyTrajectory:
        path = pathlib.Path(path)
        if path.is_dir():
            path = path / FILENAME
        if not path.is_file():
            raise FileNotFoundError(f"no proxy trajectory at {path}")
        z = np.load(path)
        kw = {f.name: z[f.name] for f in dataclasses.fields(cls)}
        kw["task"], kw["control_dt"] = str(kw["task"]), float(kw["control_dt"])
        return cls(**kw)


def _row(env, state) -> dict:
    d = state.pipeline_state
    k = mjx.kinematics(env.mjx_model, d)  # the pose of this qpos, not of the substep before
    b = env.tm.object_body
    n = 1 if env.task.kind == "joint" else 7
    a = env.tm.object_qadr
    return {
        "proxy_pos": env.proxy_pos(d),
        "phase": state.info["phase"],
        "attach_idx": state.info["attach_idx"],
        "object_qpos": d.qpos[a : a + n],
        "object_pos": k.xpos[b],
        "object_quat": k.xquat[b],
        "success": state.info["success"],
    }


def trajectory_from_states(env: TaskEnv, states: State) -> ProxyTrajectory:
    """The trajectory of one episode given as stacked brax ``State`` rows [T + 1] (row 0 the
    reset state), e.g. the deterministic episode that ``ag2jax.eval.policy.evaluate`` keeps."""
    rows = jax.jit(jax.vmap(lambda s: _row(env, s)))(states)
    cat = {k: np.asarray(v) for k, v in rows.items()}
    cat["attach_idx"] = cat["attach_idx"].astype(np.int32)
    return ProxyTrajectory(task=env.task.name, control_dt=float(env.dt), **cat)


def record_proxy_trajectory(
    env: TaskEnv, policy: Callable, rng: jax.Array | None = None
) -> ProxyTrajectory:
    """Rolls ``policy(state) -> action`` for one episode of ``env`` (a ProxyEnv) and records it."""
    from ag2jax.envs.rollout import rollout

    if not callable(policy):
        raise TypeError(f"policy must be callable state -> action, got {type(policy).__name__}")
    s0 = env.reset(rng if rng is not None else jax.random.PRNGKey(0))

    @jax.jit
    def run(s):
        return rollout(env, policy, s, keep=lambda st: st)[1]

    states = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), s0, run(s0))
    return trajectory_from_states(env, states)


def expert_trajectory(task: str) -> ProxyTrajectory:
    """The scripted expert's proxy trajectory on ``task`` (succeeds on every task)."""
    from ag2jax.envs import make
    from ag2jax.envs.expert import expert_action

    env = make(task)
    return record_proxy_trajectory(env, lambda s: expert_action(env, s))
