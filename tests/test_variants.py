"""Held-out task variants (ag2jax.tasks.variants, their per-family rules in
ag2jax.tasks.variant_rules) and their rows in the success table."""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np
import pytest
import scripts
from mujoco import mjx
from proxy_cpu import expert_and_idle

from ag2jax import envs, tasks
from ag2jax.eval import tables
from ag2jax.tasks import variant_rules as R
from ag2jax.tasks import variants as V
from ag2jax.tasks.model import compile_task

UNCHANGED = ("init", "goal", "tol", "attach", "proxy_start", "workspace", "kind", "family")
ALL = tasks.names()
# one task per family, and the kettle (a free body on the shifted kitchen's oven top): the
# scripted expert on their variants (MuJoCo C, no XLA compile)
ONE_PER_FAMILY = sorted({tasks.get(n).family: n for n in reversed(ALL)}.values())
EXPERT_TASKS = [*ONE_PER_FAMILY, "move_kettle"]
# families whose placement's z is derived (standing on the floor / a table under the object)
Z_DERIVED = ("button", "dishwasher", "cube", "stack_cube", "clutter")


def _fields(p) -> dict:
    return {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}


def test_every_registered_task_has_a_variant_rule():
    assert {tasks.get(n).family for n in ALL} <= set(R.SIZE_FIELDS) == set(R.POSITION_FIELDS)
    assert len(ONE_PER_FAMILY) == len({tasks.get(n).family for n in ALL})


def test_deterministic_per_seed_and_different_between_seeds():
    for name in ALL:
        v0, v1 = tasks.variant(name, 0), tasks.variant(name, 1)
        assert v0 == tasks.variant(name, 0) and v0.name == f"{name}@v0"
        assert v0.params != v1.params and v0.cameras != v1.cameras
        base = tasks.get(name)  # seed 0 is a real perturbation, never the task itself
        assert v0.params != base.params and v0.cameras != base.cameras
        pos = R.POSITION_FIELDS[base.family]
        assert getattr(v0.params, pos) != getattr(base.params, pos), name
    assert tasks.variant("pull_drawer", 0).params != tasks.variant("push_drawer", 0).params


@pytest.mark.parametrize("seed", [0, 7])
def test_perturbations_stay_within_the_documented_ranges(seed):
    for name in ALL:
        base, v = tasks.get(name), tasks.variant(name, seed)
        fam = base.family
        for f in UNCHANGED + ("episode_length", "control_dt", "substeps", "expert_force"):
            assert getattr(v, f) == getattr(base, f), (name, f)
        p0, p = _fields(base.params), _fields(v.params)
        pos = R.POSITION_FIELDS[fam]
        ruled = {*R.SIZE_FIELDS[fam], pos, *R.DEPENDENT.get(fam, ()), "colors"}
        changed = {f for f in p if p[f] != p0.get(f)}
        assert changed <= ruled, (name, changed - ruled)  # joints, masses, materials kept
        for f in R.SIZE_FIELDS[fam]:
            ratio = np.asarray(p[f]) / np.asarray(p0[f])
            assert np.all((ratio >= 0.85) & (ratio <= 1.15)), (name, f, ratio)
            assert not np.allclose(ratio, 1.0), (name, f)
        shift = np.abs(np.subtract(p[pos], p0[pos]))
        assert np.all(shift[:2] <= R.SHIFT_M + 1e-12), (name, shift)
        if fam not in Z_DERIVED:
            assert shift[2] <= R.SHIFT_M + 1e-12, (name, shift)
        colors = R.base_colors(fam)
        assert [mat for mat, *_ in p["colors"]] == list(colors) and "agent" not in colors
        for mat, *rgba in p["colors"]:
            assert np.all(np.abs(np.subtract(rgba[:3], colors[mat][:3])) <= 0.08 + 1e-12)
            assert 0 <= min(rgba) and max(rgba) <= 1 and rgba[3] == colors[mat][3]
        for c0, c in zip(base.cameras, v.cameras, strict=True):
            assert c.name == c0.name and c.fovy == c0.fovy
            assert np.all(np.abs(np.subtract(c.pos, c0.pos)) <= V.CAMERA_SHIFT_M + 1e-12)
            d0, d = np.subtract(c0.lookat, c0.pos), np.subtract(c.lookat, c.pos)
            assert np.isclose(np.linalg.norm(d), np.linalg.norm(d0))
            angle = np.degrees(np.arccos(d.dot(d0) / np.linalg.norm(d) / np.linalg.norm(d0)))
            assert 0 < angle <= V.CAMERA_TILT_DEG + 1e-6
    kitchen = tasks.variant("open_microwave", seed).params
    assert kitchen.offset[2] == 0.0 and any(m.startswith("kitchen/") for m, *_ in kitchen.colors)


