"""Hand-avatar demo dataset: masks are the avatar's pixels, the default (out-of-domain) demos
never show an evaluated family or a benchmark camera, in-domain samples avoid benchmark
defaults, and the output goes through agent removal into a loadable dataset."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scripts

from ag2jax import pipeline
from ag2jax.config import demo_profile
from ag2jax.data import demo_cameras, demo_render, demo_tasks, demos
from ag2jax.data import demo_scenes as S
from ag2jax.data.decode import read_image
from ag2jax.data.preprocess import preprocess
from ag2jax.tasks import registry

TINY_FAMILY = "lid"  # a demo-only family: the tiny dataset is of the default (out-of-domain) set
# Every rendered clip here has TINY_FRAMES frames at TINY_RES px: one family's renderer is then
# one program (its clips share it, and the persistent compilation cache serves it to every new
# renderer of that family, in this process or a spawned worker).
TINY_FRAMES, TINY_RES = 6, 32


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    man = demos.make_demos(
        out,
        "cpu",
        clips=2,
        frames=TINY_FRAMES,
        resolution=TINY_RES,
        seed=3,
        families=(TINY_FAMILY,),
        log=None,
    )
    return out, man


def _load(out, sub, cid, t):
    return read_image(out / sub / cid / f"{t:05d}.png", color=(sub != "masks"))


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
        # the scene changes between the first and the last frame outside the avatar too (the
        # lid turned)
        still = ~(masks[0] | masks[-1])
        assert (frames[0][still] != frames[-1][still]).any(), cid
    # exact check on one clip: pixels that change when only the skin/sleeve colours change
    # are exactly the mask pixels
    samples = demos.sample_demos(2, 3, (TINY_FAMILY,))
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


def test_hidden_render_is_the_scene_without_the_avatar(tmp_path):
    """``make_clip_fn(hidden=True)``: the same visible frames and masks, plus frames with no
    avatar pixel that do not change with the avatar's colours; the mask coverage of
    `benchmarks/mask_coverage.py` on them counts erased and restored object pixels."""
    s = demos.sample_demos(2, 3, (TINY_FAMILY,))[0]
    v = demo_render.build_variant(s)
    x = demo_render.clip_inputs(v, s, TINY_FRAMES)
    rgb, mask = map(np.asarray, demo_render.make_clip_fn(v, TINY_RES, TINY_RES)(v.mx, x))
    fn = demo_render.make_clip_fn(v, TINY_RES, TINY_RES, hidden=True)
    rgb_v, mask_v, rgb_h, geom_h = map(np.asarray, fn(v.mx, x))
    np.testing.assert_array_equal(rgb_v, rgb)
    np.testing.assert_array_equal(mask_v, mask)
    assert mask.any() and not np.isin(geom_h, v.avatar_geoms).any()
    assert (rgb_h[mask] != rgb[mask]).any(-1).mean() > 0.5  # behind the hand: the scene
    x2 = dict(x, albedo=x["albedo"].copy())
    x2["albedo"][v.avatar_geoms] = 1.0 - x2["albedo"][v.avatar_geoms]
    np.testing.assert_array_equal(np.asarray(fn(v.mx, x2)[2]), rgb_h)
    # make-demos --hidden-copy writes these frames beside the visible ones (the same renderer:
    # no new compile), and they go through preprocess unchanged as a perfect agent removal
    out = tmp_path / "demos"
    kw = dict(frames=TINY_FRAMES, resolution=TINY_RES, seed=3, families=(TINY_FAMILY,), log=None)
    man = demos.make_demos(out, "cpu", clips=1, hidden_copy=True, **kw)
    cid = man["clips"][0]["id"]
    assert man["hidden_copy"] is True and man["cameras"] == "wide"
    assert man["demo_version"] == S.DEMO_VERSION  # the generator's version, refused if older
    for t in range(TINY_FRAMES):
        np.testing.assert_array_equal(_load(out, "hidden", cid, t), rgb_h[t])
        np.testing.assert_array_equal(_load(out, "videos", cid, t), rgb[t])
    summary = preprocess(str(out / "hidden"), None, str(tmp_path / "ds"), TINY_RES, TINY_FRAMES)
    assert not summary.agent_removed and [c["num_frames"] for c in summary.clips] == [TINY_FRAMES]
    demos.make_demos(tmp_path / "plain", "cpu", clips=1, **kw)
    assert not (tmp_path / "plain" / "hidden").exists()

    mask_coverage = scripts.load("mask_coverage")
    coverage = mask_coverage.clip_coverage
    obj = np.isin(geom_h, np.flatnonzero(v.m.geom_bodyid == v.object_body))
    assert obj.any()
    # nothing masked: every object pixel kept as it is
    px, erased, restored, kept = coverage(rgb_h, np.zeros_like(mask), rgb_h, obj, tol=0)
    assert (px, erased, kept) == (obj.sum() / len(obj), 0.0, 1.0)
    # the object under the mask in every frame: erased, and no frame of the window restores it
    px, erased, restored, kept = coverage(rgb_h, obj, rgb_h, obj, tol=0)
    assert erased == 1.0 and restored < 0.5 and kept == restored
    # a mask on one row of the object: without dilation only that row is erased
    row = int(np.median(np.nonzero(obj[0])[0]))
    thin = np.zeros_like(mask)
    thin[:, row] = obj[:, row]
    undilated = coverage(rgb_h, thin, rgb_h, obj, 0, dilate=0)[1]
    assert undilated == thin.sum() / obj.sum() < coverage(rgb_h, thin, rgb_h, obj, 0)[1]
    with pytest.raises(SystemExit, match="unknown families.*valid: drawer"):
        mask_coverage.main(["--families", "bogus", "--out", "/nonexistent"])

    # benchmarks/static_frames.py on the same clip (its renderer again): the lid's motion
    # lies inside the timing's span, and the still triplets are counted
    static_frames = scripts.load("static_frames")
    rng = np.random.default_rng(0)
    assert static_frames.still_triplets(np.ones(6, bool), rng, 50) == 1.0
    assert static_frames.still_triplets(np.array([1, 0, 0, 0, 0, 1], bool), rng, 50) == 0.0
    args = ["--clips", "1", "--frames", str(TINY_FRAMES), "--resolution", str(TINY_RES)]
    args += ["--seed", "3", "--families", TINY_FAMILY, "--workers", "1"]
    assert static_frames.main([*args, "--out", str(tmp_path / "sf")]) == 0
    got = json.loads((tmp_path / "sf" / "static_frames.json").read_text())
    (row,) = got["clips"]
    assert row["family"] == TINY_FAMILY and 0.0 < row["still"] < 1.0
    assert row["hidden_total_change"] > 0.0 and 0.0 < row["hidden_motion_kept"] <= 1.0
    assert [r["family"] for r in got["rows"]] == [TINY_FAMILY, "all"]


def test_in_domain_samples_never_equal_benchmark_defaults():
    rng = np.random.default_rng(0)
    for fam in S.EVALUATED_FAMILIES:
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
    assert meta["demo_set"] == "out_of_domain" and meta["families"] == [TINY_FAMILY]
    assert meta["excluded_camera_radius"] == demo_cameras.EXCLUDED_CAMERA_RADIUS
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
    assert args.demo_set == "out_of_domain"
    args = build_parser().parse_args(["pretrain", "--profile", "cpu", "--steps", "5"])
    assert args.steps == 5 and args.resume and args.demo_set == "out_of_domain"
    args = build_parser().parse_args(["pretrain", "--demo-set", "in_domain"])
    assert args.demo_set == "in_domain"
    args = build_parser().parse_args(["make-demos", "--out", "x", "--demo-set", "in_domain"])
    assert args.demo_set == "in_domain"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["pretrain", "--demo-set", "epic"])
    assert pipeline.DEMO_SETS == tuple(S.DEMO_SETS)  # the CLI's choices are the real sets


def test_twin_tasks_share_one_model_structure():
    """open/close twins must not recompile the clip renderer (MJX keeps model names static)."""
    import jax

    samples = demos.sample_demos(56, 0, ("drawer", "door") + S.OOD_FAMILIES)  # every twin drawn
    templates, structures, tasks = {}, {}, {}
    for s in samples:
        v = demo_render.build_variant(s)
        tmpl = templates.setdefault(s.family, v.mx)
        structures.setdefault(s.family, set()).add(
            jax.tree.structure(demo_render.same_structure(v.mx, tmpl))
        )
        tasks.setdefault(s.family, set()).add(s.task)
    # every task of the family (both twins) was sampled, all in one model structure
    assert all(len(t) == len(S.family_tasks(f)) for f, t in tasks.items()), tasks
    assert all(len(r) == 1 for r in structures.values()), structures


def test_workers_give_the_same_dataset(tmp_path):
    """Two families (two clips each) in two spawned workers, one family each, against one
    process rendering all four: the same clips, pixel for pixel. A demo-only family (the tiny
    set's, at its size: no new compile) and a benchmark one with the poke grip (button)."""
    kw = dict(
        profile="cpu",
        clips=4,
        frames=TINY_FRAMES,
        resolution=TINY_RES,
        seed=5,
        families=(TINY_FAMILY, "button"),
        log=None,
    )
    one = demos.make_demos(tmp_path / "one", **kw)
    two = demos.make_demos(tmp_path / "two", workers=2, **kw)
    assert [c["id"] for c in one["clips"]] == [c["id"] for c in two["clips"]]
    assert sorted(c["family"] for c in one["clips"]) == sorted(2 * [TINY_FAMILY, "button"])
    for c in one["clips"]:
        for sub in ("videos", "masks"):
            for t in range(TINY_FRAMES):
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
    assert pipeline.pretrain_config("cpu", 5).seed == 0  # the default encoder's
    assert pipeline.pretrain_config("cpu", 5, "ours", seed=2).seed == 2
    with pytest.raises(ValueError, match="valid: ours, agent_aware, vip"):
        pipeline.default_paths("gpu", "r3m")
    # prepare_data reuses existing demos; 'agent_aware' keeps the frames exactly as rendered
    out, man = tiny
    root = tmp_path / "chain"
    shutil.copytree(out, root / "demos")
    from ag2jax.data.manifest import read_manifest

    seed = man["seed"]  # the copied demos' (another seed's folder is refused)
    data = pipeline.prepare_data("cpu", root, seed, variant="agent_aware", log=None)
    assert data == root / "frames" and read_manifest(data)["agent_removed"] is False
    removed = pipeline.prepare_data("cpu", root, seed, variant="ours", log=None)
    assert removed == root / "agent_removed" and read_manifest(removed)["agent_removed"] is True
    # the dataset records its demos' set; the other set's chain refuses both folders
    rec = read_manifest(removed)
    assert rec["demo_set"] == "out_of_domain" and rec["families"] == [TINY_FAMILY]
    with pytest.raises(ValueError, match="holds out_of_domain demos, not in_domain"):
        pipeline.prepare_data("cpu", root, demo_set="in_domain", log=None)
    in_dom = tmp_path / "in_domain_demos"
    shutil.copytree(out, in_dom)
    meta = json.loads((in_dom / "demos.json").read_text())
    (in_dom / "demos.json").write_text(json.dumps(dict(meta, demo_set="in_domain")))
    with pytest.raises(ValueError, match="agent_removed holds out_of_domain demos, not in_domain"):
        pipeline.remove_agent("cpu", in_dom, removed, log=None)


def test_leave_family_out_demos_and_paths(monkeypatch, tmp_path):
    """``pretrain --exclude-families`` over the default (out-of-domain) set and the in-domain
    set: the demos hold no clip of an excluded family, the chain lives in its own folders, and
    a folder holding an excluded family or the other demo set is never reused."""
    kept = pipeline.demo_families(("lid", "carry"))
    assert kept == tuple(f for f in S.OOD_FAMILIES if f not in ("lid", "carry"))
    assert {s.family for s in demos.sample_demos(12, 0, kept)} == set(kept)
    assert pipeline.demo_families() == S.OOD_FAMILIES  # the default set
    assert pipeline.demo_families(("door",), "in_domain") == tuple(
        f for f in S.EVALUATED_FAMILIES if f != "door"
    )
    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path))
    p = pipeline.default_paths("cpu", exclude=("sash", "knob"))
    assert p["demos"].name == "demos-cpu-without-knob-sash"
    assert p["encoder"].parent.name == "pretrain-cpu-without-knob-sash"
    assert pipeline.default_paths("cpu")["demos"].name == "demos-cpu"
    q = pipeline.default_paths("cpu", "vip", ("door", "drawer"), "in_domain")
    assert q["demos"].name == "demos-cpu-in-domain-without-door-drawer"
    assert q["encoder"].parent.name == "pretrain-cpu-in-domain-without-door-drawer-vip"
    assert (
        pipeline.default_paths("gpu", demo_set="in_domain")["run"].name == "pretrain-gpu-in-domain"
    )
    with pytest.raises(ValueError, match=r"unknown demo families \['drawer'\] in demo set "):
        pipeline.demo_families(("drawer",))
    with pytest.raises(ValueError, match=r"unknown demo families \['lid'\] in demo set 'in_"):
        pipeline.demo_families(("lid",), "in_domain")
    with pytest.raises(ValueError, match="valid: out_of_domain, in_domain"):
        pipeline.default_paths("cpu", demo_set="epic")
    with pytest.raises(ValueError, match="leaves no demo family"):
        pipeline.demo_families(S.OOD_FAMILIES)
    seen = {}

    def fake_make_demos(out, profile, seed, log, workers, families):
        seen["families"] = families
        out.mkdir(parents=True)
        rec = {"families": list(families), "seed": seed, "demo_version": S.DEMO_VERSION}
        (out / "demos.json").write_text(json.dumps(rec))

    monkeypatch.setattr(demos, "make_demos", fake_make_demos)
    d = pipeline.make_demos("cpu", tmp_path / "d", exclude=("knob",), log=None)
    assert set(seen["families"]) == set(S.OOD_FAMILIES) - {"knob"}
    assert pipeline.make_demos("cpu", d, exclude=("knob",), log=None) == d  # skipped: same set
    assert pipeline.make_demos("cpu", d, log=None) == d  # a user's subset folder is reused
    with pytest.raises(ValueError, match=r"holds demos of \['lid'\], which this chain leaves out"):
        pipeline.make_demos("cpu", d, exclude=("lid",), log=None)
    with pytest.raises(ValueError, match="holds out_of_domain demos, not in_domain"):
        pipeline.make_demos("cpu", d, demo_set="in_domain", log=None)
    # another seed's demos are never reused in its place (`pretrain --seed 1` on a default home)
    with pytest.raises(ValueError, match=r"holds demos of seed 0, not 1: .*--seed 0\)"):
        pipeline.make_demos("cpu", d, seed=1, exclude=("knob",), log=None)
    # nor demos of an older generator (no version recorded: 1, the knob's short bar)
    rec = json.loads((d / "demos.json").read_text())
    (d / "demos.json").write_text(json.dumps({k: v for k, v in rec.items() if k != "demo_version"}))
    with pytest.raises(ValueError, match=f"generator version 1, not {S.DEMO_VERSION}: move it"):
        pipeline.make_demos("cpu", d, exclude=("knob",), log=None)
    # a folder from before demo sets (families only, all evaluated) counts as in-domain
    old = pipeline.make_demos("cpu", tmp_path / "old", demo_set="in_domain", log=None)
    assert seen["families"] == S.EVALUATED_FAMILIES
    with pytest.raises(ValueError, match="holds in_domain demos, not out_of_domain"):
        pipeline.make_demos("cpu", old, log=None)


