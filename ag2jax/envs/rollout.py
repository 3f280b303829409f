"""Fixed-length rollouts with `lax.scan` (one episode per env, no auto-reset)."""

from __future__ import annotations

from collections.abc import Callable

import jax
from brax.envs.base import State

from ag2jax.envs.proxy_env import ProxyEnv

Policy = Callable[[State], jax.Array]


def rollout(
    env: ProxyEnv,
    policy: Policy,
    state: State,
    steps: int | None = None,
    keep: Callable[[State], object] | None = None,
) -> tuple[State, object]:
    """Runs ``steps`` (default: the episode length) control steps from ``state``.

    Returns (final state, stacked ``keep(state)`` after every step; default: obs, reward,
    done and metrics).
    """
    n = env.episode_length if steps is None else steps
    keep = keep or (
        lambda s: {"obs": s.obs, "reward": s.reward, "done": s.done, "metrics": s.metrics}
    )

    def body(s, _):
        s = env.step(s, policy(s))
        return s, keep(s)

    return jax.lax.scan(body, state, None, length=n)
