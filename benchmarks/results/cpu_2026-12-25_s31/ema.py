"""Ours' recipe on seed s's own demos (the thirtieth session's /tmp/s30/s<s>), with a weight EMA."""
import dataclasses, pathlib, shutil, sys
from ag2jax.pipeline import pretrain_config
from ag2jax.data.dataset import load_clip_dataset
from ag2jax.vision.pretrain import pretrain

seed, decay, out = int(sys.argv[1]), float(sys.argv[2]), pathlib.Path(sys.argv[3])
variant = sys.argv[4] if len(sys.argv) > 4 else "ours"
src, data = {"ours": (f"/tmp/s30/s{seed}/ours", "agent_removed"), "agent_aware": (f"/tmp/s30/s{seed}/aa", "frames")}[variant]
cfg = dataclasses.replace(pretrain_config("cpu", variant=variant, seed=seed), ema_decay=decay)
ds = load_clip_dataset(pathlib.Path(src) / data, resolution=cfg.resolution, workers=2)
res = pretrain(cfg, ds, out, progress=False)
shutil.copy(pathlib.Path(src) / "encoder" / "demo_families.json", res.encoder_path)
print("wrote", res.encoder_path)
