"""Summarise a JAX profiler trace: GPU kernel time by kernel and by kind.

    python benchmarks/trace_summary.py TRACE_DIR [--top 25] [--steps N]

``TRACE_DIR`` is what ``jax.profiler.trace(dir, create_perfetto_trace=True)`` wrote (the
newest ``perfetto_trace.json.gz`` under it is read), e.g. from ``train_throughput.py --trace``
or ``step_breakdown.py --trace``. Kernels are the complete events on the device processes
(process name containing ``GPU``/``TPU``/``device``). Kinds: ``conv`` (cuDNN / implicit-GEMM
convolutions), ``gemm``, ``fusion`` (XLA loop/input fusions), ``copy`` (memcpy/memset/copy),
``other``. ``--steps``: divide by this many control steps to print ms per step. Prints
markdown tables and writes ``kernel_summary.json`` beside the trace.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ag2jax.io import write_json  # noqa: E402

KINDS = ("conv", "gemm", "fusion", "copy", "other")


def kernel_kind(name: str) -> str:
    n = name.lower()
    if "fusion" in n or n.startswith(
        ("loop_", "input_", "wrapped_")
    ):  # before conv: loop_convert_fusion
        return "fusion"
    if any(k in n for k in ("conv", "xmma", "cudnn", "implicit", "fprop", "dgrad", "wgrad")):
        return "conv"
    if any(k in n for k in ("gemm", "cublas", "matmul", "dot")):
        return "gemm"
    if any(k in n for k in ("memcpy", "memset", "copy")):
        return "copy"
    return "other"


def find_trace(path: pathlib.Path) -> pathlib.Path:
    if path.is_file():
        return path
    found = sorted(path.rglob("perfetto_trace.json.gz"), key=lambda p: p.stat().st_mtime)
    if not found:
        raise FileNotFoundError(
            f"no perfetto_trace.json.gz under {path} (trace with create_perfetto_trace=True)"
        )
    return found[-1]


def summarize(path: pathlib.Path) -> dict:
    """{'total_us', 'span_us', 'by_kind': {kind: us}, 'by_kernel': [(name, kind, us, count)]}."""
    with gzip.open(path, "rt") as f:
        data = json.load(f)
    events = data["traceEvents"] if isinstance(data, dict) else data
    device_pids = {
        e["pid"]
        for e in events
        if e.get("ph") == "M"
        and e.get("name") == "process_name"
        and any(k in e["args"].get("name", "") for k in ("GPU", "TPU", "device"))
    }
    per = collections.defaultdict(lambda: [0.0, 0])
    spans = []
    for e in events:
        if e.get("ph") == "X" and e.get("pid") in device_pids:
            per[e["name"]][0] += float(e.get("dur", 0.0))
            per[e["name"]][1] += 1
            spans.append((float(e["ts"]), float(e["ts"]) + float(e.get("dur", 0.0)), e["name"]))
    if not per:
        raise ValueError(f"{path} has no device kernel events (was it traced on a GPU?)")
    spans.sort()
    t0, t1 = spans[0][0], max(s[1] for s in spans)
    gaps, end, last = [], spans[0][1], spans[0][2]  # idle time between busy intervals (any stream)
    for s, e, name in spans[1:]:
        if s > end:
            gaps.append((s - end, end - t0, last, name))
        if e > end:
            end, last = e, name
    by_kind = dict.fromkeys(KINDS, 0.0)
    rows = []
    for name, (us, n) in per.items():
        k = kernel_kind(name)
        by_kind[k] += us
        rows.append((name, k, us, n))
    rows.sort(key=lambda r: -r[2])
    gaps.sort(key=lambda g: -g[0])
    return {
        "trace": str(path),
        "total_us": sum(by_kind.values()),
        "span_us": t1 - t0,
        "idle_us": sum(g[0] for g in gaps),
        "idle_over_1ms_us": sum(g[0] for g in gaps if g[0] > 1e3),
        "gaps_over_1ms": sum(g[0] > 1e3 for g in gaps),
        "gaps": len(gaps),
        "idle_by_gap_size_us": {
            f"<={hi:g}us": sum(g[0] for g in gaps if lo < g[0] <= hi)
            for lo, hi in ((0, 10), (10, 100), (100, 1e3), (1e3, 1e12))
        },
        "by_kind": by_kind,
        "by_kernel": rows,
        "largest_gaps": [dict(zip(("us", "at_us", "after", "before"), g)) for g in gaps[:20]],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("trace", type=pathlib.Path)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument(
        "--steps", type=int, default=0, help="control steps in the trace (0: print totals)"
    )
    a = ap.parse_args(argv)
    path = find_trace(a.trace)
    s = summarize(path)
    div, unit = (a.steps * 1e3, "ms/step") if a.steps else (1e3, "ms")
    print(
        f"# {path}\nkernel time {s['total_us'] / div:.2f} {unit} over a span of {s['span_us'] / div:.2f} {unit}"
    )
    print(
        f"device idle {s['idle_us'] / div:.2f} {unit} in {s['gaps']} gaps "
        f"({s['gaps_over_1ms']} gaps > 1 ms: {s['idle_over_1ms_us'] / div:.2f} {unit})"
    )
    print(
        "idle by gap size: "
        + ", ".join(f"{k} {v / div:.2f}" for k, v in s["idle_by_gap_size_us"].items())
    )
    print(
        "\n| largest idle gaps (ms) | at (ms) | after kernel | before kernel |\n|---|---|---|---|"
    )
    for g in s["largest_gaps"][:10]:
        print(
            f"| {g['us'] / 1e3:.2f} | {g['at_us'] / 1e3:.1f} | {g['after'][:50]} | {g['before'][:50]} |"
        )
    print(f"\n| kind | {unit} | share |\n|---|---|---|")
    for k, us in s["by_kind"].items():
        print(f"| {k} | {us / div:.3f} | {us / s['total_us']:.1%} |")
    print(f"\n| kernel | kind | {unit} | calls |\n|---|---|---|---|")
    for name, k, us, n in s["by_kernel"][: a.top]:
        print(f"| {name[:90]} | {k} | {us / div:.3f} | {n} |")
    out = path.parent / "kernel_summary.json"
    write_json(
        out,
        {**s, "by_kernel": [dict(zip(("name", "kind", "us", "calls"), r)) for r in s["by_kernel"]]},
    )
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
