"""Demonstration-video readers that yield clips of uint8 RGB frames ``[T, H, W, 3]``.

Three on-disk layouts are understood (see :func:`detect_layout`):

``videos``  a folder of video files (``.mp4 .avi .mov .mkv``, any case); one clip per file,
            clip id = file stem.  Decoded with ``cv2.VideoCapture``, converted BGR -> RGB.
``frames``  a folder of frame folders; each sub-folder is one clip (clip id = folder name) whose
            ``.png/.jpg/.jpeg`` images are ordered by *natural* sort (``f2 < f10``).
``epic``    the EPIC-KITCHENS-100 layout (annotation CSV of action segments), implemented in
            :mod:`ag2jax.data.epic`.

Clips are produced lazily by iterating a reader.  Each clip is optionally subsampled to at most
``max_frames`` frames (uniformly over its length, never holding more than that many) and
resized to a square ``resolution`` (centre crop then ``INTER_AREA`` resize, or a plain stretch).
A clip that cannot be read (no decodable frame, an unreadable image, fewer than
:data:`MIN_FRAMES` frames, missing source) is skipped, logged as a warning and recorded in the
reader's ``skipped`` list as a :class:`SkippedClip`; nothing is dropped silently.
"""

from __future__ import annotations

import logging
import pathlib
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

log = logging.getLogger(__name__)

VIDEO_EXTENSIONS: tuple[str, ...] = (".mp4", ".avi", ".mov", ".mkv")
IMAGE_EXTENSIONS: tuple[str, ...] = (".png", ".jpg", ".jpeg")
MIN_FRAMES = 3
SquareMode = Literal["crop", "stretch"]
SQUARE_MODES: tuple[str, ...] = ("crop", "stretch")


class ClipReadError(RuntimeError):
    """A single clip could not be read; readers turn it into a :class:`SkippedClip`."""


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
    clip_id: str
    path: str
    reason: str

    def to_json(self) -> dict[str, str]:
        return {"id": self.clip_id, "path": self.path, "reason": self.reason}


# ----------------------------------------------------------------------------- helpers


def natural_key(name: str) -> list[object]:
    """Sort key that orders embedded integers numerically: ``f2 < f10``."""
    return [int(tok) if tok.isdigit() else tok.lower() for tok in re.split(r"(\d+)", name)]


def uniform_indices(length: int, max_frames: int | None) -> np.ndarray:
    """``min(length, max_frames)`` indices spread uniformly over ``[0, length)``, first and last kept."""
    if max_frames is None or length <= max_frames:
        return np.arange(length, dtype=np.int64)
    return np.unique(np.round(np.linspace(0, length - 1, max_frames)).astype(np.int64))


def to_square(
    image: np.ndarray,
    resolution: int | None,
    square: str = "crop",
    interpolation: int = cv2.INTER_AREA,
) -> np.ndarray:
    """Resize one image (``[H,W]`` or ``[H,W,C]``) to ``resolution`` x ``resolution``.

    ``square="crop"`` takes the centred ``min(H,W)`` square first (keeps aspect ratio);
    ``"stretch"`` resizes the full image.  ``resolution=None`` returns the image unchanged.
    """
    if resolution is None:
        return image
    if square not in SQUARE_MODES:
        raise ValueError(f"square={square!r} is not one of {SQUARE_MODES}")
    h, w = image.shape[:2]
    if square == "crop" and h != w:
        s = min(h, w)
        y0, x0 = (h - s) // 2, (w - s) // 2
        image = image[y0 : y0 + s, x0 : x0 + s]
    if image.shape[0] == resolution and image.shape[1] == resolution:
        return np.ascontiguousarray(image)
    return cv2.resize(image, (resolution, resolution), interpolation=interpolation)


def list_videos(root: pathlib.Path) -> list[pathlib.Path]:
    """Video files directly inside ``root`` (any-case extension in VIDEO_EXTENSIONS), natural order."""
    files = [p for p in root.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS]
    return sorted(files, key=lambda p: natural_key(p.name))


