"""ag2jax.eval.trace on a synthetic perfetto trace (no profiler, no GPU)."""

import gzip
import json

import pytest

from ag2jax.eval import trace as ts


def _write(path, events):
    path.mkdir(parents=True, exist_ok=True)
    with gzip.open(path / "perfetto_trace.json.gz", "wt") as f:
        json.dump({"traceEvents": events}, f)


def test_kernel_time_kinds_and_idle_gaps(tmp_path):
    gpu = {"ph": "M", "pid": 7, "name": "process_name", "args": {"name": "/device:GPU:0"}}
    host = {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "/host:CPU"}}

    def k(ts, dur, name, tid=1):
        return {"ph": "X", "pid": 7, "tid": tid, "ts": ts, "dur": dur, "name": name}

    _write(
        tmp_path / "plugins" / "profile" / "run",
        [
            gpu,
            host,
            {"ph": "X", "pid": 1, "tid": 1, "ts": 0, "dur": 1e6, "name": "python"},  # host: ignored
            k(0, 100, "sm90_xmma_fprop_implicit_gemm_bf16"),
            k(100, 30, "loop_maximum_fusion_1"),
            k(130, 20, "loop_convert_fusion"),  # a fusion, although its name has "conv"
            k(120, 60, "Memset 3", tid=2),  # overlaps on another stream: no gap
            k(2180, 20, "nvjet_sm90_tst_256x128"),  # 2 ms idle before it
            k(2205, 5, "cutlass_gemm_bf16"),  # 5 us idle before it
        ],
    )
    s = ts.summarize(ts.find_trace(tmp_path))
    assert s["total_us"] == pytest.approx(235)
    assert s["span_us"] == pytest.approx(2210)
    assert s["by_kind"] == {"conv": 100, "gemm": 5, "fusion": 50, "copy": 60, "other": 20}
    assert s["gaps"] == 2 and s["gaps_over_1ms"] == 1
    assert s["idle_us"] == pytest.approx(2005) and s["idle_over_1ms_us"] == pytest.approx(2000)
    assert s["largest_gaps"][0]["after"] == "Memset 3" and s["largest_gaps"][0][
        "at_us"
    ] == pytest.approx(180)
    assert ts.kernel_kind("loop_convert_fusion") == "fusion"
    assert [r[0] for r in s["by_kernel"]][:2] == ["sm90_xmma_fprop_implicit_gemm_bf16", "Memset 3"]
    md = ts.report(s, top=3, steps=2)
    assert "kernel time 0.12 ms/step over a span of 1.10 ms/step" in md
    assert "| conv | 0.050 | 42.6% |" in md and md.count("| sm90_") == 1
    assert ts.as_json(s)["by_kernel"][0] == {
        "name": "sm90_xmma_fprop_implicit_gemm_bf16",
        "kind": "conv",
        "us": 100.0,
        "calls": 1,
    }


def test_a_trace_without_device_kernels_or_files_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no perfetto_trace.json.gz"):
        ts.find_trace(tmp_path)
    _write(
        tmp_path,
        [
            {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "/host:CPU"}},
            {"ph": "X", "pid": 1, "tid": 1, "ts": 0, "dur": 5, "name": "python"},
        ],
    )
    with pytest.raises(ValueError, match="no device kernel events"):
        ts.summarize(ts.find_trace(tmp_path))
