"""FP8 (float8_e4m3fn) weights and activations for the folded encoder, per-tensor scales.

For every convolution after the stem, with folded kernel ``w'`` (float32) and input ``x``::

    s_w = max|w'| / 448,          q_w = round_e4m3(w' / s_w)               (at fold time)
    s_x = margin * A_x / 448,     q_x = round_e4m3(clamp(x / s_x, -448, 448))   (at run time)
    conv(x, w') ~= conv(s_x q_x, s_w q_w)

448 is the largest finite e4m3 value.  ``A_x = max|x|`` is calibrated once, on a batch of
images run through the bfloat16 folded encoder; a run-time activation beyond ``448 s_x``
saturates.  The scales are scalars of the folded tree (inputs of the jitted program, like the
weights).  The stem (3 input channels), the head and the blocks of stages outside
``InferSpec.fp8_stages`` stay in bfloat16 / float32.  e4m3 keeps 3
mantissa bits, so each quantised operand carries up to 2^-4 relative rounding error.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping

import jax
import jax.numpy as jnp

from ag2jax.vision.folded import (
    FP8_DTYPE,
    FP8_MAX,
    Folded,
    InferSpec,
    block_layout,
    cast_folded,
    forward,
)


def _calibration_spec(spec: InferSpec) -> InferSpec:
    return dataclasses.replace(spec, precision="bfloat16")


def activation_amax(folded32: Folded, spec: InferSpec, images: jax.Array) -> dict[str, jax.Array]:
    """``{conv name: max|x|}`` of every convolution input over ``images`` (bfloat16 folded
    encoder in ``spec``'s layout); names as ``stage2_block1/conv2``, ``stem``."""
    cspec = _calibration_spec(spec)

    def amax(f32: Folded, x: jax.Array) -> dict[str, jax.Array]:
        taps: dict[str, jax.Array] = {}
        forward(cast_folded(f32, cspec), x, cspec, taps)
        return taps

    return jax.jit(amax)(folded32, images)


def _scale(amax: jax.Array) -> jax.Array:
    """``amax / 448``, 1 where ``amax`` is 0 (an all-zero tensor quantises exactly anyway)."""
    amax = jnp.asarray(amax, jnp.float32)
    return jnp.where(amax > 0, amax / FP8_MAX, 1.0)


def quantize_conv(
    conv32: Mapping[str, jax.Array], x_amax: jax.Array, spec: InferSpec, margin: float
) -> dict[str, jax.Array]:
    """One float32 HWIO folded conv -> ``{"w": q_w, "w_scale", "x_scale", "b"}`` in ``spec``'s
    layout (bias in the epilogue dtype)."""
    w = conv32["w"] if spec.layout == "NHWC" else jnp.transpose(conv32["w"], (3, 2, 0, 1))
    w_scale = _scale(jnp.max(jnp.abs(w)))
    q_w = jnp.clip(w / w_scale, -FP8_MAX, FP8_MAX).astype(FP8_DTYPE)
    return {
        "w": q_w,
        "w_scale": w_scale,
        "x_scale": _scale(margin * jnp.asarray(x_amax, jnp.float32)),
        "b": conv32["b"].astype(spec.epilogue_dtype),
    }


def quantize_folded(
    folded32: Folded, spec: InferSpec, calib_images: jax.Array, margin: float = 1.0
) -> Folded:
    """The fp8 folded tree of a float32 HWIO one (see the module docstring)."""
    if spec.precision != "fp8":
        raise ValueError(
            f"quantize_folded needs an fp8 InferSpec, got precision={spec.precision!r}"
        )
    if not margin >= 1.0:
        raise ValueError(f"margin={margin!r} must be >= 1 (headroom above the calibrated max|x|)")
    amax = activation_amax(folded32, spec, calib_images)
    return _quantize_tree(folded32, amax, spec, float(margin))


@functools.partial(jax.jit, static_argnums=(2, 3))
def _quantize_tree(folded32: Folded, amax: dict, spec: InferSpec, margin: float) -> Folded:
    plain = cast_folded(folded32, _calibration_spec(spec))  # stem in bfloat16, float32 head
    blocks = []
    for blk, plain_blk, (name, _) in zip(
        folded32["blocks"], plain["blocks"], block_layout(spec.depth)
    ):
        if int(name[len("stage")]) not in spec.fp8_stages:
            blocks.append(plain_blk)
            continue
        blocks.append(
            {k: quantize_conv(c, amax[f"{name}/{k}"], spec, margin) for k, c in blk.items()}
        )
    return {"stem": plain["stem"], "blocks": tuple(blocks), "head": plain["head"]}
