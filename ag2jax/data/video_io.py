"""Clip readers of the ``videos`` and ``frames`` layouts, and what every reader yields.

``videos``  a folder of video files (``.mp4 .avi .mov .mkv``, any case); one clip per file,
            clip id = file stem.  Decoded with ``cv2.VideoCapture``, converted BGR -> RGB.
``frames``  a folder of frame folders; each sub-folder is one clip (clip id = folder name) whose
            ``.png/.jpg/.jpeg`` images are ordered by *natural* sort (``f2 < f10``).

Clips are produced lazily by iterating a reader.  Each clip is optionally subsampled to at most
``max_frames`` frames (uniformly over its length, never holding more than that many) and
resized to a square ``resolution`` (see :mod:`ag2jax.data.decode`).  A clip that cannot be read
(no decodable frame, an unreadable image, fewer than :data:`MIN_FRAMES` frames, missing source)
is skipped, logged as a warning and recorded in the reader's ``skipped`` list as a
:class:`SkippedClip`; nothing is dropped silently.  The EPIC-KITCHENS reader is in
:mod:`ag2jax.data.epic`; :func:`ag2jax.data.readers.open_clips` picks the reader for a path.
"""

from __future__ import annotations

import collections
import concurrent.futures
import logging
import pathlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ag2jax.checks import is_positive_int
from ag2jax.data.decode import (
    SQUARE_MODES,
    ClipReadError,
    ReadResult,
    read_image_sequence,
    read_video,
)
from ag2jax.data.files import (
    IMAGE_EXTENSIONS,
    VIDEO_EXTENSIONS,
    list_images,
    list_videos,
    natural_key,
    require_dir,
)

log = logging.getLogger(__name__)

MIN_FRAMES = 3


@dataclass(frozen=True)
class Clip:
    """One demonstration clip.

    ``frames`` is uint8 RGB ``[T, H, W, 3]``.  The remaining fields describe how ``frames`` was
    derived from the source so that per-frame side data (agent masks) can be mapped identically:
    ``frame_indices`` are 0-based indices of the kept frames within the clip's native frame
    sequence of ``native_length`` frames of size ``native_hw``; ``resolution``/``square`` are the
    resize that was applied (``None`` = native size).
    """

    clip_id: str
    frames: np.ndarray
    source: str
    frame_indices: np.ndarray | None = None
    native_length: int | None = None
    native_hw: tuple[int, int] | None = None
    resolution: int | None = None
    square: str = "crop"


@dataclass(frozen=True)
class SkippedClip:
    """A clip left out of a dataset: its id, where it came from and why (reported, not dropped)."""

    clip_id: str
    path: str
    reason: str

    def to_json(self) -> dict[str, str]:
        """The manifest's ``skipped`` entry: ``{"id", "path", "reason"}``."""
        return {"id": self.clip_id, "path": self.path, "reason": self.reason}


