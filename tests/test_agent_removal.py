"""Agent removal, the D^a writer/reader round trip, preprocess() end to end, human-mask helpers.

Restoration metric: mean absolute error (gray levels, over all channels) between the cleaned
frames and the true static background, on the pixels covered by the agent mask.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
import types

import cv2
import numpy as np
import pytest

from ag2jax.cli.preprocess import add_subcommand
from ag2jax.data.agent_removal import AgentRemovalConfig, remove_agent
from ag2jax.data.clips import ClipDataset
from ag2jax.data.dataset import load_clip_dataset
from ag2jax.data.dataset_writer import write_dataset
from ag2jax.data.human_masks import HumanMaskSource, MissingExtraError, hand_mask
from ag2jax.data.mask_sources import ArrayMaskSource, FolderMaskSource
from ag2jax.data.preprocess import preprocess
from ag2jax.data.video_io import Clip, FrameFolderReader, VideoFolderReader

T, S = 24, 64
AGENT = (255, 0, 255)


def textured_background(size: int = S, seed: int = 0, noise: float = 8.0) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size] * (64 / size)
    bg = np.stack(
        [
            128 + 60 * np.sin(xx / 5) * np.cos(yy / 7),
            100 + 80 * np.sin((xx + yy) / 9),
            90 + 50 * np.cos(xx / 4),
        ],
        -1,
    )
    bg += np.random.default_rng(seed).normal(0, noise, bg.shape)
    return np.clip(bg, 0, 255).astype(np.uint8)


def moving_square(
    bg: np.ndarray, n: int = T, side: int = 14, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Static background + a square sweeping left to right (2 px/frame, bobbing vertically)."""
    size = bg.shape[0]
    frames = np.repeat(bg[None], n, 0)
    masks = np.zeros((n, size, size), bool)
    for t in range(n):
        x, y = 2 + 2 * t * size // 64, size // 3 + (t + seed) % 5
        frames[t, y : y + side, x : x + side] = AGENT
        masks[t, y : y + side, x : x + side] = True
    return frames, masks


def masked_mae(a: np.ndarray, b: np.ndarray, masks: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int32) - b.astype(np.int32))[masks].mean())


# ----------------------------------------------------------------------------- remove_agent


def test_moving_agent_is_removed_by_temporal_median():
    bg = textured_background()
    frames, masks = moving_square(bg)
    assert masked_mae(frames, bg[None], masks) > 100  # the agent is really there
    clean = remove_agent(frames, masks)
    assert masked_mae(clean, bg[None], masks) < 3.0
    np.testing.assert_array_equal(clean[~masks], frames[~masks])  # dilation halo is background
    # integer masks (nonzero = agent) and a tiny per-chunk memory budget give the same result
    chunked = remove_agent(
        frames, masks.astype(np.uint8) * 255, AgentRemovalConfig(max_window_bytes=4096)
    )
    np.testing.assert_array_equal(chunked, clean)


def test_always_covered_pixels_fall_back_to_telea_inpainting():
    yy, xx = np.mgrid[0:S, 0:S]
    bg = np.stack([2 * xx + 40, 2 * yy + 30, xx + yy + 20], -1).astype(np.uint8)  # smooth ramp
    frames = np.repeat(bg[None], 8, 0)
    masks = np.zeros((8, S, S), bool)
    frames[:, 20:30, 24:34], masks[:, 20:30, 24:34] = AGENT, True  # never moves
    clean = remove_agent(frames, masks, AgentRemovalConfig(temporal_window=3))
    assert masked_mae(frames, bg[None], masks) > 100
    assert masked_mae(clean, bg[None], masks) < 6.0
    assert np.abs(clean.astype(int) - bg[None])[masks].max() < 40  # no agent colour left


def test_dilation_covers_an_unmasked_halo_and_scales_with_resolution():
    cfg = AgentRemovalConfig()
    assert [cfg.dilation_px(r, r) for r in (64, 128, 256)] == [2, 5, 10]
    assert AgentRemovalConfig(scale_dilation=False).dilation_px(256, 256) == 5
    bg = textured_background(128)
    frames, masks = moving_square(bg, side=20)
    halo = cv2.dilate(masks.astype(np.uint8).transpose(1, 2, 0), np.ones((5, 5), np.uint8))
    halo = halo.transpose(2, 0, 1).astype(bool) & ~masks  # 2-px shadow outside the mask
    frames[halo] = 0
    without = remove_agent(frames, masks, AgentRemovalConfig(dilate_radius=0))
    with_dil = remove_agent(frames, masks)
    assert masked_mae(without, bg[None], halo) > 50
    assert masked_mae(with_dil, bg[None], halo) < 3.0


