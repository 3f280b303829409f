"""Paper Table I: successes per task over (seed, camera) runs, suite and overall averages.

    python benchmarks/success_table.py --tasks pull_drawer,open_door --cameras front,left,right
    python benchmarks/success_table.py --tasks pull_drawer --seeds 1 --cameras front --quick
    python benchmarks/success_table.py --collect runs    # table of finished run directories

Each (task, seed, camera) is trained with ``ag2jax.train``; counting and averaging are in
`ag2jax.eval.tables` (a task's entry is ``successes / (seeds x cameras)``, out of 9 for 3
seeds x 3 cameras as in the paper). The paper's rows are printed beside ours. Writes
``success_table.{csv,json,md}`` (one row per run; rewritten after every run, so a call cut
short keeps the table of the finished runs). ``--collect DIR`` trains nothing: it reads
every ``DIR/*/summary.json`` (runs of ``ag2jax train``, e.g. made on another machine),
keeps those matching ``--agent/--reward/--encoder`` and tabulates them as
``success_table_collected.*``. Runs of different agents, rewards or encoders are separate
rows of the table ("Ours (Proxy)", "w/o Rew.Shp. (Proxy)", "w/o Act.Repr.", ...), never
pooled; "Ours" (the Panda) appears for runs trained with ``--set retarget=true``.
``--variants K`` also evaluates each trained policy (its deterministic episode) on the
held-out variants 0..K-1 of its task (``ag2jax.tasks.variant``: sizes, placement, colours
and cameras perturbed): the rows get ``variants`` and ``variant_success`` (solved / K) and
the markdown a "..., held-out variants" row group counted per variant. Policies are never
trained on variants.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from collections.abc import Callable
from typing import Any

from ag2jax.eval import bench, tables

ALL_CAMERAS = "front,left,right"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = bench.parser(__doc__)
    ap.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    ap.add_argument("--seeds", type=int, default=3, help="number of seeds per task and camera")
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. + seeds - 1")
    ap.add_argument("--cameras", default=ALL_CAMERAS)
    ap.add_argument(
        "--reward",
        default=None,
        choices=("shaped", "similarity", "oracle"),
        help="reward of the runs (default: shaped); with --collect: only runs of this reward",
    )
    ap.add_argument(
        "--agent",
        default=None,
        choices=("proxy", "franka", "franka_ee"),
        help="agent of the runs (default: proxy); with --collect: only runs of this agent",
    )
    ap.add_argument("--profile", default="cpu", choices=("cpu", "gpu"))
    ap.add_argument(
        "--encoder",
        default=None,
        help="encoder directory (default: the profile's default encoder); '{family}' in it is "
        "replaced by each task's family (leave-family-out encoders); with --collect: only its "
        "runs",
    )
    ap.add_argument(
        "--allow-seen-families",
        action="store_true",
        help="train with an encoder that saw the task's family (or of unknown demo families): "
        "an ablation, labelled 'in-domain demos' / 'unknown demos' in the table; without it "
        "such an encoder is refused",
    )
    ap.add_argument("--steps", type=int, default=None, help="env steps per run (profile default)")
    ap.add_argument(
        "--runs",
        default=None,
        metavar="DIR",
        help="parent of the run directories (default: OUT/runs)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a TrainConfig / PPO field for every run (as `ag2jax train --set`)",
    )
    ap.add_argument(
        "--collect",
        default=None,
        metavar="DIR",
        help="train nothing: tabulate the finished runs DIR/*/summary.json",
    )
    ap.add_argument(
        "--variants",
        type=int,
        default=0,
        metavar="K",
        help="also evaluate each trained policy on the held-out variants 0..K-1 of its task "
        "(ag2jax.tasks.variant): a variant_success column and '..., held-out variants' rows "
        "(proxy agent only; not with --collect)",
    )
    bench.add_common_args(ap, quick_help="tiny CPU smoke runs (not meaningful numbers)")
    a = ap.parse_args(argv)
    if a.variants < 0:
        ap.error("--variants must be >= 0")
    if a.variants and a.collect:
        ap.error("--variants evaluates trained policies: not with --collect (no params kept)")
    if a.variants and (a.agent or "proxy") != "proxy":
        ap.error("--variants needs the proxy agent (the Franka's placement is per registered task)")
    return a


def task_encoder(a: argparse.Namespace, task: str) -> str | None:
    """The encoder of ``task``'s runs (`ag2jax.eval.encoders.encoder_for_task`: one that never
    saw the task's family unless --allow-seen-families); None for the oracle reward."""
    from ag2jax.eval.encoders import encoder_for_task
    from ag2jax.pipeline import default_paths

    if a.reward == "oracle":
        return None
    template = a.encoder or str(default_paths(a.profile)["encoder"])
    try:
        return str(encoder_for_task(task, template, a.allow_seen_families or a.quick))
    except ValueError as e:
        raise SystemExit(str(e)) from None


