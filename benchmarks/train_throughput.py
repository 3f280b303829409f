"""Env-steps/s of the full PPO loop with the visual reward vs (a) the oracle reward and
(b) the encoder alone on the same batch.

    python benchmarks/train_throughput.py                 # 2048 and 4096 envs, 128 px, ResNet50
    python benchmarks/train_throughput.py --quick         # tiny CPU smoke run

For each env count: PPO as ``ag2jax.train`` runs it (``--impl trainer``: ``ag2jax.rl.loop``;
``--impl brax``: brax's ``ppo.train`` through ``ag2jax.rl.ppo.run_ppo``, the former path), two
epochs of ``--updates-per-epoch`` PPO updates each, the second timed so compilation is
excluded, with the shaped visual reward, and the jitted encoder on a
[num_envs, H, W, 3] batch of rendered frames (images/s = env-steps/s if the encoder were the
only cost); then, for every env count, the same PPO loop with the oracle reward. Prints
visual/encoder-only and visual/oracle ratios (goal on an H100: visual >= 0.7 x encoder-only)
and writes ``train_throughput.{csv,json,md}`` after every measurement.

An epoch is one call of brax's pmapped epoch function plus its dispatch, a host callback per
update (training metrics) and a final block. That per-epoch cost is fixed, so timing an epoch
of one update would charge all of it to a few control steps; training runs several updates per
epoch (``experiments/defaults.json``), and so does the timed epoch here (default 4).
"""

from __future__ import annotations

import pathlib
import sys
import tempfile
import time

import jax

from ag2jax.config import PPOConfig, load_config
from ag2jax.eval import bench


def ppo_sps(env, cfg, trace_dir: str | None = None, impl: str = "trainer") -> float:
    """env steps/s of the second PPO epoch; ``trace_dir``: profile that epoch there
    (``jax.profiler``, perfetto trace; summarise with ``benchmarks/trace_summary.py``)."""
    from ag2jax.api import build_eval_env
    from ag2jax.rl.loop import train_run
    from ag2jax.rl.ppo import run_ppo

    got, tracing = [], []

    def on_eval(step, m):
        got.append(m.get("training/sps"))
        if trace_dir and step > 0 and not tracing:  # after the first epoch: trace the second
            jax.profiler.start_trace(trace_dir, create_perfetto_trace=True)
            tracing.append(step)

    with tempfile.TemporaryDirectory() as d:
        try:
            if impl == "brax":
                run_ppo(env, cfg.ppo, cfg.seed, pathlib.Path(d), run_evals=False, on_eval=on_eval)
            else:
                ev = build_eval_env(cfg)
                train_run(env, cfg.ppo, cfg.seed, pathlib.Path(d), eval_env=ev, on_eval=on_eval)
        finally:
            if tracing:
                jax.profiler.stop_trace()
    return float(got[-1])  # second epoch: compiled already (the trainer's step-0 entry: eval)


def encoder_sps(cfg, encoder, num_envs: int, iters: int) -> float:
    """images/s of the jitted encoder alone on ``num_envs`` frames of the training renderer."""
    from ag2jax.api import build_env
    from ag2jax.render.raycast import RenderConfig
    from ag2jax.vision.resnet import embed

    variables, enc_cfg = encoder
    env = build_env(cfg.replace(reward="oracle"))
    r = env.renderer(RenderConfig(cfg.image_size, cfg.image_size))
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


def markdown(rows: list[dict]) -> str:
    """One row per env count: visual PPO, oracle PPO, encoder alone and the two ratios."""
    lines = [
        "| envs | caster | visual PPO (steps/s) | oracle PPO (steps/s) | encoder alone (img/s) "
        "| visual / encoder | visual / oracle |",
        "|---" * 7 + "|",
    ]
    for r in rows:
        lines.append(
            f"| {r['num_envs']} | {r['caster']} | {r['visual_sps']:,.0f} | {r['oracle_sps']:,.0f} "
            f"| {r['encoder_only_sps']:,.0f} | {r['visual_over_encoder']:.2f} "
            f"| {r['visual_over_oracle']:.3f} |"
        )
    return "\n".join(lines)


def write_rows(stem: pathlib.Path, device: str, rows: list[dict]) -> None:
    """CSV + JSON + markdown of the rows so far (a skipped, NaN, value is null in the JSON)."""
    bench.write_table(stem, rows, markdown=markdown(rows), meta={"device": device})


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    bench.add_workload_args(ap)
    ap.add_argument("--unroll", type=int, default=10)
    ap.add_argument(
        "--updates-per-epoch",
        type=int,
        default=4,
        help="PPO updates (batch x minibatches x unroll env steps each) per timed epoch",
    )
    ap.add_argument(
        "--impl",
        default="trainer",
        choices=("trainer", "brax"),
        help="the PPO loop: ag2jax.rl.loop (what train uses) or brax's ppo.train (former)",
    )
    ap.add_argument(
        "--no-oracle",
        action="store_true",
        help="skip the oracle-reward PPO run (saves its compile; visual/oracle is then NaN)",
    )
    bench.add_common_args(
        ap,
        quick_help="tiny CPU smoke run (8 envs, 32 px, ResNet18)",
        trace_help="profile the timed visual PPO epoch of the first env count into DIR "
        "(its rate is then measured with the profiler on)",
    )
    a = ap.parse_args(argv)
    from ag2jax.api import build_env

    if a.updates_per_epoch < 1:
        ap.error(f"--updates-per-epoch must be >= 1, got {a.updates_per_epoch}")
    if a.quick:
        a.envs, a.image_size, a.depth, a.unroll, a.updates_per_epoch = "8", 32, 18, 5, 1
    envs = bench.csv_ints(a.envs)
    encoder = bench.workload_encoder(a)
    device = jax.devices()[0].device_kind
    print(
        f"device: {device} ({jax.default_backend()}), encoder ResNet{encoder[1].depth} "
        f"{encoder[1].dtype}, {a.image_size} px, task {a.task}/{a.camera}"
    )
    stem = pathlib.Path(a.out) / f"train_throughput{'_quick' if a.quick else ''}"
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
        over["still_frame_chunks"] = a.still_frame_chunks
        cfg = load_config(a.task, "gpu" if not a.quick else "cpu", over).replace(ppo=ppo)
        vis_env = build_env(cfg.replace(reward="shaped"), encoder)
        caster = bench.reward_caster(vis_env)
        vis = ppo_sps(vis_env, cfg, a.trace if not rows else None, a.impl)
        enc = encoder_sps(cfg, encoder, n, 3 if a.quick else 10)
        print(
            f"envs {n:5d} ({caster} caster): "
            f"visual PPO {vis:.0f} env steps/s (timed epoch) | encoder only {enc:.0f} img/s | "
            f"visual/encoder {vis / enc:.2f} (goal >= 0.7 on H100)",
            flush=True,
        )
        rows.append(
            {
                "device": device,
                "num_envs": n,
                "image_size": a.image_size,
                "depth": encoder[1].depth,
                "caster": caster,
                "impl": a.impl,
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
        # after every measurement: a call cut short keeps what it measured
        write_rows(stem, device, rows)
    for row, cfg in zip(rows, cfgs) if not a.no_oracle else ():
        ora = ppo_sps(build_env(cfg.replace(reward="oracle")), cfg, impl=a.impl)
        row.update(oracle_sps=ora, visual_over_oracle=row["visual_sps"] / ora)
        write_rows(stem, device, rows)
    print("\n" + markdown(rows) + "\n(goal: visual / encoder >= 0.7 on an H100)")
    print(f"wrote {stem}.csv, .json and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
