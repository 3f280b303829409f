"""The shared result writers (strict JSON, CSV cells, atomic replace) and the benchmark harness
(ag2jax.eval.bench: table writer, median timer, CLI options; ag2jax.eval.suite: stage runner)."""

from __future__ import annotations

import csv
import json
import math

import pytest

from ag2jax.io import json_safe, markdown_table, write_csv, write_json


def _strict_load(path):
    def reject(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(path.read_text(), parse_constant=reject)


def test_json_non_finite_becomes_null_everywhere(tmp_path):
    obj = {
        "device": "cpu",
        "rows": [{"a": 1.5, "b": float("nan")}, {"a": float("inf"), "b": (2.0, -math.inf)}],
        "meta": {"x": float("-inf"), "n": 3, "s": "nan"},
    }
    got = _strict_load(write_json(tmp_path / "r.json", obj))
    assert got == {
        "device": "cpu",
        "rows": [{"a": 1.5, "b": None}, {"a": None, "b": [2.0, None]}],
        "meta": {"x": None, "n": 3, "s": "nan"},
    }
    # the caller's object is not modified
    assert math.isnan(obj["rows"][0]["b"])


def test_json_safe_keeps_finite_values_and_types():
    assert json_safe([0.0, -1e300, 7, True, None, "x"]) == [0.0, -1e300, 7, True, None, "x"]


def test_csv_header_missing_and_extra_keys(tmp_path):
    rows = [{"a": 1, "b": float("nan")}, {"a": 2}]
    p = write_csv(tmp_path / "r.csv", rows)
    with p.open() as f:
        got = list(csv.DictReader(f))
    assert got == [{"a": "1", "b": "nan"}, {"a": "2", "b": ""}]
    with pytest.raises(ValueError):  # a key outside the default header is not dropped silently
        write_csv(tmp_path / "bad.csv", [{"a": 1}, {"a": 2, "c": 3}])
    p = write_csv(tmp_path / "sel.csv", [{"a": 1, "c": 3}], fields=("a", "b"))
    assert p.read_text().splitlines() == ["a,b", "1,"]
    with pytest.raises(ValueError, match="no rows"):
        write_csv(tmp_path / "empty.csv", [])


def test_failed_write_keeps_previous_file(tmp_path):
    p = write_json(tmp_path / "r.json", {"ok": 1})
    with pytest.raises(TypeError):
        write_json(p, {"bad": object()})
    assert _strict_load(p) == {"ok": 1}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r.json"]  # no temporary file left behind


def test_written_files_get_umask_permissions(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        p = write_json(tmp_path / "r.json", [1])
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == 0o644


# ----------------------------------------------------------------------------- the harness
def test_write_table_files_and_json_shape(tmp_path):
    from ag2jax.eval import bench

    rows = [{"a": 1, "b": float("nan")}]
    paths = bench.write_table(tmp_path / "t", rows, markdown="| a |\n")
    assert [p.name for p in paths] == ["t.csv", "t.json", "t.md"]
    assert _strict_load(paths[1]) == [{"a": 1, "b": None}]
    assert paths[2].read_text() == "| a |\n"
    paths = bench.write_table(tmp_path / "m", rows, fields=("a",), meta={"device": "cpu"})
    assert _strict_load(paths[1]) == {"device": "cpu", "rows": [{"a": 1, "b": None}]}
    assert paths[0].read_text().splitlines() == ["a", "1"] and len(paths) == 2


def test_write_rows_writes_the_fields_markdown_and_returns_it(tmp_path):
    from ag2jax.eval import bench

    rows = [{"a": 1, "b": 2.5, "c": "x"}, {"a": 3, "b": 4.0, "c": "y"}]
    md = bench.write_rows(tmp_path / "r", rows, ("b", "a"), note="on cpu", meta={"k": 1})
    assert md == (tmp_path / "r.md").read_text().rstrip("\n")
    assert md.splitlines()[0].split("|")[1:3] == [" b ", " a "] and md.endswith("\n\non cpu")
    assert "x" not in md and len(md.splitlines()) == 6  # header, rule, 2 rows, blank, note
    assert (tmp_path / "r.csv").read_text().splitlines() == ["b,a", "2.5,1", "4.0,3"]
    assert _strict_load(tmp_path / "r.json") == {"k": 1, "rows": rows}


def test_median_time_blocks_and_takes_the_median():
    import jax.numpy as jnp

    from ag2jax.eval import bench

    calls = []

    def fn(x):
        calls.append(x)
        return jnp.ones(3) * x

    assert bench.median_time(fn, 2.0, repeats=3, warmup=2) >= 0.0
    assert calls == [2.0] * 5


def test_common_args():
    import argparse

    from ag2jax.eval import bench

    ap = argparse.ArgumentParser()
    bench.add_common_args(ap, trace_help="profile")
    a = ap.parse_args(["--quick", "--trace", "/tmp/t"])
    assert a.quick and a.trace == "/tmp/t" and a.out == bench.DEFAULT_OUT
    ap = argparse.ArgumentParser()
    bench.add_common_args(ap, out_default=None)
    with pytest.raises(SystemExit):
        ap.parse_args([])
    assert not hasattr(ap.parse_args(["--out", "x"]), "trace")


def test_stage_runner_runs_skips_and_stops_on_budget(tmp_path):
    """A stage that fits runs; one whose estimate does not fit is skipped; one that overruns
    is stopped at the deadline; the summary is written as it goes."""
    import sys
    import time

    from ag2jax.eval.suite import Runner, Skip, Stage

    def py(code):
        return lambda d: [[sys.executable, "-c", code, str(d)]]

    def nothing(d):
        raise Skip("nothing to do")

    write = "import pathlib, sys; (pathlib.Path(sys.argv[1]) / 'r.txt').write_text('ok')"
    stages = [
        Stage("fits", 1, py(write)),
        Stage("too_long", 1000, py("pass")),
        Stage("empty", 1, nothing),
        Stage("fails", 1, py("raise SystemExit(3)")),
        Stage("hangs", 1, py("import time; time.sleep(60)")),
    ]
    t0 = time.monotonic()
    rows = Runner(tmp_path, budget_s=6, echo=False).run(stages)
    assert time.monotonic() - t0 < 30
    assert [(r["stage"], r["status"]) for r in rows] == [
        ("fits", "ok"),
        ("too_long", "skipped"),
        ("empty", "skipped"),
        ("fails", "failed"),
        ("hangs", "timeout"),
    ]
    assert (tmp_path / "fits" / "r.txt").read_text() == "ok"
    assert rows[3]["rc"] == 3 and rows[2]["note"] == "nothing to do"
    assert "| hangs | timeout |" in (tmp_path / "summary.md").read_text()
    assert "skip too_long" in (tmp_path / "run_all.log").read_text()
    assert _strict_load(tmp_path / "summary.json")[0]["stage"] == "fits"


def test_torn_last_csv_row_is_dropped_with_a_warning(tmp_path):
    """A kill during a metrics write leaves at most a torn last row: resume drops it, saying so."""
    from ag2jax.io import read_float_csv

    p = tmp_path / "metrics.csv"
    for torn in ("16000,", "16"):
        p.write_text(f"step,reward\n0,1.0\n8000,0.5\n{torn}")
        said: list[str] = []
        rows = read_float_csv(p, warn=said.append)
        assert [r["step"] for r in rows] == [0.0, 8000.0] and "torn last row" in said[0]
    p.write_text("step,reward\n0,x\n8000,0.5\n")
    with pytest.raises(ValueError, match="line 2 is not a row of numbers"):
        read_float_csv(p)


def test_markdown_table_has_a_header_a_rule_and_one_line_per_row():
    md = markdown_table(("task", "wall_s"), [["pull_drawer", 1.5], ["open_door", None]])
    assert md.splitlines() == [
        "| task | wall_s |",
        "|---|---|",
        "| pull_drawer | 1.5 |",
        "| open_door | None |",
    ]
    assert markdown_table(("a",), []) == "| a |\n|---|"


def test_cache_reuse_refuses_thresholds_that_are_not_seconds(tmp_path):
    import scripts

    with pytest.raises(SystemExit, match="--thresholds: comma-separated seconds, got 'x,0'"):
        scripts.load("cache_reuse").main(["--thresholds", "x,0", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())  # refused before anything was written


# a fresh interpreter that records every attempt to import torch (not installed here: the
# finder only notes the attempt; where torch is installed, tensorboardX loads it at import)
_RECORD_TORCH = """
import sys
class Finder:
    seen = []
    def find_spec(self, name, path=None, target=None):
        if name == "torch":
            Finder.seen.append(name)
        return None
sys.meta_path.insert(0, Finder())
"""


def _torch_attempts(body: str, tmp_path) -> list[str]:
    import subprocess
    import sys

    code = _RECORD_TORCH + body + "\nprint(Finder.seen)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    return eval(out.stdout.strip().splitlines()[-1])


def test_summary_writer_does_not_import_torch(tmp_path):
    # the plain import tries torch: the condition the helper avoids
    assert _torch_attempts("import tensorboardX", tmp_path) == ["torch"]
    body = (
        "from ag2jax.io import summary_writer\nw = summary_writer('tb')\nw.add_scalar('x', 1.0, 1)"
    )
    body += "\nw.close()\nassert 'torch' not in sys.modules"
    assert _torch_attempts(body, tmp_path) == []
    assert list((tmp_path / "tb").iterdir()), "the writer wrote no event file"
    # a later import of torch is not blocked: it reaches the finders as usual
    assert _torch_attempts(
        body + "\ntry:\n    import torch\nexcept ImportError:\n    pass", tmp_path
    ) == ["torch"]