def variant_success(cfg: Any, result: Any, k: int) -> float:
    """The fraction of the held-out variants 0..k-1 of ``cfg.task`` on which the trained
    policy's deterministic episode succeeds (``result``: `ag2jax.api.TrainResult`)."""
    from ag2jax.api import build_eval_env
    from ag2jax.eval.policy import evaluate
    from ag2jax.tasks import variant

    if cfg.agent != "proxy":
        raise SystemExit(f"--variants needs the proxy agent, not {cfg.agent!r} (set by --set?)")
    wins = 0
    for v in range(k):
        env = build_eval_env(cfg.replace(task=variant(cfg.task.name, v)))
        ev, _ = evaluate(env, result.make_policy, result.params, cfg.eval_episodes, cfg.seed + 1)
        wins += int(ev["deterministic_success"] > 0.5)
        print(f"   variant {v}: {'success' if ev['deterministic_success'] > 0.5 else 'failure'}")
    return wins / k


def train_runs(
    a: argparse.Namespace, out: pathlib.Path, done: Callable[[list[dict]], None]
) -> list[dict]:
    """Trains every (task, seed, camera) of the arguments; one table row per run, passed to
    ``done(rows so far)`` after each run."""
    from ag2jax import tasks as tasks_lib
    from ag2jax.api import train
    from ag2jax.cli.train import parse_sets
    from ag2jax.config import load_config, smoke_overrides
    from ag2jax.tasks.config import CAMERA_NAMES

    names = a.tasks.split(",") if a.tasks else list(tasks_lib.names())
    cams = a.cameras.split(",")
    for c in cams:
        if c not in CAMERA_NAMES:
            raise SystemExit(f"unknown camera {c!r}; valid: {list(CAMERA_NAMES)}")
    for t in names:
        tasks_lib.get(t)  # fail fast on unknown task names
    if a.seeds < 1 or a.first_seed < 0:
        raise SystemExit("--seeds must be >= 1 and --first-seed >= 0")
    out.mkdir(parents=True, exist_ok=True)
    if a.quick and not a.encoder and a.reward != "oracle":  # None: shaped
        a.encoder = str(tables.quick_encoder(out))
        print(f"--quick: random-init ResNet18 encoder {a.encoder} (smoke run only, not a result)")
    encoders = {t: task_encoder(a, t) for t in names}  # refused before any training
    rows = []
    for t in names:
        for seed in range(a.first_seed, a.first_seed + a.seeds):
            for cam in cams:
                over = {"camera": cam, "seed": seed, "reward": a.reward or "shaped"}
                over["agent"] = a.agent or "proxy"
                over["out_dir"] = a.runs or str(out / "runs")
                if encoders[t]:
                    over["encoder"] = encoders[t]
                if a.quick:
                    over.update(smoke_overrides())
                if a.steps:
                    over["num_timesteps"] = a.steps
                over.update(parse_sets(a.set))
                cfg = load_config(t, a.profile, over)
                res = train(cfg)
                s = res.summary
                rows.append(tables.run_row(s, s["run_dir"]))
                print(
                    f"== {t} seed {seed} camera {cam}: "
                    f"{'success' if rows[-1]['success'] else 'failure'} "
                    f"(stochastic success rate {s['success_rate']:.2f})"
                )
                if a.variants:
                    rows[-1]["variants"] = a.variants
                    rows[-1]["variant_success"] = variant_success(cfg, res, a.variants)
                done(rows)
    return rows


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    out = pathlib.Path(a.out)
    if a.collect:
        from ag2jax.eval.encoders import task_path

        cams = a.cameras.split(",") if a.cameras != ALL_CAMERAS else None
        fixed = a.encoder and "{family}" not in a.encoder
        rows = tables.collect(
            pathlib.Path(a.collect),
            a.tasks.split(",") if a.tasks else None,
            cams,
            agent=a.agent,
            reward=a.reward,
            encoder=str(pathlib.Path(a.encoder).resolve()) if fixed else None,
        )
        if a.encoder and not fixed:  # a per-family template: each task's own encoder
            rows = [r for r in rows if r["encoder"] == str(task_path(a.encoder, r["task"]))]
        name = "success_table_collected"
    else:
        name = f"success_table{'_quick' if a.quick else ''}"
    note = "quick: not a result" if a.quick else ""

    def write(rows: list[dict]) -> str:  # after every run: a session cut short keeps its table
        md = tables.success_table(rows, note)
        bench.write_table(out / name, rows, markdown=md)
        return md

    md = write(rows if a.collect else train_runs(a, out, write))
    print(md)
    print(f"wrote {out / name}.csv, .json and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
