"""Video/frame-folder/EPIC readers on small synthetic data written to tmp_path.

Frames encode their index in the green channel (``G = 10 + 8 t``; R = 200, B = 30) so order,
subsampling and RGB conversion can be checked through lossy codecs (tolerance a few levels).
"""

from __future__ import annotations

import logging
import pathlib

import cv2
import numpy as np
import pytest

from ag2jax.data import decode
from ag2jax.data.decode import uniform_indices
from ag2jax.data.epic import EpicReader, read_epic_annotations
from ag2jax.data.files import natural_key
from ag2jax.data.readers import detect_layout, open_clips
from ag2jax.data.video_io import FrameFolderReader, VideoFolderReader

H, W = 48, 64


def frame(t: int, h: int = H, w: int = W) -> np.ndarray:
    f = np.empty((h, w, 3), np.uint8)
    f[..., 0], f[..., 1], f[..., 2] = 200, 10 + 8 * t, 30
    return f


def decode_index(f: np.ndarray) -> int:
    return int(round((float(f[..., 1].mean()) - 10) / 8))


def write_video(path: pathlib.Path, n: int, fourcc: str = "MJPG", h: int = H, w: int = W) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10, (w, h))
    assert writer.isOpened(), f"cv2 cannot write {fourcc} to {path}"
    for t in range(n):
        writer.write(cv2.cvtColor(frame(t, h, w), cv2.COLOR_RGB2BGR))
    writer.release()


