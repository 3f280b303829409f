"""Your own videos end to end (``make pretrain DATA=DIR``): agent masks computed from the
videos alone (no simulator masks), written as mask videos, then agent removal and pretraining.

CI has no MediaPipe (it needs numpy < 2, see ``ag2jax.data.mask_videos``): the detector here is
a colour threshold standing in for MediaPipe's ``frame_mask``; everything after it is the
code path ``make pretrain DATA=DIR`` runs.
"""

from __future__ import annotations

import json
import pathlib

import cv2
import numpy as np

from ag2jax.data.mask_videos import mask_folder


def _video(path: pathlib.Path, seed: int, n: int = 24, size: int = 48) -> None:
    """A textured scene with a red 'hand' sweeping across it (mp4, like a user's clip)."""
    rng = np.random.default_rng(seed)
    bg = rng.integers(40, 200, (size, size, 3), dtype=np.uint8)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (size, size))
    for t in range(n):
        f = bg.copy()
        x = 2 + t
        f[16:30, x : x + 10] = (255, 0, 0)  # RGB red
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()


def _red(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 180) & (g < 90) & (b < 90)


def test_own_videos_to_encoder(tmp_path, monkeypatch):
    from ag2jax.cli import main
    from ag2jax.eval.encoders import seen_families

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path / "home"))
    videos, masks = tmp_path / "my_videos", tmp_path / "my_videos-masks"
    videos.mkdir()
    for i in range(9):  # the cpu profile samples 8 distinct clips per batch
        _video(videos / f"clip{i}.mp4", i)
    written = mask_folder(videos, masks, _red, log=lambda m: None)
    assert [p.name for p in written] == [f"clip{i}.mp4" for i in range(9)]
    cap = cv2.VideoCapture(str(written[0]))
    frames = []
    while (got := cap.read())[0]:
        frames.append(got[1][..., 0] > 127)
    assert len(frames) == 24 and 100 < frames[0].sum() < 200  # the red patch, 14 x 10 px
    again = mask_folder(videos, masks, lambda f: np.zeros(f.shape[:2], bool), log=lambda m: None)
    assert again == written and frames[0].sum() > 0  # an existing mask video is kept
    argv = ["pretrain", "--profile", "cpu", "--data", str(videos), "--masks", str(masks)]
    assert main([*argv, "--steps", "2"]) == 0
    run = tmp_path / "home" / "pretrain-cpu-data-my_videos"
    manifest = json.loads((run / "agent_removed" / "manifest.json").read_text())
    assert manifest["agent_removed"] and len(manifest["clips"]) == 9
    assert seen_families(run / "encoder") == ()  # none of the benchmark's families
    prov = json.loads((run / "encoder" / "demo_families.json").read_text())
    assert prov["demo_set"] == "user_videos" and prov["source"] == str(videos.resolve())
