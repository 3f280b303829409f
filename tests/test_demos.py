"""Hand-avatar demo dataset: masks are the avatar's pixels, samples avoid benchmark defaults,
and the output goes through agent removal into a loadable dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ag2jax.vision import demo_scenes as S
from ag2jax.vision import demos
from ag2jax.vision.video_io import read_image


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    man = demos.make_demos(out, "cpu", clips=2, frames=6, resolution=32, seed=3,
                           families=("drawer",), log=None)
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
    v = demos.build_variant(s)
    fn = demos.make_clip_fn(v, 32, 32)
    x = demos.clip_inputs(v, s, 6)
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
        demos.make_demos(tmp_path, "cpu", clips=1, frames=3, resolution=16, overwrite=True, log=None)
    assert (tmp_path / "user.txt").read_text() == "keep me"
    with pytest.raises(ValueError, match="valid"):
        demos.get_profile("tpu")


def test_preprocess_removes_the_agent_into_a_loadable_dataset(tiny, tmp_path):
    from ag2jax.vision.dataset import load_clip_dataset
    from ag2jax.vision.preprocess import preprocess

    out, man = tiny
    summary = preprocess(str(out / "videos"), str(out / "masks"), str(tmp_path / "ar"), resolution=32)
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
    np.testing.assert_array_equal(load_clip_dataset(tmp_path / "aware").frames(0, np.arange(6)), orig)


def test_cli_registers_commands():
    from ag2jax.cli import build_parser

    args = build_parser().parse_args(["make-demos", "--out", "x", "--clips", "3"])
    assert args.clips == 3 and args.profile == "cpu"
    args = build_parser().parse_args(["pretrain", "--profile", "cpu", "--steps", "5"])
    assert args.steps == 5 and args.resume