def test_wrong_mask_shape_is_a_clear_error():
    frames, masks = moving_square(textured_background())
    with pytest.raises(ValueError) as e:
        remove_agent(frames, masks[:, :32], clip_id="demo_7")
    msg = str(e.value)
    assert "(24, 32, 64)" in msg and "(24, 64, 64)" in msg and "demo_7" in msg


# ------------------------------------------------------------------------ dataset writer/reader


def _clips(n: int = 2, size: int = 32) -> list[Clip]:
    rng = np.random.default_rng(1)
    return [
        Clip(
            f"clip{i}",
            rng.integers(0, 256, (5 + i, size, size, 3), dtype=np.uint8),
            f"synthetic{i}",
        )
        for i in range(n)
    ]


def test_write_load_round_trip_in_memory_and_lazy(tmp_path):
    clips = _clips()
    out = tmp_path / "da"
    manifest = write_dataset(clips, None, out, 32)
    assert manifest["agent_removed"] is False
    on_disk = json.loads((out / "manifest.json").read_text())
    assert on_disk["format"] == "ag2jax-clips-v1" and on_disk["resolution"] == 32
    assert [c["id"] for c in on_disk["clips"]] == ["clip0", "clip1"]
    assert sorted(p.name for p in (out / "clips" / "clip1").iterdir())[-1] == "000005.png"
    for budget in (None, 0):  # default budget: one in-memory array; 0: decode per request
        ds = load_clip_dataset(out, max_memory_bytes=budget)
        assert isinstance(ds, ClipDataset)  # the protocol pretraining consumes
        assert ds.in_memory is (budget is None)
        assert ds.num_clips == 2 and ds.clip_ids == ["clip0", "clip1"]
        np.testing.assert_array_equal(ds.lengths, [5, 6])
        idx = np.array([5, 0, 2])
        got = ds.frames(1, idx)
        assert got.dtype == np.uint8 and got.shape == (3, 32, 32, 3)
        np.testing.assert_array_equal(got, clips[1].frames[idx])  # PNG is lossless, RGB kept
        with pytest.raises(IndexError, match="clip1"):
            ds.frames(1, np.array([6]))
    small = load_clip_dataset(out, resolution=16)
    expect = cv2.resize(clips[0].frames[3], (16, 16), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(small.frames(0, np.array([3]))[0], expect)
    threaded = load_clip_dataset(out, resolution=16, workers=3)  # decoded on threads: the same
    np.testing.assert_array_equal(threaded.array, small.array)
    assert threaded.array[small.offsets[1] + 5].any()
    with pytest.raises(ValueError, match="workers"):
        load_clip_dataset(out, workers=0)


def test_writer_refuses_to_overwrite_and_leaves_no_partial_output(tmp_path):
    out = tmp_path / "da"
    write_dataset(_clips(1), None, out, 32)
    with pytest.raises(FileExistsError, match="overwrite"):
        write_dataset(_clips(2), None, out, 32)
    assert len(json.loads((out / "manifest.json").read_text())["clips"]) == 1
    write_dataset(_clips(2), None, out, 32, overwrite=True)
    assert len(json.loads((out / "manifest.json").read_text())["clips"]) == 2
    user = tmp_path / "user_data"
    user.mkdir()
    (user / "thesis.txt").write_text("precious")
    with pytest.raises(FileExistsError, match="not an ag2jax dataset"):
        write_dataset(_clips(1), None, user, 32, overwrite=True)
    assert (user / "thesis.txt").read_text() == "precious"
    bad_masks = {"clip0": np.zeros((5, 8, 8), bool)}  # wrong shape -> ValueError mid-write
    with pytest.raises(ValueError, match="clip0"):
        write_dataset(_clips(1), bad_masks, tmp_path / "fresh", 32)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["da", "user_data"]  # no temp dirs left


def test_mapping_masks_remove_agent_and_report_missing(tmp_path):
    bg = textured_background()
    frames, masks = moving_square(bg)
    clips = [
        Clip("sim0", frames, "sim"),
        Clip("sim1", frames, "sim"),
        Clip("short", frames[:2], "sim"),
        Clip("../evil", frames, "sim"),
    ]
    manifest = write_dataset(clips, {"sim0": masks, "short": masks[:2]}, tmp_path / "da", S)
    assert manifest["agent_removed"] is True
    assert [c["id"] for c in manifest["clips"]] == ["sim0"]
    reasons = {s["id"]: s["reason"] for s in manifest["skipped"]}
    assert set(reasons) == {"sim1", "short", "../evil"}
    assert "mask" in reasons["sim1"] and "only 2 frame(s)" in reasons["short"]
    assert "directory name" in reasons["../evil"]
    ds = load_clip_dataset(tmp_path / "da")
    assert masked_mae(ds.frames(0, np.arange(T)), bg[None], masks) < 3.0


def test_threaded_writer_writes_the_same_dataset_as_one_thread(tmp_path):
    """Agent removal on several threads: the same clips, order, skips and PNG bytes as one
    thread, including a clip whose mask is missing and a duplicate id while the first is in
    flight; a mask source that is not thread_safe runs on one thread."""
    bg = textured_background()
    clips = []
    for i in range(7):
        frames, masks = moving_square(bg, seed=i)
        clips.append((Clip(f"c{i % 5}", frames, f"sim{i}"), masks))
    masks = {c.clip_id: m for c, m in clips if c.clip_id != "c3"}  # c3: no mask
    outs = {}
    for w in (1, 3):
        m = write_dataset([c for c, _ in clips], masks, tmp_path / f"w{w}", S, workers=w)
        files = sorted((tmp_path / f"w{w}" / "clips").rglob("*.png"))
        outs[w] = (
            m["clips"],
            m["skipped"],
            [(f.relative_to(tmp_path / f"w{w}"), f.read_bytes()) for f in files],
        )
    assert outs[1] == outs[3]
    assert [c["id"] for c in outs[1][0]] == ["c0", "c1", "c2", "c4"]
    assert [(s["id"], "duplicate" in s["reason"]) for s in outs[1][1]] == [
        ("c3", False),
        ("c0", True),
        ("c1", True),
    ]

    class Unsafe:  # records how many calls overlap
        thread_safe, now, most = False, 0, 0

        def __call__(self, clip):
            Unsafe.now += 1
            Unsafe.most = max(Unsafe.most, Unsafe.now)
            time.sleep(0.01)
            Unsafe.now -= 1
            return masks.get(clip.clip_id, masks["c0"])

    write_dataset([c for c, _ in clips[:4]], Unsafe(), tmp_path / "unsafe", S, workers=4)
    assert Unsafe.most == 1
    with pytest.raises(ValueError, match="workers must be a positive int"):
        write_dataset([c for c, _ in clips], masks, tmp_path / "bad", S, workers=0)


def test_folder_masks_are_removed_in_worker_processes_with_the_same_bytes(tmp_path):
    """A folder mask source (`process_safe`) on 2 workers runs in spawned processes (threads
    of one process would queue on its interpreter lock) and writes the PNG bytes of one
    worker; in-memory masks and no masks stay on threads."""
    import concurrent.futures

    from ag2jax.data import dataset_writer

    bg = textured_background()
    for i in range(3):
        frames, masks = moving_square(bg, seed=i)
        for sub, imgs in (("videos", frames[..., ::-1]), ("masks", masks.astype(np.uint8) * 255)):
            (tmp_path / sub / f"c{i}").mkdir(parents=True)
            for t, im in enumerate(imgs):
                cv2.imwrite(str(tmp_path / sub / f"c{i}" / f"{t:03d}.png"), im)
    source = FolderMaskSource(tmp_path / "masks")
    with dataset_writer._pool(2, source) as pool:
        assert isinstance(pool, concurrent.futures.ProcessPoolExecutor)
    for other in (None, ArrayMaskSource({"c0": np.zeros((T, S, S), bool)})):
        with dataset_writer._pool(2, other) as pool:
            assert isinstance(pool, concurrent.futures.ThreadPoolExecutor)
    written = {}
    for w in (1, 2):
        preprocess(str(tmp_path / "videos"), str(tmp_path / "masks"), str(tmp_path / f"o{w}"),
                   resolution=S, workers=w)  # fmt: skip
        files = sorted((tmp_path / f"o{w}" / "clips").rglob("*.png"))
        written[w] = [(f.relative_to(tmp_path / f"o{w}"), f.read_bytes()) for f in files]
    assert len(written[1]) == 3 * T and written[1] == written[2]
    ds = load_clip_dataset(tmp_path / "o2")
    assert masked_mae(ds.frames(1, np.arange(T)), bg[None], moving_square(bg, seed=1)[1]) < 3.0


def test_loader_errors_name_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="manifest.json"):
        load_clip_dataset(tmp_path)
    out = tmp_path / "da"
    write_dataset(_clips(1), None, out, 32)
    (out / "clips" / "clip0" / "000003.png").unlink()
    with pytest.raises(FileNotFoundError, match="000003.png"):
        load_clip_dataset(out)
    (out / "manifest.json").write_text(json.dumps({"format": "other-v9", "clips": []}))
    with pytest.raises(ValueError, match="ag2jax-clips-v1"):
        load_clip_dataset(out)


