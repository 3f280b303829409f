"""Fast encoder inference: fold a trained encoder once, then embed with weights as inputs.

Usage (the folded tree is an argument of the jitted function, never a closure constant, so
one executable serves every encoder of one architecture at one image size and batch)::

    spec = spec_for(cfg)                            # InferSpec(depth=50, "bfloat16", "NHWC")
    folded = fold_encoder(variables, spec)          # once per trained encoder
    z = embed_fn(spec)(folded, images)              # uint8 [B, H, W, 3] -> float32 [B, K]
    # inside an outer jit: embed_folded(folded, images, spec), folded passed in as an input

The math (BatchNorm folding, precisions, layouts) is in :mod:`ag2jax.vision.folded`, the FP8
scaling in :mod:`ag2jax.vision.infer_fp8`.  :func:`encoder_flops` counts the multiply-adds of
the network analytically, for achieved-TFLOP/s figures.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax

from ag2jax.vision.folded import (
    Folded,
    InferSpec,
    block_layout,
    cast_folded,
    check_folded,
    embed_folded,
    fold_batch_norm,
)
from ag2jax.vision.infer_fp8 import quantize_folded
from ag2jax.vision.resnet import _STAGES, EncoderConfig

__all__ = [
    "Folded",
    "InferSpec",
    "check_folded",
    "embed_fn",
    "embed_folded",
    "encoder_flops",
    "fold_encoder",
    "spec_for",
]


def spec_for(
    cfg: EncoderConfig,
    precision: str | None = None,
    layout: str = "NHWC",
    f32_epilogue: bool = False,
) -> InferSpec:
    """The :class:`InferSpec` of an encoder config; ``precision`` defaults to ``cfg.dtype``."""
    precision = cfg.dtype if precision is None else precision
    if precision == "float16":
        raise ValueError(
            "the folded encoder has no float16 path; valid precisions: float32, bfloat16, fp8"
        )
    return InferSpec(depth=cfg.depth, precision=precision, layout=layout, f32_epilogue=f32_epilogue)


def fold_encoder(
    variables: Mapping[str, Any],
    spec: InferSpec,
    calib_images: jax.Array | None = None,
    margin: float = 1.0,
) -> Folded:
    """The folded tree :func:`embed_folded` takes for ``spec``, from ``{'params', 'batch_stats'}``.

    ``fp8`` needs ``calib_images`` (uint8 [B, H, W, 3], e.g. rendered frames of the task): the
    activation scales are ``margin * max|x| / 448`` over that batch (see
    :mod:`ag2jax.vision.infer_fp8`); the other precisions take none.
    """
    folded32 = fold_batch_norm(variables, spec.depth)
    if spec.precision != "fp8":
        if calib_images is not None:
            raise ValueError(
                f"calib_images is only used by precision='fp8', not {spec.precision!r}"
            )
        return cast_folded(folded32, spec)
    if calib_images is None:
        raise ValueError("precision='fp8' needs calib_images (uint8 [B, H, W, 3]) for its scales")
    return quantize_folded(folded32, spec, calib_images, margin)


# jitted so a fold is one small program, not one compiled kernel per eager op and shape
_fold32 = jax.jit(fold_batch_norm, static_argnums=1)


@functools.partial(jax.jit, static_argnums=1)
def _fold_cast(variables: Mapping[str, Any], spec: InferSpec) -> Folded:
    return cast_folded(fold_batch_norm(variables, spec.depth), spec)


@functools.lru_cache(maxsize=32)
def embed_fn(spec: InferSpec) -> Callable[[Folded, jax.Array], jax.Array]:
    """``jax.jit(embed_folded)`` for ``spec``: ``fn(folded, images) -> z``, cached per spec."""
    return jax.jit(functools.partial(embed_folded, spec=spec))


def encoder_flops(
    depth: int, embed_dim: int, image_size: int | Sequence[int], width: int = 64
) -> int:
    """Floating-point operations (2 per multiply-add) of one image through the encoder's
    convolutions and head; biases, ReLU, pooling and normalisation are not counted.

    Output sizes follow SAME padding (``ceil(n / stride)``), as do the stem's explicit 3-pixel
    pad and the 3x3/2 max pool. ``width``: the stem's channels (``EncoderConfig.width``).
    """
    h, w = (image_size, image_size) if isinstance(image_size, int) else tuple(image_size)
    counts, kind = _STAGES[depth]
    total = 0

    def conv(h: int, w: int, k: int, cin: int, cout: int, s: int) -> tuple[int, int]:
        nonlocal total
        h, w = -(-h // s), -(-w // s)
        total += 2 * h * w * k * k * cin * cout
        return h, w

    h, w = conv(h, w, 7, 3, width, 2)
    h, w = -(-h // 2), -(-w // 2)  # max pool
    cin = width
    for (_, stride), stage in zip(block_layout(depth), _stage_index(counts)):
        f = width * 2**stage
        out = 4 * f if kind == "bottleneck" else f
        if cin != out or stride != 1:
            conv(h, w, 1, cin, out, stride)  # projection shortcut
        if kind == "bottleneck":
            conv(h, w, 1, cin, f, 1)
            h2, w2 = conv(h, w, 3, f, f, stride)
            conv(h2, w2, 1, f, out, 1)
        else:
            h2, w2 = conv(h, w, 3, cin, f, stride)
            conv(h2, w2, 3, f, f, 1)
        h, w, cin = h2, w2, out
    return total + 2 * cin * embed_dim


def _stage_index(counts: Sequence[int]) -> list[int]:
    return [s for s, n in enumerate(counts) for _ in range(n)]
