"""Inference-only ResNet encoder: BatchNorm folded into the convolutions, weights as inputs.

In inference mode every BatchNorm of :mod:`ag2jax.vision.resnet` is a per-channel affine map
of the convolution before it, so it folds into that convolution's kernel and a bias::

    BN(conv(x, w))_c = gamma_c (conv(x, w)_c - mu_c) / sqrt(var_c + eps) + beta_c
                     = conv(x, w')_c + b'_c
    s_c = gamma_c / sqrt(var_c + eps),   w'[..., c] = s_c w[..., c],   b'_c = beta_c - mu_c s_c

(eps = 1e-5, the encoder's BatchNorm epsilon).  A block is then only conv + bias + ReLU steps
ending in ``relu(conv3(y) + b3 + shortcut(x))``: the conv + bias (+ side input) + ReLU idiom
that XLA:GPU rewrites into one fused cuDNN call, where the reference writes every conv output
and reads it back for the BatchNorm.  Stem, max pool, global average pool and the float32 head
are those of the reference.

This module holds the folded program: :class:`InferSpec`, the folding (:func:`fold_batch_norm`,
:func:`cast_folded`) and :func:`embed_folded`, a pure function of ``(folded, images)``: under
``jax.jit`` the weights are *inputs*, so one compiled executable serves every encoder of one
architecture and spec.  The entry point is :mod:`ag2jax.vision.infer`.
Precisions (``InferSpec.precision``):

- ``float32``:  everything in float32 (the reference up to rounding).
- ``bfloat16``: kernels, activations and biases in bfloat16; cuDNN accumulates in float32.  With
  ``f32_epilogue`` the convolutions return float32 (``preferred_element_type``) and bias,
  residual and ReLU run in float32 before one rounding to bfloat16.
- ``fp8``: as bfloat16, but each convolution after the stem takes float8_e4m3fn operands with
  per-tensor scales (:mod:`ag2jax.vision.infer_fp8`): ``q(x) = sat(x / s_x)``, the conv runs on
  ``s_x q(x)`` and ``s_w q(w')``, written as dequantise-then-convolve, the idiom XLA:GPU turns
  into a cuDNN FP8 graph convolution on Hopper; elsewhere (CPU) it is only emulated.

Layouts: ``NHWC`` activations with ``HWIO`` kernels, or ``NCHW`` with ``OIHW``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
from jax import lax

from ag2jax.vision.resnet import _STAGES, IMAGENET_MEAN, IMAGENET_STD, VALID_DEPTHS, check_images

BN_EPS = 1e-5  # the epsilon of resnet._norm
PRECISIONS = ("float32", "bfloat16", "fp8")
KERNEL_LAYOUT = {"NHWC": "HWIO", "NCHW": "OIHW"}  # activation layout -> kernel layout
FP8_DTYPE = jnp.float8_e4m3fn
FP8_MAX = 448.0  # largest finite float8_e4m3fn

Folded = dict[str, Any]  # {"stem": conv, "blocks": (block, ...), "head": {"w", "b"}}


@dataclasses.dataclass(frozen=True)
class InferSpec:
    """Static description of the folded encoder program (hashable: a ``jax.jit`` static arg).

    ``depth``: ResNet 18/34/50; ``precision``: float32, bfloat16 or fp8 (module docstring);
    ``layout``: NHWC (HWIO kernels) or NCHW (OIHW); ``f32_epilogue``: convs return float32 and
    bias / residual / ReLU run in float32; ``fp8_stages``: the stages (1-4) whose convolutions
    take fp8 operands when ``precision='fp8'`` (the others run in bfloat16).
    """

    depth: int = 50
    precision: str = "bfloat16"
    layout: str = "NHWC"
    f32_epilogue: bool = False
    fp8_stages: tuple[int, ...] = (1, 2, 3, 4)  # stages whose convs use fp8 (precision="fp8")

    def __post_init__(self) -> None:
        if isinstance(self.depth, bool) or self.depth not in VALID_DEPTHS:
            raise ValueError(f"InferSpec.depth={self.depth!r}; valid choices: 18, 34, 50")
        if self.precision not in PRECISIONS:
            raise ValueError(
                f"InferSpec.precision={self.precision!r}; valid choices: {', '.join(PRECISIONS)}"
            )
        if self.layout not in KERNEL_LAYOUT:
            raise ValueError(f"InferSpec.layout={self.layout!r}; valid choices: NHWC, NCHW")
        stages = self.fp8_stages
        if not (isinstance(stages, tuple) and stages and set(stages) <= {1, 2, 3, 4}):
            raise ValueError(
                f"InferSpec.fp8_stages={stages!r} must be a non-empty tuple from 1, 2, 3, 4"
            )

    @property
    def compute_dtype(self) -> jnp.dtype:
        return jnp.dtype(jnp.float32 if self.precision == "float32" else jnp.bfloat16)

    @property
    def epilogue_dtype(self) -> jnp.dtype:
        """Dtype of conv outputs, biases, residual sums and ReLU."""
        return jnp.dtype(jnp.float32) if self.f32_epilogue else self.compute_dtype

    @property
    def channel_axis(self) -> int:
        return 3 if self.layout == "NHWC" else 1


def block_layout(depth: int) -> tuple[tuple[str, int], ...]:
    """``(block name, stride)`` of every residual block, in order (``stage{s}_block{b}``)."""
    counts, _ = _STAGES[depth]
    return tuple(
        (f"stage{s + 1}_block{b + 1}", 2 if (s > 0 and b == 0) else 1)
        for s, n in enumerate(counts)
        for b in range(n)
    )


def block_convs(depth: int) -> tuple[str, ...]:
    """The main-path convolutions of one block: conv1..conv3 (bottleneck) or conv1, conv2."""
    return ("conv1", "conv2", "conv3") if _STAGES[depth][1] == "bottleneck" else ("conv1", "conv2")


# ----------------------------------------------------------------------------- folding
def _fold(kernel: jax.Array, bn: Mapping[str, jax.Array], stats: Mapping[str, jax.Array]) -> dict:
    """``{"w": w', "b": b'}`` in float32, HWIO (see the module docstring)."""
    kernel = jnp.asarray(kernel, jnp.float32)
    s = jnp.asarray(bn["scale"], jnp.float32) * lax.rsqrt(
        jnp.asarray(stats["var"], jnp.float32) + BN_EPS
    )
    return {"w": kernel * s, "b": jnp.asarray(bn["bias"], jnp.float32) - stats["mean"] * s}


def fold_batch_norm(variables: Mapping[str, Any], depth: int) -> Folded:
    """Float32, HWIO folded tree of a ``depth`` encoder's ``{'params', 'batch_stats'}``."""
    params, stats = variables["params"], variables["batch_stats"]
    names = [n for n, _ in block_layout(depth)]
    have = sorted(k for k in params if k.startswith("stage"))
    bottleneck = _STAGES[depth][1] == "bottleneck"
    if (
        have != sorted(names)
        or any(k not in params for k in ("stem_conv", "stem_bn", "head"))
        or any(("conv3" in params[n]) != bottleneck for n in names)
    ):
        raise ValueError(
            f"variables are not a ResNet-{depth} encoder ({len(have)} residual blocks, "
            f"{len(names)} expected); fold with the InferSpec depth of the encoder's config"
        )
    blocks = []
    for name in names:
        p, st = params[name], stats[name]
        blk = {
            c: _fold(p[c]["kernel"], p[f"bn{c[-1]}"], st[f"bn{c[-1]}"]) for c in block_convs(depth)
        }
        if "conv_proj" in p:
            blk["proj"] = _fold(p["conv_proj"]["kernel"], p["bn_proj"], st["bn_proj"])
        blocks.append(blk)
    stem = _fold(params["stem_conv"]["kernel"], params["stem_bn"], stats["stem_bn"])
    head = {k: jnp.asarray(params["head"][k], jnp.float32) for k in ("kernel", "bias")}
    return {"stem": stem, "blocks": tuple(blocks), "head": {"w": head["kernel"], "b": head["bias"]}}


