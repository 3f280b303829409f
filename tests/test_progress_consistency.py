"""Spearman rank correlation (scipy-free) and the Table II progress-consistency pipeline."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_pipeline_on_one_task(tmp_path):
    # raw pixels as the "encoder": finite, and the distance to the goal image must shrink as
    # the expert opens the drawer, so rho must be clearly positive
    pixels = lambda im: im.reshape(len(im), -1).astype(np.float64)  # noqa: E731
    cache = tmp_path / "frames"
    args = dict(resolution=32, n_traj=2, stride=5, log=None, cache=cache)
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


def test_random_encoder_embeds():
    enc = pc.load_encoders(None, random_depth=18, resolution=32)["random"]
    z = enc(np.random.default_rng(0).integers(0, 255, (4, 32, 32, 3), dtype=np.uint8))
    assert z.shape[0] == 4 and np.all(np.isfinite(z)) and np.ptp(z, axis=0).max() > 0
