"""Table III in simulation (`ag2jax.imitation`): AWR vs BC, the advantage weights, the noisy
demonstrations and the table script on its --quick config."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import pathlib

import numpy as np
import pytest

from ag2jax.imitation import awr, demos, script
from ag2jax.imitation.policy import Policy

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The two rollout tests cost ~600 CPU-s on 2 shared cores (FrankaEnv step/observe compiles and
# their first slow calls, 5 policies x 3 episodes x 150 steps): over CI's budget, so opt-in.
ROLLOUTS = pytest.mark.skipif(
    os.environ.get("AG2JAX_TABLE3_ROLLOUTS") != "1",
    reason="set AG2JAX_TABLE3_ROLLOUTS=1 (about 10 min of CPU)",
)


def _table3():
    spec = importlib.util.spec_from_file_location("table3_cli", ROOT / "benchmarks/table3.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_awr_with_uniform_weights_is_behaviour_cloning():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(64, 5)).astype(np.float32)
    a = np.tanh(rng.normal(size=(64, 8))).astype(np.float32)
    pol = Policy.for_inputs(x, hidden=(16,))
    bc, _ = awr.fit(pol, x, a, None, seed=3, steps=20, batch=16)
    uni, _ = awr.fit(pol, x, a, np.ones(64, np.float32), seed=3, steps=20, batch=16)
    skew, _ = awr.fit(pol, x, a, np.linspace(0.1, 1.9, 64).astype(np.float32), 3, 20, 16)
    for p, q in zip(jax_leaves(bc), jax_leaves(uni)):
        np.testing.assert_allclose(p, q, rtol=0, atol=1e-7)
    assert any(np.abs(p - r).max() > 1e-4 for p, r in zip(jax_leaves(bc), jax_leaves(skew)))


def jax_leaves(tree):
    import jax

    return [np.asarray(v) for v in jax.tree.leaves(tree)]


def test_weights_favour_progress_making_transitions():
    """One trajectory approaches the goal embedding (0), one stands still, one moves away."""
    t = np.arange(11, dtype=np.float64)[:, None]
    d = np.ones((1, 4))
    z = np.stack([(10 - t) * d, 5 * np.ones((11, 4)), (5 + 0.5 * t) * d])  # [3, 11, 4]
    adv, scale = awr.advantages(z, np.zeros(4))
    assert adv.shape == (3, 10) and (adv[0] > 0).all() and (adv[2] < 0).all()
    np.testing.assert_allclose(adv[1], 0.0)
    w = awr.awr_weights(adv, scale)
    assert abs(w.mean() - 1.0) < 1e-5
    assert w[0].min() > w[1].max() > w[2].max()
    # an encoder whose embeddings do not change: float noise never turns into weights
    still = awr.awr_weights(np.full((2, 5), 1e-9) * np.arange(5), sim_scale=7.0)
    np.testing.assert_allclose(still, 1.0, atol=1e-3)


def test_schedule_is_deterministic_per_seed_and_has_failure_modes():
    from ag2jax.imitation.plan import INTERACT, NominalPlan

    seg = np.r_[[0] * 5, [1] * 5, [2] * 5, [3] * 5, [4] * 5, [INTERACT] * 20, [6] * 5]
    plan = NominalPlan(
        None, None, np.linspace(0, 1, len(seg))[:, None] * np.ones(7), np.full(len(seg), 0.08), seg
    )
    noise = script.DemoNoise()
    a, b = (script.schedule(plan, 90, noise, 7) for _ in range(2))
    np.testing.assert_array_equal(a.q_ref, b.q_ref)
    np.testing.assert_array_equal(a.eps, b.eps)
    c = script.schedule(plan, 90, noise, 8)
    assert not np.array_equal(a.eps, c.eps)
    modes = {script.schedule(plan, 90, noise, s).fail_mode for s in range(40)}
    assert modes == {"", *script.FAIL_MODES}


@pytest.fixture(scope="module")
def quick_demos(tmp_path_factory):
    """The --quick demonstrations of push_drawer, stored where the table test reads them."""
    from ag2jax.imitation.tasks import task_config

    out = tmp_path_factory.mktemp("table3")
    t3 = _table3()
    cfg = t3.config(t3.parse_args(["--quick", "--out", str(out)])).demos
    data = demos.cached(task_config("push_drawer"), cfg, out / "demos", log=None)
    return out, cfg, data


@ROLLOUTS
@pytest.mark.slow
def test_demos_are_deterministic_and_include_failures(quick_demos):
    from ag2jax.imitation.tasks import task_config

    out, cfg, data = quick_demos
    n, t = cfg.num_demos, cfg.horizon
    assert data["rgb"].shape == (n, t + 1, cfg.image_size, cfg.image_size, 3)
    assert data["actions"].shape == (n, t, 8) and data["proprio"].shape == (n, t + 1, 18)
    assert (data["success"] == 1).any() and (data["success"] == 0).any()  # failures included
    assert not np.array_equal(data["rgb"], data["rgb_removed"])  # the robot is drawn
    again = demos.generate(task_config("push_drawer"), cfg)
    for k in demos.FIELDS:
        np.testing.assert_array_equal(again[k], data[k], err_msg=k)
    with pytest.raises(FileExistsError):
        demos.save(next((out / "demos").glob("*.npz")), again)


@ROLLOUTS
@pytest.mark.slow
def test_table_script_writes_a_well_formed_table(quick_demos, capsys):
    out, _, _ = quick_demos
    assert _table3().main(["--quick", "--out", str(out), "--data", str(out / "demos")]) == 0
    rows = list(csv.DictReader((out / "table3.csv").open()))
    methods = {r["method"] for r in rows}
    assert len(rows) == 5 and len(methods) == 5 and "BC (uniform weights, Ours features)" in methods
    assert all(0 <= int(r["successes"]) <= int(r["episodes"]) == 3 for r in rows)
    md = (out / "table3.md").read_text()
    assert "| Ours (paper, real robot) | 7 |" in md and "push_drawer (PushDrawer)" in md
    assert json.loads((out / "table3.json").read_text())["device"].startswith("cpu")
    assert (out / "table3.png").stat().st_size > 1000


def test_table_script_refuses_a_missing_encoder(tmp_path):
    with pytest.raises(SystemExit, match="no 'ours' encoder at .*nowhere.*pretrain"):
        _table3().main(["--ours", str(tmp_path / "nowhere"), "--out", str(tmp_path)])
