"""EPIC-KITCHENS-100 layout: one clip per annotated action segment.

Annotation CSV: at least ``video_id, start_frame, stop_frame`` (1-based, inclusive frame numbers as
EPIC counts them); optional ``narration_id`` (clip id; default ``<video_id>_<start>_<stop>``) and
``participant_id`` (default: ``video_id`` up to the first ``_``).  Frames for a segment come from
the video ``<root>/<participant_id>/videos/<video_id>.MP4`` (any case, any of
:data:`~ag2jax.data.files.VIDEO_EXTENSIONS`) or, when no video exists, from the frame folder
``<root>/<participant_id>/rgb_frames/<video_id>/frame_0000000001.jpg``.
"""

from __future__ import annotations

import csv
import pathlib
from collections.abc import Iterator
from dataclasses import dataclass

from ag2jax.data.decode import ClipReadError, ReadResult, read_image_sequence, read_video
from ag2jax.data.files import VIDEO_EXTENSIONS, list_videos, require_dir
from ag2jax.data.video_io import Clip, ClipReader

EPIC_REQUIRED_COLUMNS: tuple[str, ...] = ("video_id", "start_frame", "stop_frame")


@dataclass(frozen=True)
class EpicSegment:
    clip_id: str
    participant_id: str
    video_id: str
    start_frame: int  # 1-based inclusive
    stop_frame: int  # 1-based inclusive


def read_epic_annotations(csv_path: str | pathlib.Path) -> list[EpicSegment]:
    """Parse an EPIC-KITCHENS-style annotation CSV into segments (row order kept).

    ``participant_id`` defaults to the ``video_id`` prefix before the first ``_`` (``P01_101`` ->
    ``P01``); the clip id is ``narration_id`` when that column exists, else
    ``<video_id>_<start>_<stop>``.
    """
    csv_path = pathlib.Path(csv_path)
    if not csv_path.is_file():
        raise FileNotFoundError(f"annotation CSV not found: {csv_path}")
    with csv_path.open(newline="", encoding="utf-8-sig") as f:
        reader = csv.DictReader(f)
        columns = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in EPIC_REQUIRED_COLUMNS if c not in columns]
        if missing:
            raise ValueError(
                f"annotation CSV {csv_path} lacks required column(s) {missing}; "
                f"found columns {columns}; required {list(EPIC_REQUIRED_COLUMNS)}"
            )
        segments = []
        for line, row in enumerate(reader, start=2):
            row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
            vid = row["video_id"]
            try:
                start, stop = int(row["start_frame"]), int(row["stop_frame"])
            except ValueError:
                raise ValueError(
                    f"{csv_path}:{line}: start_frame/stop_frame must be integers, "
                    f"got {row['start_frame']!r}, {row['stop_frame']!r}"
                ) from None
            pid = row.get("participant_id") or vid.split("_")[0]
            cid = row.get("narration_id") or f"{vid}_{start}_{stop}"
            segments.append(EpicSegment(cid, pid, vid, start, stop))
    return segments


class EpicReader(ClipReader):
    """One clip per EPIC-KITCHENS action segment listed in the ``annotations`` CSV.

    For each segment the video ``<root>/<pid>/videos/<video_id>.<ext>`` (any case of a video
    extension) is tried first, then the frame folder ``<root>/<pid>/rgb_frames/<video_id>/``
    with files ``frame_%010d.jpg`` (1-based).  Video frame ``k`` (1-based) is decoded index ``k-1``.
    Kept ``frame_indices`` are relative to ``start_frame``.
    """

    def __init__(self, root: str | pathlib.Path, annotations: str | pathlib.Path, **kw):
        super().__init__(**kw)
        self.root = pathlib.Path(root)
        self.annotations = pathlib.Path(annotations)
        require_dir(self.root, "EPIC root")
        self.segments = read_epic_annotations(self.annotations)

    def _find_video(self, seg: EpicSegment) -> pathlib.Path | None:
        vdir = self.root / seg.participant_id / "videos"
        if vdir.is_dir():
            for p in list_videos(vdir):
                if p.stem == seg.video_id:
                    return p
        return None

    def _read_segment(self, video: pathlib.Path, seg: EpicSegment) -> ReadResult:
        out = read_video(
            video,
            start=seg.start_frame - 1,
            stop=seg.stop_frame,
            max_frames=self.max_frames,
            resolution=self.resolution,
            square=self.square,
        )
        want = seg.stop_frame - seg.start_frame + 1
        if out[2] != want:
            raise ClipReadError(
                f"{video} ends after {seg.start_frame - 1 + out[2]} frame(s) but "
                f"the segment needs frames {seg.start_frame}..{seg.stop_frame}"
            )
        return out

    def _clips(self) -> Iterator[Clip]:
        seen: set[str] = set()
        for seg in self.segments:
            if seg.clip_id in seen:
                self._skip(seg.clip_id, self.annotations, "duplicate clip id in annotation CSV")
                continue
            seen.add(seg.clip_id)
            if seg.start_frame < 1 or seg.stop_frame < seg.start_frame:
                self._skip(
                    seg.clip_id,
                    self.annotations,
                    f"invalid segment [start_frame="
                    f"{seg.start_frame}, stop_frame={seg.stop_frame}] (1-based, start<=stop)",
                )
                continue
            video = self._find_video(seg)
            fdir = self.root / seg.participant_id / "rgb_frames" / seg.video_id
            if video is not None:
                clip = self._make(
                    seg.clip_id, video, lambda v=video, s=seg: self._read_segment(v, s)
                )
            elif fdir.is_dir():
                paths = epic_frame_paths(fdir, seg.start_frame, seg.stop_frame)
                clip = self._make(
                    seg.clip_id,
                    fdir,
                    lambda paths=paths: read_image_sequence(
                        paths,
                        max_frames=self.max_frames,
                        resolution=self.resolution,
                        square=self.square,
                    ),
                )
            else:
                exts = ",".join(e[1:] for e in VIDEO_EXTENSIONS)
                self._skip(
                    seg.clip_id,
                    self.root / seg.participant_id,
                    f"no source for video {seg.video_id}: searched "
                    f"{self.root / seg.participant_id / 'videos' / seg.video_id}.{{{exts}}}"
                    f" (any case) and {fdir}/",
                )
                continue
            if clip is not None:
                yield clip


def epic_frame_paths(folder: pathlib.Path, start_frame: int, stop_frame: int) -> list[pathlib.Path]:
    """EPIC rgb_frames file names for 1-based inclusive ``[start_frame, stop_frame]``."""
    return [folder / f"frame_{k:010d}.jpg" for k in range(start_frame, stop_frame + 1)]
