"""Paper rows "Ours" (retargeted Franka) vs "Ours (Proxy)": per task, over the runs.

    python benchmarks/retarget_table.py --runs runs            # every RUN_DIR/proxy_trajectory.npz
    python benchmarks/retarget_table.py --quick                # scripted expert, pull_drawer/open_door

For each proxy trajectory (a training run's deterministic evaluation episode, 3 seeds x 3
cameras per task in the paper's protocol) the skill is retargeted to the Panda with mink
(`ag2jax.retarget`), replayed in MuJoCo and scored with the task's success predicate.
Columns: proxy successes, robot successes with the weld-at-closure grasp (the default,
documented in `ag2jax.retarget.replay`) and with a pure friction grasp, unreachable IK
targets and IK wall time per trajectory. Writes ``retarget_table.{md,csv,json}`` to --out.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ag2jax.io import write_csv, write_json  # noqa: E402

FIELDS = (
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


def evaluate(traj, run: str) -> dict:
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


def table(rows: list[dict]) -> str:
    lines = [
        "| Task | Runs | Ours (Proxy) | Ours (Franka, weld grasp) | Franka, friction grasp | "
        "Unreachable targets | IK time / trajectory (s) |",
        "|---" * 7 + "|",
    ]
    for t in dict.fromkeys(r["task"] for r in rows):
        rs = [r for r in rows if r["task"] == t]
        n = len(rs)
        s = lambda k: sum(r[k] for r in rs)  # noqa: E731
        lines.append(
            f"| {t} | {n} | {s('proxy_success')}/{n} | {s('robot_success')}/{n} | "
            f"{s('robot_success_friction')}/{n} | {s('unreachable')} | "
            f"{sum(r['ik_seconds'] for r in rs) / n:.3f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", default="runs", help="directory searched for */proxy_trajectory.npz")
    ap.add_argument("--tasks", default=None, help="comma-separated task filter")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="scripted-expert trajectories on pull_drawer and open_door (no runs needed)",
    )
    ap.add_argument("--out", default="benchmarks/results")
    a = ap.parse_args(argv)
    from ag2jax.retarget.trajectory import FILENAME, ProxyTrajectory, expert_trajectory

    want = set(a.tasks.split(",")) if a.tasks else None
    rows = []
    t0 = time.time()
    if a.quick:
        for name in sorted(want or {"pull_drawer", "open_door"}):
            rows.append(evaluate(expert_trajectory(name), "scripted-expert"))
    else:
        files = sorted(pathlib.Path(a.runs).glob(f"**/{FILENAME}"))
        if not files:
            raise SystemExit(
                f"no {FILENAME} under {a.runs} (train with ag2jax.train, or use --quick)"
            )
        for f in files:
            traj = ProxyTrajectory.load(f)
            if want is None or traj.task in want:
                rows.append(evaluate(traj, str(f.parent)))
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    md = table(rows) + (
        f"\n\nSource: {'scripted expert (--quick)' if a.quick else a.runs}; "
        f"total {time.time() - t0:.1f} s on CPU."
    )
    (out / "retarget_table.md").write_text(md + "\n")
    write_csv(out / "retarget_table.csv", rows, FIELDS)
    write_json(out / "retarget_table.json", rows)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
