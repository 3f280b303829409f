"""Hand-avatar demo dataset: masks are the avatar's pixels, samples avoid benchmark defaults,
and the output goes through agent removal into a loadable dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ag2jax import pipeline
from ag2jax.config import demo_profile
from ag2jax.data import demo_render, demos
from ag2jax.data import demo_scenes as S
from ag2jax.data.decode import read_image


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    man = demos.make_demos(
        out, "cpu", clips=2, frames=6, resolution=32, seed=3, families=("drawer",), log=None
    )
    return out, man


def _load(out, sub, cid, t):
    return read_image(out / sub / cid / f"{t:05d}.png", color=(sub == "videos"))


def test_frames_and_masks_match_the_avatar(tiny):
    out, man = tiny
    assert len(man["clips"]) == 2
    for c in man["clips"]:
        cid = c["id"]
        frames = [_load(out, "videos", cid, t) for t in range(6)]
        masks = [_load(out, "masks", cid, t) > 0 for t in range(6)]
        assert frames[0].shape == (32, 32, 3) and masks[0].shape == (32, 32)
        assert sum(m.sum() for m in masks) > 0, f"{cid}: empty masks"
        # the avatar moves: its mask changes between the first and the middle frame
        assert (masks[0] != masks[3]).any()
    # exact check on one clip: pixels that change when only the skin/sleeve colours change
    # are exactly the mask pixels
    samples = demos.sample_demos(2, 3, ("drawer",))
    s = samples[0]
    v = demo_render.build_variant(s)
    fn = demo_render.make_clip_fn(v, 32, 32)
    x = demo_render.clip_inputs(v, s, 6)
    rgb_a, mask = map(np.asarray, fn(v.mx, x))
    x2 = dict(x, albedo=x["albedo"].copy())
    x2["albedo"][v.avatar_geoms] = 1.0 - x2["albedo"][v.avatar_geoms]
    rgb_b, _ = map(np.asarray, fn(v.mx, x2))
    changed = (rgb_a != rgb_b).any(-1)
    assert mask.any()
    np.testing.assert_array_equal(changed, mask)
    # the file on disk is the same mask
    disk = np.stack([_load(out, "masks", man["clips"][0]["id"], t) > 0 for t in range(6)])
    np.testing.assert_array_equal(disk, mask)


def test_samples_never_equal_benchmark_defaults():
    rng = np.random.default_rng(0)
    for fam in S.FAMILIES:
        task = S.family_tasks(fam)[0]
        for _ in range(15):
            s = S.sample_demo(fam, rng, {"wood": (0.5, 0.4, 0.2)})
            assert s.params != task.params
            assert S.param_distance(s.params, task.params) >= S.MIN_PARAM_DIST
            assert S.camera_distance(np.asarray(s.cam_pos), fam) >= S.MIN_CAMERA_DIST
    # the defaults themselves are at distance 0, so a sampler that returns them is rejected
    assert S.param_distance(task.params, task.params) == 0.0
    with pytest.raises(RuntimeError, match="far enough"):
        S.sample_demo("drawer", rng, {}, vary=lambda p, r: p)


def test_manifest_and_overwrite_policy(tiny, tmp_path):
    out, man = tiny
    meta = json.loads((out / demos.MANIFEST).read_text())
    assert [c["id"] for c in meta["clips"]] == [c["id"] for c in man["clips"]]
    with pytest.raises(FileExistsError):
        demos.make_demos(out, "cpu", clips=1, frames=3, resolution=16, log=None)
    (tmp_path / "user.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="non-demo"):
        demos.make_demos(
            tmp_path, "cpu", clips=1, frames=3, resolution=16, overwrite=True, log=None
        )
    assert (tmp_path / "user.txt").read_text() == "keep me"
    with pytest.raises(ValueError, match="valid"):
        demo_profile("tpu")


def test_preprocess_removes_the_agent_into_a_loadable_dataset(tiny, tmp_path):
    from ag2jax.data.dataset import load_clip_dataset
    from ag2jax.data.preprocess import preprocess

    out, man = tiny
    summary = preprocess(
        str(out / "videos"), str(out / "masks"), str(tmp_path / "ar"), resolution=32
    )
    assert summary.agent_removed and len(summary.clips) == 2 and not summary.skipped
    ds = load_clip_dataset(tmp_path / "ar")
    assert ds.num_clips == 2 and list(ds.lengths) == [6, 6]
    cid = man["clips"][0]["id"]
    orig = np.stack([_load(out, "videos", cid, t) for t in range(6)])
    mask = np.stack([_load(out, "masks", cid, t) > 0 for t in range(6)])
    cleaned = ds.frames(0, np.arange(6))
    assert cleaned.shape == (6, 32, 32, 3)
    # masked pixels were replaced, unmasked far-away pixels are kept
    assert (cleaned[mask] != orig[mask]).any()
    aware = preprocess(str(out / "videos"), "none", str(tmp_path / "aware"), resolution=32)
    assert not aware.agent_removed
    np.testing.assert_array_equal(
        load_clip_dataset(tmp_path / "aware").frames(0, np.arange(6)), orig
    )


def test_cli_registers_commands():
    from ag2jax.cli import build_parser

    args = build_parser().parse_args(["make-demos", "--out", "x", "--clips", "3"])
    assert args.clips == 3 and args.profile == "cpu"
    args = build_parser().parse_args(["pretrain", "--profile", "cpu", "--steps", "5"])
    assert args.steps == 5 and args.resume


def test_twin_tasks_share_one_model_structure():
    """open/close twins must not recompile the clip renderer (MJX keeps model names static)."""
    import jax

    samples = demos.sample_demos(12, 0, ("drawer", "door"))
    templates, structures, tasks = {}, {}, {}
    for s in samples:
        v = demo_render.build_variant(s)
        tmpl = templates.setdefault(s.family, v.mx)
        structures.setdefault(s.family, set()).add(
            jax.tree.structure(demo_render.same_structure(v.mx, tmpl))
        )
        tasks.setdefault(s.family, set()).add(s.task)
    assert all(len(t) == 2 for t in tasks.values()), tasks  # both twins were sampled
    assert all(len(r) == 1 for r in structures.values())


def test_workers_give_the_same_dataset(tmp_path):
    kw = dict(
        profile="cpu",
        clips=4,
        frames=3,
        resolution=16,
        seed=5,
        families=("drawer", "button"),
        log=None,
    )
    one = demos.make_demos(tmp_path / "one", **kw)
    two = demos.make_demos(tmp_path / "two", workers=2, **kw)
    assert [c["id"] for c in one["clips"]] == [c["id"] for c in two["clips"]]
    for c in one["clips"]:
        for sub in ("videos", "masks"):
            for t in range(3):
                np.testing.assert_array_equal(
                    _load(tmp_path / "one", sub, c["id"], t),
                    _load(tmp_path / "two", sub, c["id"], t),
                )
    with pytest.raises(ValueError, match="workers"):
        demos.make_demos(tmp_path / "bad", workers=0, **kw)


def test_chain_variants_layout_and_agent_aware_data(tiny, tmp_path, monkeypatch):
    import shutil

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path / "home"))
    ours, aa, vip = (pipeline.default_paths("gpu", v) for v in pipeline.VARIANTS)
    home = tmp_path / "home"
    assert (
        ours["run"] == home / "pretrain-gpu"
        and ours["dataset"] == home / "pretrain-gpu" / "agent_removed"
    )
    assert aa["run"] == home / "pretrain-gpu-agent_aware" and aa["dataset"] == aa["run"] / "frames"
    assert (
        vip["dataset"] == ours["dataset"]
        and vip["encoder"] == home / "pretrain-gpu-vip" / "encoder"
    )
    assert len({p["demos"] for p in (ours, aa, vip)}) == 1  # one demo set for all three
    assert pipeline.pretrain_config("cpu", 5, "vip").loss == "vip"
    assert pipeline.pretrain_config("cpu", 5, "agent_aware").loss == "tcn"
    with pytest.raises(ValueError, match="valid: ours, agent_aware, vip"):
        pipeline.default_paths("gpu", "r3m")
    # prepare_data reuses existing demos; 'agent_aware' keeps the frames exactly as rendered
    out, man = tiny
    root = tmp_path / "chain"
    shutil.copytree(out, root / "demos")
    from ag2jax.data.manifest import read_manifest

    data = pipeline.prepare_data("cpu", root, variant="agent_aware", log=None)
    assert data == root / "frames" and read_manifest(data)["agent_removed"] is False
    removed = pipeline.prepare_data("cpu", root, variant="ours", log=None)
    assert removed == root / "agent_removed" and read_manifest(removed)["agent_removed"] is True


def test_leave_family_out_demos_and_paths(monkeypatch, tmp_path):
    """``pretrain --exclude-families``: the demos hold no clip of an excluded family, the chain
    lives in its own folders, and a folder holding an excluded family is never reused."""
    from ag2jax import pipeline
    from ag2jax.data import demos
    from ag2jax.data.demo_scenes import FAMILIES

    kept = pipeline.demo_families(("drawer", "door"))
    assert {s.family for s in demos.sample_demos(12, 0, kept)} == set(FAMILIES) - {"drawer", "door"}
    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path))
    p = pipeline.default_paths("cpu", exclude=("door", "drawer"))
    assert p["demos"].name == "demos-cpu-without-door-drawer"
    assert p["encoder"].parent.name == "pretrain-cpu-without-door-drawer"
    assert pipeline.default_paths("cpu")["demos"].name == "demos-cpu"
    with pytest.raises(ValueError, match=r"unknown demo families \['lid'\]; valid: drawer"):
        pipeline.demo_families(("lid",))
    with pytest.raises(ValueError, match="leaves no demo family"):
        pipeline.demo_families(FAMILIES)
    seen = {}

    def fake_make_demos(out, profile, seed, log, workers, families):
        seen["families"] = families
        out.mkdir(parents=True)
        (out / "demos.json").write_text(json.dumps({"families": list(families)}))

    monkeypatch.setattr(demos, "make_demos", fake_make_demos)
    d = pipeline.make_demos("cpu", tmp_path / "d", exclude=("cube",), log=None)
    assert "cube" not in seen["families"] and len(seen["families"]) == len(FAMILIES) - 1
    assert pipeline.make_demos("cpu", d, exclude=("cube",), log=None) == d  # skipped: same set
    assert pipeline.make_demos("cpu", d, log=None) == d  # a user's subset folder is reused
    with pytest.raises(ValueError, match=r"holds demos of \['door'\], which this chain leaves out"):
        pipeline.make_demos("cpu", d, exclude=("door",), log=None)
