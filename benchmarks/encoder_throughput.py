"""Encoder throughput benchmark: inference images/s (reference and folded) and pretraining clips/s.

Goal (issue 17): >= 145k img/s for ResNet-50 -> 1024 inference at 128 px on one H100 (2x the
72k img/s of the reference bf16 Flax encoder). The RL reward embeds one frame per environment
step, so this bounds the vision cost of a PPO iteration.

Inference paths (``--paths``):

* ``reference``: ``ag2jax.vision.resnet.embed`` (Flax, BatchNorm applied after each conv).
* ``folded``: ``ag2jax.vision.infer`` (BatchNorm folded into conv weights + bias, plain
  ``lax.conv_general_dilated``, weights passed as inputs), per ``--layouts`` and ``--epilogues``.
* ``fp8``: the folded encoder with float8_e4m3fn convolutions in the stages ``--fp8-stages``
  (per-tensor scales calibrated on 16 images). cuDNN runs FP8 convs on Hopper; elsewhere, and
  wherever the ``fp8 convs`` column reads 0, FP8 is only emulated (bf16 convs + casts).

Measured per row: compile time (``lower().compile()``), then ``--warmup`` untimed and ``--repeats``
timed calls on a device-resident uint8 batch, each ended with ``jax.block_until_ready``;
img/s = batch / median time. TFLOP/s = analytic FLOPs per image (``infer.encoder_flops``: 2 per
multiply-add of every conv and the head) x img/s; ``% peak`` divides by the card's dense peak
(:data:`PEAK_TFLOPS`, by device kind; fp8 rows use the fp8 peak, float32 the TF32 one; an
unknown card prints n/a). ``xla GFLOP`` is XLA's own cost analysis per image, where it reports
one. ``cudnn fused/graph/plain`` counts the conv custom calls of the optimised program (bias +
ReLU (+ residual) fused, FP8 graph, unfused). Accuracy on 16 check images (a goal, 7 frames
blending it into another image, 8 others), against the float32 reference at highest precision:
``rel err`` = max_i ||z_i - r_i|| / ||r_i||, ``S err`` = max_t |S_t - S^r_t| / max_t |S^r_t| with
S_t = -||z_t - z_goal|| over the 7 frames, and ``ranks`` whether the frames' S order is kept.
Weights: ``--encoder DIR`` (a trained artifact) or a random-init ResNet whose BatchNorms are
randomised (``ag2jax.vision.infer_check.randomize_batch_norm``: else folding is near trivial).
Pretraining: the jitted data-parallel ``train_step`` at the default ``PretrainConfig`` on a
device-resident batch, clips/s from the median of ``--repeats`` chunks of ``--pretrain-steps``.

Note: XLA:CPU runs a 3x3 convolution on a 2x2 feature map (ResNet stage 4 at 48-64 px input)
through a very slow path, so CPU numbers at those sizes are not representative.

Usage::

    python benchmarks/encoder_throughput.py                # full sizes (GPU)
    python benchmarks/encoder_throughput.py --resolutions 128 --dtypes bfloat16 \\
        --batches 1024,2048,4096,8192 --layouts NHWC,NCHW --skip-pretrain   # the issue-17 sweep
    python benchmarks/encoder_throughput.py --quick        # tiny sizes, runs on CPU

Writes ``encoder_throughput_<device>.{csv,json,md}`` to ``--out`` and prints a markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import re
import sys
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.eval import bench
from ag2jax.vision.encoder_artifact import load_encoder
from ag2jax.vision.infer import InferSpec, embed_fn, encoder_flops, fold_encoder
from ag2jax.vision.infer_check import randomize_batch_norm, relative_error, similarity_ranks
from ag2jax.vision.pretrain_config import PretrainConfig
from ag2jax.vision.pretrain_step import init_state, make_mesh, make_train_step
from ag2jax.vision.resnet import EncoderConfig, embed, init_encoder

GOAL_IMG_PER_S = 145_000  # issue 17: 2x the 72k img/s of the reference at 128 px on an H100
# Dense peak TFLOP/s by jax device_kind: bf16 / fp8 tensor cores; float32 = TF32 tensor cores
# (XLA's default precision for float32 convs on these cards).
PEAK_TFLOPS: dict[str, dict[str, float]] = {
    "NVIDIA H100 80GB HBM3": {"bfloat16": 989.4, "fp8": 1978.9, "float32": 494.7},
    "NVIDIA H200": {"bfloat16": 989.4, "fp8": 1978.9, "float32": 494.7},
    "NVIDIA H100 PCIe": {"bfloat16": 756.0, "fp8": 1513.0, "float32": 378.0},
}
PATHS = ("reference", "folded", "fp8")
FIELDS = (
    "bench",
    "path",
    "depth",
    "dtype",
    "layout",
    "epilogue",
    "fp8_stages",
    "resolution",
    "batch",
    "devices",
    "compile_s",
    "median_s",
    "throughput",
    "unit",
    "speedup",
    "flops_per_img",
    "tflops",
    "peak_pct",
    "xla_gflop",
    "cudnn_convs",
    "rel_err",
    "s_err",
    "ranks_kept",
    "error",
)
N_FRAMES = 7  # check set: goal, N_FRAMES blends of it into another image, 8 other images
_CUDNN_CONV = re.compile(
    r'custom_call_target="__cudnn\$(convBiasActivationForward|convForwardGraph|convForward)"'
)


def _parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = bench.parser(__doc__)
    p.add_argument("--depth", type=int, default=50, choices=(18, 34, 50))
    p.add_argument("--embed-dim", type=int, default=1024)
    p.add_argument("--encoder", default=None, metavar="DIR", help="time this trained encoder")
    p.add_argument("--batch", type=int, default=4096, help="inference batch size")
    p.add_argument(
        "--batches", default=None, help="batch-size sweep, e.g. 1024,4096 (over --batch)"
    )
    p.add_argument("--resolutions", default="64,96,128,224")
    p.add_argument("--dtypes", default="bfloat16,float32", help="of the reference and folded paths")
    p.add_argument("--paths", default=",".join(PATHS), help=f"subset of {','.join(PATHS)}")
    p.add_argument("--layouts", default="NHWC", help="folded/fp8 layouts: NHWC, NCHW")
    p.add_argument(
        "--epilogues", default="compute", help="folded/fp8 conv output dtype: compute, float32"
    )
    p.add_argument("--fp8-stages", default="1234", help="comma list, e.g. 1234,34,4")
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--pretrain-batch", type=int, default=PretrainConfig.batch_clips)
    p.add_argument("--pretrain-resolution", type=int, default=PretrainConfig.resolution)
    p.add_argument("--pretrain-steps", type=int, default=10, help="updates per timed chunk")
    p.add_argument("--skip-pretrain", action="store_true")
    bench.add_common_args(
        p,
        quick_help="tiny sizes (ResNet18, 32/96 px, batch 8) for CPU smoke runs; an explicit "
        "--resolutions or --batches is kept",
    )
    args = p.parse_args(argv)
    if args.quick:  # tiny sizes; an explicit --resolutions / --batches is kept
        args.depth, args.embed_dim, args.batch = 18, 64, 8
        if args.resolutions == p.get_default("resolutions"):
            args.resolutions = "32,96"
        (
            args.warmup,
            args.repeats,
            args.pretrain_batch,
            args.pretrain_resolution,
            args.pretrain_steps,
        ) = 1, 3, 4, 32, 2
    _check_choices(p, args)
    return args


def _check_choices(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    def subset(name: str, text: str, valid: tuple[str, ...]) -> list[str]:
        items = [x for x in text.split(",") if x]
        bad = [x for x in items if x not in valid]
        if bad or not items:
            p.error(f"--{name} {text!r}: valid choices are {', '.join(valid)}")
        return items

    args.paths = subset("paths", args.paths, PATHS)
    args.dtypes = subset("dtypes", args.dtypes, ("bfloat16", "float32"))
    args.layouts = subset("layouts", args.layouts, ("NHWC", "NCHW"))
    args.epilogues = subset("epilogues", args.epilogues, ("compute", "float32"))
    stages = [x for x in args.fp8_stages.split(",") if x]
    if not stages or any(not s or set(s) - set("1234") for s in stages):
        p.error(f"--fp8-stages {args.fp8_stages!r}: comma list of digit strings from 1234")
    args.fp8_stages = [tuple(sorted({int(c) for c in s})) for s in stages]
    args.batches = bench.csv_ints(args.batches) if args.batches else [args.batch]


def _fmt(x: Any, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def _markdown(rows: list[dict[str, Any]], device: str) -> str:
    lines = [
        f"Device: {device} (x{jax.local_device_count()}), jax {jax.__version__}",
        "",
        "| bench | path | depth | dtype | layout | epi | px | batch | compile s | ms / call | "
        "throughput | x ref | TFLOP/s | % peak | xla GFLOP | cudnn fused/graph/plain | "
        "rel err | S err | ranks |",
        "|" + "---|" * 19,
    ]
    for r in rows:
        dtype = r["dtype"] + (f"[{r['fp8_stages']}]" if r.get("fp8_stages") else "")
        key = (
            f"| {r['bench']} | {r.get('path', '')} | {r['depth']} | {dtype} | "
            f"{r.get('layout', '')} | {r.get('epilogue', '')} | {r['resolution']} | {r['batch']} | "
        )
        if r.get("error"):
            lines.append(key + f"- | - | error: {r['error'][:80]} |" + " |" * 8)
            continue
        convs = r.get("cudnn_convs") or "-"
        lines.append(
            key + f"{r['compile_s']:.1f} | {1e3 * r['median_s']:.2f} | "
            f"{r['throughput']:,.0f} {r['unit']} | {_fmt(r.get('speedup'), '.2f')} | "
            f"{_fmt(r.get('tflops'), '.4g')} | {_fmt(r.get('peak_pct'), '.1f')} | "
            f"{_fmt(r.get('xla_gflop'), '.3f')} | {convs} | {_fmt(r.get('rel_err'), '.2e')} | "
            f"{_fmt(r.get('s_err'), '.2e')} | {r.get('ranks_kept', '')} |"
        )
    return "\n".join(lines)


def _encoder(args: argparse.Namespace) -> tuple[dict[str, Any], Any, str]:
    """(variables, EncoderConfig, description) of ``--encoder`` or a randomised random init."""
    if args.encoder:
        variables, cfg = load_encoder(args.encoder)
        return variables, cfg, f"encoder {args.encoder}"
    cfg = EncoderConfig(depth=args.depth, embed_dim=args.embed_dim)
    variables = init_encoder(cfg, jax.random.PRNGKey(0), 32)
    variables = randomize_batch_norm(variables, cfg, check_images(32, 32, seed=7), seed=0)
    return variables, cfg, "random init, BatchNorm randomised"


def check_images(n: int, size: int, seed: int) -> np.ndarray:
    """``n`` smooth random uint8 images (8x8 noise, bilinearly upsampled to ``size``)."""
    lo = np.random.default_rng(seed).integers(0, 256, (n, 8, 8, 3)).astype(np.float32)
    up = jax.image.resize(lo, (n, size, size, 3), "linear")
    return np.asarray(up).round().clip(0, 255).astype(np.uint8)


def check_set(size: int) -> np.ndarray:
    """[16, size, size, 3]: a goal, ``N_FRAMES`` frames blending it into another image (blend
    weights rising to 1), then 8 other images."""
    goal, other = check_images(2, size, seed=3)
    a = np.linspace(0.1, 1.0, N_FRAMES)[:, None, None, None]
    frames = ((1 - a) * goal.astype(np.float32) + a * other).round().astype(np.uint8)
    return np.concatenate([goal[None], frames, check_images(8, size, seed=4)])


def _accuracy(z: np.ndarray, ref: np.ndarray) -> dict[str, Any]:
    """rel err over the rows present, S err and rank agreement over the blend frames."""
    n = min(len(z), len(ref))
    out: dict[str, Any] = {"rel_err": relative_error(z[:n], ref[:n])}
    if n > N_FRAMES:
        s = -np.linalg.norm(z[1 : N_FRAMES + 1] - z[0], axis=1)
        s_ref = -np.linalg.norm(ref[1 : N_FRAMES + 1] - ref[0], axis=1)
        out["s_err"] = float(np.max(np.abs(s - s_ref)) / np.max(np.abs(s_ref)))
        ranks = similarity_ranks(z[1 : N_FRAMES + 1], z[0])
        out["ranks_kept"] = bool(np.all(ranks == similarity_ranks(ref[1 : N_FRAMES + 1], ref[0])))
    return out


def _xla_gflop(compiled: Any, batch: int) -> float | None:
    """XLA's cost-analysis FLOPs per image (GFLOP), None where the backend gives none."""
    try:
        cost = compiled.cost_analysis()
    except Exception:  # not every backend implements it
        return None
    cost = cost[0] if isinstance(cost, (list, tuple)) and cost else cost
    flops = cost.get("flops") if isinstance(cost, dict) else None
    return float(flops) / batch / 1e9 if flops and flops > 0 else None


