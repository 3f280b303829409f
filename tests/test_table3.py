"""Table III in simulation (`ag2jax.imitation`): AWR vs BC, the advantage weights, the noisy
demonstrations, the nominal script on the cube tasks and the table script on its --quick
config.

The rollout tests share one robot per (task, horizon) (`ag2jax.imitation.robot.robot_for`):
the --quick task's demonstrations, their regeneration, the table's evaluations and the
nominal pick_up_cube demonstration run on one compiled step and observation."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import scripts

from ag2jax.eval.paper import TABLE3, TABLE3_TASKS
from ag2jax.imitation import awr, demos, script
from ag2jax.imitation.policy import Policy


def _table3():
    return scripts.load("table3")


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
    nominal = script.schedule(plan, 90, script.NO_NOISE, 7)
    np.testing.assert_array_equal(nominal.q_ref, plan.q[np.minimum(np.arange(90), len(seg) - 1)])
    assert nominal.fail_mode == "" and not nominal.eps.any() and not nominal.dq0.any()


def test_retime_bounds_the_joint_step_and_keeps_the_plan():
    from ag2jax.imitation.plan import retime

    q = np.array([[0.0] * 7, [0.1] + [0.0] * 6, [0.1] + [0.01] * 6])
    qr, wr, sr = retime(q, np.array([0.08, 0.0, 0.0]), np.array([0, 4, 5]), 0.04)
    assert len(qr) == 1 + 3 + 1 and np.abs(np.diff(qr, axis=0)).max() <= 0.04 + 1e-12
    np.testing.assert_allclose(qr[[0, 3, 4]], q)
    np.testing.assert_allclose(wr[:4], [0.08, 0.08 * 2 / 3, 0.08 / 3, 0.0])
    assert list(sr) == [0, 4, 4, 4, 5]


def test_cube_grasp_faces_the_front_and_reaches_the_centre():
    """The cube's front-face attach point (not its +x face), the site pushed half the cube in;
    a drawer handle's bar centre, not pushed."""
    from ag2jax.imitation.plan import grasp_depth, scripted_path
    from ag2jax.imitation.tasks import task_config
    from ag2jax.retarget.placement import choose_placement
    from ag2jax.tasks.model import compile_task

    for name, depth in (("pick_up_cube", 0.02), ("push_drawer", 0.0)):
        task = task_config(name)
        i = int(scripted_path(task).attach_idx[0])
        local = compile_task(task)[1].attach_local[i]
        front = np.asarray(task.front)
        assert local @ front == pytest.approx(np.max(compile_task(task)[1].attach_local @ front))
        assert grasp_depth(task, choose_placement(task)) == pytest.approx(depth, abs=1e-6)
    assert i == 0  # the drawer's bar centre, the first of its equals


@pytest.fixture(scope="module")
def quick_args(tmp_path_factory):
    """The table script's --quick arguments and ``ExperimentConfig``, writing to a temp dir."""
    out = tmp_path_factory.mktemp("table3")
    t3 = _table3()
    a = t3.parse_args(["--quick", "--out", str(out)])
    return t3, a, t3.config(a), out


@pytest.fixture(scope="module")
def quick_demos(quick_args):
    """The --quick demonstrations, stored where the table test reads them."""
    from ag2jax.imitation.tasks import task_config

    _, a, cfg, out = quick_args
    return demos.cached(task_config(a.tasks), cfg.demos, out / "demos", log=None)


@pytest.mark.slow
def test_demos_are_deterministic_and_include_failures(quick_args, quick_demos):
    from ag2jax.imitation.tasks import task_config

    _, a, cfg, out = quick_args
    data = quick_demos
    n, t = cfg.demos.num_demos, cfg.demos.horizon
    size = cfg.demos.image_size
    assert data["rgb"].shape == (n, t + 1, size, size, 3)
    assert data["actions"].shape == (n, t, 8) and data["proprio"].shape == (n, t + 1, 18)
    assert (data["success"] == 1).any() and (data["success"] == 0).any()  # failures included
    assert set(data["fail_mode"]) & set(script.FAIL_MODES)  # intended failures among them
    assert not np.array_equal(data["rgb"], data["rgb_removed"])  # the robot is drawn
    assert data["goal_rgb"].shape == (size, size, 3)
    again = demos.generate(task_config(a.tasks), cfg.demos)
    for k in demos.FIELDS:
        np.testing.assert_array_equal(again[k], data[k], err_msg=k)
    with pytest.raises(FileExistsError):
        demos.save(next((out / "demos").glob("*.npz")), again)


