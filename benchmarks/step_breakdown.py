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
writes CSV + JSON.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
from throughput import _time as median_time  # noqa: E402  (same folder)
from train_throughput import add_workload_args, workload_encoder  # noqa: E402

from ag2jax.io import write_csv, write_json  # noqa: E402
from ag2jax.config import load_config  # noqa: E402

PARTS = ("physics", "render", "encoder", "visual", "residual")


def _median_s(fn, *args, repeats: int, trace_dir: str | None = None) -> float:
    """Compiles ``fn``, then throughput.py's median synchronised wall time (profiled if ``trace_dir``)."""
    jax.block_until_ready(fn(*args))  # compile
    if not trace_dir:
        return median_time(fn, *args, repeats=repeats)
    jax.profiler.start_trace(trace_dir, create_perfetto_trace=True)
    try:
        return median_time(fn, *args, repeats=repeats)
    finally:
        jax.profiler.stop_trace()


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

    return 1e3 * _median_s(run, state, acts, repeats=repeats, trace_dir=trace_dir) / steps


def breakdown(
    cfg, encoder, num_envs: int, steps: int, repeats: int, trace_dir: str | None = None
) -> dict:
    """ms per control step of each part (module doc); ``trace_dir``: profile the visual rollouts."""
    from ag2jax.api import build_env
    from ag2jax.vision.resnet import embed

    variables, enc_cfg = encoder
    visual_env, _ = build_env(cfg.replace(reward="shaped"), encoder)
    oracle_env, _ = build_env(cfg.replace(reward="oracle"))
    reward = visual_env.reward_fn
    states = jax.jit(jax.vmap(oracle_env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    render = jax.jit(lambda d: reward.renderer.render_batch(d, reward.camera).rgb)
    frames = render(states.pipeline_state)
    encode = jax.jit(lambda v, x: embed(v, x, enc_cfg))
    row = {
        "num_envs": num_envs,
        "physics": _rollout_ms(oracle_env, num_envs, steps, repeats),
        "render": 1e3 * _median_s(render, states.pipeline_state, repeats=repeats),
        "encoder": 1e3 * _median_s(encode, variables, frames, repeats=repeats),
        "visual": _rollout_ms(visual_env, num_envs, steps, repeats, trace_dir),
    }
    row["residual"] = row["visual"] - row["physics"] - row["render"] - row["encoder"]
    row["visual_env_sps"] = num_envs / row["visual"] * 1e3
    row["encoder_sps"] = num_envs / row["encoder"] * 1e3
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_workload_args(ap)
    ap.add_argument("--steps", type=int, default=10, help="env steps per timed rollout")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument(
        "--trace",
        default=None,
        metavar="DIR",
        help="profile the timed visual rollouts of the first env count into DIR "
        "(repeats x steps control steps; see benchmarks/trace_summary.py)",
    )
    ap.add_argument(
        "--quick", action="store_true", help="tiny CPU smoke run (4 envs, 32 px, ResNet18)"
    )
    a = ap.parse_args(argv)
    if a.quick:
        a.envs, a.image_size, a.depth, a.steps, a.repeats = "4", 32, 18, 2, 2
    encoder = workload_encoder(a)
    device = jax.devices()[0].device_kind
    cfg = load_config(
        a.task, "gpu" if not a.quick else "cpu", {"camera": a.camera, "image_size": a.image_size}
    )
    print(
        f"device: {device}; {a.task}/{a.camera}, {a.image_size} px, ResNet{encoder[1].depth} {encoder[1].dtype}, "
        f"{cfg.render_caster} caster",
        flush=True,
    )
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"step_breakdown{'_quick' if a.quick else ''}"
    rows = []
    for n in (int(x) for x in a.envs.split(",")):
        rows.append(
            {
                "device": device,
                "caster": cfg.render_caster,
                "image_size": a.image_size,
                **breakdown(cfg, encoder, n, a.steps, a.repeats, a.trace if not rows else None),
            }
        )
        print(
            {k: round(v, 3) if isinstance(v, float) else v for k, v in rows[-1].items()}, flush=True
        )
        write_csv(f"{stem}.csv", rows)
        write_json(f"{stem}.json", {"device": device, "rows": rows})
    print(
        "\n| envs | "
        + " | ".join(f"{p} (ms)" for p in PARTS)
        + " | visual env steps/s | encoder img/s |"
    )
    print("|---" * (len(PARTS) + 3) + "|")
    for r in rows:
        print(
            f"| {r['num_envs']} | "
            + " | ".join(f"{r[p]:.2f}" for p in PARTS)
            + f" | {r['visual_env_sps']:,.0f} | {r['encoder_sps']:,.0f} |"
        )
    print(f"\nwrote {stem}.csv and {stem}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