class ClipReader:
    """Base class: iterate to get :class:`Clip` objects lazily; failures land in ``skipped``.

    ``resolution`` (square side, ``None`` = native), ``max_frames`` (uniform subsample bound,
    ``None`` = all) and ``square`` (``'crop'`` or ``'stretch'``) apply to every clip.
    ``workers`` > 1: the frame-folder reader decodes up to 2 x workers clips ahead on that many
    threads (OpenCV decodes without the GIL); clips and skips come in the same order.
    """

    def __init__(
        self,
        *,
        resolution: int | None = None,
        max_frames: int | None = None,
        square: str = "crop",
        workers: int = 1,
    ):
        if not is_positive_int(workers):
            raise ValueError(f"workers must be a positive int, got {workers!r}")
        self.workers = workers
        if resolution is not None and resolution < 1:
            raise ValueError(f"resolution must be a positive int or None, got {resolution}")
        if max_frames is not None and max_frames < MIN_FRAMES:
            raise ValueError(f"max_frames must be >= {MIN_FRAMES} or None, got {max_frames}")
        if square not in SQUARE_MODES:
            raise ValueError(f"square={square!r} is not one of {SQUARE_MODES}")
        self.resolution, self.max_frames, self.square = resolution, max_frames, square
        self.skipped: list[SkippedClip] = []

    def _skip(self, clip_id: str, path: pathlib.Path | str, reason: str) -> None:
        self.skipped.append(SkippedClip(clip_id, str(path), reason))
        log.warning("skipping clip %r (%s): %s", clip_id, path, reason)

    def _make(
        self, clip_id: str, path: pathlib.Path, read: Callable[[], ReadResult]
    ) -> Clip | None:
        try:
            frames, kept, n, hw = read()
        except ClipReadError as e:
            self._skip(clip_id, path, str(e))
            return None
        if n < MIN_FRAMES:
            self._skip(clip_id, path, f"only {n} frame(s); at least {MIN_FRAMES} are needed")
            return None
        return Clip(clip_id, frames, str(path), kept, n, hw, self.resolution, self.square)

    def __iter__(self) -> Iterator[Clip]:
        """Yield the readable clips; ``skipped`` is reset and refilled by each full pass."""
        self.skipped = []
        yield from self._clips()

    def _clips(self) -> Iterator[Clip]:
        raise NotImplementedError(f"{type(self).__name__} must implement _clips")


class VideoFolderReader(ClipReader):
    """One clip per video file directly inside ``root`` (clip id = file stem)."""

    def __init__(self, root: str | pathlib.Path, **kw):
        super().__init__(**kw)
        self.root = pathlib.Path(root)
        require_dir(self.root, "video folder")
        self.paths = list_videos(self.root)
        if not self.paths:
            raise FileNotFoundError(
                f"no videos found in {self.root} (searched extensions "
                f"{', '.join(VIDEO_EXTENSIONS)}, any case)"
            )

    def _clips(self) -> Iterator[Clip]:
        seen: set[str] = set()
        for p in self.paths:
            if p.stem in seen:
                self._skip(p.stem, p, "duplicate clip id (another video has the same stem)")
                continue
            seen.add(p.stem)
            clip = self._make(
                p.stem,
                p,
                lambda p=p: read_video(
                    p, max_frames=self.max_frames, resolution=self.resolution, square=self.square
                ),
            )
            if clip is not None:
                yield clip


class FrameFolderReader(ClipReader):
    """One clip per sub-folder of ``root`` holding image frames (clip id = folder name)."""

    def __init__(self, root: str | pathlib.Path, **kw):
        super().__init__(**kw)
        self.root = pathlib.Path(root)
        require_dir(self.root, "frame-folder root")
        self.folders = sorted(
            (p for p in self.root.iterdir() if p.is_dir()), key=lambda p: natural_key(p.name)
        )
        if not self.folders:
            raise FileNotFoundError(f"no frame folders (sub-directories) found in {self.root}")

    def _read(self, d: pathlib.Path) -> ReadResult:
        images = list_images(d)
        if not images:
            raise ClipReadError(f"no frames with extensions {', '.join(IMAGE_EXTENSIONS)}")
        return read_image_sequence(
            images, max_frames=self.max_frames, resolution=self.resolution, square=self.square
        )

    def _clips(self) -> Iterator[Clip]:
        for d, read in read_ahead(self.folders, self._read, self.workers):
            clip = self._make(d.name, d, read)
            if clip is not None:
                yield clip


def read_ahead(
    items: list, read: Callable[[Any], ReadResult], workers: int
) -> Iterator[tuple[Any, Callable[[], ReadResult]]]:
    """``(item, thunk)`` in order, each thunk returning (or raising) ``read(item)``; with
    ``workers`` > 1 the reads run on that many threads, at most 2 x workers ahead."""
    if workers <= 1:
        yield from ((it, lambda it=it: read(it)) for it in items)
        return
    with concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="decode") as pool:
        pending: collections.deque = collections.deque()
        for it in items:
            pending.append((it, pool.submit(read, it)))
            if len(pending) > 2 * workers:
                first, fut = pending.popleft()
                yield first, fut.result
        while pending:
            first, fut = pending.popleft()
            yield first, fut.result
