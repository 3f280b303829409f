"""Paper rows "Ours" (retargeted Franka) vs "Ours (Proxy)": per task, over the runs.

    python benchmarks/retarget_table.py --runs runs   # every RUN_DIR/proxy_trajectory.npz
    python benchmarks/retarget_table.py --quick       # scripted expert, pull_drawer + open_door

For each proxy trajectory (a training run's deterministic evaluation episode, 3 seeds x 3
cameras per task in the paper's protocol; ``--quick --tasks A,B``: the scripted expert of
those tasks) the skill is retargeted to the Panda with mink, replayed and scored
(`ag2jax.eval.robot_table`). Columns: proxy successes, robot successes with the friction grasp
within the time limit (the default; an arm-scene collision or an unreachable IK target before
the success is a failure), with the labelled weld-at-closure option, replays where the arm hit
the scene, unreachable IK targets, when the object entered its band (median over the runs
that got there, and the limit), IK wall time per trajectory, and the reason when a trajectory
has no robot plan. Writes ``retarget_table.{md,csv,json}`` to --out.
"""

from __future__ import annotations

import pathlib
import sys
import time

from ag2jax.eval import bench, robot_table

QUICK_TASKS = ("open_door", "pull_drawer")  # one drawer, one hinged door: both grasp paths


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    ap.add_argument("--runs", default="runs", help="directory searched for */proxy_trajectory.npz")
    ap.add_argument("--tasks", default=None, help="comma-separated task filter")
    bench.add_common_args(
        ap, quick_help="scripted-expert trajectories on pull_drawer and open_door (no runs needed)"
    )
    a = ap.parse_args(argv)
    from ag2jax.retarget.trajectory import expert_trajectory

    want = a.tasks.split(",") if a.tasks else None
    t0 = time.time()
    if a.quick:
        trajs = [(expert_trajectory(t), "scripted-expert") for t in sorted(want or QUICK_TASKS)]
    else:
        trajs = robot_table.proxy_trajectories(a.runs, want)
    rows = [robot_table.retarget_row(traj, run) for traj, run in trajs]
    md = robot_table.retarget_table(rows) + (
        f"\n\nSource: {'scripted expert (--quick)' if a.quick else a.runs}; "
        f"total {time.time() - t0:.1f} s on CPU."
    )
    bench.write_table(
        pathlib.Path(a.out) / "retarget_table",
        rows,
        fields=robot_table.RETARGET_FIELDS,
        markdown=md,
    )
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
