"""ResNet image encoder (Flax linen) mapping uint8 RGB frames to K-dim embeddings.

Computation, for images ``x`` of shape ``[B, H, W, 3]`` with values in ``[0, 255]``::

    x_n = (x / 255 - mean) / std              # ImageNet mean/std, per channel, in float32
    h   = ResNet-{18,34,50}(x_n)              # conv7x7/2 -> maxpool3x3/2 -> 4 stages, in ``dtype``
    g   = mean_{h,w} h                        # global average pool, float32, [B, C]
    z   = W g + b                             # linear head, float32, [B, embed_dim]

ResNet-18/34 use basic blocks (two 3x3 convs), ResNet-50 bottleneck blocks (1x1, 3x3, 1x1
with 4x expansion); stage widths w, 2w, 4w, 8w (w = ``width``, 64 in the standard ResNets;
the CPU profile's small encoder uses 16) and stride 2 at the first block of stages 2-4.
BatchNorm uses batch statistics in training mode (``train=True``, updating running averages
with momentum 0.9) and the running statistics at inference (``train=False``).  Convolutions and
BatchNorm compute in ``dtype`` (bfloat16 by default) while all parameters are stored in
float32; the pooled features and the head are float32, so ``z`` is float32.  Trained weights
are saved and loaded by :mod:`ag2jax.vision.encoder_artifact`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
VALID_DEPTHS = (18, 34, 50)
VALID_DTYPES = ("bfloat16", "float32", "float16")
# depth -> (blocks per stage, block kind)
_STAGES: dict[int, tuple[tuple[int, ...], str]] = {
    18: ((2, 2, 2, 2), "basic"),
    34: ((3, 4, 6, 3), "basic"),
    50: ((3, 4, 6, 3), "bottleneck"),
}

Variables = dict[str, Any]


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
    """Encoder architecture: ResNet ``depth`` (18/34/50), embedding size, compute dtype name,
    ``width`` (channels of the stem and the first stage; 64 is the standard ResNet)."""

    depth: int = 50
    embed_dim: int = 1024
    dtype: str = "bfloat16"
    width: int = 64

    def __post_init__(self) -> None:
        if isinstance(self.depth, bool) or self.depth not in VALID_DEPTHS:
            raise ValueError(
                f"EncoderConfig.depth={self.depth!r} is not supported; valid choices: 18, 34, 50"
            )
        if (
            isinstance(self.embed_dim, bool)
            or not isinstance(self.embed_dim, (int, np.integer))
            or self.embed_dim < 1
        ):
            raise ValueError(
                f"EncoderConfig.embed_dim={self.embed_dim!r} must be a positive integer"
            )
        if self.dtype not in VALID_DTYPES:
            raise ValueError(
                f"EncoderConfig.dtype={self.dtype!r} is not supported; "
                f"valid choices: {', '.join(VALID_DTYPES)}"
            )
        if (
            isinstance(self.width, bool)
            or not isinstance(self.width, (int, np.integer))
            or not 4 <= self.width <= 256
        ):
            raise ValueError(f"EncoderConfig.width={self.width!r} must be an integer in [4, 256]")

    @property
    def compute_dtype(self) -> jnp.dtype:
        return jnp.dtype(self.dtype)

    def to_dict(self) -> dict[str, Any]:
        d = {"depth": int(self.depth), "embed_dim": int(self.embed_dim), "dtype": self.dtype}
        if self.width != 64:  # the standard width stays implicit: records made before the
            d["width"] = int(self.width)  # field existed keep their meaning (and hashes)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EncoderConfig:
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(
                f"unknown EncoderConfig fields {sorted(unknown)}; "
                "valid: depth, embed_dim, dtype, width"
            )
        return cls(**d)


def check_images(images: Any) -> None:
    """Raise ``ValueError`` unless ``images`` is an integer (uint8-like) array [B, H, W, 3].

    Only shape and dtype are checked, so this also works on tracers inside ``jax.jit``; the values
    are assumed to lie in [0, 255].  Float inputs are rejected because images already scaled to
    [0, 1] would silently be normalised wrongly.
    """
    shape = getattr(images, "shape", None)
    dtype = getattr(images, "dtype", None)
    if shape is None or dtype is None:
        raise ValueError(
            f"images must be an array of shape [B, H, W, 3], got {type(images).__name__}"
        )
    if len(shape) != 4 or shape[-1] != 3:
        raise ValueError(
            "images must have shape [B, H, W, 3] (rank 4, 3 RGB channels), "
            f"got shape {tuple(shape)}"
        )
    if not jnp.issubdtype(dtype, jnp.integer):
        raise ValueError(
            f"images must be uint8-like integers in [0, 255], got dtype {dtype}; "
            "convert float images with (x * 255).round().astype(np.uint8)"
        )


class ImageNetNormalize(nn.Module):
    """``(x / 255 - mean) / std`` per RGB channel in float32 (ImageNet statistics)."""

    @nn.compact
    def __call__(self, images: jax.Array) -> jax.Array:
        mean = jnp.asarray(IMAGENET_MEAN, jnp.float32)
        std = jnp.asarray(IMAGENET_STD, jnp.float32)
        return (images.astype(jnp.float32) / 255.0 - mean) / std


def _conv(dtype: Any, features: int, k: int, strides: int, name: str) -> nn.Conv:
    """``k x k`` convolution, SAME padding, no bias, computing in ``dtype``."""
    return nn.Conv(
        features,
        (k, k),
        (strides, strides),
        padding="SAME",
        use_bias=False,
        dtype=dtype,
        param_dtype=jnp.float32,
        name=name,
    )


def _norm(train: bool, dtype: Any, name: str, zero: bool = False) -> nn.BatchNorm:
    """BatchNorm (momentum 0.9, eps 1e-5): batch statistics when ``train``, else the running
    ones.  ``zero`` starts the scale at 0, so a residual branch begins as the identity."""
    return nn.BatchNorm(
        use_running_average=not train,
        momentum=0.9,
        epsilon=1e-5,
        dtype=dtype,
        param_dtype=jnp.float32,
        scale_init=nn.initializers.zeros if zero else nn.initializers.ones,
        name=name,
    )


def _shortcut(x: jax.Array, out: int, strides: int, dtype: Any, train: bool) -> jax.Array:
    """Identity, or a 1x1 projection with BN where the block changes width or resolution."""
    if x.shape[-1] == out and strides == 1:
        return x
    return _norm(train, dtype, "bn_proj")(_conv(dtype, out, 1, strides, "conv_proj")(x))


class _Block(nn.Module):
    """Fields shared by the residual blocks: width, stride of the first conv, compute dtype,
    BatchNorm mode."""

    features: int
    strides: int
    dtype: Any
    train: bool


class BasicBlock(_Block):
    """Two 3x3 convs with BN; identity (or 1x1 projection) shortcut; ``relu(F(x) + s(x))``."""

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        conv = functools.partial(_conv, self.dtype)
        norm = functools.partial(_norm, self.train, self.dtype)
        y = nn.relu(norm("bn1")(conv(self.features, 3, self.strides, "conv1")(x)))
        y = norm("bn2", zero=True)(conv(self.features, 3, 1, "conv2")(y))
        return nn.relu(y + _shortcut(x, self.features, self.strides, self.dtype, self.train))


class BottleneckBlock(_Block):
    """1x1 (f) -> 3x3 (f, stride) -> 1x1 (4f) convs with BN; projection shortcut when shapes
    differ."""

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        conv = functools.partial(_conv, self.dtype)
        norm = functools.partial(_norm, self.train, self.dtype)
        out = 4 * self.features
        y = nn.relu(norm("bn1")(conv(self.features, 1, 1, "conv1")(x)))
        y = nn.relu(norm("bn2")(conv(self.features, 3, self.strides, "conv2")(y)))
        y = norm("bn3", zero=True)(conv(out, 1, 1, "conv3")(y))
        return nn.relu(y + _shortcut(x, out, self.strides, self.dtype, self.train))


class ResNetEncoder(nn.Module):
    """uint8 [B, H, W, 3] -> float32 [B, embed_dim]; see the module docstring for the math."""

    depth: int = 50
    embed_dim: int = 1024
    dtype: Any = jnp.bfloat16
    width: int = 64

    @nn.compact
    def __call__(self, images: jax.Array, train: bool = False) -> jax.Array:
        check_images(images)
        blocks, kind = _STAGES[self.depth]
        block_cls = BasicBlock if kind == "basic" else BottleneckBlock
        x = ImageNetNormalize(name="normalize")(images).astype(self.dtype)
        x = nn.Conv(
            self.width,
            (7, 7),
            (2, 2),
            padding=((3, 3), (3, 3)),
            use_bias=False,
            dtype=self.dtype,
            param_dtype=jnp.float32,
            name="stem_conv",
        )(x)
        x = _norm(train, self.dtype, "stem_bn")(x)
        x = nn.relu(x)
        x = nn.max_pool(x, (3, 3), (2, 2), padding="SAME")
        for stage, n in enumerate(blocks):
            for b in range(n):
                strides = 2 if (stage > 0 and b == 0) else 1
                x = block_cls(
                    self.width * 2**stage,
                    strides,
                    self.dtype,
                    train,
                    name=f"stage{stage + 1}_block{b + 1}",
                )(x)
        pooled = jnp.mean(x.astype(jnp.float32), axis=(1, 2))
        z = nn.Dense(self.embed_dim, dtype=jnp.float32, param_dtype=jnp.float32, name="head")(
            pooled
        )
        return z.astype(jnp.float32)


def build_encoder(cfg: EncoderConfig) -> ResNetEncoder:
    """The (stateless) Flax module described by ``cfg``."""
    return ResNetEncoder(
        depth=cfg.depth, embed_dim=cfg.embed_dim, dtype=cfg.compute_dtype, width=cfg.width
    )


def _image_hw(image_size: int | Sequence[int]) -> tuple[int, int]:
    hw = (
        (image_size, image_size) if isinstance(image_size, (int, np.integer)) else tuple(image_size)
    )
    if len(hw) != 2 or any(int(s) < 1 for s in hw):
        raise ValueError(
            f"image_size must be an int or (H, W) of positive ints, got {image_size!r}"
        )
    return int(hw[0]), int(hw[1])


def init_encoder(cfg: EncoderConfig, rng: jax.Array, image_size: int | Sequence[int]) -> Variables:
    """Randomly initialised variables ``{'params': ..., 'batch_stats': ...}`` (float32 leaves).

    ``image_size`` (int or (H, W)) only fixes the trace shape; the weights themselves are
    resolution independent thanks to the global average pool.
    """
    return _init_fn(cfg, _image_hw(image_size))(rng)


@functools.lru_cache(maxsize=16)
def _init_fn(cfg: EncoderConfig, hw: tuple[int, int]):
    """Jitted initialiser per (cfg, image size), cached so repeated calls do not recompile."""

    def init(rng: jax.Array) -> Variables:
        variables = build_encoder(cfg).init(rng, jnp.zeros((1, *hw, 3), jnp.uint8), train=False)
        return {"params": variables["params"], "batch_stats": variables["batch_stats"]}

    return jax.jit(init)


def embed(variables: Mapping[str, Any], images: jax.Array, cfg: EncoderConfig) -> jax.Array:
    """Inference embeddings ``z = f(images)`` (float32 [B, embed_dim]) with BN running statistics.

    Pure function of its arguments (weights are passed in, nothing is global or mutated), so it
    can be used inside ``jax.jit``, ``jax.vmap`` and ``lax.scan`` bodies.
    """
    check_images(images)
    return build_encoder(cfg).apply(
        {"params": variables["params"], "batch_stats": variables["batch_stats"]},
        images,
        train=False,
    )


def embed_train(
    variables: Mapping[str, Any], images: jax.Array, cfg: EncoderConfig
) -> tuple[jax.Array, Any]:
    """Training-mode forward pass: BN uses batch statistics; returns ``(z, new_batch_stats)``."""
    check_images(images)
    z, updates = build_encoder(cfg).apply(
        {"params": variables["params"], "batch_stats": variables["batch_stats"]},
        images,
        train=True,
        mutable=["batch_stats"],
    )
    return z, updates["batch_stats"]
