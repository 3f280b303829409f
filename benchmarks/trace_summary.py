"""Summarise a JAX profiler trace: GPU kernel time by kernel and by kind, idle gaps.

    python benchmarks/trace_summary.py TRACE_DIR [--top 25] [--steps N]

``TRACE_DIR`` is what ``jax.profiler.trace(dir, create_perfetto_trace=True)`` wrote (the
newest ``perfetto_trace.json.gz`` under it is read), e.g. from ``train_throughput.py --trace``
or ``step_breakdown.py --trace``. Kinds and gaps: `ag2jax.eval.trace`. ``--steps``: divide by
this many control steps to print ms per step. Prints markdown tables and writes
``kernel_summary.json`` beside the trace.
"""

from __future__ import annotations

import pathlib
import sys

from ag2jax.eval import bench, trace
from ag2jax.io import write_json


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    ap.add_argument("trace", type=pathlib.Path)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument(
        "--steps", type=int, default=0, help="control steps in the trace (0: print totals)"
    )
    a = ap.parse_args(argv)
    path = trace.find_trace(a.trace)
    s = trace.summarize(path)
    print(trace.report(s, a.top, a.steps))
    out = write_json(path.parent / "kernel_summary.json", trace.as_json(s))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
