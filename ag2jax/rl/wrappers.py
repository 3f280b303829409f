"""Training wrapper for brax PPO: vmap + whole-state auto-reset + episode metrics.

brax's default ``envs.training.wrap`` does not fit :class:`ag2jax.envs.ProxyEnv`:

- ``EpisodeWrapper`` sets ``truncation = 1 - done`` at the horizon, which is 0 here because
  the env already reports ``done = 1`` there (the value would not be bootstrapped);
- ``AutoResetWrapper`` resets only ``pipeline_state`` and ``obs``, not the env's ``info``
  (step counter, PD target, phase, attach index, latched success, the reward's beta).

:class:`AutoResetTrainingWrapper` vmaps the env and, where ``done``, swaps in the stored first
state for ``pipeline_state``, ``obs`` and every env ``info`` entry (except ``truncation``, kept
from the step, and rng-like keys), while ``reward``, ``done`` and ``metrics`` stay those of the
finished step. brax's PPO reads ``info['truncation']``: its GAE masks the transition with
``truncation = 1`` and bootstraps ``V`` of the last observation of the episode instead of
treating the time limit as a termination (``termination = done * (1 - truncation) = 0``).

It also provides what brax's trainer and ``EvalWrapper`` read: ``info['steps']``,
``info['episode_done']``, ``info['episode_metrics']``; and the metric ``final_success``
(= latched success on the last step of an episode, else 0), whose episode sum is the episode's
0/1 success.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

_RNG_KEYS = ("rng", "key")
_WRAPPER_KEYS = ("first", "steps", "episode_done", "episode_metrics")


class AutoResetTrainingWrapper(Wrapper):
    """Batched env (``reset(keys [N, 2])``) with whole-state auto-reset; see the module doc."""

    def __init__(self, env: Env, episode_length: int | None = None):
        super().__init__(env)
        self.episode_length = episode_length

    @staticmethod
    def _episode_metrics(metrics: dict, reward: jax.Array) -> dict:
        z = jnp.zeros_like(reward)
        return {"sum_reward": z, "length": z, **{k: jnp.zeros_like(v) for k, v in metrics.items()}}

    def reset(self, rng: jax.Array) -> State:
        state = jax.vmap(self.env.reset)(rng)
        metrics = dict(state.metrics, final_success=jnp.zeros_like(state.reward))
        info = dict(state.info)
        info["first"] = {
            "pipeline_state": state.pipeline_state,
            "obs": state.obs,
            "info": {k: v for k, v in state.info.items() if k not in _RNG_KEYS},
        }
        info["steps"] = jnp.zeros_like(state.reward)
        info["episode_done"] = jnp.zeros_like(state.reward)
        info["episode_metrics"] = self._episode_metrics(metrics, state.reward)
        return state.replace(metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        outer = {k: state.info[k] for k in _WRAPPER_KEYS}
        inner_info = {k: v for k, v in state.info.items() if k not in _WRAPPER_KEYS}
        inner = state.replace(info=inner_info, done=jnp.zeros_like(state.done))
        ns = jax.vmap(self.env.step)(inner, action)
        done = ns.done
        metrics = dict(ns.metrics, final_success=ns.metrics["success"] * done)

        # Episode accumulators (the same convention as brax's EpisodeWrapper).
        prev_done = outer["episode_done"]
        em = {k: v * (1 - prev_done) for k, v in outer["episode_metrics"].items()}
        em["sum_reward"] = em["sum_reward"] + ns.reward
        em["length"] = em["length"] + 1.0
        for k, v in metrics.items():
            if k in em:
                em[k] = em[k] + v

        def where_done(first, x):
            d = jnp.reshape(done, done.shape + (1,) * (x.ndim - done.ndim))
            return jnp.where(d > 0.5, first, x)

        first = outer["first"]
        info = dict(ns.info)
        for k, v0 in first["info"].items():
            if k != "truncation":
                info[k] = where_done(v0, ns.info[k])
        info.update(
            first=first,
            steps=ns.info["step"].astype(jnp.float32),
            episode_done=done,
            episode_metrics=em,
        )
        return ns.replace(
            pipeline_state=jax.tree.map(where_done, first["pipeline_state"], ns.pipeline_state),
            obs=where_done(first["obs"], ns.obs),
            metrics=metrics,
            info=info,
        )


def wrap_for_training(
    env: Env,
    episode_length: int = 75,
    action_repeat: int = 1,
    randomization_fn: Callable | None = None,
) -> AutoResetTrainingWrapper:
    """``wrap_env_fn`` for ``brax.training.agents.ppo.train`` (same keyword signature)."""
    if action_repeat != 1:
        raise ValueError(f"action_repeat must be 1 for the proxy env, got {action_repeat}")
    if randomization_fn is not None:
        raise ValueError("domain randomization is not supported by AutoResetTrainingWrapper")
    if episode_length is not None and episode_length != env.episode_length:
        raise ValueError(f"episode_length {episode_length} != the task's {env.episode_length}")
    return AutoResetTrainingWrapper(env, episode_length)
