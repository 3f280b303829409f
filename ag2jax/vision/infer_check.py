"""Checking an optimised encoder against the reference: test weights and error measures.

* :func:`random_variables`: encoder variables with LeCun-normal kernels
  (``N(0, 1 / fan_in)``, as Flax's default) drawn by NumPy, BatchNorm at (1, 0, 0, 1): no XLA
  compile of the initialiser (which costs more than the encoder itself on CPU).
* :func:`randomize_batch_norm`: a freshly initialised encoder has BatchNorm scale 1 (0 on the
  last BN of every residual branch), bias 0, running mean 0 and variance 1, so folding it would
  test almost nothing.  This draws every BN's ``gamma ~ U(0.5, 1.5)`` (``U(0.05, 0.35)`` on the
  last BN of a residual branch, small as in trained ResNets) and ``beta ~ N(0, 0.2^2)``, then sets
  the running statistics to the batch statistics ``(mu_B, var_B)`` of ``images`` (a training-mode
  pass) perturbed as ``mu = mu_B + 0.1 sqrt(var_B) n``, ``var = var_B exp(u)``, ``n ~ N(0, 1)``,
  ``u ~ U(-0.2, 0.2)``: non-trivial statistics that still match the activations, as a trained
  encoder's do (random statistics that do not match them make the random network blow its
  activations up by orders of magnitude).  Without ``images`` the statistics are drawn as
  ``mean ~ N(0, 0.3^2)``, ``var ~ logU(0.01, 2)`` (no training pass: cheap, and enough for a
  float32 equivalence check, though not for precision bounds).  Convolution and head weights
  are kept.
* :func:`relative_error`: ``max_i ||z_i - r_i|| / ||r_i||`` over the rows of a batch.
* :func:`similarity_ranks`: ranks of ``S = -||z_t - z_g||`` (the reward's similarity) of frames
  against a goal embedding.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.vision.resnet import EncoderConfig, Variables, build_encoder, embed_train

_BN_MOMENTUM = 0.9  # of resnet._norm


def random_variables(cfg: EncoderConfig, seed: int = 0) -> Variables:
    """``{'params', 'batch_stats'}`` of a ``cfg`` encoder (see the module docstring)."""
    dummy = jnp.zeros((1, 32, 32, 3), jnp.uint8)
    shapes = jax.eval_shape(lambda: build_encoder(cfg).init(jax.random.PRNGKey(0), dummy))
    rng = np.random.default_rng(seed)

    def draw(path: tuple, leaf: jax.ShapeDtypeStruct) -> jax.Array:
        key, shape = path[-1].key, leaf.shape
        if key == "kernel":
            a = rng.normal(0.0, 1.0 / np.sqrt(np.prod(shape[:-1])), shape)
        else:
            a = np.ones(shape) if key in ("scale", "var") else np.zeros(shape)
        return jnp.asarray(a, jnp.float32)

    return {k: jax.tree_util.tree_map_with_path(draw, shapes[k]) for k in ("params", "batch_stats")}


def randomize_batch_norm(
    variables: Mapping[str, Any], cfg: EncoderConfig, images: Any | None, seed: int = 0
) -> dict[str, Any]:
    """``variables`` with every BatchNorm's scale, bias and running statistics redrawn (see the
    module docstring; ``images``: uint8 [B, H, W, 3] or None); float32 leaves, same tree."""
    rng = np.random.default_rng(seed)
    params = jax.tree.map(np.asarray, dict(variables["params"]))
    for name, block in params.items():
        bns = [(None, block)] if name == "stem_bn" else [(k, v) for k, v in block.items()]
        last = "bn3" if "conv3" in block else "bn2"
        for bn, p in bns:
            if bn is not None and not bn.startswith("bn"):
                continue
            lo, hi = (0.05, 0.35) if bn == last else (0.5, 1.5)
            p["scale"] = rng.uniform(lo, hi, p["scale"].shape)
            p["bias"] = rng.normal(0.0, 0.2, p["bias"].shape)
    params = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), params)
    if images is None:
        stats = jax.tree_util.tree_map_with_path(
            lambda p, a: jnp.asarray(
                rng.normal(0.0, 0.3, a.shape)
                if p[-1].key == "mean"
                else np.exp(rng.uniform(np.log(0.01), np.log(2.0), a.shape)),
                jnp.float32,
            ),
            variables["batch_stats"],
        )
        return {"params": params, "batch_stats": stats}
    # from zero running statistics one training-mode update leaves (1 - momentum) * batch stats
    zeros = jax.tree.map(jnp.zeros_like, variables["batch_stats"])
    f32 = dataclasses.replace(cfg, dtype="float32")
    _, upd = jax.jit(lambda p, s, x: embed_train({"params": p, "batch_stats": s}, x, f32))(
        params, zeros, jnp.asarray(images)
    )
    stats = jax.tree.map(lambda a: np.asarray(a, np.float64) / (1.0 - _BN_MOMENTUM), upd)

    def perturb(st: dict) -> dict:
        if "mean" not in st:
            return {k: perturb(v) for k, v in st.items()}
        n = rng.normal(0.0, 1.0, st["mean"].shape)
        u = rng.uniform(-0.2, 0.2, st["var"].shape)
        return {"mean": st["mean"] + 0.1 * np.sqrt(st["var"]) * n, "var": st["var"] * np.exp(u)}

    stats = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), perturb(stats))
    return {"params": params, "batch_stats": stats}


def relative_error(z: Any, ref: Any) -> float:
    """``max_i ||z_i - ref_i||_2 / ||ref_i||_2`` over the batch rows (float64)."""
    z, ref = np.asarray(z, np.float64), np.asarray(ref, np.float64)
    if z.shape != ref.shape or z.ndim != 2:
        raise ValueError(f"need two [B, K] arrays of one shape, got {z.shape} and {ref.shape}")
    return float(np.max(np.linalg.norm(z - ref, axis=1) / np.linalg.norm(ref, axis=1)))


def similarity_ranks(z: Any, z_goal: Any) -> np.ndarray:
    """Ranks (0 = closest to the goal) of ``S_t = -||z_t - z_goal||`` over the frames ``z``."""
    s = -np.linalg.norm(np.asarray(z, np.float64) - np.asarray(z_goal, np.float64), axis=-1)
    return np.argsort(np.argsort(-s))
