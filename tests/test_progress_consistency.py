"""Spearman rank correlation (scipy-free) and the Table II progress-consistency pipeline."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scripts

from ag2jax.eval import progress as pc


def test_rankdata_averages_ties():
    np.testing.assert_array_equal(pc.rankdata([10, 20, 20, 5]), [2.0, 3.5, 3.5, 1.0])
    np.testing.assert_array_equal(pc.rankdata([1, 1, 1]), [2.0, 2.0, 2.0])


def test_spearman_hand_computed():
    assert pc.spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert pc.spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # ranks x = (1,2,3,4,5), y = (2,1,4,3,5): d^2 sum = 4 -> rho = 1 - 6*4/(5*24) = 0.8
    assert pc.spearman([1, 2, 3, 4, 5], [2, 1, 4, 3, 5]) == pytest.approx(0.8)
    # ties: y ranks (1.5, 1.5, 3, 4); x ranks (1,2,3,4) -> cov/(sd sd) = 4.5 / sqrt(5 * 4.5)
    assert pc.spearman([1, 2, 3, 4], [7, 7, 8, 9]) == pytest.approx(4.5 / np.sqrt(5 * 4.5))
    # monotone transforms do not change rho
    x = np.random.default_rng(0).normal(size=20)
    y = x + np.random.default_rng(1).normal(size=20)
    assert pc.spearman(x, y) == pytest.approx(pc.spearman(np.exp(x), y**3 + 0 * y))
    assert np.isnan(pc.spearman([1, 2, 3], [5, 5, 5]))
    with pytest.raises(ValueError, match="equal length"):
        pc.spearman([1, 2], [1, 2, 3])


FRAMES = dict(resolution=32, n_traj=2, stride=5)  # one render of pull_drawer for the module


@pytest.fixture(scope="module")
def frames_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("frames")


def test_pipeline_on_one_task(frames_cache):
    # raw pixels as the "encoder": finite, and the distance to the goal image must shrink as
    # the expert opens the drawer, so rho must be clearly positive
    pixels = lambda im: im.reshape(len(im), -1).astype(np.float64)  # noqa: E731
    cache = frames_cache
    args = dict(**FRAMES, log=None, cache=cache)
    rows = pc.evaluate(["pull_drawer"], {"pixels": pixels}, **args)
    assert [p.name for p in cache.iterdir()] == ["pull_drawer-r32-n2-s5.npz"]
    # from the cache: the same frames, so the same rows
    again = pc.evaluate(["pull_drawer"], {"pixels": pixels}, **args)
    assert again == rows
    assert len(rows) == 2 and {r["encoder"] for r in rows} == {"pixels"}
    for r in rows:
        assert -1.0 <= r["rho"] <= 1.0 and r["frames"] == 15
        assert r["rho"] > 0.5
        assert r["expert_progress"] > 0.5, "the scripted expert should move the drawer"
    table = pc.markdown(rows, ["partmanip"])
    assert "pixels (measured here)" in table and "0.740" in table
    seen = [{**r, "encoder": "seen", "demos": "in-domain"} for r in rows]  # the ablation's rows
    assert "| seen (in-domain demos; measured here) |" in pc.markdown(rows + seen, ["partmanip"])


def test_reference_encoders_embed():
    encs = pc.load_encoders(None, random_depth=18, resolution=32)
    images = np.random.default_rng(0).integers(0, 255, (4, 32, 32, 3), dtype=np.uint8)
    z = encs["random"](images)
    assert z.shape[0] == 4 and np.all(np.isfinite(z)) and np.ptp(z, axis=0).max() > 0
    np.testing.assert_array_equal(encs["pixels"](images), images.reshape(4, -1).astype(np.float32))
    for name in pc.RESERVED:
        with pytest.raises(ValueError, match="reserved"):
            pc.load_encoders(f"{name}=/nowhere", random_depth=18, resolution=32)


def test_script_keeps_rows_and_resumes(frames_cache, tmp_path, monkeypatch):
    # after test_pipeline_on_one_task, pull_drawer's frames are in the cache (else rendered)
    mod = scripts.load("progress_consistency")
    out = tmp_path / "pc"
    argv = ["--tasks", "pull_drawer", "--resolution", "32", "--trajectories", "2"]
    argv += ["--stride", "5", "--random-depth", "18", "--frames-cache", str(frames_cache)]
    argv += ["--out", str(out)]
    assert mod.main(argv) == 0
    table = json.loads((out / "progress_consistency.json").read_text())
    assert table["complete"] is True and len(table["rows"]) == 4
    assert {r["encoder"] for r in table["rows"]} == {"random", "pixels"}
    with pytest.raises(SystemExit, match="pass --resume"):
        mod.main(argv)  # the table is never overwritten
    with pytest.raises(SystemExit, match="was made with"):
        mod.main([*argv[:-4], "--stride", "4", *argv[-4:], "--resume"])
    # a run cut short after no task: --resume makes exactly the missing rows
    cut = {**table, "rows": [], "complete": False}
    (out / "progress_consistency.json").write_text(json.dumps(cut))
    assert mod.main([*argv, "--resume"]) == 0
    again = json.loads((out / "progress_consistency.json").read_text())
    assert again["rows"] == table["rows"] and again["complete"] is True
    # nothing missing: nothing evaluated
    monkeypatch.setattr(mod.progress, "evaluate", lambda *a, **k: pytest.fail("re-evaluated"))
    assert mod.main([*argv, "--resume"]) == 0
    assert json.loads((out / "progress_consistency.json").read_text())["rows"] == table["rows"]


def test_frames_workers_split_the_tasks(tmp_path, monkeypatch):
    mod = scripts.load("progress_consistency")
    made = []
    monkeypatch.setattr(mod.progress, "cached_expert_frames", lambda t, *a: made.append(t))
    tasks = "pull_drawer,open_door,close_door,press_button,push_drawer"
    for i in range(2):
        argv = ["--frames-only", "--frames-cache", str(tmp_path), "--tasks", tasks]
        assert mod.main([*argv, "--worker", f"{i}/2"]) == 0
    assert made == ["pull_drawer", "close_door", "push_drawer", "open_door", "press_button"]
    with pytest.raises(SystemExit):
        mod.main([*argv, "--worker", "2/2"])


def test_seed_summary_groups_encoders_of_one_recipe():
    """Encoders named recipe@seed form one recipe: each one's overall rho, their mean ± sample
    std, the tasks on which a recipe's mean leads the other recipe of as many encoders, and the
    difference of the recipes' means with its standard error."""

    def rows_of(name, rhos):
        return [{"encoder": name, "task": t, "suite": "s", "rho": v} for t, v in zip("abc", rhos)]

    rows = (
        rows_of("ours", [0.9, 0.1, 0.5])
        + rows_of("ours@s1", [0.7, 0.3, 0.5])
        + rows_of("tcn", [0.2, 0.8, 0.4])
        + rows_of("tcn@s1", [0.4, 0.6, float("nan")])
        + rows_of("random", [0.0, 0.0, 0.0])
    )
    assert pc.seed_summary([r for r in rows if "@" not in r["encoder"]]) == []
    lines = pc.seed_summary(rows)
    ours = next(ln for ln in lines if ln.startswith("| ours |"))
    tcn = next(ln for ln in lines if ln.startswith("| tcn |"))
    # ours: overall 0.5 and 0.5; tcn: 0.467 and 0.5 (nan left out); per task ours leads on a
    # (0.8 vs 0.3) and c (0.5 vs 0.4), tcn on b (0.7 vs 0.2)
    assert ours == "| ours | 2 | 0.500 / 0.500 | 0.500 ± 0.000 | 2 of 3 |"
    assert tcn == "| tcn | 2 | 0.467 / 0.500 | 0.483 ± 0.024 | 1 of 3 |"  # sample std (n - 1)
    # the first recipe's mean minus the other's, ± sqrt(0^2 / 2 + 0.0236^2 / 2)
    assert lines[-1] == "Difference of the means ± its standard error: ours − tcn +0.017 ± 0.017"
    assert not any(ln.startswith("| random |") for ln in lines)  # a single encoder: no row
    assert "Over pretraining seeds" in pc.markdown(rows, ["s"])
