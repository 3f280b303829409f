"""Evaluation of a trained policy on its task: latched success and return per episode, and
the frames of the deterministic episode for the run's video."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

if TYPE_CHECKING:
    from ag2jax.envs.base import TaskEnv
    from ag2jax.render.raycast import RayRenderer
    from ag2jax.tasks.config import Camera


def evaluate(
    env: TaskEnv, make_policy: Callable, params: Any, episodes: int, seed: int = 0
) -> tuple[dict[str, Any], Any]:
    """``episodes`` parallel episodes with the stochastic policy plus one deterministic one.

    One jitted ``lax.scan`` (the env step, renderer and encoder compile once; the params are
    an argument, so another run of the same shapes reuses the compiled program). Returns
    (metrics, the deterministic episode as stacked brax ``State`` rows [T + 1], row 0 the
    reset: for the video and the proxy trajectory): per-episode latched success and return,
    their means, and the deterministic episode's success (the env's resets are
    deterministic, so one such episode suffices).
    """
    n = episodes + 1
    is_det = (jnp.arange(n) == episodes)[:, None]

    def run(params, key):
        stoch = make_policy(params, deterministic=False)
        det = make_policy(params, deterministic=True)
        s0 = jax.vmap(env.reset)(jax.random.split(key, n))

        def body(carry, k):
            s, ret = carry
            a = jnp.where(is_det, det(s.obs, k)[0], stoch(s.obs, k)[0])
            s = jax.vmap(env.step)(s, a)
            return (s, ret + s.reward), jax.tree.map(lambda x: x[-1], s)

        (s, ret), traj = jax.lax.scan(
            body, (s0, jnp.zeros(n)), jax.random.split(key, env.episode_length)
        )
        traj = jax.tree.map(lambda a, b: jnp.concatenate([a[-1][None], b]), s0, traj)
        return s.info["success"], ret, traj

    succ, ret, traj = jax.jit(run)(params, jax.random.PRNGKey(seed))
    succ, ret = np.asarray(succ), np.asarray(ret)
    return {
        "episodes": int(episodes),
        "success_rate": float(succ[:-1].mean()),
        "successes": int(succ[:-1].sum()),
        "episode_success": succ[:-1].tolist(),
        "mean_return": float(ret[:-1].mean()),
        "episode_return": ret[:-1].tolist(),
        "deterministic_success": float(succ[-1]),
        "deterministic_return": float(ret[-1]),
    }, traj


def render_frames(renderer: RayRenderer, camera: Camera, traj: Any) -> np.ndarray:
    """uint8 [T, H, W, 3] frames of a stacked ``mjx.Data`` trajectory (an episode's
    ``pipeline_state``)."""
    return np.asarray(
        jax.jit(lambda ds: jax.lax.map(lambda d: renderer.render(d, camera).rgb, ds))(traj)
    )
