"""Still frames' A/B: visual-reward runs with every frame embedded (``still_frame_chunks=0``)
against runs that skip the frames equal to the env's previous one (``ag2jax.rl.still_frames``).

    python benchmarks/still_frames.py --profile gpu --encoder DIR --tasks pull_drawer \
        --chunks 0,8 --out benchmarks/results/<card>_<date>/still_frames

Each (task, chunks) is one ``ag2jax.train`` run (front camera, seed 0 unless given; the
profile's budget unless --steps) in ``OUT/runs/k<chunks>/``; a run with its ``summary.json``
is read back, not trained again. Per run: training env steps/s (median over its epochs after
the first, which compiles), the training episodes' share of frames embedded (first and last
epoch, mean), the run's seconds, the evaluation success (stochastic, at the end) and the
deterministic policy's, the first env step with success >= 0.9. Same seed, same encoder, the
same S_t up to float noise (which PPO amplifies: the runs' successes are two samples, not one),
so the speed is the difference. Writes ``still_frames.{md,csv,json}``.
"""

from __future__ import annotations

import json
import pathlib
import statistics
from typing import Any

from ag2jax.eval import bench
from ag2jax.io import read_float_csv

FIELDS = [
    "task",
    "chunks",
    "sps",
    "embedded_first",
    "embedded_last",
    "embedded_mean",
    "wall_s",
    "success",
    "deterministic",
    "steps_to_0.9",
]


def row(run: pathlib.Path, task: str, chunks: int) -> dict[str, Any]:
    """The table's row of a finished run directory."""
    rows = read_float_csv(run / "metrics.csv")
    summary = json.loads((run / "summary.json").read_text())
    sps = [r["sps"] for r in rows[2:] if r["sps"] == r["sps"]] or [rows[-1]["sps"]]
    emb = [r.get("embedded", float("nan")) for r in rows[1:]]
    emb = [e for e in emb if e == e]
    hit = next((r for r in rows if r["success"] >= 0.9), None)
    return {
        "task": task,
        "chunks": chunks,
        "sps": round(statistics.median(sps)),
        "embedded_first": round(emb[0], 3) if emb else None,
        "embedded_last": round(emb[-1], 3) if emb else None,
        "embedded_mean": round(statistics.fmean(emb), 3) if emb else None,
        "wall_s": round(summary["wall_s"], 1),
        "success": summary["success_rate"],
        "deterministic": summary.get("deterministic_success"),
        "steps_to_0.9": None if hit is None else int(hit["step"]),
    }


def main() -> None:
    ap = bench.parser(__doc__)
    ap.add_argument("--tasks", default="pull_drawer", help="comma-separated task names")
    ap.add_argument("--chunks", default="0,8", help="still_frame_chunks values (0: every frame)")
    ap.add_argument("--profile", default="gpu", choices=("cpu", "gpu"))
    ap.add_argument("--encoder", required=True, help="the reward's encoder directory")
    ap.add_argument("--steps", type=int, default=None, help="env steps per run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--camera", default="front")
    bench.add_common_args(ap, quick_help="(no effect)", out_default=None)
    a = ap.parse_args()
    from ag2jax import train
    from ag2jax.config import load_config

    out = pathlib.Path(a.out)
    table = []
    for task in [t for t in a.tasks.split(",") if t]:
        for k in bench.csv_ints(a.chunks):
            runs = out / "runs" / f"k{k}"
            run = runs / f"{task}-{a.camera}-s{a.seed}-shaped"
            if not (run / "summary.json").is_file():
                over = {"camera": a.camera, "seed": a.seed, "encoder": a.encoder}
                over |= {"still_frame_chunks": k, "out_dir": str(runs)}
                over |= {"num_timesteps": a.steps} if a.steps else {}
                run = train(load_config(task, a.profile, over)).run_dir
            table.append(row(run, task, k))
            md = bench.write_rows(
                out / "still_frames", table, FIELDS, meta={"device": bench.device_card()}
            )
            print(md, flush=True)


if __name__ == "__main__":
    main()
