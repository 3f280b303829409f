"""Time to success of finished (or cut) training runs, from their own files.

    python benchmarks/time_to_success.py benchmarks/results/h200_2026-12-24_s24/runs \
        --out benchmarks/results/h200_2026-12-24_s24/time_to_success

For each run directory found under the arguments (a folder holding ``metrics.csv``, written
by ``ag2jax train`` at every evaluation): the first env step at which the evaluation success
(stochastic policy, the evaluation envs) reached each ``--levels`` value, and the run's
elapsed seconds then (``elapsed_s``: from the run's start, its compile included), the last
evaluation's step and success, and, when the run finished (``summary.json``), its final
success over the evaluation episodes and the deterministic policy's. The task, camera, seed
and device come from ``summary.json`` or ``config.json``. Writes
``time_to_success.{md,csv,json}`` to --out; a level never reached is empty (null).
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

from ag2jax.eval import bench
from ag2jax.io import markdown_table, read_float_csv


def run_dirs(paths: list[str]) -> list[pathlib.Path]:
    """Every directory holding a ``metrics.csv`` at or under ``paths``, sorted."""
    found: set[pathlib.Path] = set()
    for p in map(pathlib.Path, paths):
        if not p.exists():
            raise SystemExit(f"error: {p} does not exist")
        found |= {
            m.parent for m in ([p / "metrics.csv"] if p.is_file() else p.rglob("metrics.csv"))
        }
    return sorted(d for d in found if (d / "metrics.csv").is_file())


def _about(d: pathlib.Path) -> dict[str, Any]:
    for name in ("summary.json", "config.json"):
        if (d / name).is_file():
            s = json.loads((d / name).read_text())
            task = s.get("task")
            task = task.get("name") if isinstance(task, dict) else task
            return {"task": task, "camera": s.get("camera"), "seed": s.get("seed")}
    return {"task": None, "camera": None, "seed": None}


def time_to_success(d: pathlib.Path, levels: list[float]) -> dict[str, Any]:
    """One row: ``d``'s first steps / seconds at each success level, last and final success."""
    rows = [r for r in read_float_csv(d / "metrics.csv") if r["success"] == r["success"]]
    try:
        name = str(d.resolve().relative_to(pathlib.Path.cwd()))
    except ValueError:  # outside the working directory
        name = str(d)
    out: dict[str, Any] = {"run": name, **_about(d)}
    for level in levels:
        hit = next((r for r in rows if r["success"] >= level), None)
        out[f"steps_to_{level:g}"] = None if hit is None else int(hit["step"])
        out[f"s_to_{level:g}"] = None if hit is None else round(hit["elapsed_s"], 1)
    out["last_step"] = int(rows[-1]["step"]) if rows else None
    out["last_success"] = round(rows[-1]["success"], 3) if rows else None
    summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").is_file() else {}
    out["final_success"] = summary.get("success_rate")
    out["deterministic"] = summary.get("deterministic_success")
    out["device"] = summary.get("device")
    return out


def main() -> None:
    ap = bench.parser(__doc__)
    ap.add_argument("runs", nargs="+", help="run directories or folders of them")
    ap.add_argument("--levels", default="0.5,0.9", help="evaluation success levels")
    bench.add_common_args(ap, quick_help="(no effect: reads files only)", out_default=None)
    a = ap.parse_args()
    levels = [float(x) for x in a.levels.split(",") if x]
    rows = [time_to_success(d, levels) for d in run_dirs(a.runs)]
    if not rows:
        raise SystemExit(f"error: no metrics.csv under {', '.join(a.runs)}")
    fields = list(rows[0])
    md = markdown_table(fields, [["" if r[f] is None else r[f] for f in fields] for r in rows])
    bench.write_table(pathlib.Path(a.out) / "time_to_success", rows, fields=fields, markdown=md)
    print(md)


if __name__ == "__main__":
    main()
