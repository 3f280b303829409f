"""Per run of run.sh: evaluation success, mean return, the deterministic evaluation episode's
object start / end position, its largest distance from the start, the control steps attached (phase 1).
Usage: python summarise.py /tmp/s33/free > summary.md"""

import json
import pathlib
import sys

import numpy as np

root = pathlib.Path(sys.argv[1])
print("| task | condition | success (16 stochastic) | deterministic | mean return | object start -> end (m) | max travel (m) | steps attached |")
print("|---|---|---|---|---|---|---|---|")
for d in sorted(root.glob("*/*-front-s0-shaped")):
    if not (d / "summary.json").exists():
        continue
    s = json.loads((d / "summary.json").read_text())
    t = np.load(d / "proxy_trajectory.npz")
    p = t["object_pos"]
    travel = float(np.max(np.linalg.norm(p - p[0], axis=-1)))
    att = int(np.sum(t["phase"] > 0.5))
    cond = d.parent.name[len(s["task"]) + 1 :]
    det = s.get("deterministic_success")
    fmt = lambda v: "(" + ", ".join(f"{x:.2f}" for x in v) + ")"  # noqa: E731
    print(
        f"| {s['task']} | {cond} | {s['successes']}/{s['episodes']} | {det} | "
        f"{s['mean_return']:.1f} | {fmt(p[0])} -> {fmt(p[-1])} | {travel:.2f} | {att} |"
    )
