"""GPU kernel time of a JAX profiler trace, by kernel and by kind, and the device's idle gaps.

Kernels are the complete (``ph == "X"``) events of the device processes (process name holding
``GPU``/``TPU``/``device``). Kinds: ``conv`` (cuDNN / implicit-GEMM convolutions), ``gemm``,
``fusion`` (XLA loop/input fusions), ``copy`` (memcpy/memset/copy), ``other``. An idle gap is
a stretch of the trace's span covered by no kernel on any stream: with busy intervals sorted by
start, a gap opens where an interval starts after the furthest end seen so far, so kernels
overlapping on two streams leave none.
"""

from __future__ import annotations

import collections
import gzip
import json
import pathlib
from typing import Any

KINDS = ("conv", "gemm", "fusion", "copy", "other")


def kernel_kind(name: str) -> str:
    """The kind (module docstring) of a kernel, from its name."""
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
    """``path`` if a file, else the newest ``perfetto_trace.json.gz`` below it."""
    if path.is_file():
        return path
    found = sorted(path.rglob("perfetto_trace.json.gz"), key=lambda p: p.stat().st_mtime)
    if not found:
        raise FileNotFoundError(
            f"no perfetto_trace.json.gz under {path} (trace with create_perfetto_trace=True)"
        )
    return found[-1]


def summarize(path: pathlib.Path) -> dict[str, Any]:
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


def report(s: dict[str, Any], top: int = 25, steps: int = 0) -> str:
    """Markdown of a :func:`summarize` result; times in ms, or ms per control step when
    ``steps`` (the number of control steps the trace covers) is given."""
    div, unit = (steps * 1e3, "ms/step") if steps else (1e3, "ms")
    lines = [
        f"# {s['trace']}",
        f"kernel time {s['total_us'] / div:.2f} {unit} "
        f"over a span of {s['span_us'] / div:.2f} {unit}",
        f"device idle {s['idle_us'] / div:.2f} {unit} in {s['gaps']} gaps "
        f"({s['gaps_over_1ms']} gaps > 1 ms: {s['idle_over_1ms_us'] / div:.2f} {unit})",
        "idle by gap size: "
        + ", ".join(f"{k} {v / div:.2f}" for k, v in s["idle_by_gap_size_us"].items()),
        "",
        "| largest idle gaps (ms) | at (ms) | after kernel | before kernel |",
        "|---|---|---|---|",
    ]
    for g in s["largest_gaps"][:10]:
        lines.append(
            f"| {g['us'] / 1e3:.2f} | {g['at_us'] / 1e3:.1f} | {g['after'][:50]} "
            f"| {g['before'][:50]} |"
        )
    lines += ["", f"| kind | {unit} | share |", "|---|---|---|"]
    for k, us in s["by_kind"].items():
        lines.append(f"| {k} | {us / div:.3f} | {us / s['total_us']:.1%} |")
    lines += ["", f"| kernel | kind | {unit} | calls |", "|---|---|---|---|"]
    for name, k, us, n in s["by_kernel"][:top]:
        lines.append(f"| {name[:90]} | {k} | {us / div:.3f} | {n} |")
    return "\n".join(lines)


def as_json(s: dict[str, Any]) -> dict[str, Any]:
    """:func:`summarize`'s result with each kernel row as a dict (for ``kernel_summary.json``)."""
    kernels = [dict(zip(("name", "kind", "us", "calls"), r)) for r in s["by_kernel"]]
    return {**s, "by_kernel": kernels}