def cast_folded(folded32: Folded, spec: InferSpec) -> Folded:
    """The float32 HWIO tree in ``spec``'s layout and dtypes (float32 head kept)."""

    def conv(c: Mapping[str, jax.Array]) -> dict:
        w = c["w"] if spec.layout == "NHWC" else jnp.transpose(c["w"], (3, 2, 0, 1))
        return {"w": w.astype(spec.compute_dtype), "b": c["b"].astype(spec.epilogue_dtype)}

    blocks = tuple({k: conv(c) for k, c in blk.items()} for blk in folded32["blocks"])
    return {"stem": conv(folded32["stem"]), "blocks": blocks, "head": dict(folded32["head"])}


# ----------------------------------------------------------------------------- forward pass
def _quantize(x: jax.Array, scale: jax.Array) -> jax.Array:
    """``sat(x / s)`` as float8_e4m3fn: the divide-clamp-convert idiom of a saturating cast."""
    v = x / scale.astype(x.dtype)
    lo, hi = jnp.full(v.shape, -FP8_MAX, v.dtype), jnp.full(v.shape, FP8_MAX, v.dtype)
    return lax.clamp(lo, v, hi).astype(FP8_DTYPE)


def _conv(
    x: jax.Array, p: Mapping[str, jax.Array], stride: int, padding: Any, spec: InferSpec,
    name: str, taps: dict | None,
) -> jax.Array:  # fmt: skip
    """``conv(x, w') + b'`` in the epilogue dtype; fp8 operands when ``p`` has scales."""
    if taps is not None:
        taps[name] = jnp.max(jnp.abs(x)).astype(jnp.float32)
    w = p["w"]
    if "x_scale" in p:
        dt = spec.compute_dtype
        x = _quantize(x, p["x_scale"]).astype(dt) * p["x_scale"].astype(dt)
        w = w.astype(dt) * p["w_scale"].astype(dt)
    y = lax.conv_general_dilated(
        x,
        w,
        (stride, stride),
        padding,
        dimension_numbers=(spec.layout, KERNEL_LAYOUT[spec.layout], spec.layout),
        preferred_element_type=jnp.float32 if spec.f32_epilogue else None,
    )
    return y + lax.broadcast_in_dim(p["b"], y.shape, (spec.channel_axis,))