def test_folder_demo_set_records_and_infers(tmp_path):
    from ag2jax.data.manifest import folder_demo_set, folder_families

    def folder(name, **manifest):
        (tmp_path / name).mkdir()
        file = "demos.json" if "families" in manifest else "manifest.json"
        (tmp_path / name / file).write_text(json.dumps(manifest))
        return tmp_path / name

    assert folder_demo_set(tmp_path / "missing") is None
    assert folder_demo_set(folder("a", families=["lid"], demo_set="in_domain")) == "in_domain"
    assert folder_demo_set(folder("b", families=["door", "cube"])) == "in_domain"
    assert folder_demo_set(folder("c", families=["door", "lid"])) is None  # a mix: unknown
    ids = [{"id": "0000_pull_drawer"}, {"id": "0001_press_button"}]
    assert folder_demo_set(folder("d", clips=ids)) == "in_domain"  # legacy dataset manifest
    assert folder_families(tmp_path / "d") == ["button", "drawer"]
    ids = [{"id": "0000_open_lid"}, {"id": "0001_carry_canister"}]
    assert folder_demo_set(folder("e", clips=ids)) == "out_of_domain"
    assert folder_demo_set(folder("f", clips=[{"id": "P01_101"}])) is None  # EPIC: unknown


def test_default_demos_never_show_an_evaluated_family_or_a_benchmark_camera(monkeypatch):
    samples = demos.sample_demos(300, 0)
    evaluated = {registry.get(n).family for n in registry.all_names()}
    assert set(S.EVALUATED_FAMILIES) <= evaluated and not evaluated & set(S.OOD_FAMILIES)
    assert {s.family for s in samples} == set(S.OOD_FAMILIES)
    assert not {s.task for s in samples} & set(registry.names())
    cams = np.array([c.pos for n in registry.names() for c in registry.get(n).cameras])
    pos = np.array([s.cam_pos for s in samples])
    dist = np.linalg.norm(pos[:, None] - cams[None], axis=-1).min(1)
    assert dist.min() >= demo_cameras.EXCLUDED_CAMERA_RADIUS == 0.25
    # the cameras really are wide: both sides, near and far, narrow and wide lenses
    rel = pos - np.array([s.cam_lookat for s in samples])
    r = np.linalg.norm(rel, axis=-1)
    az = np.degrees(np.arctan2(rel[:, 0], -rel[:, 1]))
    assert 0.5 - 1e-9 <= r.min() < 0.7 and 1.4 < r.max() <= 1.6 + 1e-9
    assert az.min() < -60 and az.max() > 60 and np.abs(az).max() <= 80 + 1e-6
    fovy = np.array([s.fovy for s in samples])
    assert 45 <= fovy.min() < 50 and 90 < fovy.max() <= 95
    for s in samples:  # inside the room, outside the furniture
        lo, hi = s.params.bounds()
        assert not np.all((np.array(s.cam_pos) > lo) & (np.array(s.cam_pos) < hi))
        assert s.cam_pos[1] < s.params.room.back_y and s.cam_pos[2] > 0
    # the 'near' distribution (ablation): the same rules, at arm's length; the other draws
    # of a sample (family, task, colours) are the same as the default's
    near = demos.sample_demos(60, 0, cameras="near")
    pos_n = np.array([s.cam_pos for s in near])
    r_n = np.linalg.norm(pos_n - np.array([s.cam_lookat for s in near]), axis=-1)
    assert 0.35 - 1e-9 <= r_n.min() < 0.45 and 0.8 < r_n.max() <= 0.9 + 1e-9
    dist_n = np.linalg.norm(pos_n[:, None] - cams[None], axis=-1).min(1)
    assert dist_n.min() >= demo_cameras.EXCLUDED_CAMERA_RADIUS
    assert [s.family for s in near] == [s.family for s in samples[:60]]
    with pytest.raises(ValueError, match="unknown demo cameras 'far'; valid: wide, near"):
        demos.sample_demos(2, 0, cameras="far")
    with pytest.raises(ValueError, match="apply to demo-only families"):
        demos.sample_demos(2, 0, families=("drawer",), cameras="near")
    # a ball that swallows every camera cannot be sampled around
    monkeypatch.setattr(demo_cameras, "EXCLUDED_CAMERA_RADIUS", 100.0)
    with pytest.raises(RuntimeError, match="EXCLUDED_CAMERA_RADIUS=100.0"):
        S.sample_demo("knob", np.random.default_rng(0), {})