def list_images(folder: pathlib.Path) -> list[pathlib.Path]:
    """Image files directly inside ``folder`` (IMAGE_EXTENSIONS, any case), natural order."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS]
    return sorted(files, key=lambda p: natural_key(p.name))


def require_dir(path: pathlib.Path, what: str) -> None:
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {path}")
    if not path.is_dir():
        raise NotADirectoryError(f"{what} must be a directory, got a file: {path}")


# ----------------------------------------------------------------------------- low-level readers

ReadResult = tuple[np.ndarray, np.ndarray, int, tuple[int, int]]


def _scan_video(
    path: pathlib.Path,
    start: int,
    stop: int | None,
    keep: set[int] | None,
    convert: Callable[[np.ndarray], np.ndarray],
) -> tuple[list[np.ndarray], list[int], int, tuple[int, int] | None]:
    """One sequential pass over frames ``[start, stop)``: ``convert`` the frames whose relative
    index is in ``keep`` (all when None), only ``grab`` the others.  Returns (frames, their
    indices, number of frames in the range, native (H, W) or None if no frame decoded)."""
    cap = cv2.VideoCapture(str(path))
    out: list[np.ndarray] = []
    kept: list[int] = []
    native_hw: tuple[int, int] | None = None
    count = 0
    try:
        if not cap.isOpened():
            raise ClipReadError(f"cv2.VideoCapture could not open {path}")
        if start > 0 and not cap.set(cv2.CAP_PROP_POS_FRAMES, float(start)):
            raise ClipReadError(f"cannot seek to frame {start} in {path}")
        while stop is None or start + count < stop:
            wanted = keep is None or count in keep
            if wanted or native_hw is None:
                ok, frame = cap.read()
                ok = ok and frame is not None
            else:
                ok, frame = cap.grab(), None
            if not ok:
                break
            if frame is not None:
                native_hw = frame.shape[:2]
                if wanted:
                    out.append(convert(frame))
                    kept.append(count)
            count += 1
    finally:
        cap.release()
    return out, kept, count, native_hw


def _frame_count_hint(path: pathlib.Path) -> int:
    cap = cv2.VideoCapture(str(path))
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()


def read_video(
    path: str | pathlib.Path,
    *,
    start: int = 0,
    stop: int | None = None,
    max_frames: int | None = None,
    indices: np.ndarray | None = None,
    resolution: int | None = None,
    square: str = "crop",
    color: bool = True,
) -> ReadResult:
    """Decode frames ``[start, stop)`` (0-based, ``stop=None`` = to the end) of a video.

    Frames kept: those at ``indices`` (relative to ``start``) when given, else
    ``uniform_indices(length, max_frames)``.  The length is taken from the container's frame
    count; if decoding finds a different number of frames, a second pass samples the true length,
    so the selection is exactly uniform while at most ``max_frames`` frames are ever held.
    Returns ``(frames, kept_indices, native_length, native_hw)``: RGB uint8 ``[T,H,W,3]``
    (grayscale ``[T,H,W]`` with ``color=False``), kept indices relative to ``start``, the number
    of frames decoded in the range and the native ``(H, W)``.  Raises :class:`ClipReadError` when
    the file cannot be opened, yields no frame, or ends before a requested index.
    """
    path = pathlib.Path(path)
    code = cv2.COLOR_BGR2RGB if color else cv2.COLOR_BGR2GRAY

    def convert(frame: np.ndarray) -> np.ndarray:
        return to_square(cv2.cvtColor(frame, code), resolution, square)

    if indices is not None:
        keep: set[int] | None = set(int(i) for i in indices)
    elif max_frames is None:
        keep = None
    else:
        hint = _frame_count_hint(path) - start
        hint = hint if stop is None else min(hint, stop - start)
        keep = set(uniform_indices(hint, max_frames).tolist()) if hint > 0 else set()
    frames, kept, count, native_hw = _scan_video(path, start, stop, keep, convert)
    if native_hw is None:
        where = f" from frame {start}" if start else ""
        raise ClipReadError(f"no decodable frames{where} in {path}")
    if indices is None and max_frames is not None:
        target = uniform_indices(count, max_frames).tolist()
        if kept != target:  # the container's frame count was wrong: sample the true length
            frames, kept, count, _ = _scan_video(path, start, stop, set(target), convert)
            if kept != target:
                raise ClipReadError(f"{path} decoded differently on a second pass ({count} frames)")
    elif indices is not None and len(kept) != len(keep):
        raise ClipReadError(
            f"{path} has {count} decodable frame(s); frame index {max(keep)} was requested"
        )
    return np.stack(frames), np.asarray(kept, np.int64), count, native_hw


def read_image(path: pathlib.Path, color: bool = True) -> np.ndarray:
    """Read one image as RGB uint8 ``[H,W,3]`` (or grayscale ``[H,W]``); raises ClipReadError."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR if color else cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ClipReadError(f"unreadable or missing image {path}")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB) if color else img


