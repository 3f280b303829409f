"""Paper Table I: successes per task over (seed, camera) runs, suite and overall averages.

    python benchmarks/success_table.py --tasks pull_drawer,open_door --seeds 3 --cameras front,left,right
    python benchmarks/success_table.py --tasks pull_drawer --seeds 1 --cameras front --quick
    python benchmarks/success_table.py --collect runs          # table of finished run directories

Each (task, seed, camera) is trained with ``ag2jax.train`` and counted a success when its
deterministic evaluation episode succeeds (``summary.json['success']``); a task's entry is
``successes / (seeds x cameras)`` (out of 9 for 3 seeds x 3 cameras, as in the paper).
Suite averages are over the tasks of the suite that were run; "overall" is over all runs.
The paper's rows are printed beside ours. Writes ``success_table.csv`` (one row per run) and
``success_table.md``. ``--collect DIR`` trains nothing: it reads every ``DIR/*/summary.json``
(runs of ``ag2jax train``, e.g. made on another machine) and tabulates those.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ag2jax.io import write_csv  # noqa: E402

SUITES = ("frankakitchen", "maniskill", "partmanip")
SUITE_TITLES = {
    "frankakitchen": "FrankaKitchen",
    "maniskill": "ManiSkill",
    "partmanip": "PartManip",
}
# Ag2Manip paper, Table I (success rate %, overall and, for "Ours", per suite).
PAPER = [
    ("Ours (paper)", {"frankakitchen": 88.9, "maniskill": 65.3, "partmanip": 79.6}, 78.7),
    ("Ours (Proxy) (paper)", {}, 85.7),
    ("w/o Rew.Shp. (paper)", {}, 67.6),
    ("w/o Act.Repr. (paper)", {}, 43.5),
    ("R3M (paper)", {}, 11.1),
    ("VIP (paper)", {}, 12.0),
    ("Eureka (paper)", {}, 18.5),
]
QUICK = dict(
    num_envs=8,
    unroll_length=10,
    batch_size=8,
    num_minibatches=2,
    num_updates_per_batch=2,
    num_timesteps=1600,
    num_checkpoints=2,
    num_eval_envs=4,
    eval_episodes=4,
    video_size=32,
    image_size=32,
)


def quick_encoder(out: pathlib.Path) -> pathlib.Path:
    """A random-init ResNet18 (32 px) for --quick smoke runs, so no pretraining is needed."""
    import jax

    from ag2jax.vision.resnet import EncoderConfig, init_encoder, save_encoder

    path = out / "quick_encoder"
    if not (path / "encoder_config.json").is_file():
        cfg = EncoderConfig(depth=18, embed_dim=128, dtype="float32")
        save_encoder(path, init_encoder(cfg, jax.random.PRNGKey(0), 32), cfg)
    return path


def table(rows: list[dict], label: str) -> str:
    """Markdown: per-task successes, then our suite averages beside the paper's rows."""
    tasks = sorted({r["task"] for r in rows}, key=lambda t: [r["task"] for r in rows].index(t))
    lines = ["| Task | Suite | Successes | Rate |", "|---|---|---|---|"]
    per_task = {}
    for t in tasks:
        rs = [r for r in rows if r["task"] == t]
        k = sum(int(r["success"]) for r in rs)
        per_task[t] = (rs[0]["suite"], k / len(rs))
        lines.append(
            f"| {t} | {SUITE_TITLES.get(rs[0]['suite'], rs[0]['suite'])} | {k}/{len(rs)} | {100 * k / len(rs):.1f}% |"
        )
    suite = {s: [v for (ss, v) in per_task.values() if ss == s] for s in SUITES}
    ours = {s: 100 * sum(v) / len(v) for s, v in suite.items() if v}
    overall = 100 * sum(int(r["success"]) for r in rows) / len(rows)
    lines += [
        "",
        "| Method | " + " | ".join(SUITE_TITLES[s] for s in SUITES) + " | Overall |",
        "|---" * (len(SUITES) + 2) + "|",
    ]
    fmt = lambda d, s: f"{d[s]:.1f}" if s in d else "-"  # noqa: E731
    lines.append(f"| {label} | " + " | ".join(fmt(ours, s) for s in SUITES) + f" | {overall:.1f} |")
    for name, suites, ov in PAPER:
        lines.append(f"| {name} | " + " | ".join(fmt(suites, s) for s in SUITES) + f" | {ov:.1f} |")
    lines.append(
        f"\nOurs: {len(rows)} runs over {len(tasks)} task(s); the paper used 3 seeds x 3 cameras "
        "on all tasks, so partial subsets are not directly comparable."
    )
    return "\n".join(lines)