def _block(
    x: jax.Array, blk: Mapping[str, Any], stride: int, spec: InferSpec, name: str,
    taps: dict | None,
) -> jax.Array:  # fmt: skip
    """``relu(F(x) + shortcut(x))`` with every conv + bias folded (no BatchNorm left)."""
    dt = spec.compute_dtype
    convs = block_convs(spec.depth)
    shortcut = x
    if "proj" in blk:
        shortcut = _conv(x, blk["proj"], stride, "SAME", spec, f"{name}/proj", taps)
    y = x
    for i, c in enumerate(convs):
        # the stride sits on the 3x3 conv: conv2 of a bottleneck, conv1 of a basic block
        s = stride if (i == len(convs) - 2) else 1
        y = _conv(y, blk[c], s, "SAME", spec, f"{name}/{c}", taps)
        if i < len(convs) - 1:
            y = jax.nn.relu(y).astype(dt)
    return jax.nn.relu(y + shortcut).astype(dt)


def forward(
    folded: Folded, images: jax.Array, spec: InferSpec, taps: dict | None = None
) -> jax.Array:
    """Embeddings ``z`` [B, K]; when ``taps`` is a dict, each conv's ``max|input|`` lands in it
    under ``stem``, ``stage{s}_block{b}/{conv1,...,proj}`` (fp8 calibration)."""
    check_images(images)
    check_folded(folded, spec)
    mean = jnp.asarray(IMAGENET_MEAN, jnp.float32)
    std = jnp.asarray(IMAGENET_STD, jnp.float32)
    x = ((images.astype(jnp.float32) / 255.0 - mean) / std).astype(spec.compute_dtype)
    if spec.layout == "NCHW":
        x = jnp.transpose(x, (0, 3, 1, 2))
    x = _conv(x, folded["stem"], 2, ((3, 3), (3, 3)), spec, "stem", taps)
    x = jax.nn.relu(x).astype(spec.compute_dtype)
    window = (1, 3, 3, 1) if spec.layout == "NHWC" else (1, 1, 3, 3)
    pool_stride = (1, 2, 2, 1) if spec.layout == "NHWC" else (1, 1, 2, 2)
    x = lax.reduce_window(x, -jnp.inf, lax.max, window, pool_stride, "SAME")
    for blk, (name, stride) in zip(folded["blocks"], block_layout(spec.depth)):
        x = _block(x, blk, stride, spec, name, taps)
    spatial = (1, 2) if spec.layout == "NHWC" else (2, 3)
    pooled = jnp.mean(x.astype(jnp.float32), axis=spatial)
    head = folded["head"]
    return jnp.dot(pooled, head["w"]) + head["b"]


