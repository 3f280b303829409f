"""Pretraining configuration, the random streams derived from its seed, and resume checks.

Every random choice of a run comes from ``root_key(cfg.seed, stream)``: stream
:data:`INIT_STREAM` initialises the encoder, :data:`DATA_STREAM` (folded with the step) picks
each batch's clips and frames on the host, :data:`NEGATIVE_STREAM` seeds the in-step negative
sampling carried in the training state.  Hence a run is a pure function of its config.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Mapping
from typing import Any

import jax
import numpy as np

from ag2jax.checks import is_positive_int
from ag2jax.vision.resnet import EncoderConfig

VALID_LOSSES = ("tcn", "vip")
# Fields that may change between a run and its resumption (they do not alter the trajectory;
# ``updates_per_call`` only groups the same updates into device calls).
RESUMABLE_FIELDS = ("num_steps", "log_every", "ckpt_every", "updates_per_call")
INIT_STREAM, DATA_STREAM, NEGATIVE_STREAM = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class PretrainConfig:
    """Pretraining hyper-parameters; ``lambda_*`` weight the loss terms (see
    :mod:`ag2jax.vision.losses`)."""

    encoder: EncoderConfig = EncoderConfig()
    batch_clips: int = 64
    lr: float = 1e-4
    resolution: int = 128
    num_steps: int = 20_000
    log_every: int = 100
    ckpt_every: int = 1_000
    updates_per_call: int = 10  # updates per device call (`pretrain_step.make_train_chunk`)
    loss: str = "tcn"
    lambda_tcn: float = 1.0
    lambda_vip: float = 1.0
    lambda_l1: float = 1e-5
    lambda_l2: float = 1e-5
    num_negatives: int = 3
    gamma: float = 0.98
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.encoder, Mapping):
            object.__setattr__(self, "encoder", EncoderConfig.from_dict(self.encoder))
        if self.loss not in VALID_LOSSES:
            raise ValueError(
                f"PretrainConfig.loss={self.loss!r}; valid choices: {', '.join(VALID_LOSSES)}"
            )
        for name in (
            "batch_clips",
            "resolution",
            "num_steps",
            "log_every",
            "ckpt_every",
            "updates_per_call",
            "num_negatives",
        ):
            v = getattr(self, name)
            if not is_positive_int(v, (int, np.integer)):
                raise ValueError(f"PretrainConfig.{name}={v!r} must be a positive integer")
        if self.batch_clips < self.num_negatives + 1:
            raise ValueError(
                f"PretrainConfig.batch_clips={self.batch_clips} must be >= num_negatives + 1 = "
                f"{self.num_negatives + 1} "
                "(negatives come from other clips of the batch)"
            )
        if not self.lr > 0:
            raise ValueError(f"PretrainConfig.lr={self.lr!r} must be > 0")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"PretrainConfig.gamma={self.gamma!r} must lie in (0, 1)")

    @property
    def frames_per_clip(self) -> int:
        """Frames sampled per clip: ``i<j<k`` for TCN, ``(s, t, t+1, g)`` for VIP."""
        return 3 if self.loss == "tcn" else 4

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (the encoder config nested as a dict)."""
        d = dataclasses.asdict(self)
        d["encoder"] = self.encoder.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PretrainConfig:
        """Inverse of :meth:`to_dict`; unknown fields are an error."""
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown PretrainConfig fields {sorted(unknown)}")
        return cls(**d)


def root_key(seed: int, stream: int) -> jax.Array:
    """The PRNG key of random ``stream`` (see the module docstring) of a run seeded ``seed``."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), stream)


def check_resumable(saved: Mapping[str, Any], cfg: PretrainConfig, path: pathlib.Path) -> None:
    """Raise unless ``cfg`` equals the ``saved`` config of ``path`` up to
    :data:`RESUMABLE_FIELDS` (a resumed run must follow the same trajectory)."""
    now = cfg.to_dict()
    diff = sorted(
        k for k in set(saved) | set(now) if k not in RESUMABLE_FIELDS and saved.get(k) != now.get(k)
    )
    if diff:
        details = ", ".join(f"{k}: {saved.get(k)!r} -> {now.get(k)!r}" for k in diff)
        raise ValueError(
            f"{path} was written by a run with a different config ({details}); use a fresh out_dir"
        )
