"""The metrics an epoch of ``ag2jax.rl.trainer`` reports, as arrays (no host callback).

``episode/*``: brax's ``EpisodeMetricsLogger`` means over the training episodes that finished
in the epoch (``*_per_step`` metrics divided by the episode length; NaN when none finished)
and ``episode/count``; ``training/*``: brax's PPO loss metrics averaged over the epoch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

Metrics = dict[str, jax.Array]


def episode_sums(extras: dict) -> dict[str, jax.Array]:
    """Sums of every episode metric over the episodes finished in one unroll batch, and their
    count (brax's ``EpisodeMetricsLogger``: ``*_per_step`` metrics divided by the length)."""
    done = extras["episode_done"]
    em = extras["episode_metrics"]
    out = {"count": jnp.sum(done)}
    for name, v in em.items():
        v = v / (em["length"] + 1e-8) if name.endswith("_per_step") else v
        out[name] = jnp.sum(v * done)
    return out


def episode_means(sums: dict[str, jax.Array]) -> Metrics:
    """``episode/<name>`` = sum over the epoch's finished episodes / their count."""
    n = jnp.sum(sums["count"])
    out = {"episode/count": n.astype(jnp.float32)}
    for name, v in sums.items():
        if name != "count":
            out[f"episode/{name}"] = jnp.where(n > 0, jnp.sum(v) / jnp.maximum(n, 1), jnp.nan)
    return out


def training_means(loss_metrics: dict[str, jax.Array]) -> Metrics:
    """``training/<name>`` = the loss metric's mean over the epoch's minibatch updates."""
    return {f"training/{k}": jnp.mean(v) for k, v in loss_metrics.items()}
