"""Table I tabulation (ag2jax.eval.tables): counts, suite averages, collecting runs."""

from __future__ import annotations

import json
import pathlib

import pytest

from ag2jax.eval import bench, tables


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
    rows = tables.collect(tmp_path)
    assert len(rows) == 5 and sum(r["success"] for r in rows) == 3
    assert len(tables.collect(tmp_path, tasks=["pull_drawer"])) == 3
    assert len(tables.collect(tmp_path, cameras=["left"])) == 1
    md = tables.success_table(rows, "Ours")
    assert "| pull_drawer | PartManip | 2/3 | 66.7% |" in md
    # suite average over its tasks' rates: PartManip (2/3 + 0/1) / 2; overall over runs 3/5
    assert "| Ours | - | 100.0 | 33.3 | 60.0 |" in md
    # the paper's rows follow ours
    assert "| Ours (paper) | 88.9 | 65.3 | 79.6 | 78.7 |" in md
    paths = bench.write_table(tmp_path / "out" / "success_table_collected", rows, markdown=md)
    assert [p.name for p in paths] == [
        "success_table_collected.csv",
        "success_table_collected.json",
        "success_table_collected.md",
    ]
    assert json.loads(paths[1].read_text())[0]["run_dir"].endswith("open_door-left-s0-shaped")
    with pytest.raises(SystemExit, match="no finished runs"):
        tables.collect(tmp_path / "unfinished")


def test_quick_profile_is_a_valid_training_config():
    from ag2jax.config import load_config, smoke_overrides

    quick = smoke_overrides()  # the config tree's smoke section, used by --quick
    cfg = load_config("pull_drawer", "cpu", quick)
    assert cfg.ppo.num_envs == quick["num_envs"] == 8 and cfg.image_size == 32
