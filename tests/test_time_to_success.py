"""benchmarks/time_to_success.py on run files written by hand."""

import json

import scripts


def _run(d, rows, summary=None):
    d.mkdir(parents=True)
    lines = ["step,reward,train_success,success,progress,sps,elapsed_s"]
    lines += [f"{s},1.0,0.5,{ok},0.5,1000.0,{t}" for s, ok, t in rows]
    (d / "metrics.csv").write_text("\n".join(lines) + "\n")
    about = {"task": "pull_drawer", "camera": "front", "seed": 0}
    (d / "summary.json").write_text(json.dumps({**about, **(summary or {})}))


def test_first_steps_at_each_level_last_and_final_success(tmp_path):
    """The first evaluation at or over each level gives its step and seconds; a level never
    reached is empty; a NaN evaluation row is skipped; the final success is the summary's."""
    tts = scripts.load("time_to_success")
    rows = [(0, "nan", 40.0), (100, 0.2, 50.0), (200, 0.6, 60.0), (300, 0.95, 70.0)]
    _run(tmp_path / "a", rows, {"success_rate": 1.0, "deterministic_success": 1.0})
    _run(tmp_path / "runs" / "b", [(0, 0.0, 5.0), (100, 0.3, 9.0)])
    found = tts.run_dirs([str(tmp_path)])
    assert [d.name for d in found] == ["a", "b"]
    a, b = (tts.time_to_success(d, [0.5, 0.9]) for d in found)
    assert (a["steps_to_0.5"], a["s_to_0.5"], a["steps_to_0.9"], a["s_to_0.9"]) == (
        200,
        60.0,
        300,
        70.0,
    )
    assert a["final_success"] == 1.0 and a["last_step"] == 300 and a["task"] == "pull_drawer"
    assert b["steps_to_0.5"] is None and b["last_success"] == 0.3 and b["final_success"] is None
