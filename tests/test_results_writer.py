"""The shared benchmark result writer: strict JSON, CSV cells, atomic replace."""

from __future__ import annotations

import csv
import json
import math

import pytest

from ag2jax.io import json_safe, write_csv, write_json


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