@pytest.mark.parametrize("seed", [0, 7, 11])
def test_variants_keep_the_scene_standing_and_the_peg_fitting(seed):
    """What each rule keeps (ag2jax.tasks.variant_rules): carcasses on the floor, table tops
    under the objects that start on them, the peg's clearance, the goal in the hole."""

    def v(name):
        return tasks.variant(name, seed).params

    cube, init = v("pick_up_cube"), tasks.get("pick_up_cube").init
    assert np.isclose(cube.table_center[2] + 0.01 + cube.cube_half, init[2])
    for name in ("press_button", "open_dishwasher"):  # on the floor
        assert np.isclose(v(name).body_center[2], v(name).body_half[2])
    sc = v("stack_cube")  # both cubes on the table top
    top = sc.table_center[2] + 0.01
    assert np.isclose(top, tasks.get("stack_cube").init[2] - sc.cube_half)
    assert np.isclose(top, sc.base_pos[2] - sc.cube_half)
    c0, c = tasks.get("pick_up_clutter").params, v("pick_up_clutter")
    top0, top = c0.table_center[2] + 0.01, c.table_center[2] + 0.01
    assert np.isclose(top, tasks.get("pick_up_clutter").init[2] - c.mug_half_h)
    for f in R.DEPENDENT["clutter"]:  # the other objects on the table, as far above its top
        assert np.isclose(getattr(c, f)[2] - top, getattr(c0, f)[2] - top0), f
    fork_gap = c.fork_pos[0] - (c.mug_pos[0] - c.mug_radius)
    assert np.isclose(fork_gap, c0.fork_pos[0] - (c0.mug_pos[0] - c0.mug_radius))
    peg_task = tasks.get("insert_peg")
    g0, g = peg_task.params, v("insert_peg")
    top = g.table_center[2] + 0.01
    assert np.isclose(top, peg_task.init[2] - g.peg_half[2])  # the peg on the table
    assert np.isclose(g.box_pos[2] - g.box_half[2], top)  # the box on it too ...
    assert g.box_pos[2] == peg_task.goal[2]  # ... its hole at the goal's height
    assert g.peg_half[1] == g.peg_half[2]  # square, with the task's clearance
    assert np.isclose(g.hole_half - g.peg_half[1], g0.hole_half - g0.peg_half[1])
    move = np.subtract(g.box_pos, g0.box_pos)
    t = -move @ (np.cos(g.yaw), np.sin(g.yaw), 0.0)  # along the hole's axis, towards the peg
    assert 0 < t <= R.SHIFT_M and np.allclose(
        move, -t * np.array([np.cos(g.yaw), np.sin(g.yaw), 0])
    )


def test_every_variant_compiles_with_the_tasks_model_structure():
    for name in ALL:
        m0, tm0 = compile_task(tasks.get(name))
        variant = tasks.variant(name, 0)
        m, tm = compile_task(variant)
        mjx.put_model(m, impl="jax")  # no collision pair MJX lacks
        for f in ("ngeom", "nbody", "njnt", "nq", "nv", "nu", "nmat"):
            assert getattr(m, f) == getattr(m0, f), (name, f)
        assert tm.attach_local.shape == tm0.attach_local.shape
        assert np.allclose(m.body_mass, m0.body_mass), name  # masses unchanged
        assert tm.object_qadr == tm0.object_qadr and tm.proxy_qadr == tm0.proxy_qadr
        colors = {mat: rgba for mat, *rgba in variant.params.colors}
        for mat, rgba in R.base_colors(variant.family).items():
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, mat)
            assert np.allclose(m0.mat_rgba[i], rgba, atol=1e-6), (name, mat)  # task's kept
            assert np.allclose(m.mat_rgba[i], colors[mat], atol=1e-6), (name, mat)
        if variant.family == "kitchen":  # moved as a whole, never scaled
            assert np.array_equal(m.geom_size, m0.geom_size)
            assert not np.allclose(m.geom_pos, m0.geom_pos)
        else:
            assert not np.allclose(m.geom_size, m0.geom_size)


def _deepest_contact(task) -> float:
    m, tm = compile_task(task)
    d = mujoco.MjData(m)
    d.qpos[:] = tm.qpos0
    mujoco.mj_forward(m, d)
    return min([c.dist for c in d.contact[: d.ncon]], default=0.0)


def test_variants_start_states_are_valid():
    """No geom starts inside another (the free bodies start at the task's init, among
    resized and moved neighbours: the clutter's fork next to the mug is the tight one, 2.6
    mm into it at seed 2 if it did not move with the mug's radius)."""
    for name in ALL:
        for seed in (0, 1, 2):
            assert _deepest_contact(tasks.variant(name, seed)) > -1e-4, (name, seed)


@functools.cache
def _episodes(name: str, seed: int) -> tuple:
    """The env of variant ``seed`` of ``name`` and its expert's and do-nothing episodes."""
    env = envs.make(tasks.variant(name, seed))
    return (env, *expert_and_idle(env))  # asserts the expert succeeds, do-nothing does not


