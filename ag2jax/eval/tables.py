"""Paper Table I (policy success) and the retargeting rows ("Ours" on the Panda vs "Ours (Proxy)").

Table I. A run is one (task, seed, camera) trained with ``ag2jax.train``; it is a success
(s_r = 1) when its deterministic evaluation episode succeeds (``summary.json['success']``).
With R_t the runs of task t and T_s the tasks of suite s that were run:

    rate_t = sum_{r in R_t} s_r / |R_t|                 (out of 9 for 3 seeds x 3 cameras)
    suite_s = mean_{t in T_s} rate_t,     overall = sum_r s_r / (number of runs)

so the overall figure weighs tasks by their run count, as the paper's average over all runs.

Retargeting. Each proxy trajectory is retargeted to the Panda (`ag2jax.retarget`), replayed in
MuJoCo with the weld-at-closure grasp (the default, `ag2jax.retarget.replay`) and with
friction only, and scored with the task's success predicate.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ag2jax.eval.paper import SUITE_TITLES, SUITES, TABLE1

# --quick training overrides for success-table smoke runs: the smallest PPO that still runs
# every stage (rollout, update, checkpoint, evaluation, video) in seconds on a CPU. Its
# successes mean nothing. (The config tree in experiments/ is meant to hold this profile.)
RETARGET_FIELDS = (
    "task",
    "run",
    "proxy_success",
    "robot_success",
    "robot_success_friction",
    "unreachable",
    "ik_seconds",
    "ik_steps",
    "max_pos_residual_mm",
    "max_rot_residual_rad",
)


# ----------------------------------------------------------------------------- Table I
def quick_encoder(out: pathlib.Path) -> pathlib.Path:
    """A random-init ResNet18 (32 px) saved under ``out`` for --quick runs, so no pretraining
    is needed; reused when already there."""
    import jax

    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import EncoderConfig, init_encoder

    path = pathlib.Path(out) / "quick_encoder"
    if not (path / "encoder_config.json").is_file():
        cfg = EncoderConfig(depth=18, embed_dim=128, dtype="float32")
        save_encoder(path, init_encoder(cfg, jax.random.PRNGKey(0), 32), cfg)
    return path


def run_row(summary: Mapping[str, Any], run_dir: str | pathlib.Path) -> dict[str, Any]:
    """The table row of one finished run from its ``summary.json`` contents."""
    s = summary
    return {
        "task": s["task"],
        "suite": s["suite"],
        "seed": s["seed"],
        "camera": s["camera"],
        "reward": s["reward"],
        "success": int(s["success"] > 0.5),
        "success_rate": s["success_rate"],
        "steps": s["steps"],
        "run_dir": str(run_dir),
    }


def collect(
    root: pathlib.Path, tasks: Sequence[str] | None = None, cameras: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """One row per finished run directory ``root/*/summary.json`` (sorted by name), optionally
    only of ``tasks`` / ``cameras``; ``SystemExit`` if there is none."""
    rows = []
    for f in sorted(pathlib.Path(root).glob("*/summary.json")):
        s = json.loads(f.read_text())
        if (tasks and s["task"] not in tasks) or (cameras and s["camera"] not in cameras):
            continue
        rows.append(run_row(s, f.parent))
    if not rows:
        raise SystemExit(f"no finished runs (*/summary.json) under {root}")
    return rows


def success_rates(rows: Sequence[Mapping[str, Any]]) -> tuple[dict, dict, float]:
    """``({task: (suite, successes, runs)}, {suite: %}, overall %)`` (module docstring);
    tasks in first-seen order, suites only where a task of theirs was run."""
    per_task: dict[str, tuple[str, int, int]] = {}
    for r in rows:
        suite, k, n = per_task.get(r["task"], (r["suite"], 0, 0))
        per_task[r["task"]] = (suite, k + int(r["success"]), n + 1)
    rates = {s: [k / n for ss, k, n in per_task.values() if ss == s] for s in SUITES}
    suites = {s: 100 * sum(v) / len(v) for s, v in rates.items() if v}
    overall = 100 * sum(int(r["success"]) for r in rows) / len(rows)
    return per_task, suites, overall


