"""Ours' recipe with every pretraining frame randomly shifted (not in the code: it trains without
augmentation). The frames are padded by PAD px by edge replication and cropped back at an offset
drawn per frame. Demos, seed and updates are those of the baseline; only the feeder changes.
Usage: python augshift.py SRC SEED OUT PAD [VARIANT].
SRC is ours' pretrain out dir (its demos/, agent_removed/ dataset and encoder/demo_families.json).
VARIANT agent_aware: the agent-aware TCN's dataset (the avatar kept) is made from SRC/demos in
OUT/data first, and that recipe is pretrained with the same shift."""

import pathlib
import shutil
import sys

import numpy as np

import ag2jax.vision.pretrain as P
from ag2jax.data.dataset import load_clip_dataset
from ag2jax.pipeline import pretrain_config, remove_agent
from ag2jax.vision.pretrain_data import ChunkFeeder

src, seed, out, pad = pathlib.Path(sys.argv[1]), int(sys.argv[2]), pathlib.Path(sys.argv[3]), int(sys.argv[4])
variant = sys.argv[5] if len(sys.argv) > 5 else "ours"


class ShiftFeeder(ChunkFeeder):
    def __call__(self, first: int, n: int) -> np.ndarray:
        x = super().__call__(first, n)  # uint8 [K, B, F, R, R, 3]
        k, b, f, r = x.shape[:4]
        rng = np.random.default_rng([self.cfg.seed, first])
        xp = np.pad(x, ((0, 0),) * 3 + ((pad, pad), (pad, pad), (0, 0)), mode="edge")
        dy, dx = rng.integers(0, 2 * pad + 1, size=(2, k, b, f))
        rows = (dy[..., None] + np.arange(r))[..., :, None]
        cols = (dx[..., None] + np.arange(r))[..., None, :]
        ik, ib, i_f = np.ix_(np.arange(k), np.arange(b), np.arange(f))
        return xp[ik[..., None, None], ib[..., None, None], i_f[..., None, None], rows, cols]


P.ChunkFeeder = ShiftFeeder
cfg = pretrain_config("cpu", variant=variant, seed=seed)
data = src / "agent_removed"
if variant == "agent_aware":
    data = remove_agent("cpu", (src / "demos").resolve(), out / "data", True, print, 2)
ds = load_clip_dataset(data, resolution=cfg.resolution, workers=2)
res = P.pretrain(cfg, ds, out, progress=False)
shutil.copy(src / "encoder" / "demo_families.json", res.encoder_path)
print("wrote", res.encoder_path)