def collect(
    root: pathlib.Path, tasks: list[str] | None = None, cameras: list[str] | None = None
) -> list[dict]:
    """One table row per finished run directory ``root/*/summary.json`` (sorted by name)."""
    import json

    rows = []
    for f in sorted(root.glob("*/summary.json")):
        s = json.loads(f.read_text())
        if (tasks and s["task"] not in tasks) or (cameras and s["camera"] not in cameras):
            continue
        rows.append(
            {
                "task": s["task"],
                "suite": s["suite"],
                "seed": s["seed"],
                "camera": s["camera"],
                "reward": s["reward"],
                "success": int(s["success"] > 0.5),
                "success_rate": s["success_rate"],
                "steps": s["steps"],
                "run_dir": str(f.parent),
            }
        )
    if not rows:
        raise SystemExit(f"no finished runs (*/summary.json) under {root}")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cameras", default="front,left,right")
    ap.add_argument("--reward", default="shaped", choices=("shaped", "similarity", "oracle"))
    ap.add_argument("--profile", default="cpu", choices=("cpu", "gpu"))
    ap.add_argument("--encoder", default=None)
    ap.add_argument("--out", default="benchmarks/results")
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
        "--quick", action="store_true", help="tiny CPU smoke runs (not meaningful numbers)"
    )
    a = ap.parse_args(argv)
    if a.collect:
        rows = collect(
            pathlib.Path(a.collect),
            a.tasks.split(",") if a.tasks else None,
            a.cameras.split(",") if a.cameras != "front,left,right" else None,
        )
        return write(
            rows,
            pathlib.Path(a.out),
            "success_table_collected",
            f"Ours (ag2jax, {', '.join(sorted({r['reward'] for r in rows}))})",
        )
    from ag2jax import tasks as tasks_lib
    from ag2jax.api import train
    from ag2jax.config import load_config
    from ag2jax.cli.train import parse_sets
    from ag2jax.tasks.config import CAMERA_NAMES

    names = a.tasks.split(",") if a.tasks else list(tasks_lib.names())
    cams = a.cameras.split(",")
    for c in cams:
        if c not in CAMERA_NAMES:
            raise SystemExit(f"unknown camera {c!r}; valid: {list(CAMERA_NAMES)}")
    for t in names:
        tasks_lib.get(t)  # fail fast on unknown task names
    if a.seeds < 1:
        raise SystemExit("--seeds must be >= 1")
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.quick and not a.encoder and a.reward != "oracle":
        a.encoder = str(quick_encoder(out))
        print(f"--quick: random-init ResNet18 encoder {a.encoder} (smoke run only, not a result)")
    rows = []
    for t in names:
        for seed in range(a.seeds):
            for cam in cams:
                over = {
                    "camera": cam,
                    "seed": seed,
                    "reward": a.reward,
                    "out_dir": a.runs or str(out / "runs"),
                }
                if a.encoder:
                    over["encoder"] = a.encoder
                if a.quick:
                    over.update(QUICK)
                if a.steps:
                    over["num_timesteps"] = a.steps
                over.update(parse_sets(a.set))
                res = train(load_config(t, a.profile, over))
                s = res.summary
                rows.append(
                    {
                        "task": t,
                        "suite": s["suite"],
                        "seed": seed,
                        "camera": cam,
                        "reward": a.reward,
                        "success": int(s["success"] > 0.5),
                        "success_rate": s["success_rate"],
                        "steps": s["steps"],
                        "run_dir": s["run_dir"],
                    }
                )
                print(
                    f"== {t} seed {seed} camera {cam}: {'success' if rows[-1]['success'] else 'failure'} "
                    f"(stochastic success rate {s['success_rate']:.2f})"
                )
    return write(
        rows,
        out,
        f"success_table{'_quick' if a.quick else ''}",
        f"Ours (ag2jax, {a.reward}{', quick' if a.quick else ''})",
    )


def write(rows: list[dict], out: pathlib.Path, name: str, label: str) -> int:
    out.mkdir(parents=True, exist_ok=True)
    stem = out / name
    write_csv(f"{stem}.csv", rows)
    md = table(rows, label)
    pathlib.Path(f"{stem}.md").write_text(md + "\n")
    print(md)
    print(f"wrote {stem}.csv and {stem}.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
