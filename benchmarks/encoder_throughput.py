"""Encoder throughput benchmark: inference images/s and pretraining clips/s.

Goal: >= 60k img/s for ResNet-50 inference at 128 px in bfloat16 on one H100. The RL reward
needs one embedding per environment step, so this bounds the vision cost of a PPO iteration.

Measured, per (resolution, dtype): compile time (``lower().compile()``), then ``--warmup``
untimed calls and ``--repeats`` timed calls of the jitted inference ``embed`` on a device-resident
uint8 batch, each ended with ``jax.block_until_ready``; the reported figure is batch / median
time.  Pretraining: the jitted data-parallel ``train_step`` at the default ``PretrainConfig``
(64 clips x 3 frames, 128 px) on a device-resident batch (host data loading excluded), clips/s
from the median of ``--repeats`` timed chunks of ``--pretrain-steps`` updates.

Note: XLA:CPU runs a 3x3 convolution on a 2x2 feature map (ResNet stage 4 at 48-64 px input)
through a very slow path, so CPU numbers at those sizes are not representative.

Usage::

    python benchmarks/encoder_throughput.py                # full sizes (GPU)
    python benchmarks/encoder_throughput.py --quick        # tiny sizes, runs on CPU in seconds

Writes ``encoder_throughput_<device>.{csv,json,md}`` to ``--out`` and prints a markdown table.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.eval import bench
from ag2jax.vision.pretrain_config import PretrainConfig
from ag2jax.vision.pretrain_step import init_state, make_mesh, make_train_step
from ag2jax.vision.resnet import EncoderConfig, embed, init_encoder

GOAL_IMG_PER_S = 60_000
FIELDS = (
    "bench",
    "depth",
    "dtype",
    "resolution",
    "batch",
    "devices",
    "compile_s",
    "median_s",
    "throughput",
    "unit",
    "error",
)


def _parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = bench.parser(__doc__)
    p.add_argument("--depth", type=int, default=50, choices=(18, 34, 50))
    p.add_argument("--embed-dim", type=int, default=1024)
    p.add_argument("--batch", type=int, default=4096, help="inference batch size")
    p.add_argument("--resolutions", default="64,96,128,224")
    p.add_argument("--dtypes", default="bfloat16,float32")
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--pretrain-batch", type=int, default=PretrainConfig.batch_clips)
    p.add_argument("--pretrain-resolution", type=int, default=PretrainConfig.resolution)
    p.add_argument("--pretrain-steps", type=int, default=10, help="updates per timed chunk")
    p.add_argument("--skip-pretrain", action="store_true")
    bench.add_common_args(
        p, quick_help="tiny sizes (ResNet18, 32/96 px, batch 8) for CPU smoke runs"
    )
    args = p.parse_args(argv)
    if args.quick:
        args.depth, args.embed_dim, args.batch, args.resolutions = 18, 64, 8, "32,96"
        (
            args.warmup,
            args.repeats,
            args.pretrain_batch,
            args.pretrain_resolution,
            args.pretrain_steps,
        ) = 1, 3, 4, 32, 2
    return args


def bench_inference(
    variables: dict[str, Any],
    depth: int,
    embed_dim: int,
    dtype: str,
    resolution: int,
    batch: int,
    warmup: int,
    repeats: int,
) -> dict[str, Any]:
    """``variables``: float32 weights of a ``depth`` encoder (shared by every dtype and
    resolution)."""
    cfg = EncoderConfig(depth=depth, embed_dim=embed_dim, dtype=dtype)
    shape = (batch, resolution, resolution, 3)
    images = jax.jit(lambda k: jax.random.randint(k, shape, 0, 256, jnp.int32).astype(jnp.uint8))(
        jax.random.PRNGKey(1)
    )
    t = time.perf_counter()
    compiled = jax.jit(lambda v, x: embed(v, x, cfg)).lower(variables, images).compile()
    compile_s = time.perf_counter() - t
    median = bench.median_time(compiled, variables, images, repeats=repeats, warmup=warmup)
    return {
        "bench": "inference",
        "depth": depth,
        "dtype": dtype,
        "resolution": resolution,
        "batch": batch,
        "devices": 1,
        "compile_s": compile_s,
        "median_s": median,
        "throughput": batch / median,
        "unit": "img/s",
    }


def bench_pretrain(
    depth: int,
    embed_dim: int,
    batch_clips: int,
    resolution: int,
    steps: int,
    warmup: int,
    repeats: int,
) -> dict[str, Any]:
    cfg = PretrainConfig(
        encoder=EncoderConfig(depth=depth, embed_dim=embed_dim),
        batch_clips=batch_clips,
        resolution=resolution,
    )
    mesh = make_mesh()
    state = init_state(cfg, mesh)
    frames = np.random.default_rng(0).integers(
        0, 256, (batch_clips, cfg.frames_per_clip, resolution, resolution, 3), dtype=np.uint8
    )
    batch = {
        "frames": jax.device_put(
            frames, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("data"))
        )
    }
    step = make_train_step(cfg, mesh)
    t = time.perf_counter()
    compiled = step.lower(state, batch).compile()
    compile_s = time.perf_counter() - t
    holder = {"state": state}

    def chunk():
        s, m = holder["state"], None
        for _ in range(steps):
            s, m = compiled(s, batch)
        holder["state"] = s
        return m

    median = bench.median_time(chunk, repeats=repeats, warmup=warmup)
    return {
        "bench": "pretrain",
        "depth": depth,
        "dtype": cfg.encoder.dtype,
        "resolution": resolution,
        "batch": batch_clips,
        "devices": mesh.devices.size,
        "compile_s": compile_s,
        "median_s": median / steps,
        "throughput": steps * batch_clips / median,
        "unit": "clips/s",
    }


def _markdown(rows: list[dict[str, Any]], device: str) -> str:
    lines = [
        f"Device: {device} (x{jax.local_device_count()}), jax {jax.__version__}",
        "",
        "| bench | depth | dtype | px | batch | devices | compile s | ms / call | throughput |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        key = f"| {r['bench']} | {r['depth']} | {r['dtype']} | {r['resolution']} | {r['batch']} | "
        if r.get("error"):
            lines.append(key + f"{r.get('devices', '')} | - | - | error: {r['error'][:60]} |")
        else:
            lines.append(
                key + f"{r['devices']} | {r['compile_s']:.1f} | {1e3 * r['median_s']:.2f} | "
                f"{r['throughput']:,.0f} {r['unit']} |"
            )
    return "\n".join(lines)


def _error_row(bench_name: str, depth: int, dtype: str, res: int, batch: int, e: Exception):
    return {
        "bench": bench_name,
        "depth": depth,
        "dtype": dtype,
        "resolution": res,
        "batch": batch,
        "error": f"{type(e).__name__}: {e}",
    }


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    args = _parse_args(argv)
    device = jax.devices()[0].device_kind
    slug = re.sub(r"[^a-z0-9]+", "-", device.lower()).strip("-") + ("-quick" if args.quick else "")
    stem = pathlib.Path(args.out) / f"encoder_throughput_{slug}"
    rows: list[dict[str, Any]] = []

    def measured(row: dict[str, Any]) -> None:
        """Adds ``row`` and rewrites the files: a call cut short keeps what it measured."""
        rows.append(row)
        print(f"[bench] {row}", file=sys.stderr, flush=True)
        table = _markdown(rows, device)
        meta = {
            "device": device,
            "num_devices": jax.local_device_count(),
            "jax": jax.__version__,
            "args": vars(args),
            "goal_img_per_s_128px_bf16": GOAL_IMG_PER_S,
            "markdown": table,
        }
        bench.write_table(stem, rows, fields=FIELDS, markdown=table, meta=meta)

    variables = init_encoder(
        EncoderConfig(depth=args.depth, embed_dim=args.embed_dim), jax.random.PRNGKey(0), 32
    )
    sizes = (args.batch, args.warmup, args.repeats)
    for res in bench.csv_ints(args.resolutions):
        for dtype in args.dtypes.split(","):
            try:
                row = bench_inference(variables, args.depth, args.embed_dim, dtype, res, *sizes)
            except Exception as e:  # e.g. out of memory at a large size: report and go on
                row = _error_row("inference", args.depth, dtype, res, args.batch, e)
            measured(row)
    if not args.skip_pretrain:
        res, batch = args.pretrain_resolution, args.pretrain_batch
        try:
            row = bench_pretrain(
                args.depth, args.embed_dim, batch, res, args.pretrain_steps, *sizes[1:]
            )
        except Exception as e:
            row = _error_row("pretrain", args.depth, "bfloat16", res, batch, e)
        measured(row)
    print(_markdown(rows, device))
    goal = [
        r
        for r in rows
        if r["bench"] == "inference"
        and r.get("resolution") == 128
        and r.get("dtype") == "bfloat16"
        and not r.get("error")
    ]
    if goal and args.depth == 50:
        ok = goal[0]["throughput"] >= GOAL_IMG_PER_S
        print(
            f"\ngoal >= {GOAL_IMG_PER_S:,} img/s (ResNet50, 128 px, bf16): "
            f"{goal[0]['throughput']:,.0f} img/s -> {'met' if ok else 'NOT met'}"
        )
    print(f"\nwrote {stem}.csv, .json and .md", file=sys.stderr)
    return rows


if __name__ == "__main__":
    main()