def read_image_sequence(
    paths: Sequence[pathlib.Path],
    *,
    max_frames: int | None = None,
    indices: np.ndarray | None = None,
    resolution: int | None = None,
    square: str = "crop",
    color: bool = True,
) -> ReadResult:
    """Read ordered image files; same arguments and return convention as :func:`read_video`.

    All images must share one size; an unreadable or differently sized image raises
    :class:`ClipReadError` naming the file.
    """
    if not paths:
        raise ClipReadError("no image files")
    keep = uniform_indices(len(paths), max_frames) if indices is None else np.asarray(indices)
    if keep.size and (keep.min() < 0 or keep.max() >= len(paths)):
        raise ClipReadError(
            f"{len(paths)} frame(s) available; frame index {int(keep.max())} "
            f"was requested (first file {paths[0]})"
        )
    out: list[np.ndarray] = []
    native_hw: tuple[int, int] | None = None
    for i in keep:
        img = read_image(paths[i], color)
        if native_hw is None:
            native_hw = img.shape[:2]
        elif img.shape[:2] != native_hw:
            raise ClipReadError(
                f"image {paths[i]} has size {img.shape[:2]}, expected {native_hw} "
                f"like the first frame"
            )
        out.append(to_square(img, resolution, square))
    if native_hw is None:
        raise ClipReadError(f"no frame indices requested from {paths[0].parent}")
    return np.stack(out), keep.astype(np.int64), len(paths), native_hw


# ----------------------------------------------------------------------------- clip readers


class ClipReader:
    """Base class: iterate to get :class:`Clip` objects lazily; failures land in ``skipped``.

    ``resolution`` (square side, ``None`` = native), ``max_frames`` (uniform subsample bound,
    ``None`` = all) and ``square`` (``'crop'`` or ``'stretch'``) apply to every clip.
    """

    def __init__(
        self, *, resolution: int | None = None, max_frames: int | None = None, square: str = "crop"
    ):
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

    def _clips(self) -> Iterator[Clip]:
        for d in self.folders:
            images = list_images(d)
            if not images:
                self._skip(d.name, d, f"no frames with extensions {', '.join(IMAGE_EXTENSIONS)}")
                continue
            clip = self._make(
                d.name,
                d,
                lambda images=images: read_image_sequence(
                    images,
                    max_frames=self.max_frames,
                    resolution=self.resolution,
                    square=self.square,
                ),
            )
            if clip is not None:
                yield clip


# ----------------------------------------------------------------------------- layout detection

Layout = Literal["videos", "frames", "epic"]


def detect_layout(path: str | pathlib.Path) -> Layout:
    """Classify ``path``: a ``.csv`` file -> ``'epic'``; a folder holding video files ->
    ``'videos'``; a folder whose sub-folders hold images -> ``'frames'``.  Anything else raises."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"input path not found: {path}")
    if path.is_file():
        if path.suffix.lower() == ".csv":
            return "epic"
        raise ValueError(
            f"cannot detect layout of file {path}: expected a .csv annotation file "
            f"(EPIC-KITCHENS) or a directory"
        )
    if list_videos(path):
        return "videos"
    if any(d.is_dir() and list_images(d) for d in path.iterdir()):
        return "frames"
    raise ValueError(
        f"cannot detect layout of {path}: expected video files ({', '.join(VIDEO_EXTENSIONS)}) "
        f"directly inside it ('videos'), sub-folders of images ({', '.join(IMAGE_EXTENSIONS)}) "
        f"('frames'), or an EPIC-KITCHENS annotation .csv ('epic', pass the CSV)"
    )


def open_clips(
    path: str | pathlib.Path,
    *,
    annotations: str | pathlib.Path | None = None,
    resolution: int | None = None,
    max_frames: int | None = None,
    square: str = "crop",
) -> ClipReader:
    """Build the reader for ``path``.  With ``annotations`` (or ``path`` being a CSV, whose folder
    is then the EPIC root) the EPIC reader is used; otherwise the layout is detected."""
    path = pathlib.Path(path)
    kw: dict = dict(resolution=resolution, max_frames=max_frames, square=square)
    from ag2jax.data.epic import EpicReader  # epic builds on this module

    if annotations is not None:
        return EpicReader(root=path, annotations=pathlib.Path(annotations), **kw)
    layout = detect_layout(path)
    if layout == "epic":
        return EpicReader(root=path.parent, annotations=path, **kw)
    if layout == "videos":
        return VideoFolderReader(root=path, **kw)
    return FrameFolderReader(root=path, **kw)