def success_table(rows: Sequence[Mapping[str, Any]], label: str) -> str:
    """Markdown: per-task successes, then our suite averages beside the paper's rows."""
    per_task, ours, overall = success_rates(rows)
    lines = ["| Task | Suite | Successes | Rate |", "|---|---|---|---|"]
    for t, (suite, k, n) in per_task.items():
        title = SUITE_TITLES.get(suite, suite)
        lines.append(f"| {t} | {title} | {k}/{n} | {100 * k / n:.1f}% |")
    lines += [
        "",
        "| Method | " + " | ".join(SUITE_TITLES[s] for s in SUITES) + " | Overall |",
        "|---" * (len(SUITES) + 2) + "|",
    ]

    def row(name: str, suites: Mapping[str, float], ov: float) -> str:
        cells = (f"{suites[s]:.1f}" if s in suites else "-" for s in SUITES)
        return f"| {name} | " + " | ".join(cells) + f" | {ov:.1f} |"

    lines.append(row(label, ours, overall))
    lines += [row(name, suites, ov) for name, suites, ov in TABLE1]
    lines.append(
        f"\nOurs: {len(rows)} runs over {len(per_task)} task(s); the paper used 3 seeds x 3 "
        "cameras on all tasks, so partial subsets are not directly comparable."
    )
    return "\n".join(lines)


# ----------------------------------------------------------------------------- retargeting
def proxy_trajectories(
    root: str | pathlib.Path, tasks: Iterable[str] | None = None
) -> list[tuple[Any, str]]:
    """``(ProxyTrajectory, run dir)`` of every ``root/**/proxy_trajectory.npz`` (sorted),
    optionally only of ``tasks``; ``SystemExit`` if there is no such file."""
    from ag2jax.retarget.trajectory import FILENAME, ProxyTrajectory

    want = set(tasks) if tasks else None
    files = sorted(pathlib.Path(root).glob(f"**/{FILENAME}"))
    if not files:
        raise SystemExit(f"no {FILENAME} under {root} (train with ag2jax.train, or use --quick)")
    out = [(ProxyTrajectory.load(f), str(f.parent)) for f in files]
    return [(t, run) for t, run in out if want is None or t.task in want]


def retarget_row(traj: Any, run: str) -> dict[str, Any]:
    """Retargets ``traj`` (a `ProxyTrajectory`), replays it with both grasps; the row."""
    from ag2jax.retarget.replay import replay
    from ag2jax.retarget.retarget import retarget

    p = retarget(traj)
    weld, fric = replay(p), replay(p, grasp_mode="friction")
    return {
        "task": traj.task,
        "run": run,
        "proxy_success": int(traj.proxy_success),
        "robot_success": int(weld.success),
        "robot_success_friction": int(fric.success),
        "unreachable": len(p.ik.failures),
        "ik_seconds": round(p.ik.seconds, 4),
        "ik_steps": len(p.targets),
        "max_pos_residual_mm": round(1e3 * float(p.ik.pos_residual.max()), 3),
        "max_rot_residual_rad": round(float(p.ik.rot_residual.max()), 4),
    }


def retarget_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: per task, proxy vs robot successes (both grasps), unreachable IK targets and
    the mean IK wall time per trajectory."""
    lines = [
        "| Task | Runs | Ours (Proxy) | Ours (Franka, weld grasp) | Franka, friction grasp | "
        "Unreachable targets | IK time / trajectory (s) |",
        "|---" * 7 + "|",
    ]
    for t in dict.fromkeys(r["task"] for r in rows):
        rs = [r for r in rows if r["task"] == t]
        n = len(rs)
        total = {k: sum(r[k] for r in rs) for k in RETARGET_FIELDS[2:]}
        lines.append(
            f"| {t} | {n} | {total['proxy_success']}/{n} | {total['robot_success']}/{n} | "
            f"{total['robot_success_friction']}/{n} | {total['unreachable']} | "
            f"{total['ik_seconds'] / n:.3f} |"
        )
    return "\n".join(lines)
