"""Env-steps/s of the full PPO loop with the visual reward vs (a) the oracle reward and
(b) the encoder alone on the same batch.

    python benchmarks/train_throughput.py                 # 2048 and 4096 envs, 128 px, ResNet50
    python benchmarks/train_throughput.py --quick         # tiny CPU smoke run

For each env count: brax PPO (``ag2jax.rl.ppo.run_ppo``, two epochs of ``--updates-per-epoch``
PPO updates each; the second epoch is timed so compilation is excluded) with the shaped visual
reward, and the jitted encoder on a
[num_envs, H, W, 3] batch of rendered frames (images/s = env-steps/s if the encoder were the
only cost); then, for every env count, the same PPO loop with the oracle reward. Prints
visual/encoder-only and visual/oracle ratios (goal on an H100: visual >= 0.7 x encoder-only)
and writes CSV + JSON after every measurement.

An epoch is one call of brax's pmapped epoch function plus its dispatch, a host callback per
update (training metrics) and a final block; a 40-control-step epoch at 2048 envs profiled with
the GPU idle for ~0.4 s of its 1.7 s. The GPU training profile (``experiments/ppo_default.json``)
runs 7 updates per epoch; the default here is 4; ``--updates-per-epoch 1`` is what this
benchmark measured up to 2026-12-16.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import jax  # noqa: E402

from ag2jax.io import write_csv, write_json  # noqa: E402
from ag2jax.config import PPOConfig, load_config  # noqa: E402


def ppo_sps(cfg, encoder, trace_dir: str | None = None) -> float:
    """env steps/s of the second PPO epoch; ``trace_dir``: profile that epoch there
    (``jax.profiler``, perfetto trace; summarise with ``benchmarks/trace_summary.py``)."""
    from ag2jax.api import build_env
    from ag2jax.rl.ppo import run_ppo

    env, _ = build_env(cfg, encoder)
    got, tracing = [], []

    def on_eval(step, m):
        got.append(m.get("training/sps"))
        if trace_dir and step > 0 and not tracing:  # after the first epoch: trace the second
            jax.profiler.start_trace(trace_dir, create_perfetto_trace=True)
            tracing.append(step)

    with tempfile.TemporaryDirectory() as d:
        try:
            run_ppo(env, cfg.ppo, cfg.seed, pathlib.Path(d), run_evals=False, on_eval=on_eval)
        finally:
            if tracing:
                jax.profiler.stop_trace()
    return float(got[-1])  # second epoch: compiled already


def encoder_sps(cfg, encoder, num_envs: int, iters: int) -> float:
    from ag2jax.api import build_env
    from ag2jax.render.raycast import RenderConfig
    from ag2jax.vision.resnet import embed

    variables, enc_cfg = encoder
    env, _ = build_env(cfg.replace(reward="oracle"))
    r = env.renderer(RenderConfig(cfg.image_size, cfg.image_size, caster=cfg.render_caster))
    cam = env.task.camera(cfg.camera)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    frames = jax.jit(jax.vmap(lambda d: r.render(d, cam).rgb))(states.pipeline_state)
    f = jax.jit(lambda v, x: embed(v, x, enc_cfg))
    f(variables, frames).block_until_ready()
    t = time.perf_counter()
    for _ in range(iters):
        z = f(variables, frames)
    z.block_until_ready()
    return num_envs * iters / (time.perf_counter() - t)


def write_rows(stem: pathlib.Path, device: str, rows: list[dict]) -> None:
    """CSV + JSON of the rows so far; a skipped (NaN) value is null in the JSON."""
    write_csv(f"{stem}.csv", rows)
    write_json(f"{stem}.json", {"device": device, "rows": rows})


def add_workload_args(ap: argparse.ArgumentParser) -> None:
    """The task / camera / env counts / image size / encoder options shared with step_breakdown.py."""
    ap.add_argument("--task", default="pull_drawer")
    ap.add_argument("--camera", default="front")
    ap.add_argument("--envs", default="2048,4096")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument(
        "--depth",
        type=int,
        default=50,
        help="random-init ResNet depth (weights do not matter here)",
    )
    ap.add_argument("--encoder", default=None, help="use this encoder instead of a random-init one")


def workload_encoder(a):
    """(variables, EncoderConfig): ``--encoder`` loaded, else a random-init ResNet of ``--depth``."""
    from ag2jax.vision.resnet import EncoderConfig, init_encoder, load_encoder

    if a.encoder:
        return load_encoder(a.encoder)
    ecfg = EncoderConfig(depth=a.depth, embed_dim=1024 if a.depth == 50 else 512)
    return init_encoder(ecfg, jax.random.PRNGKey(0), a.image_size), ecfg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_workload_args(ap)
    ap.add_argument("--unroll", type=int, default=10)
    ap.add_argument(
        "--updates-per-epoch",
        type=int,
        default=4,
        help="PPO updates (batch x minibatches x unroll env steps each) per timed epoch",
    )
    ap.add_argument(
        "--caster",
        choices=("mjx", "fused"),
        default=None,
        help="reward renderer's ray caster (default: experiments/ppo_default.json's)",
    )
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument(
        "--no-oracle",
        action="store_true",
        help="skip the oracle-reward PPO run (saves its compile; visual/oracle is then NaN)",
    )
    ap.add_argument(
        "--trace",
        default=None,
        metavar="DIR",
        help="profile the timed visual PPO epoch of the first env count into DIR "
        "(its rate is then measured with the profiler on)",
    )
    ap.add_argument(
        "--quick", action="store_true", help="tiny CPU smoke run (8 envs, 32 px, ResNet18)"
    )
    a = ap.parse_args(argv)
    if a.updates_per_epoch < 1:
        ap.error(f"--updates-per-epoch must be >= 1, got {a.updates_per_epoch}")
    if a.quick:
        a.envs, a.image_size, a.depth, a.unroll, a.updates_per_epoch = "8", 32, 18, 5, 1
    envs = [int(n) for n in a.envs.split(",")]
    encoder = workload_encoder(a)
    device = jax.devices()[0].device_kind
    print(
        f"device: {device} ({jax.default_backend()}), encoder ResNet{encoder[1].depth} "
        f"{encoder[1].dtype}, {a.image_size} px, task {a.task}/{a.camera}"
    )
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"train_throughput{'_quick' if a.quick else ''}"
    rows, cfgs = [], []
    # Pass 1: visual PPO and encoder alone for every env count (the goal ratio); pass 2: the
    # oracle PPO runs. A call cut short thus has every visual/encoder ratio before any oracle run.
    for n in envs:
        batch = max(1, min(512, n // 4)) if not a.quick else n
        mb = max(1, (4 * n) // batch) if not a.quick else 2
        ppo = PPOConfig(
            num_envs=n,
            unroll_length=a.unroll,
            batch_size=batch,
            num_minibatches=mb,
            num_updates_per_batch=2,
            num_checkpoints=2,
            num_eval_envs=8,
            num_timesteps=2 * a.updates_per_epoch * batch * mb * a.unroll,
        )
        over = {"camera": a.camera, "image_size": a.image_size}
        if a.caster:
            over["render_caster"] = a.caster
        cfg = load_config(a.task, "gpu" if not a.quick else "cpu", over).replace(ppo=ppo)
        vis = ppo_sps(cfg.replace(reward="shaped"), encoder, a.trace if not rows else None)
        enc = encoder_sps(cfg, encoder, n, iters=3 if a.quick else 10)
        print(
            f"envs {n:5d} ({cfg.render_caster} caster): visual PPO {vis:.0f} env steps/s (timed epoch) | "
            f"encoder only {enc:.0f} img/s | visual/encoder {vis / enc:.2f} (goal >= 0.7 on H100)",
            flush=True,
        )
        rows.append(
            {
                "device": device,
                "num_envs": n,
                "image_size": a.image_size,
                "depth": encoder[1].depth,
                "caster": cfg.render_caster,
                "visual_sps": vis,
                "oracle_sps": float("nan"),
                "encoder_only_sps": enc,
                "visual_over_encoder": vis / enc,
                "visual_over_oracle": float("nan"),
                "updates_per_epoch": a.updates_per_epoch,
                "traced": bool(a.trace) and not rows,
            }
        )
        cfgs.append(cfg)
        write_rows(
            stem, device, rows
        )  # after every measurement: a call cut short keeps what it measured
    for row, cfg in zip(rows, cfgs) if not a.no_oracle else ():
        ora = ppo_sps(cfg.replace(reward="oracle"), None)
        row.update(oracle_sps=ora, visual_over_oracle=row["visual_sps"] / ora)
        write_rows(stem, device, rows)
    for row in rows:
        print(
            f"envs {row['num_envs']:5d} ({row['caster']} caster): visual PPO {row['visual_sps']:10.0f} steps/s | "
            f"oracle PPO {row['oracle_sps']:10.0f} | encoder only {row['encoder_only_sps']:10.0f} img/s | "
            f"visual/encoder {row['visual_over_encoder']:.2f} (goal >= 0.7 on H100) | "
            f"visual/oracle {row['visual_over_oracle']:.3f}",
            flush=True,
        )
    print(f"wrote {stem}.csv and {stem}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