# ----------------------------------------------------------------------------- preprocess()


def _write_avi(path: pathlib.Path, frames: np.ndarray) -> None:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, frames.shape[1:3][::-1])
    for f in frames:
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()


def test_preprocess_end_to_end_with_mask_folder_and_video(tmp_path, capsys):
    bg = textured_background(noise=0.0)  # smooth texture: MJPG's own error stays ~1 level
    videos, masks_dir = tmp_path / "videos", tmp_path / "masks"
    videos.mkdir()
    masks_dir.mkdir()
    truth = {}
    for seed, cid in enumerate(["demo_a", "demo_b"]):
        frames, m = moving_square(bg, seed=seed)
        truth[cid] = m
        _write_avi(videos / f"{cid}.avi", frames)
    (videos / "broken.mp4").write_bytes(np.random.default_rng(3).bytes(2048))
    (masks_dir / "demo_a").mkdir()  # demo_a: PNG mask frames; demo_b: a mask video
    for t, mt in enumerate(truth["demo_a"]):
        cv2.imwrite(str(masks_dir / "demo_a" / f"m{t}.png"), mt.astype(np.uint8) * 255)
    _write_avi(
        masks_dir / "demo_b.avi",
        np.repeat(truth["demo_b"][..., None] * 255, 3, -1).astype(np.uint8),
    )

    summary = preprocess(
        str(videos), str(masks_dir), str(tmp_path / "da"), resolution=S, max_frames=12
    )
    assert summary.agent_removed and [c["id"] for c in summary.clips] == ["demo_a", "demo_b"]
    assert [s["id"] for s in summary.skipped] == ["broken"]
    ds = load_clip_dataset(tmp_path / "da")
    plain = preprocess(str(videos), "none", str(tmp_path / "aware"), resolution=S, max_frames=12)
    assert not plain.agent_removed
    aware = load_clip_dataset(tmp_path / "aware")
    # reference: the agent-free background through the same lossy MJPG encode/decode
    (tmp_path / "bg").mkdir()
    _write_avi(tmp_path / "bg" / "bg.avi", np.repeat(bg[None], 3, 0))
    ref = next(iter(VideoFolderReader(tmp_path / "bg"))).frames[0]
    kept = np.round(np.linspace(0, T - 1, 12)).astype(int)
    for k, cid in enumerate(["demo_a", "demo_b"]):
        m = truth[cid][kept]
        assert masked_mae(aware.frames(k, np.arange(12)), ref[None], m) > 100
        assert masked_mae(ds.frames(k, np.arange(12)), ref[None], m) < 2.0

    parser = argparse.ArgumentParser()
    add_subcommand(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "preprocess",
            "--videos",
            str(videos),
            "--masks",
            str(masks_dir),
            "--out",
            str(tmp_path / "da"),
            "--resolution",
            "32",
            "--overwrite",
        ]
    )
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert "wrote 2 clip(s)" in printed and "broken" in printed and "skipped 1" in printed
    assert load_clip_dataset(tmp_path / "da").frames(0, np.array([0])).shape == (1, 32, 32, 3)