def embed_folded(folded: Folded, images: jax.Array, spec: InferSpec) -> jax.Array:
    """uint8 [B, H, W, 3] -> float32 [B, K] embeddings of the folded encoder.

    Pure in ``(folded, images)``: jit it with ``spec`` static (or use
    :func:`ag2jax.vision.infer.embed_fn`) and pass ``folded`` as an argument, never as a closure
    constant.
    """
    return forward(folded, images, spec, None)


def check_folded(folded: Folded, spec: InferSpec) -> None:
    """Raise ``ValueError`` unless ``folded`` was built for ``spec`` (structure, dtype, layout).

    Shapes and dtypes only, so it works on tracers."""
    blocks = folded.get("blocks", ()) if isinstance(folded, Mapping) else ()
    n = len(block_layout(spec.depth))
    if len(blocks) != n or not all(k in folded for k in ("stem", "head")):
        raise ValueError(
            f"folded tree does not match ResNet-{spec.depth} ({n} blocks, got {len(blocks)}); "
            "build it with fold_encoder(variables, spec)"
        )
    stem_w = folded["stem"]["w"]
    want_shape = (7, 7, 3) if spec.layout == "NHWC" else (3, 7, 7)
    got_shape = tuple(stem_w.shape[:3]) if spec.layout == "NHWC" else tuple(stem_w.shape[1:])
    if got_shape != want_shape:
        raise ValueError(
            f"folded stem kernel {tuple(stem_w.shape)} is not in {KERNEL_LAYOUT[spec.layout]} "
            f"layout (spec.layout={spec.layout!r}); fold with the same spec"
        )
    first = [n for n, _ in block_layout(spec.depth)].index(f"stage{min(spec.fp8_stages)}_block1")
    conv1 = blocks[first][block_convs(spec.depth)[0]]
    has_fp8 = "x_scale" in conv1
    want_w = FP8_DTYPE if spec.precision == "fp8" else spec.compute_dtype
    if (
        has_fp8 != (spec.precision == "fp8")
        or conv1["w"].dtype != want_w
        or conv1["b"].dtype != spec.epilogue_dtype
    ):
        raise ValueError(
            f"folded tree has {conv1['w'].dtype} kernels / {conv1['b'].dtype} biases "
            f"({'with' if has_fp8 else 'without'} fp8 scales), spec wants precision="
            f"{spec.precision!r}, f32_epilogue={spec.f32_epilogue}; fold with the same spec"
        )
