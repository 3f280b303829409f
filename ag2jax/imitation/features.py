"""The frozen encoders compared in Table III and the features they give the policy and AWR.

Every encoder is used twice, frozen, with the same code:

* policy features: z_t = f(o_t) of the robot-camera frame o_t with the robot drawn;
* AWR's goal similarity (`ag2jax.imitation.awr`): z_t = f(o'_t) of the frame the encoder was
  pretrained to see (``view``): the robot left out for encoders pretrained on agent-removed
  frames (ours, VIP), drawn for the agent-aware one and the random-init ResNet; the goal
  image z_g = f(o_g) always without the robot (the object at its goal, as every goal image).

Roles (:data:`ROLES`): 'ours' (agent removed, TCN), 'agent_aware' (agent kept, TCN: our R3M
analog), 'vip' (agent removed, VIP loss), 'random' (random-init ResNet50: our ImageNet
analog), used with its initial BatchNorm statistics. Random-init ResNets map our frames to
near-identical embeddings (measured on the 32 px --quick frames: a standard deviation over
frames of ~1e-7 against a norm of ~7, with batch statistics too), so that row's policy leans on
proprioception and its weights come out near uniform (the advantage floor of
`ag2jax.imitation.awr`).
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.vision.resnet import EncoderConfig, Variables, embed, init_encoder


@dataclasses.dataclass(frozen=True)
class Role:
    label: str  # the table row
    view: str  # 'removed' | 'visible': the frames of its goal similarity
    paper: str | None  # the paper's row it stands for (`ag2jax.eval.paper.TABLE3`)


ROLES = {
    "ours": Role("Ours (agent removed, TCN)", "removed", "Ours"),
    "agent_aware": Role("Agent-aware TCN (R3M analog)", "visible", "R3M"),
    "vip": Role("VIP loss (agent removed)", "removed", "VIP"),
    "random": Role("Random-init ResNet (ImageNet analog)", "visible", None),
}
BC = "bc"  # behaviour cloning: ours' policy features, uniform weights
BC_LABEL = "BC (uniform weights, Ours features)"


@dataclasses.dataclass
class FrozenEncoder:
    """``variables`` + ``cfg`` of one role; :meth:`__call__` embeds uint8 [..., H, W, 3]."""

    name: str
    variables: Variables
    cfg: EncoderConfig

    def __call__(self, images: np.ndarray, chunk: int = 256) -> np.ndarray:
        x = np.asarray(images)
        flat = x.reshape(-1, *x.shape[-3:])
        out = [
            np.asarray(_embed_fn(self.cfg)(self.variables, jnp.asarray(flat[i : i + chunk])))
            for i in range(0, len(flat), chunk)
        ]
        return np.concatenate(out).reshape(*x.shape[:-3], -1)

    @property
    def role(self) -> Role:
        return ROLES[self.name]


@functools.cache
def _embed_fn(cfg: EncoderConfig) -> Callable:
    return jax.jit(lambda v, im: embed(v, im, cfg))


def random_encoder(
    depth: int, embed_dim: int, image_size: int, seed: int = 0, width: int = 64
) -> FrozenEncoder:
    """The random-init role (float32, initial BN statistics; ``width``: the ResNet's)."""
    cfg = EncoderConfig(depth=depth, embed_dim=embed_dim, dtype="float32", width=width)
    return FrozenEncoder("random", init_encoder(cfg, jax.random.PRNGKey(seed), image_size), cfg)


def load_roles(paths: dict[str, str | pathlib.Path]) -> dict[str, FrozenEncoder]:
    """name -> encoder for the pretrained roles in ``paths`` (a ValueError naming the valid
    roles for another name; `load_encoder`'s error for a missing or broken artifact)."""
    from ag2jax.vision.encoder_artifact import load_encoder

    out = {}
    for name, path in paths.items():
        if name not in ROLES or name == "random":
            valid = [r for r in ROLES if r != "random"]
            raise ValueError(f"unknown encoder role {name!r}; valid: {', '.join(valid)}")
        out[name] = FrozenEncoder(name, *load_encoder(pathlib.Path(path).expanduser()))
    return out


QUICK_WIDTH = 16  # the --quick encoders' ResNet width (the cpu pretrain profile's)


def quick_encoders(out: str | pathlib.Path, image_size: int = 32) -> dict[str, pathlib.Path]:
    """Random-init ResNet18 artifacts (embedding 128, width :data:`QUICK_WIDTH`) for the three
    pretrained roles under ``out/quick_encoders/`` (init keys 1, 2, 3: three different
    encoders), for --quick runs without pretraining; reused when already there."""
    from ag2jax.pipeline import has_encoder
    from ag2jax.vision.encoder_artifact import save_encoder

    paths = {}
    for i, name in enumerate(("ours", "agent_aware", "vip"), start=1):
        path = pathlib.Path(out) / "quick_encoders" / name
        if not has_encoder(path):
            cfg = EncoderConfig(depth=18, embed_dim=128, dtype="float32", width=QUICK_WIDTH)
            save_encoder(path, init_encoder(cfg, jax.random.PRNGKey(i), image_size), cfg)
        paths[name] = path
    return paths
