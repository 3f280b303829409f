"""Trimming still frames off clips (`ag2jax.data.static_trim`): the span where the scene
changes is kept, a still clip stays whole, and the trimmed dataset copies exactly those
frames and records the cut."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ag2jax.data import static_trim
from ag2jax.data.dataset import load_clip_dataset
from ag2jax.data.dataset_writer import write_dataset
from ag2jax.data.video_io import Clip


def _clip(still_before: int, moving: int, still_after: int, noise: float = 0.0, seed: int = 0):
    """A 32 px textured scene whose 6 px square moves 1 px per frame during ``moving`` frames,
    with optional per-pixel noise of ``noise`` grey levels (the removal's)."""
    rng = np.random.default_rng(seed)
    bg = rng.integers(60, 200, (32, 32, 3)).astype(np.float32)
    xs = [0] * still_before + list(range(moving)) + [moving - 1] * still_after
    frames = []
    for x in xs:
        f = bg.copy()
        f[10:16, 2 + x : 8 + x] = 250.0
        f += rng.normal(0.0, noise, f.shape) if noise else 0.0
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
    return np.stack(frames)


def test_moving_span_keeps_the_motion():
    frames = _clip(10, 20, 12)
    # steps 11 .. 29 move (frame 10 is the first moved); one still frame each side
    assert static_trim.moving_span(frames) == (10, 30)
    np.testing.assert_array_equal(static_trim.step_changes(frames)[:9], 0.0)
    # the removal's noise (1 grey level) stays below the motion's share: the same cut
    assert static_trim.moving_span(_clip(10, 20, 12, noise=1.0)) == (10, 30)
    # a still clip, even noisy, is kept whole; so is a clip not longer than min_frames
    assert static_trim.moving_span(_clip(20, 1, 20, noise=0.3)) == (0, 41)
    assert static_trim.moving_span(frames[:6]) == (0, 6)
    # a short motion is widened to min_frames, inside the clip
    start, stop = static_trim.moving_span(_clip(0, 3, 30))
    assert (start, stop) == (0, 8)


def test_trim_dataset_copies_the_span_and_records_it(tmp_path, capsys):
    clips = [
        Clip(clip_id=f"c{i}", frames=_clip(b, 20, a, seed=i), source=f"synthetic{i}")
        for i, (b, a) in enumerate([(10, 12), (0, 5)])
    ]
    write_dataset(clips, None, tmp_path / "d", 32)
    assert static_trim.main(["--data", str(tmp_path / "d"), "--out", str(tmp_path / "t")]) == 0
    assert "kept 40 of 67 frames" in capsys.readouterr().out
    man = json.loads((tmp_path / "t" / "manifest.json").read_text())
    assert [c["trim"] for c in man["clips"]] == [[10, 30], [0, 20]]
    assert [c["num_frames"] for c in man["clips"]] == [20, 20]
    assert man["trim"]["rel"] == static_trim.DEFAULT_REL and man["resolution"] == 32
    got, src = load_clip_dataset(tmp_path / "t"), load_clip_dataset(tmp_path / "d")
    np.testing.assert_array_equal(got.frames(0, np.arange(20)), src.frames(0, np.arange(10, 30)))
    with pytest.raises(SystemExit, match="not empty"):
        static_trim.main(["--data", str(tmp_path / "d"), "--out", str(tmp_path / "t")])
    with pytest.raises(SystemExit, match="need 0 < rel < 1"):
        static_trim.main(
            ["--data", str(tmp_path / "d"), "--out", str(tmp_path / "u"), "--rel", "2"]
        )


def test_static_frames_reports_the_expert_trajectories_changes(tmp_path):
    """``static_frames.py --expert-frames``: per task of a Table II frames cache, the peak
    and first-to-last change of its trajectories; an empty cache stops with one line."""
    import scripts

    sf = scripts.load("static_frames")
    traj = _clip(10, 20, 12)
    np.savez_compressed(
        tmp_path / "pull_drawer-r32-n1-s1.npz",
        goal=traj[-1],
        suite="partmanip",
        progress=np.ones(1),
        traj0=traj,
    )
    assert sf.main(["--expert-frames", str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    (row,) = json.loads((tmp_path / "o" / "expert_frames.json").read_text())
    assert row["task"] == "pull_drawer" and row["suite"] == "partmanip"
    assert row["peak_change"] == static_trim.step_changes(traj).max() > 0.0
    assert row["total_change"] == static_trim.step_changes(traj[[0, -1]])[0] > 0.0
    with pytest.raises(SystemExit, match="no Table II frames"):
        sf.main(["--expert-frames", str(tmp_path / "o"), "--out", str(tmp_path / "p")])