def test_mask_folder_with_wrong_size_is_a_clear_error(tmp_path):
    clip_dir = tmp_path / "frames" / "c1"
    clip_dir.mkdir(parents=True)
    for t in range(4):
        cv2.imwrite(str(clip_dir / f"{t}.png"), textured_background(32, t))
        (tmp_path / "masks" / "c1").mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(tmp_path / "masks" / "c1" / f"{t}.png"), np.zeros((20, 32), np.uint8))
    (clip,) = list(FrameFolderReader(tmp_path / "frames", resolution=16))
    with pytest.raises(ValueError) as e:
        FolderMaskSource(tmp_path / "masks")(clip)
    assert "(4, 20, 32)" in str(e.value) and "(4, 32, 32)" in str(e.value) and "c1" in str(e.value)


# ----------------------------------------------------------------------------- human masks


def test_auto_masks_without_mediapipe_say_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # makes `import mediapipe` fail
    with pytest.raises(MissingExtraError) as e:
        HumanMaskSource()
    assert "make human-venv" in str(e.value) and "mediapipe==0.10.21" in str(e.value)
    (tmp_path / "v").mkdir()
    _write_avi(tmp_path / "v" / "x.avi", moving_square(textured_background())[0])
    with pytest.raises(MissingExtraError, match="make human-venv"):
        preprocess(str(tmp_path / "v"), "auto", str(tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def _upright_hand(cx: float = 32, wrist_y: float = 40) -> np.ndarray:
    """21 landmarks of an open hand pointing up (fingers at small y), wrist at the bottom."""
    pts = np.zeros((21, 2))
    pts[0] = (cx, wrist_y)
    for finger, dx in enumerate([-8, -4, 0, 4, 8]):  # thumb, index, middle, ring, pinky
        for j in range(4):
            pts[1 + 4 * finger + j] = (cx + dx * (1 + 0.1 * j), wrist_y - 8 - 4 * j)
    return pts


def test_hand_mask_hull_and_forearm_extension():
    pts = _upright_hand()
    m = hand_mask(pts, (64, 64), dilate_px=0)
    assert m[30, 32] and m[int(pts[16, 1]), 32]  # inside the hull, up to the fingertips
    assert m[63, 32] and not m[63, 10]  # forearm band reaches the bottom border, palm-wide
    assert not m[5, 32] and not m[30, 2]  # nothing above the fingers or far to the side
    short = hand_mask(pts, (64, 64), dilate_px=0, forearm_length=6)
    assert short[44, 32] and not short[60, 32]
    assert hand_mask(pts, (64, 64), dilate_px=3).sum() > m.sum()
    with pytest.raises(ValueError, match="21, 2"):
        hand_mask(pts[:5], (64, 64))


def test_human_mask_source_glue_with_a_fake_mediapipe(monkeypatch):
    pts = _upright_hand()
    hand = types.SimpleNamespace(
        landmark=[types.SimpleNamespace(x=x / 64, y=y / 64) for x, y in pts]
    )
    seg = np.zeros((64, 64), np.float32)
    seg[:10, :10] = 0.9

    class Model:
        def __init__(self, **kw):
            self.kw = kw

        def process(self, image):
            return types.SimpleNamespace(multi_hand_landmarks=[hand], segmentation_mask=seg)

        def close(self):
            pass

    solutions = types.SimpleNamespace(
        hands=types.SimpleNamespace(Hands=Model),
        selfie_segmentation=types.SimpleNamespace(SelfieSegmentation=Model),
    )
    monkeypatch.setitem(sys.modules, "mediapipe", types.SimpleNamespace(solutions=solutions))
    src = HumanMaskSource(dilate_px=0)
    masks = src(Clip("h", np.zeros((2, 64, 64, 3), np.uint8), "x"))
    expect = hand_mask(pts, (64, 64), dilate_px=0) | (seg > 0.5)
    assert masks.shape == (2, 64, 64)
    np.testing.assert_array_equal(masks[1], expect)
