"""Glue for `ag2jax.train(..., retarget=True)`: save the trained policy's proxy trajectory
into the run directory and retarget it to the Panda.

Intended use at the end of ``train`` (after evaluation)::

    from ag2jax.retarget.hooks import after_train
    rt = after_train(run_dir, env, make_policy, params, retarget=cfg.retarget, log=log)

``after_train`` always writes ``RUN_DIR/proxy_trajectory.npz`` (the deterministic policy's
episode) and, if ``retarget``, runs `ag2jax.retarget.run.run_retarget` on it.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import jax

from ag2jax.retarget.trajectory import ProxyTrajectory, record_proxy_trajectory

if TYPE_CHECKING:
    from ag2jax.envs.base import TaskEnv


def brax_policy(make_policy: Callable, params: Any, seed: int = 0) -> Callable:
    """``state -> action`` of brax's deterministic inference function for one (unbatched) env."""
    det = make_policy(params, deterministic=True)
    key = jax.random.PRNGKey(seed)
    return lambda s: det(s.obs[None], key)[0][0]


def save_policy_trajectory(
    env: TaskEnv, make_policy: Callable, params: Any, run_dir: str | pathlib.Path, seed: int = 0
) -> pathlib.Path:
    """Records the deterministic policy's episode to ``RUN_DIR/proxy_trajectory.npz``."""
    traj: ProxyTrajectory = record_proxy_trajectory(env, brax_policy(make_policy, params, seed))
    return traj.save(pathlib.Path(run_dir))


def after_train(
    run_dir: str | pathlib.Path,
    env: TaskEnv,
    make_policy: Callable,
    params: Any,
    retarget: bool = False,
    video: bool = True,
    log: Callable[[str], None] = print,
) -> dict | None:
    """Saves the proxy trajectory; if ``retarget``, returns the retargeting result dict."""
    path = save_policy_trajectory(env, make_policy, params, run_dir)
    log(f"proxy trajectory -> {path}")
    if not retarget:
        return None
    from ag2jax.retarget.run import run_retarget

    try:
        return run_retarget(run_dir, video=video, log=log)
    except ValueError as e:  # e.g. the policy never attached: nothing to retarget
        log(f"retargeting skipped: {e}")
        return {"robot_success": False, "error": str(e)}