def write_frames(folder: pathlib.Path, names: list[str], indices: list[int]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, t in zip(names, indices):
        assert cv2.imwrite(str(folder / name), cv2.cvtColor(frame(t), cv2.COLOR_RGB2BGR))


def test_helpers():
    assert sorted(["f10.png", "f2.png", "f1.png"], key=natural_key) == [
        "f1.png",
        "f2.png",
        "f10.png",
    ]
    np.testing.assert_array_equal(uniform_indices(10, 4), [0, 3, 6, 9])
    np.testing.assert_array_equal(uniform_indices(3, 8), [0, 1, 2])


def test_video_folder_formats_rgb_and_corrupt_skip(tmp_path, caplog):
    write_video(tmp_path / "a.avi", 6, "MJPG")
    write_video(tmp_path / "b.mp4", 5, "mp4v")
    write_video(tmp_path / "c.mkv", 4, "MJPG")
    (tmp_path / "c.mkv").rename(tmp_path / "C.MKV")  # upper-case extension is found too
    (tmp_path / "corrupt.mp4").write_bytes(np.random.default_rng(0).bytes(4096))
    write_video(tmp_path / "short.avi", 2, "MJPG")
    (tmp_path / "notes.txt").write_text("not a video")
    reader = VideoFolderReader(tmp_path)
    with caplog.at_level(logging.WARNING):
        clips = list(reader)
    assert [c.clip_id for c in clips] == ["a", "b", "C"]
    assert [len(c.frames) for c in clips] == [6, 5, 4]
    for c in clips:
        assert c.frames.dtype == np.uint8 and c.frames.shape[1:] == (H, W, 3)
        assert abs(float(c.frames[..., 0].mean()) - 200) < 6  # R stays R: BGR -> RGB done
        assert abs(float(c.frames[..., 2].mean()) - 30) < 6
        assert [decode_index(f) for f in c.frames] == list(range(len(c.frames)))
    skipped = {s.clip_id: s for s in reader.skipped}
    assert set(skipped) == {"corrupt", "short"}
    assert skipped["corrupt"].path.endswith("corrupt.mp4")
    assert (
        "could not open" in skipped["corrupt"].reason or "no decodable" in skipped["corrupt"].reason
    )
    assert "only 2 frame(s)" in skipped["short"].reason
    assert sum("skipping clip" in r.message for r in caplog.records) == 2
    assert len(list(reader)) == 3 and len(reader.skipped) == 2  # a second pass starts afresh


def test_video_subsample_and_resize(tmp_path):
    write_video(tmp_path / "long.avi", 30)
    (clip,) = list(VideoFolderReader(tmp_path, resolution=32, max_frames=5))
    assert clip.frames.shape == (5, 32, 32, 3)
    assert clip.native_length == 30 and clip.native_hw == (H, W)
    np.testing.assert_array_equal(clip.frame_indices, [0, 7, 14, 22, 29])
    assert [decode_index(f) for f in clip.frames] == [0, 7, 14, 22, 29]


@pytest.mark.parametrize("wrong_count", [0, 7, 100])
def test_video_subsample_survives_wrong_container_frame_count(tmp_path, monkeypatch, wrong_count):
    write_video(tmp_path / "long.avi", 30)
    monkeypatch.setattr(decode, "_frame_count_hint", lambda path: wrong_count)
    frames, kept, n, hw = decode.read_video(tmp_path / "long.avi", max_frames=5)
    assert n == 30 and hw == (H, W)
    np.testing.assert_array_equal(kept, [0, 7, 14, 22, 29])
    assert [decode_index(f) for f in frames] == [0, 7, 14, 22, 29]


def test_frame_folders_natural_order_and_skips(tmp_path):
    write_frames(tmp_path / "clip1", ["f1.png", "f2.png", "f10.png"], [0, 1, 2])
    write_frames(tmp_path / "clip2", ["0.jpg", "1.jpg", "2.jpg", "3.jpg"], [3, 4, 5, 6])
    write_frames(tmp_path / "broken", ["a.png", "b.png", "c.png"], [0, 1, 2])
    (tmp_path / "broken" / "b.png").write_bytes(b"\x89PNG garbage")
    write_frames(tmp_path / "tiny", ["a.png", "b.png"], [0, 1])
    (tmp_path / "empty").mkdir()
    assert detect_layout(tmp_path) == "frames"
    reader = FrameFolderReader(tmp_path, max_frames=3)
    clips = {c.clip_id: c for c in reader}
    assert set(clips) == {"clip1", "clip2"}
    assert [decode_index(f) for f in clips["clip1"].frames] == [0, 1, 2]  # f10 last
    np.testing.assert_array_equal(clips["clip2"].frame_indices, [0, 2, 3])
    assert [decode_index(f) for f in clips["clip2"].frames] == [3, 5, 6]
    reasons = {s.clip_id: s.reason for s in reader.skipped}
    assert set(reasons) == {"broken", "tiny", "empty"}
    assert "b.png" in reasons["broken"] and "only 2" in reasons["tiny"]
    assert "no frames with extensions" in reasons["empty"]
    # decoded on 2 threads, read ahead: the same clips, frames and skips, in the same order
    for k in range(6):
        write_frames(tmp_path / f"more{k}", ["a.png", "b.png", "c.png"], [k, k + 1, k + 2])
    one, two = FrameFolderReader(tmp_path), FrameFolderReader(tmp_path, workers=2)
    a, b = list(one), list(two)
    assert [c.clip_id for c in a] == [c.clip_id for c in b] and len(a) == 8
    assert all(np.array_equal(x.frames, y.frames) for x, y in zip(a, b))
    assert one.skipped == two.skipped and len(one.skipped) == 3
    with pytest.raises(ValueError, match="workers must be a positive int"):
        FrameFolderReader(tmp_path, workers=0)


def _epic_root(tmp_path: pathlib.Path) -> pathlib.Path:
    root = tmp_path / "epic"
    (root / "P01" / "videos").mkdir(parents=True)
    write_video(root / "P01" / "videos" / "P01_01.avi", 20)
    (root / "P01" / "videos" / "P01_01.avi").rename(root / "P01" / "videos" / "P01_01.MP4")
    write_frames(
        root / "P02" / "rgb_frames" / "P02_03",
        [f"frame_{k:010d}.jpg" for k in range(1, 11)],
        list(range(10)),
    )
    return root


def test_epic_reader_videos_and_frame_folders(tmp_path):
    root = _epic_root(tmp_path)
    csv = tmp_path / "EPIC_train.csv"
    csv.write_text(
        "narration_id,participant_id,video_id,narration,start_frame,stop_frame\n"
        "P01_01_0,P01,P01_01,open drawer,3,10\n"
        "P02_03_7,P02,P02_03,take cup,2,6\n"
        "P03_01_0,P03,P03_01,missing,1,5\n"
        "P01_01_9,P01,P01_01,past the end,15,40\n"
    )
    reader = EpicReader(root, csv)
    clips = {c.clip_id: c for c in reader}
    assert set(clips) == {"P01_01_0", "P02_03_7"}
    # 1-based inclusive [3, 10] -> decoded video frames 2..9
    assert [decode_index(f) for f in clips["P01_01_0"].frames] == list(range(2, 10))
    assert clips["P01_01_0"].source.endswith("P01_01.MP4")
    # rgb_frames frame_0000000002.jpg .. frame_0000000006.jpg hold frames 1..5
    assert [decode_index(f) for f in clips["P02_03_7"].frames] == [1, 2, 3, 4, 5]
    reasons = {s.clip_id: s.reason for s in reader.skipped}
    assert set(reasons) == {"P03_01_0", "P01_01_9"}
    assert "rgb_frames" in reasons["P03_01_0"] and "videos" in reasons["P03_01_0"]
    assert "ends after 20" in reasons["P01_01_9"]


def test_epic_default_ids_and_layout(tmp_path):
    root = _epic_root(tmp_path)
    csv = root / "ann.csv"
    csv.write_text("video_id,start_frame,stop_frame\nP01_01,1,4\n")
    segs = read_epic_annotations(csv)
    assert segs[0].clip_id == "P01_01_1_4" and segs[0].participant_id == "P01"
    assert detect_layout(csv) == "epic"
    reader = open_clips(csv, resolution=16)
    assert isinstance(reader, EpicReader)
    (clip,) = list(reader)
    assert clip.frames.shape == (4, 16, 16, 3)


def test_epic_csv_missing_columns(tmp_path):
    csv = tmp_path / "bad.csv"
    csv.write_text("video_id,start_frame,narration\nP01_01,1,x\n")
    with pytest.raises(ValueError) as e:
        EpicReader(tmp_path, csv)
    msg = str(e.value)
    assert "['stop_frame']" in msg and "narration" in msg and str(csv) in msg
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        EpicReader(tmp_path, tmp_path / "nope.csv")


def test_layout_and_input_errors(tmp_path):
    write_video(tmp_path / "v.avi", 3)
    assert detect_layout(tmp_path) == "videos"
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="cannot detect layout"):
        detect_layout(empty)
    with pytest.raises(FileNotFoundError, match="missing_dir"):
        detect_layout(tmp_path / "missing_dir")
    with pytest.raises(FileNotFoundError, match=r"\.mp4, \.avi, \.mov, \.mkv"):
        VideoFolderReader(empty)
    with pytest.raises(FileNotFoundError, match="missing_dir"):
        VideoFolderReader(tmp_path / "missing_dir")
    with pytest.raises(ValueError, match="max_frames"):
        VideoFolderReader(tmp_path, max_frames=2)
