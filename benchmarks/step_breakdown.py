"""Where the time of one visual-reward control step goes, per env count (no PPO).

    python benchmarks/step_breakdown.py --envs 2048,4096     # 128 px, random-init ResNet50
    python benchmarks/step_breakdown.py --quick              # tiny CPU smoke run

For N envs of the training env (``experiments/`` GPU profile, shaped visual reward), each part
is jitted on its own and timed after compilation (median of ``--repeats``), in ms per control
step of all N envs:

    physics   ``--steps`` vmapped env steps with the oracle reward (no render), inside lax.scan
    render    the reward camera's frames of N states (``RayRenderer.render_batch``)
    encoder   the encoder on those N frames
    visual    ``--steps`` vmapped env steps with the visual reward (physics + render + encoder
              + reward inside one step), inside lax.scan
    residual  visual - (physics + render + encoder): what fusing the parts into one step costs

``benchmarks/train_throughput.py`` adds the PPO update on top of ``visual``. Prints a table and
writes ``step_breakdown.{csv,json,md}``.
"""

from __future__ import annotations

import pathlib
import sys

import jax

from ag2jax.config import load_config
from ag2jax.eval import bench

PARTS = ("physics", "render", "encoder", "visual", "residual")


def _rollout_ms(
    env, num_envs: int, steps: int, repeats: int, trace_dir: str | None = None
) -> float:
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    acts = jax.random.uniform(
        jax.random.PRNGKey(1), (steps, num_envs, env.action_size), minval=-1, maxval=1
    )

    @jax.jit
    def run(s, a):
        return jax.lax.scan(lambda st, x: (jax.vmap(env.step)(st, x), None), s, a)[0].reward

    return (
        1e3
        * bench.compiled_median_time(run, state, acts, repeats=repeats, trace_dir=trace_dir)
        / steps
    )


def breakdown(
    cfg, encoder, num_envs: int, steps: int, repeats: int, trace_dir: str | None = None
) -> dict:
    """ms per control step of each part (module doc); ``trace_dir``: profile the visual rollouts."""
    from ag2jax.api import build_env
    from ag2jax.vision.resnet import embed

    variables, enc_cfg = encoder
    visual_env = build_env(cfg.replace(reward="shaped"), encoder)
    oracle_env = build_env(cfg.replace(reward="oracle"))
    reward = visual_env.reward_fn
    states = jax.jit(jax.vmap(oracle_env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    render = jax.jit(lambda d: reward.renderer.render_batch(d, reward.camera).rgb)
    frames = render(states.pipeline_state)
    encode = jax.jit(lambda v, x: embed(v, x, enc_cfg))
    row = {
        "caster": bench.reward_caster(visual_env),
        "num_envs": num_envs,
        "physics": _rollout_ms(oracle_env, num_envs, steps, repeats),
        "render": 1e3 * bench.compiled_median_time(render, states.pipeline_state, repeats=repeats),
        "encoder": 1e3 * bench.compiled_median_time(encode, variables, frames, repeats=repeats),
        "visual": _rollout_ms(visual_env, num_envs, steps, repeats, trace_dir),
    }
    row["residual"] = row["visual"] - row["physics"] - row["render"] - row["encoder"]
    row["visual_env_sps"] = num_envs / row["visual"] * 1e3
    row["encoder_sps"] = num_envs / row["encoder"] * 1e3
    return row


def markdown(rows: list[dict]) -> str:
    """One row per env count: each part's ms per control step, visual env steps/s and the
    encoder's images/s."""
    lines = [
        "| envs | "
        + " | ".join(f"{p} (ms)" for p in PARTS)
        + " | visual env steps/s | encoder img/s |",
        "|---" * (len(PARTS) + 3) + "|",
    ]
    for r in rows:
        lines.append(
            f"| {r['num_envs']} | "
            + " | ".join(f"{r[p]:.2f}" for p in PARTS)
            + f" | {r['visual_env_sps']:,.0f} | {r['encoder_sps']:,.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    bench.add_workload_args(ap)
    ap.add_argument("--steps", type=int, default=10, help="env steps per timed rollout")
    ap.add_argument("--repeats", type=int, default=5)
    bench.add_common_args(
        ap,
        quick_help="tiny CPU smoke run (4 envs, 32 px, ResNet18)",
        trace_help="profile the timed visual rollouts of the first env count into DIR "
        "(repeats x steps control steps; see benchmarks/trace_summary.py)",
    )
    a = ap.parse_args(argv)
    if a.quick:
        a.envs, a.image_size, a.depth, a.steps, a.repeats = "4", 32, 18, 2, 2
    encoder = bench.workload_encoder(a)
    device = jax.devices()[0].device_kind
    over = {"camera": a.camera, "image_size": a.image_size}
    over["still_frame_chunks"] = a.still_frame_chunks
    cfg = load_config(a.task, "gpu" if not a.quick else "cpu", over)
    print(
        f"device: {device}; {a.task}/{a.camera}, {a.image_size} px, "
        f"ResNet{encoder[1].depth} {encoder[1].dtype}",
        flush=True,
    )
    stem = pathlib.Path(a.out) / f"step_breakdown{'_quick' if a.quick else ''}"
    rows = []
    for n in bench.csv_ints(a.envs):
        rows.append(
            {
                "device": device,
                "image_size": a.image_size,
                **breakdown(cfg, encoder, n, a.steps, a.repeats, a.trace if not rows else None),
            }
        )
        print(
            {k: round(v, 3) if isinstance(v, float) else v for k, v in rows[-1].items()}, flush=True
        )
        # after every env count: a call cut short keeps what it measured
        bench.write_table(stem, rows, markdown=markdown(rows), meta={"device": device})
    print("\n" + markdown(rows))
    print(f"\nwrote {stem}.csv, .json and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
