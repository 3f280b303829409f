"""Data-parallel scaling over 1, 2, 4, 8 devices (weak scaling: fixed work per device).

For each ``n`` in ``--devices`` (those <= ``len(jax.devices())``):

- pretrain: encoder-pretraining clips/s of the real train step
  (:func:`ag2jax.vision.pretrain.make_train_step`) on a 1-D mesh over the first ``n`` devices,
  ``--clips-per-device`` clips per device per update (global batch ``n * clips``); synthetic
  uint8 frames already on the devices, so host data loading is not measured;
- rollout: env-steps/s of the proxy env with the visual reward (``ag2jax.rl.reward.make_reward``:
  ray-cast render + ResNet embed every step; randomly initialised encoder), ``--envs-per-device``
  envs per device, random actions, ``--steps`` steps in one jitted ``lax.scan``; the env batch is
  placed with a ``NamedSharding`` on the env axis and each device steps its own shard
  (``shard_map``, no cross-device traffic).

Scaling efficiency = ``rate_n / (n * rate_1)`` (goal >= 0.85 at 8 GPUs).  Prints a markdown table
and writes ``scaling_<platform>.{csv,json,md}`` to ``--out``.

On a GPU host: ``python benchmarks/scaling.py``.  CPU smoke run simulating two devices::

    XLA_FLAGS=--xla_force_host_platform_device_count=2 JAX_PLATFORMS=cpu \\
        python benchmarks/scaling.py --quick

This is a single-process benchmark of the local devices of one host.
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys
import time
from collections.abc import Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ag2jax import envs
from ag2jax.eval import bench
from ag2jax.rl.reward import make_reward
from ag2jax.vision.pretrain_config import PretrainConfig
from ag2jax.vision.pretrain_step import init_state, make_train_step
from ag2jax.vision.resnet import EncoderConfig, init_encoder

ENV_AXIS = "env"
FIELDS = (
    "card",
    "bench",
    "devices",
    "per_device",
    "global_batch",
    "rate",
    "efficiency",
    "compile_s",
    "step_s",
)

if hasattr(jax, "shard_map"):  # JAX >= 0.7

    def _shard_map(f: Callable, mesh: Mesh, in_specs, out_specs) -> Callable:
        return jax.shard_map(f, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)
else:  # pragma: no cover - older JAX
    from jax.experimental.shard_map import shard_map as _legacy_shard_map

    def _shard_map(f: Callable, mesh: Mesh, in_specs, out_specs) -> Callable:
        return _legacy_shard_map(
            f, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_rep=False
        )


def bench_pretrain(
    cfg: PretrainConfig, devices: list[jax.Device], steps: int, repeats: int
) -> dict:
    """clips/s of ``steps`` consecutive train steps on a mesh over ``devices``."""
    mesh = Mesh(np.asarray(devices), ("data",))
    step = make_train_step(cfg, mesh)
    state = init_state(cfg, mesh)
    shape = (cfg.batch_clips, cfg.frames_per_clip, cfg.resolution, cfg.resolution, 3)
    frames = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    batch = {"frames": jax.device_put(frames, NamedSharding(mesh, PartitionSpec("data")))}
    t0 = time.perf_counter()
    state, m = step(state, batch)
    jax.block_until_ready(m)
    compile_s = time.perf_counter() - t0
    holder = [state]

    def run():
        s, metrics = holder[0], None
        for _ in range(steps):
            s, metrics = step(s, batch)
        holder[0] = s
        return metrics

    dt = bench.median_time(run, repeats=repeats)
    return {
        "bench": "pretrain",
        "rate": cfg.batch_clips * steps / dt,
        "compile_s": compile_s,
        "step_s": dt / steps,
    }


def make_visual_env(task: str, enc_cfg: EncoderConfig, image_size: int, camera: str):
    """ProxyEnv of ``task`` whose reward renders + embeds every step (random encoder weights)."""
    variables = init_encoder(enc_cfg, jax.random.PRNGKey(0), image_size)
    return envs.make(task, reward=make_reward("shaped", camera, (variables, enc_cfg), image_size))


def bench_rollout(
    env, devices: list[jax.Device], envs_per_device: int, steps: int, repeats: int
) -> dict:
    """env-steps/s of a ``steps``-long random-action rollout, env batch sharded over ``devices``."""
    mesh = Mesh(np.asarray(devices), (ENV_AXIS,))
    num_envs = envs_per_device * len(devices)
    env_sh = NamedSharding(mesh, PartitionSpec(ENV_AXIS))
    keys = jax.device_put(jax.random.split(jax.random.PRNGKey(0), num_envs), env_sh)
    reset = jax.jit(
        _shard_map(jax.vmap(env.reset), mesh, PartitionSpec(ENV_AXIS), PartitionSpec(ENV_AXIS))
    )
    state = reset(keys)
    acts = (
        np.random.default_rng(1)
        .uniform(-1, 1, (steps, num_envs, env.action_size))
        .astype(np.float32)
    )
    acts = jax.device_put(acts, NamedSharding(mesh, PartitionSpec(None, ENV_AXIS)))

    def local_rollout(s, a):
        s = jax.lax.scan(lambda st, at: (jax.vmap(env.step)(st, at), None), s, a)[0]
        return s.reward

    run = jax.jit(
        _shard_map(
            local_rollout,
            mesh,
            (PartitionSpec(ENV_AXIS), PartitionSpec(None, ENV_AXIS)),
            PartitionSpec(ENV_AXIS),
        )
    )
    t0 = time.perf_counter()
    jax.block_until_ready(run(state, acts))
    compile_s = time.perf_counter() - t0
    dt = bench.median_time(run, state, acts, repeats=repeats)
    return {
        "bench": "rollout",
        "rate": num_envs * steps / dt,
        "compile_s": compile_s,
        "step_s": dt / steps,
        "global_batch": num_envs,
    }


def add_efficiency(rows: list[dict]) -> None:
    """``efficiency = rate_n / (n * rate_1)`` per benchmark (empty without an n = 1 row)."""
    for kind in {r["bench"] for r in rows}:
        base = next((r["rate"] for r in rows if r["bench"] == kind and r["devices"] == 1), None)
        for r in rows:
            if r["bench"] == kind:
                r["efficiency"] = r["rate"] / (r["devices"] * base) if base else float("nan")


def markdown(rows: list[dict], card: str) -> str:
    units = {"pretrain": "clips/s", "rollout": "env-steps/s"}
    lines = [
        f"scaling on {card} (weak scaling: fixed work per device)",
        "",
        "| benchmark | devices | per device | global batch | rate | efficiency | step (ms) "
        "| compile (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['bench']} ({units[r['bench']]}) | {r['devices']} | {r['per_device']} | "
            f"{r['global_batch']} | {r['rate']:,.1f} | {r['efficiency']:.3f} "
            f"| {1e3 * r['step_s']:.2f} | {r['compile_s']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = bench.parser(__doc__)
    p.add_argument(
        "--devices", default="1,2,4,8", help="device counts to try (those available are used)"
    )
    p.add_argument("--task", default="pull_drawer")
    p.add_argument("--camera", default="front")
    p.add_argument("--depth", type=int, default=50, help="ResNet depth of the encoder (18/34/50)")
    p.add_argument("--embed-dim", type=int, default=1024)
    p.add_argument("--dtype", default="bfloat16")
    p.add_argument("--resolution", type=int, default=128, help="pretraining frame size")
    p.add_argument("--clips-per-device", type=int, default=32)
    p.add_argument("--pretrain-steps", type=int, default=10, help="timed updates per repeat")
    p.add_argument("--image-size", type=int, default=64, help="visual-reward render size")
    p.add_argument("--envs-per-device", type=int, default=512)
    p.add_argument("--steps", type=int, default=20, help="rollout steps per repeat")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip", choices=("pretrain", "rollout"), action="append", default=[])
    bench.add_common_args(p)
    args = p.parse_args(argv)
    if args.quick:
        args.depth, args.embed_dim, args.dtype, args.resolution = 18, 32, "float32", 32
        args.clips_per_device, args.pretrain_steps, args.image_size = 4, 2, 16
        args.envs_per_device, args.steps, args.repeats = 2, 3, 2
    avail = jax.devices()
    counts = sorted({int(c) for c in args.devices.split(",") if 0 < int(c) <= len(avail)})
    if not counts:
        raise SystemExit(
            f"none of --devices {args.devices} fits the {len(avail)} available devices"
        )
    card = bench.device_card()
    print(f"# {len(avail)} devices ({card}); measuring n = {counts}", flush=True)
    enc_cfg = EncoderConfig(depth=args.depth, embed_dim=args.embed_dim, dtype=args.dtype)
    rows: list[dict] = []
    if "pretrain" not in args.skip:
        base = PretrainConfig(
            encoder=enc_cfg,
            resolution=args.resolution,
            batch_clips=args.clips_per_device,
            num_negatives=min(3, args.clips_per_device - 1),
        )
        for n in counts:
            cfg = dataclasses.replace(base, batch_clips=args.clips_per_device * n)
            r = bench_pretrain(cfg, avail[:n], args.pretrain_steps, args.repeats)
            rows.append(
                {
                    **r,
                    "devices": n,
                    "per_device": args.clips_per_device,
                    "global_batch": cfg.batch_clips,
                }
            )
            print(rows[-1], flush=True)
    if "rollout" not in args.skip:
        env = make_visual_env(args.task, enc_cfg, args.image_size, args.camera)
        # The env computes (and caches) its start info at the first reset; do it here, outside
        # any mesh, so the cached arrays fit every device count's shard_map.
        jax.block_until_ready(env.reset(jax.random.PRNGKey(0)))
        for n in counts:
            r = bench_rollout(env, avail[:n], args.envs_per_device, args.steps, args.repeats)
            rows.append({**r, "devices": n, "per_device": args.envs_per_device})
            print(rows[-1], flush=True)
    add_efficiency(rows)
    meta = {
        "task": args.task,
        "camera": args.camera,
        "encoder": dataclasses.asdict(enc_cfg),
        "pretrain_resolution": args.resolution,
        "image_size": args.image_size,
        "rollout_steps": args.steps,
        "jax": jax.__version__,
    }
    for r in rows:
        r["card"] = card
    stem = pathlib.Path(args.out) / f"scaling_{avail[0].platform}"
    md = markdown(rows, card)
    bench.write_table(stem, rows, fields=FIELDS, markdown=md, meta={"meta": meta}, indent=1)
    print("\n" + md)
    for kind in ("pretrain", "rollout"):
        at8 = [r["efficiency"] for r in rows if r["bench"] == kind and r["devices"] == 8]
        if at8:
            print(
                f"{bench}: efficiency at 8 devices {at8[0]:.3f} (goal >= 0.85): "
                f"{'met' if at8[0] >= 0.85 else 'NOT met'}"
            )
    print(f"wrote {stem}.csv, .json and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