@pytest.mark.slow
def test_table_script_writes_a_well_formed_table(quick_args, quick_demos):
    from ag2jax.imitation.tasks import paper_task

    t3, a, _, out = quick_args
    assert t3.main(["--quick", "--out", str(out), "--data", str(out / "demos")]) == 0
    rows = list(csv.DictReader((out / "table3.csv").open()))
    methods = {r["method"] for r in rows}
    assert len(rows) == 5 and len(methods) == 5 and "BC (uniform weights, Ours features)" in methods
    assert all(0 <= int(r["successes"]) <= int(r["episodes"]) == a.episodes for r in rows)
    assert all(int(r["demos_succeeded"]) == int(quick_demos["success"].sum()) for r in rows)
    md = (out / "table3.md").read_text()
    col = paper_task(a.tasks)
    ours = TABLE3["Ours"][TABLE3_TASKS.index(col)]
    assert f"| Ours (paper, real robot) | {ours} |" in md and f"{a.tasks} ({col})" in md
    for r in rows:  # our rows: the one seed's count
        assert f"| {r['method']} | {r['successes']} |" in md
    assert json.loads((out / "table3.json").read_text())["device"].startswith("cpu")
    assert (out / "table3.png").stat().st_size > 1000
    # the table is never overwritten; --resume keeps its rows and makes only the missing one
    args = ["--quick", "--out", str(out), "--data", str(out / "demos")]
    with pytest.raises(SystemExit, match="holds a Table III: pass --resume"):
        t3.main(args)
    saved = json.loads((out / "table3.json").read_text())
    cut = {**saved, "rows": saved["rows"][:-1]}  # as if killed before the BC row
    (out / "table3.json").write_text(json.dumps(cut))
    assert t3.main([*args, "--resume"]) == 0
    again = json.loads((out / "table3.json").read_text())["rows"]
    assert again[:-1] == saved["rows"][:-1] and len(again) == 5
    assert again[-1]["encoder"] == saved["rows"][-1]["encoder"] == "bc"
    for k in ("successes", "final_loss"):  # the same row, made again
        assert again[-1][k] == pytest.approx(saved["rows"][-1][k], rel=1e-5), k
    with pytest.raises(SystemExit, match="other settings"):
        t3.main([*args, "--resume", "--episodes", "3"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pick_up_cube", "carry_cube"])
def test_nominal_demonstration_succeeds_in_the_franka_env(quick_args, name):
    """The noise-free script, rolled out like every demonstration, grasps the cube and brings
    it into the goal band (pick_up_cube on the --quick robot; carry_cube needs a longer
    horizon: its plan is longer)."""
    from ag2jax.imitation.plan import nominal_plan
    from ag2jax.imitation.tasks import task_config

    _, _, cfg, _ = quick_args
    task = task_config(name)
    plan = nominal_plan(task, cfg.demos.plan)
    horizon = max(cfg.demos.horizon, len(plan) + 10)
    one = demos.DemoConfig(1, 0, horizon, cfg.demos.image_size, cfg.demos.plan, script.NO_NOISE)
    data = demos.generate(task, one, plan)
    assert data["fail_mode"][0] == "" and plan.unreachable <= 0.25 * len(plan)
    assert data["success"][0] == 1.0, f"{name}: final progress {data['progress'][0, -1]:.2f}"
    assert data["progress"][0, -1] > 0.75  # carried into the band, not nudged into its edge
    width = data["proprio"][0, -1, 14]
    assert 0.03 < width < 0.05  # the jaw holds the 4 cm cube at the end


def test_table_script_refuses_a_missing_encoder(tmp_path):
    with pytest.raises(SystemExit, match="no 'ours' encoder at .*nowhere.*pretrain"):
        _table3().main(["--ours", str(tmp_path / "nowhere"), "--out", str(tmp_path)])


def test_quick_defaults_yield_to_explicit_flags(tmp_path):
    t3 = _table3()
    a = t3.parse_args(["--quick", "--episodes", "5", "--out", str(tmp_path)])
    assert a.episodes == 5 and a.demos == t3.QUICK["demos"] and a.tasks == t3.QUICK["tasks"]
    assert t3.parse_args(["--out", str(tmp_path)]).demos == 20


def test_resume_may_add_seeds_but_not_change_settings(tmp_path):
    t3 = _table3()
    path = tmp_path / "table3.json"
    row = {"task": "push_drawer", "encoder": "ours", "seed": 0}
    enc = {"ours": "/a", "random": "random init: ResNet18"}
    saved = {"config": {"episodes": 10, "seeds": [0]}, "encoders": enc, "rows": [row]}
    path.write_text(json.dumps(saved))
    more = {"config": {"episodes": 10, "seeds": (0, 1, 2)}, "encoders": enc}
    assert t3.earlier_rows(path, more, resume=True) == [row]
    for other in (
        {"config": {"episodes": 5, "seeds": (0,)}, "encoders": enc},
        {**more, "encoders": {**enc, "ours": "/b"}},
        {**more, "encoders": {**enc, "random": "random init: ResNet50"}},
    ):
        with pytest.raises(SystemExit, match="other settings or encoders"):
            t3.earlier_rows(path, other, resume=True)
    with pytest.raises(SystemExit, match="pass --resume"):
        t3.earlier_rows(path, more, resume=False)


def test_report_cells_name_their_seeds():
    from ag2jax.imitation import report

    def row(method, seed, k):
        return {
            "method": method,
            "task": "push_drawer",
            "paper_task": "PushDrawer",
            "seed": seed,
            "successes": k,
            "episodes": 10,
            "demos_succeeded": 18,
            "demos": 20,
        }

    md = report.markdown([row("A", 0, 4), row("A", 1, 6), row("B", 0, 7)])
    assert "| A | 5.0 ± 1.0 |" in md and "| B | 7 (n=1) |" in md


def test_merge_joins_tables_of_one_setting(tmp_path):
    """``--merge``: two tables of the same settings and encoder folders become one, each row
    with its table's device; other settings, a cell that differs, or a table already in
    --out stop with one line."""
    t3 = _table3()
    meta = {"encoders": {"ours": "/e/ours"}, "config": {"episodes": 10, "seeds": [0]}}

    def row(task, seed, successes):
        return {
            "task": task,
            "paper_task": task,
            "encoder": "ours",
            "method": "Ours",
            "seed": seed,
            "successes": successes,
            "episodes": 10,
            "demos_succeeded": 9,
            "demos": 10,
        }

    def table(name, rows, device, **over):
        d = tmp_path / name
        d.mkdir()
        t = {**meta, **over, "device": device, "rows": rows}
        (d / "table3.json").write_text(json.dumps(t))
        return str(d)

    a = table("a", [row("push_drawer", 0, 4)], "gpu:H100")
    b = table("b", [row("carry_cube", 0, 1), row("push_drawer", 0, 4)], "gpu:H200")
    assert t3.main(["--merge", f"{a},{b}", "--out", str(tmp_path / "ab")]) == 0
    got = json.loads((tmp_path / "ab" / "table3.json").read_text())
    assert [(r["task"], r["device"]) for r in got["rows"]] == [
        ("push_drawer", "gpu:H100"),
        ("carry_cube", "gpu:H200"),
    ]
    assert "carry_cube" in (tmp_path / "ab" / "table3.md").read_text()
    with pytest.raises(SystemExit, match="holds a Table III"):
        t3.main(["--merge", f"{a},{b}", "--out", str(tmp_path / "ab")])
    c = table("c", [row("push_drawer", 0, 5)], "gpu:H200")
    with pytest.raises(SystemExit, match="differs between the tables: 4 vs 5"):
        t3.main(["--merge", f"{a},{c}", "--out", str(tmp_path / "ac")])
    d = table("d", [row("close_door", 0, 5)], "gpu:H200", encoders={"ours": "/other"})
    with pytest.raises(SystemExit, match="other settings or encoders"):
        t3.main(["--merge", f"{a},{d}", "--out", str(tmp_path / "ad")])
