"""Agent removal of a demo set on worker threads or worker processes, alone or beside a thread
that traces (what the cold start's compile does beside it).

    python benchmarks/removal_workers.py --out benchmarks/results/cpu_<date>/removal_workers

Renders ``--clips`` out-of-domain demo clips at 128 px (`ag2jax.data.demos`, the gpu profile's
frames), then removes the agent as `ag2jax.data.preprocess.preprocess` does (their rendered masks:
agent removal + PNG writing, what `make train`'s chain runs) with ``--workers`` workers, in four
conditions interleaved ``--repeats`` times: ``threads`` / ``processes`` (the writer's pool for
a ``process_safe`` mask source), ``alone`` / ``beside`` a thread tracing pull_drawer's env step
in a loop (``jax.make_jaxpr``). Checks that every condition writes the same PNG bytes. Writes
``removal_workers.{md,csv,json}`` to --out: the median seconds per condition.
"""

from __future__ import annotations

import pathlib
import shutil
import statistics
import tempfile
import time

from ag2jax.eval import bench

FIELDS = ("pool", "condition", "workers", "clips", "repeats", "seconds")


def _remove(demos: pathlib.Path, out: pathlib.Path, workers: int, pool: str, beside: bool) -> float:
    """Seconds of one agent removal of ``demos`` into ``out`` (what
    `ag2jax.data.preprocess.preprocess` runs) with ``pool`` workers: the writer's processes
    for the folder mask source, threads for the same source marked not ``process_safe``; a
    tracing thread beside it if ``beside``."""
    from ag2jax.data.dataset_writer import write_dataset
    from ag2jax.data.mask_sources import FolderMaskSource
    from ag2jax.data.readers import open_clips

    class ThreadsOnly(FolderMaskSource):
        process_safe = False

    source = (FolderMaskSource if pool == "processes" else ThreadsOnly)(demos / "masks")
    shutil.rmtree(out, ignore_errors=True)
    with bench.tracing_beside(beside):
        t0 = time.perf_counter()
        clips = open_clips(str(demos / "videos"), resolution=128, max_frames=48, workers=workers)
        write_dataset(clips, source, out, 128, workers=workers)
        return time.perf_counter() - t0


def main() -> None:
    ap = bench.parser(__doc__)
    ap.add_argument("--clips", type=int, default=48)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    bench.add_common_args(ap, quick_help="8 clips, one repeat")
    a = ap.parse_args()
    clips, repeats = (8, 1) if a.quick else (a.clips, a.repeats)
    from ag2jax.data import demos

    conds = [(p, c) for p in ("threads", "processes") for c in ("alone", "beside")]
    times: dict[tuple[str, str], list[float]] = {k: [] for k in conds}
    out = pathlib.Path(a.out)
    with tempfile.TemporaryDirectory() as d:
        root = pathlib.Path(d)
        demos.make_demos(root / "demos", "gpu", clips=clips, log=None, workers=a.workers)
        pngs = {}
        for r in range(repeats):
            for p, c in conds:
                dst = root / f"{p}_{c}"
                times[p, c].append(_remove(root / "demos", dst, a.workers, p, c == "beside"))
                pngs[p, c] = [f.read_bytes() for f in sorted((dst / "clips").rglob("*.png"))]
                print(f"[removal_workers] repeat {r + 1} {p} {c}: {times[p, c][-1]:.2f} s")
            if len({tuple(v) for v in pngs.values()}) != 1:
                raise SystemExit("the conditions wrote different datasets")
            rows = [
                {"pool": p, "condition": c, "workers": a.workers, "clips": clips,
                 "repeats": len(v), "seconds": round(statistics.median(v), 2)}
                for (p, c), v in times.items() if v
            ]  # fmt: skip
            meta = {"device": bench.device_card()}
            md = bench.write_rows(out / "removal_workers", rows, FIELDS, meta=meta)
    print(md)


if __name__ == "__main__":
    main()
