"""The encoder-bound limit of a table: the time its runs' env steps take in the reward encoder
alone.

A visual-reward run embeds one rendered frame per env step, so ``N`` env steps take at least

    T_enc = N / R   seconds,

(a run that skips still frames, `ag2jax.rl.still_frames`, embeds only the share ``e`` of its
frames that changed: ``e N / R``, ``e`` the mean of its ``metrics.csv`` ``embedded`` column),
``R`` the reward encoder's images/s on a batch of ``num_envs`` frames at ``image_size`` px, as
the run applies it (`ag2jax.api.load_run_encoder`: the run's encoder and ``encoder_dtype``;
`ag2jax.rl.reward.encoder_fn` of ``encoder_impl``). :func:`encoder_images_per_second` measures
``R`` on this process's default device: one call compiles and warms up, then the median of
``repeats`` calls on a device-resident batch, each ended by ``block_until_ready``.
`benchmarks/table1.py` prints ``T_enc`` beside the time its runs took.
"""

from __future__ import annotations

import math
import pathlib
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.config import TrainConfig
from ag2jax.io import read_float_csv


def encoder_images_per_second(cfg: TrainConfig, repeats: int = 10) -> float:
    """``R`` of the module docstring for ``cfg`` (a visual-reward run: ValueError for
    'oracle'; the run's encoder must exist, as `load_run_encoder` requires)."""
    from ag2jax.api import load_run_encoder
    from ag2jax.rl.reward import encoder_fn, encoder_variables

    if cfg.reward == "oracle":
        raise ValueError("an 'oracle' run has no reward encoder: no encoder-bound limit")
    (variables, enc_cfg), _ = load_run_encoder(cfg)  # None only for 'oracle'
    v = jax.device_put(encoder_variables(variables, enc_cfg, cfg.encoder_impl))
    fn = jax.jit(encoder_fn(enc_cfg, cfg.encoder_impl))
    n, px = cfg.ppo.num_envs, cfg.image_size
    rng = np.random.default_rng(0)
    images = jnp.asarray(rng.integers(0, 256, (n, px, px, 3), dtype=np.uint8))
    jax.block_until_ready(fn(v, images))  # compile + warm-up
    times = []
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        jax.block_until_ready(fn(v, images))
        times.append(time.perf_counter() - t)
    return n / statistics.median(times)


def embedded_share(run_dir: str | pathlib.Path | None) -> float:
    """``e`` of a finished run (module docstring): the mean of its ``metrics.csv``'s finite
    ``embedded`` values, 1.0 for a run that embedded every frame (no such values)."""
    rows = read_float_csv(pathlib.Path(run_dir) / "metrics.csv") if run_dir else []
    e = [r["embedded"] for r in rows if math.isfinite(r.get("embedded", math.nan))]
    return statistics.fmean(e) if e else 1.0


def encoder_bound_line(
    env_steps: int,
    seconds: float,
    images_per_s: float,
    cfg: TrainConfig,
    embedded_steps: float | None = None,
) -> str:
    """One line: the runs' env steps and time beside ``T_enc`` (module docstring; of
    ``embedded_steps`` frames when given, the share embedded said)."""
    frames = env_steps if embedded_steps is None else embedded_steps
    bound = frames / images_per_s
    share = "" if embedded_steps is None else f" of the {frames / env_steps:.0%} embedded frames"
    return (
        f"[table1] {env_steps:,} env steps of visual runs in {seconds / 60:.1f} min; "
        f"encoder-bound limit{share} {bound / 60:.1f} min ({images_per_s:,.0f} img/s of the reward "
        f"encoder, {cfg.encoder_impl}, batch {cfg.ppo.num_envs} at {cfg.image_size} px, "
        f"on {jax.devices()[0].device_kind})"
    )
