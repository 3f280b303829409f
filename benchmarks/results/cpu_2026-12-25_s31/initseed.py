"""Same data (seed 0's demos), other pretraining seeds: init/batch noise vs data noise."""
import pathlib, shutil, sys
from ag2jax.pipeline import pretrain_config
from ag2jax.data.dataset import load_clip_dataset
from ag2jax.vision.pretrain import pretrain

variant, seed, out = sys.argv[1], int(sys.argv[2]), pathlib.Path(sys.argv[3])
src, data = {"ours": ("/tmp/s30/s0/ours", "agent_removed"), "agent_aware": ("/tmp/s30/s0/aa", "frames")}[variant]
cfg = pretrain_config("cpu", variant=variant, seed=seed)
ds = load_clip_dataset(pathlib.Path(src) / data, resolution=cfg.resolution, workers=2)
res = pretrain(cfg, ds, out, progress=False)
shutil.copy(pathlib.Path(src) / "encoder" / "demo_families.json", res.encoder_path)
print("wrote", res.encoder_path)