def _cudnn_convs(compiled: Any) -> str | None:
    """``fused/graph/plain`` cuDNN conv custom calls of the optimised HLO (GPU only)."""
    if jax.devices()[0].platform != "gpu":
        return None
    found = _CUDNN_CONV.findall(compiled.as_text())
    kinds = ("convBiasActivationForward", "convForwardGraph", "convForward")
    return "/".join(str(found.count(k)) for k in kinds)


def _variants(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The inference rows of one (resolution, batch), references first."""
    out = [{"path": "reference", "dtype": d} for d in args.dtypes if "reference" in args.paths]
    for layout in args.layouts:
        for epi in args.epilogues:
            if "folded" in args.paths:
                for d in args.dtypes:
                    if d == "float32" and epi == "float32":
                        continue  # the same program as 'compute'
                    out.append({"path": "folded", "dtype": d, "layout": layout, "epilogue": epi})
            if "fp8" in args.paths:
                out += [
                    {"path": "fp8", "dtype": "fp8", "layout": layout, "epilogue": epi, "stages": s}
                    for s in args.fp8_stages
                ]
    return out


def _program(v: dict[str, Any], variables: Any, cfg: Any, calib: np.ndarray) -> tuple[Any, Any]:
    """(jitted fn(weights, images), weights) of one variant."""
    if v["path"] == "reference":
        rcfg = dataclasses.replace(cfg, dtype=v["dtype"])
        return jax.jit(lambda w, x: embed(w, x, rcfg)), variables
    spec = InferSpec(
        depth=cfg.depth,
        precision=v["dtype"],
        layout=v["layout"],
        f32_epilogue=v["epilogue"] == "float32",
        fp8_stages=v.get("stages", (1, 2, 3, 4)),
    )
    calib_images = jnp.asarray(calib) if spec.precision == "fp8" else None
    return embed_fn(spec), fold_encoder(variables, spec, calib_images=calib_images)


def run_inference_rows(
    variables: Any,
    cfg: Any,
    res: int,
    args: argparse.Namespace,
    peaks: dict[str, float] | None,
    measured: Callable[[dict[str, Any]], None],
) -> None:
    """Every inference variant x batch at resolution ``res`` (see the module docstring)."""
    check = check_set(res)
    calib = check_images(16, res, seed=11)
    f32 = dataclasses.replace(cfg, dtype="float32")
    with jax.default_matmul_precision("highest"):
        ref = np.asarray(jax.jit(lambda w, x: embed(w, x, f32))(variables, check))
    flops = encoder_flops(cfg.depth, cfg.embed_dim, res)
    for batch in args.batches:
        images = jax.device_put(np.resize(check, (batch, res, res, 3)))
        ref_tp: dict[str, float] = {}
        for v in _variants(args):
            row = {
                "bench": "inference", "path": v["path"], "depth": cfg.depth, "dtype": v["dtype"],
                "layout": v.get("layout", "NHWC"), "epilogue": v.get("epilogue", "compute"),
                "fp8_stages": "".join(map(str, v["stages"])) if "stages" in v else "",
                "resolution": res, "batch": batch, "devices": 1,
            }  # fmt: skip
            try:
                fn, weights = _program(v, variables, cfg, calib)
                t = time.perf_counter()
                compiled = fn.lower(weights, images).compile()
                row["compile_s"] = time.perf_counter() - t
                median = bench.median_time(
                    compiled, weights, images, repeats=args.repeats, warmup=args.warmup
                )
                z = np.asarray(compiled(weights, images)[: len(check)])
            except Exception as e:  # e.g. out of memory, or no FP8 on this backend
                measured({**row, "error": f"{type(e).__name__}: {e}"})
                continue
            tp = batch / median
            if v["path"] == "reference":
                ref_tp[v["dtype"]] = tp
            base = ref_tp.get("bfloat16" if v["dtype"] == "fp8" else v["dtype"])
            peak = (peaks or {}).get(v["dtype"])
            row.update(
                median_s=median,
                throughput=tp,
                unit="img/s",
                speedup=tp / base if base else None,
                flops_per_img=flops,
                tflops=flops * tp / 1e12,
                peak_pct=100 * flops * tp / 1e12 / peak if peak else None,
                xla_gflop=_xla_gflop(compiled, batch),
                cudnn_convs=_cudnn_convs(compiled),
                **_accuracy(z, ref),
            )
            measured(row)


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


def _goal_line(rows: list[dict[str, Any]], depth: int) -> str | None:
    hits = [
        r
        for r in rows
        if r["bench"] == "inference" and r.get("resolution") == 128 and not r.get("error")
        and r["dtype"] in ("bfloat16", "fp8")
    ]  # fmt: skip
    if not hits or depth != 50:
        return None
    ref = [r["throughput"] for r in hits if r["path"] == "reference"]
    best = max(hits, key=lambda r: r["throughput"])
    ok = best["throughput"] >= GOAL_IMG_PER_S
    desc = f"{best['path']} {best['dtype']} {best.get('layout', '')} batch {best['batch']}"
    vs = f", {best['throughput'] / max(ref):.2f}x the best reference row" if ref else ""
    return (
        f"goal >= {GOAL_IMG_PER_S:,} img/s (ResNet50, 128 px): best {best['throughput']:,.0f} "
        f"img/s ({desc}{vs}) -> {'met' if ok else 'NOT met'}"
    )


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    args = _parse_args(argv)
    device = jax.devices()[0].device_kind
    slug = re.sub(r"[^a-z0-9]+", "-", device.lower()).strip("-") + ("-quick" if args.quick else "")
    stem = pathlib.Path(args.out) / f"encoder_throughput_{slug}"
    rows: list[dict[str, Any]] = []
    variables, cfg, enc_desc = _encoder(args)
    peaks = PEAK_TFLOPS.get(device)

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
            "weights": enc_desc,
            "peak_tflops": peaks,
            "goal_img_per_s_128px": GOAL_IMG_PER_S,
            "markdown": table,
        }
        bench.write_table(stem, rows, fields=FIELDS, markdown=table, meta=meta)

    for res in bench.csv_ints(args.resolutions):
        run_inference_rows(variables, cfg, res, args, peaks, measured)
    if not args.skip_pretrain:
        res, batch = args.pretrain_resolution, args.pretrain_batch
        try:
            row = bench_pretrain(
                cfg.depth, cfg.embed_dim, batch, res, args.pretrain_steps, args.warmup, args.repeats
            )
        except Exception as e:
            row = {"bench": "pretrain", "depth": cfg.depth, "dtype": "bfloat16", "resolution": res,
                   "batch": batch, "error": f"{type(e).__name__}: {e}"}  # fmt: skip
        measured(row)
    print(_markdown(rows, device))
    print(f"\nweights: {enc_desc}; peak table: {peaks or 'n/a (unknown device kind)'}")
    goal = _goal_line(rows, cfg.depth)
    if goal:
        print(goal)
    print(f"\nwrote {stem}.csv, .json and .md", file=sys.stderr)
    return rows


if __name__ == "__main__":
    main()