def test_new_families_build_compile_and_move():
    import mujoco
    from mujoco import mjx

    from ag2jax.tasks.model import compile_task

    rng = np.random.default_rng(1)
    for name in demo_tasks.names():
        task = demo_tasks.TASKS[name]
        assert task.family in S.OOD_FAMILIES and name not in registry.names()
        for params in (task.params, demo_tasks.sample_params(task, rng)):
            q0, q1, _ = demo_tasks.trajectory(task, params, rng)
            t = dataclasses.replace(task, init=q0, goal=q1)
            m, tm = compile_task(t, params=params)
            mjx.put_model(m, impl="jax")
            hid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")
            d = mujoco.MjData(m)
            ends = []
            for q in (q0, q1):
                d.qpos[:] = tm.qpos0
                d.qpos[tm.object_qadr : tm.object_qadr + len(q)] = q
                mujoco.mj_kinematics(m, d)
                # a corner of the handle (a knob's centre stays on its axis)
                corner = d.geom_xmat[hid].reshape(3, 3) @ m.geom_size[hid]
                ends.append(d.geom_xpos[hid] + corner)
            assert np.linalg.norm(ends[1] - ends[0]) > 0.02, (name, params)


def test_in_domain_set_still_draws_the_same_samples():
    """The ablation set is today's sampler, draw for draw (values recorded before the
    out-of-domain set existed)."""
    s = demos.sample_demos(6, 0, S.DEMO_SETS["in_domain"])
    assert [x.task for x in s] == [
        "push_drawer",
        "close_door",
        "close_slide_cabinet_primitive",
        "turn_off_switch_primitive",
        "pick_up_cube",
        "press_button",
    ]
    assert [x.seed for x in s] == [
        1826701615,
        2074602521,
        1390493183,
        1935114895,
        1711780690,
        270078281,
    ]
    np.testing.assert_allclose(
        s[0].cam_pos, (1.0964606305209164, -1.2569507310227857, 1.5385314441058422)
    )
    np.testing.assert_allclose(
        s[0].params.center, (0.09398107176008172, 0.08255111545554436, 1.0016589439417949)
    )
    assert all(x.lift == 0.0 for x in s)
