"""The retargeting rows: "Ours" (the retargeted Panda) vs "Ours (Proxy)", per task.

Each proxy trajectory is retargeted to the Panda (`ag2jax.retarget`), replayed in MuJoCo
with the friction grasp (the default, `ag2jax.retarget.replay`: success within the time
limit, no unreachable IK target and no arm-scene collision before it) and with the labelled
weld-at-closure option; a trajectory with no robot plan is a failure row with its reason.
"""

from __future__ import annotations

import pathlib
import statistics
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

RETARGET_FIELDS = (
    "task",
    "run",
    "proxy_success",
    "robot_success",
    "robot_success_weld",
    "collisions",
    "unreachable",
    "ik_seconds",
    "ik_steps",
    "max_pos_residual_mm",
    "max_rot_residual_rad",
    "band_time_s",  # friction replay: first entry into the success band (None: never)
    "time_limit_s",
    "error",  # why no robot plan exists (no reachable base placement, no grasp that fits)
)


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

    try:
        p = retarget(traj)
    except ValueError as e:  # no reachable base placement or no feasible grasp: a failure
        row = dict.fromkeys(RETARGET_FIELDS, 0)
        row.update(task=traj.task, run=run, proxy_success=int(traj.proxy_success))
        return row | {"band_time_s": None, "time_limit_s": None, "error": str(e)}
    fric, weld = replay(p), replay(p, grasp_mode="weld")
    return {
        "task": traj.task,
        "run": run,
        "proxy_success": int(traj.proxy_success),
        "robot_success": int(fric.success),
        "robot_success_weld": int(weld.success),
        "collisions": int(fric.collision is not None),
        "unreachable": len(p.ik.failures),
        "ik_seconds": round(p.ik.seconds, 4),
        "ik_steps": len(p.targets),
        "max_pos_residual_mm": round(1e3 * float(p.ik.pos_residual.max()), 3),
        "max_rot_residual_rad": round(float(p.ik.rot_residual.max()), 4),
        "band_time_s": None if fric.band_time is None else round(fric.band_time, 3),
        "time_limit_s": round(p.time_limit, 3),
        "error": "",
    }


def retarget_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: per task, proxy vs robot successes (the default friction grasp, and the
    labelled weld option), replays where the arm hit the scene, unreachable IK targets and
    the mean IK wall time per trajectory."""
    lines = [
        "| Task | Runs | Ours (Proxy) | Ours (Panda, friction grasp) | Panda, weld grasp "
        "(option) | Arm hit the scene | Unreachable targets | Object in band at (s, median; "
        "limit) | IK time / trajectory (s) |",
        "|---" * 9 + "|",
    ]
    summed = [k for k in RETARGET_FIELDS[2:] if k not in ("band_time_s", "time_limit_s", "error")]
    for t in dict.fromkeys(r["task"] for r in rows):
        rs = [r for r in rows if r["task"] == t]
        n = len(rs)
        total = {k: sum(r[k] for r in rs) for k in summed}
        times = [r["band_time_s"] for r in rs if r.get("band_time_s") is not None]
        when = f"{statistics.median(times):.2f}" if times else "never"
        limit = max((r["time_limit_s"] for r in rs if r["time_limit_s"]), default=None)
        errors = sorted({r["error"] for r in rs if r.get("error")})
        lines.append(
            f"| {t} | {n} | {total['proxy_success']}/{n} | {total['robot_success']}/{n} | "
            f"{total['robot_success_weld']}/{n} | {total['collisions']}/{n} | "
            f"{total['unreachable']} | {when} ({len(times)}/{n} runs; "
            f"{'-' if limit is None else f'{limit:.2f}'}) | {total['ik_seconds'] / n:.3f} |"
            + "".join(f" no plan: {e}" for e in errors)
        )
    return "\n".join(lines)
