"""What a new process compiles of a run its predecessors compiled: XLA's persistent cache.

    python benchmarks/cache_reuse.py --task pull_drawer --profile cpu --steps 2048 \
        --thresholds 0.5,0 --out benchmarks/results/cpu_<date>/cache_reuse

Table I trains each task in a process whose programs were compiled ahead by an earlier one
(`ag2jax.run_precompile.precompile_run`, on the compile-ahead thread of the previous run),
or by an earlier process of the same task (a resumed table, another seed). For each
``--thresholds`` value T (``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS``: only programs
compiling longer than T s are written to the cache) this starts an empty cache and runs,
each in a fresh Python process: ``precompile`` (the run's programs compiled ahead with the
run's own encoder, nothing trained), then ``train`` twice (``ag2jax.train`` of the same
config). Each process reports the programs it handed to XLA, how many the persistent cache
served, and their seconds (``ag2jax.eval.compiles``). The encoder is a random-init one of
the profile's architecture (its weights do not change the programs). Writes
``cache_reuse.{md,csv,json}`` to --out after every process (the encoder, caches and runs
live in a temporary directory, removed at the end).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

from ag2jax.eval import bench

FIELDS = ("threshold_s", "process", "wall_s", "programs", "compiled", "cached", "compile_s")
STEPS = ("precompile", "train", "train")


def child(a: argparse.Namespace) -> dict:
    """One process: ``a.child`` ('precompile' or 'train') of the config, its compile counts."""
    from ag2jax import api
    from ag2jax.config import load_config
    from ag2jax.eval import compiles

    compiles.counts()  # counting starts before anything compiles
    over = {"encoder": str(a.encoder), "out_dir": str(a.encoder.parent / "runs"), "retarget": False}
    if a.steps:
        over["num_timesteps"] = a.steps
    cfg = load_config(a.task, a.profile, over)
    t0 = time.time()
    if a.child == "precompile":
        from ag2jax.run_precompile import precompile_run

        precompile_run(cfg, own_encoder=True)
    else:
        api.train(cfg, log=lambda m: None)
    c = compiles.counts()
    return {
        "wall_s": round(time.time() - t0, 1),
        "programs": c.programs,
        "compiled": c.compiled,
        "cached": c.cached,
        "compile_s": round(c.seconds, 1),
    }


def random_encoder(path: pathlib.Path, task: str, profile: str) -> None:
    """A random-init encoder of ``profile``'s default architecture at ``path`` (kept if there)."""
    if path.exists():
        return
    import jax

    from ag2jax.config import demo_profile, load_config
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import init_encoder

    enc = demo_profile(profile).encoder_config()
    size = load_config(task, profile).image_size
    save_encoder(path, init_encoder(enc, jax.random.PRNGKey(0), size), enc)


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    ap.add_argument("--task", default="pull_drawer")
    ap.add_argument("--profile", default="cpu", choices=("cpu", "gpu"))
    ap.add_argument("--steps", type=int, default=None, help="env steps (default: profile's)")
    ap.add_argument("--thresholds", default="0.5,0", help="comma-separated seconds")
    ap.add_argument("--child", choices=("precompile", "train"), help=argparse.SUPPRESS)
    ap.add_argument("--encoder", type=pathlib.Path, help=argparse.SUPPRESS)
    bench.add_common_args(ap, quick_help="2,048 env steps per run")
    a = ap.parse_args(argv)
    a.out = pathlib.Path(a.out).resolve()
    if a.quick:
        a.steps = 2048
    if a.child:
        print("CHILD " + json.dumps(child(a)), flush=True)
        return 0
    try:
        thresholds = [float(x) for x in a.thresholds.split(",") if x]
    except ValueError:
        raise SystemExit(f"--thresholds: comma-separated seconds, got {a.thresholds!r}") from None
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="cache_reuse-"))  # encoder, caches, runs
    try:
        return measure(a, thresholds, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def measure(a: argparse.Namespace, thresholds: list[float], scratch: pathlib.Path) -> int:
    """The processes of each threshold, each on its own empty cache under ``scratch``."""
    encoder = scratch / "encoder"
    random_encoder(encoder, a.task, a.profile)
    rows, md = [], ""
    for t in thresholds:
        cache = scratch / f"jax-cache-{t:g}"
        env = {
            **os.environ,
            "JAX_COMPILATION_CACHE_DIR": str(cache),
            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": str(t),
        }
        for i, step in enumerate(STEPS):
            cmd = [sys.executable, "-u", __file__, "--child", step, "--out", str(a.out)]
            cmd += ["--task", a.task, "--profile", a.profile, "--encoder", str(encoder)]
            cmd += ["--steps", str(a.steps)] if a.steps else []
            res = subprocess.run(cmd, env=env, capture_output=True, text=True)
            line = [x for x in res.stdout.splitlines() if x.startswith("CHILD ")]
            if res.returncode or not line:
                sys.stderr.write(res.stdout[-3000:] + res.stderr[-3000:])
                raise SystemExit(f"cache_reuse: process {i + 1} ({step}) failed")
            rows.append({"threshold_s": t, "process": f"{i + 1} {step}", **json.loads(line[0][6:])})
            note = f"{a.task}, {a.profile} profile, {bench.device_card()}; a process a row."
            md = bench.write_rows(a.out / "cache_reuse", rows, FIELDS, note=note)
            print(f"threshold {t:g} s, process {i + 1} ({step}): {rows[-1]}", flush=True)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
