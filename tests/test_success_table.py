"""Table I tabulation (benchmarks/success_table.py): counts, suite averages, --collect."""

from __future__ import annotations

import importlib.util
import json
import pathlib

import pytest

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "success_table.py"
_spec = importlib.util.spec_from_file_location("success_table", _PATH)
st = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(st)


def _run(root: pathlib.Path, task: str, suite: str, seed: int, cam: str, success: float) -> None:
    d = root / f"{task}-{cam}-s{seed}-shaped"
    d.mkdir(parents=True)
    (d / "summary.json").write_text(
        json.dumps(
            {
                "task": task,
                "suite": suite,
                "seed": seed,
                "camera": cam,
                "reward": "shaped",
                "success": success,
                "success_rate": success,
                "steps": 100,
            }
        )
    )


def test_collect_and_table(tmp_path):
    for seed, ok in enumerate((1.0, 1.0, 0.0)):
        _run(tmp_path, "pull_drawer", "partmanip", seed, "front", ok)
    _run(tmp_path, "open_door", "partmanip", 0, "left", 0.0)
    _run(tmp_path, "pick_up_cube", "maniskill", 0, "front", 1.0)
    (tmp_path / "unfinished").mkdir()  # no summary.json: not a finished run
    rows = st.collect(tmp_path)
    assert len(rows) == 5 and sum(r["success"] for r in rows) == 3
    assert len(st.collect(tmp_path, tasks=["pull_drawer"])) == 3
    assert len(st.collect(tmp_path, cameras=["left"])) == 1
    md = st.table(rows, "Ours")
    assert "| pull_drawer | PartManip | 2/3 | 66.7% |" in md
    # suite average over its tasks' rates: PartManip (2/3 + 0/1) / 2; overall over runs 3/5
    assert "| Ours | - | 100.0 | 33.3 | 60.0 |" in md
    assert st.main(["--collect", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "success_table_collected.md").is_file()
    with pytest.raises(SystemExit, match="no finished runs"):
        st.collect(tmp_path / "unfinished")