@pytest.mark.parametrize("name", EXPERT_TASKS)
def test_expert_succeeds_and_idle_fails_on_variants(name):
    for seed in (0, 1):
        env, _, idle = _episodes(name, seed)
        rest = np.ones(env.mj_model.nq, bool)  # idle: the scene rests where it starts
        rest[env.tm.proxy_qadr : env.tm.proxy_qadr + 3] = False
        assert np.abs(idle["qpos"][-1] - idle["qpos"][0])[rest].max() < 0.005, (name, seed)


def test_expert_really_inserts_the_peg_on_a_variant():
    """As on the task (tests/test_new_tasks.py): the expert's peg ends in the variant's
    hole (hole frame: inside its cross-section, the tip 3 cm or more in)."""
    env, expert, _ = _episodes("insert_peg", 0)
    m, tm, p = env.mj_model, env.tm, env.task.params
    d = mujoco.MjData(m)
    d.qpos[:] = expert["qpos"][-1]
    mujoco.mj_forward(m, d)
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hole_box")
    local = d.xmat[box].reshape(3, 3).T @ (d.xpos[tm.object_body] - d.xpos[box])
    assert abs(local[1]) < p.hole_half and abs(local[2]) < p.hole_half, local
    assert local[0] + p.peg_half[0] > -p.box_half[0] + 0.03


def test_unknown_task_and_bad_seed():
    with pytest.raises(ValueError, match="valid tasks: .*pull_drawer") as e:
        tasks.variant("pull_drawr", 0)
    assert "\n" not in str(e.value)
    for seed in (-1, 1.5, True):
        with pytest.raises(ValueError, match="seed must be an int >= 0"):
            tasks.variant("pull_drawer", seed)


def test_variant_params_are_the_family_class_plus_colors():
    v = tasks.variant("open_door", 2)
    assert isinstance(v.params, type(tasks.get("open_door").params))
    fields = {f.name for f in dataclasses.fields(v.params)}
    assert fields - {f.name for f in dataclasses.fields(tasks.get("open_door").params)} == {
        "colors"
    }


def _row(seed: int, success: int, **extra) -> dict:
    return {
        "method": "Ours (Proxy)",
        "task": "pull_drawer",
        "suite": "partmanip",
        "seed": seed,
        "camera": "front",
        "agent": "proxy",
        "reward": "shaped",
        "encoder": "",
        "demos": "",
        "goal": "task",
        "success": success,
        "success_rate": float(success),
        "robot_success": "",
        "steps": 100,
        "run_dir": f"runs/{seed}",
        **extra,
    }


def test_table_has_a_held_out_variants_row_group():
    rows = [
        _row(0, 1, variants=4, variant_success=0.75),
        _row(1, 0, variants=4, variant_success=0.25),
    ]
    rows.append(_row(2, 1))  # a run without variants: only in the main row group
    g = tables.groups(rows)
    assert sorted(g) == ["Ours (Proxy)", "Ours (Proxy), held-out variants"]
    assert sum(r["success"] for r in g["Ours (Proxy), held-out variants"]) == 4
    md = tables.success_table(rows)
    assert "| Task | Suite | Ours (Proxy) | Ours (Proxy), held-out variants |" in md
    assert "| pull_drawer | PartManip | 2/3 | 4/8 |" in md
    assert (
        "| Ours (Proxy), held-out variants | - | - | 50.0 | 50.0 | 8 (variants of 2 runs) |" in md
    )
    assert "held-out variants" not in tables.success_table([_row(0, 1)])


def _success_table_script():
    return scripts.load("success_table")


def test_success_table_variants_flag(monkeypatch):
    st = _success_table_script()
    assert st.parse_args([]).variants == 0
    assert st.parse_args(["--variants", "3"]).variants == 3
    for bad in (["--variants", "2", "--collect", "runs"], ["--variants", "2", "--agent", "franka"]):
        with pytest.raises(SystemExit):
            st.parse_args(bad)

    import ag2jax.api
    import ag2jax.eval.policy
    from ag2jax.config import load_config

    seen = []
    monkeypatch.setattr(ag2jax.api, "build_eval_env", lambda cfg: seen.append(cfg.task) or cfg)

    def fake_evaluate(env, make_policy, params, episodes, seed):
        return {"deterministic_success": float(env.task.name.endswith(("v0", "v2")))}, None

    monkeypatch.setattr(ag2jax.eval.policy, "evaluate", fake_evaluate)
    cfg = load_config("pull_drawer", "cpu", {})
    res = type("R", (), {"make_policy": None, "params": None})()
    assert st.variant_success(cfg, res, 3) == pytest.approx(2 / 3)
    assert seen == [tasks.variant("pull_drawer", k) for k in range(3)]
