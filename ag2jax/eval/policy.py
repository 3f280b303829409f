"""Evaluation of a trained policy on its task: latched success and return per episode, and
the frames of the deterministic episode for the run's video.

Both are jitted programs kept per (env ``structure()``, episodes, policy) and (env
``structure()``, render settings, camera), the last few of each, so later runs of a task
(other seeds) reuse them, and :func:`compile_evaluation` (Table I's compile ahead, the cold
start's precompile) compiles them before the run ends: the policy and its params, the seed
and the episode's states are arguments, not constants."""

from __future__ import annotations

import collections
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

if TYPE_CHECKING:
    from ag2jax.envs.base import TaskEnv
    from ag2jax.render.raycast import RenderConfig
    from ag2jax.tasks.config import Camera

_KEEP = 4
_EPISODES: collections.OrderedDict = collections.OrderedDict()
_FRAMES: collections.OrderedDict = collections.OrderedDict()


def _kept(memo: collections.OrderedDict, key: Any, build: Callable[[], Callable]) -> Callable:
    if key not in memo:
        memo[key] = build()
        while len(memo) > _KEEP:
            memo.popitem(last=False)
    memo.move_to_end(key)
    return memo[key]


def episodes_program(env: TaskEnv, make_policy: Callable, episodes: int) -> Callable:
    """``run(params, key) -> (latched success [n], return [n], stacked State rows)`` of
    ``n = episodes + 1`` parallel episodes, the last one with the deterministic policy.
    ``make_policy`` is part of the key: pass the same object for the same network
    (``ag2jax.rl.networks.make_policy`` returns one per network)."""

    def build() -> Callable:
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

        return jax.jit(run)

    return _kept(_EPISODES, (env.structure(), episodes, make_policy), build)


def frames_program(env: TaskEnv, render_cfg: RenderConfig, camera: Camera) -> Callable:
    """``frames(stacked mjx.Data) -> uint8 [T, H, W, 3]``: ``env``'s scene rendered by
    ``env.renderer(render_cfg)`` from ``camera``, one frame per row."""

    def build() -> Callable:
        renderer = env.renderer(render_cfg)
        return jax.jit(lambda ds: jax.lax.map(lambda d: renderer.render(d, camera).rgb, ds))

    return _kept(_FRAMES, (env.structure(), render_cfg, camera), build)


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
    run = episodes_program(env, make_policy, episodes)
    succ, ret, traj = run(params, jax.random.PRNGKey(seed))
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


def render_frames(env: TaskEnv, render_cfg: RenderConfig, camera: Camera, traj: Any) -> np.ndarray:
    """uint8 [T, H, W, 3] frames of a stacked ``mjx.Data`` trajectory (an episode's
    ``pipeline_state``) in ``env``'s scene (:func:`frames_program`)."""
    return np.asarray(frames_program(env, render_cfg, camera)(traj))


def compile_evaluation(
    eval_env: TaskEnv,
    make_policy: Callable,
    params: Any,
    episodes: int,
    video_env: TaskEnv,
    render_cfg: RenderConfig,
    camera: Camera,
) -> None:
    """Compiles, without running, what the end of a run runs: :func:`evaluate` of
    ``eval_env`` for ``params``' shapes and :func:`render_frames` of its episode in
    ``video_env``'s scene (the episode's shapes from ``jax.eval_shape``)."""
    run = episodes_program(eval_env, make_policy, episodes)
    key = jax.random.PRNGKey(0)
    run.lower(params, key).compile()
    traj = jax.eval_shape(run, params, key)[2]
    frames_program(video_env, render_cfg, camera).lower(traj.pipeline_state).compile()
