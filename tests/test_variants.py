"""Held-out task variants (ag2jax.tasks.variants) and their rows in the success table."""

from __future__ import annotations

import dataclasses
import importlib.util
import pathlib

import numpy as np
import pytest

from ag2jax import tasks
from ag2jax.eval import tables
from ag2jax.scenes import builder as B
from ag2jax.tasks import variants as V
from ag2jax.tasks.model import compile_task

ROOT = pathlib.Path(__file__).resolve().parents[1]
UNCHANGED = ("init", "goal", "tol", "attach", "proxy_start", "workspace", "kind", "family")
# the tasks whose family has a variant rule (the real kitchen has none yet)
VARIED = [n for n in tasks.names() if tasks.get(n).family in V.SIZE_FIELDS]


def test_deterministic_per_seed_and_different_between_seeds():
    for name in VARIED:
        v0, v1 = tasks.variant(name, 0), tasks.variant(name, 1)
        assert v0 == tasks.variant(name, 0) and v0.name == f"{name}@v0"
        assert v0.params != v1.params and v0.cameras != v1.cameras
        base = tasks.get(name)  # seed 0 is a real perturbation, never the task itself
        assert v0.params != base.params and v0.cameras != base.cameras
    assert tasks.variant("pull_drawer", 0).params != tasks.variant("push_drawer", 0).params


@pytest.mark.parametrize("seed", [0, 7])
def test_perturbations_stay_within_the_documented_ranges(seed):
    for name in VARIED:
        base, v = tasks.get(name), tasks.variant(name, seed)
        for f in UNCHANGED + ("episode_length", "control_dt", "substeps", "expert_force"):
            assert getattr(v, f) == getattr(base, f), (name, f)
        p0, p = base.params, v.params
        for f in V.SIZE_FIELDS[base.family]:
            ratio = np.asarray(getattr(p, f)) / np.asarray(getattr(p0, f))
            assert np.all((ratio >= 0.85) & (ratio <= 1.15)), (name, f, ratio)
        pos = V.POSITION_FIELDS[base.family]
        shift = np.abs(np.subtract(getattr(p, pos), getattr(p0, pos)))
        assert np.all(shift[:2] <= V.SHIFT_M + 1e-12), (name, shift)  # z: see below
        if base.family not in ("cube", "button"):
            assert shift[2] <= V.SHIFT_M + 1e-12
        for f in ("travel", "damping", "mass"):  # joints and dynamics unchanged
            assert getattr(p, f, None) == getattr(p0, f, None)
        for mat, *rgba in p.colors:
            assert np.all(np.abs(np.subtract(rgba[:3], B.PALETTE[mat][:3])) <= 0.08 + 1e-12)
            assert 0 <= min(rgba) and max(rgba) <= 1 and rgba[3] == B.PALETTE[mat][3]
        for c0, c in zip(base.cameras, v.cameras):
            assert c.name == c0.name and c.fovy == c0.fovy
            assert np.all(np.abs(np.subtract(c.pos, c0.pos)) <= V.CAMERA_SHIFT_M + 1e-12)
            d0, d = np.subtract(c0.lookat, c0.pos), np.subtract(c.lookat, c.pos)
            assert np.isclose(np.linalg.norm(d), np.linalg.norm(d0))
            angle = np.degrees(np.arccos(d.dot(d0) / np.linalg.norm(d) / np.linalg.norm(d0)))
            assert angle <= V.CAMERA_TILT_DEG + 1e-6
    cube = tasks.variant("pick_up_cube", seed).params  # the cube still rests on its table
    assert np.isclose(cube.table_center[2] + 0.01 + cube.cube_half, cube.cube_pos[2])
    dw = tasks.variant("press_button", seed).params  # the dishwasher still stands on the floor
    assert np.isclose(dw.body_center[2], dw.body_half[2])


def test_every_variant_compiles_with_the_tasks_model_structure():
    for name in VARIED:
        m0, tm0 = compile_task(tasks.get(name))
        m, tm = compile_task(tasks.variant(name, 0))
        for f in ("ngeom", "nbody", "njnt", "nq", "nv", "nu", "nmat"):
            assert getattr(m, f) == getattr(m0, f), (name, f)
        assert tm.attach_local.shape == tm0.attach_local.shape
        assert tm.object_qadr == tm0.object_qadr and tm.proxy_qadr == tm0.proxy_qadr
        palette = np.array([B.PALETTE[k] for k in B.PALETTE], np.float32)
        assert np.array_equal(m0.mat_rgba, palette)  # the task's own colours untouched
        colors = dict((mat, rgba) for mat, *rgba in tasks.variant(name, 0).params.colors)
        for i, mat in enumerate(B.PALETTE):
            want = colors.get(mat, B.PALETTE[mat])
            assert np.allclose(m.mat_rgba[i], want, atol=1e-6), (name, mat)
        assert not np.allclose(m.geom_size, m0.geom_size)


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
    spec = importlib.util.spec_from_file_location("st", ROOT / "benchmarks/success_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
