"""Decoding the frames of one clip: a video file or an ordered list of image files.

Both readers keep a subset of frames -- explicit ``indices`` or :func:`uniform_indices` (at most
``max_frames``, spread uniformly over the clip, first and last kept) -- and resize every kept
frame to a square ``resolution`` with :func:`to_square` (centre crop then ``INTER_AREA`` resize,
or a plain stretch).  They return ``(frames, kept_indices, native_length, native_hw)``
(:data:`ReadResult`) so side data such as agent masks can be mapped the same way, and raise
:class:`ClipReadError` for a clip that cannot be read.  Frames are RGB (OpenCV's BGR is
converted here) or grayscale with ``color=False``.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Sequence

import cv2
import numpy as np

SQUARE_MODES: tuple[str, ...] = ("crop", "stretch")


class ClipReadError(RuntimeError):
    """A single clip could not be read; readers turn it into a
    :class:`~ag2jax.data.video_io.SkippedClip`."""


def uniform_indices(length: int, max_frames: int | None) -> np.ndarray:
    """``min(length, max_frames)`` indices spread uniformly over ``[0, length)``, first and
    last kept."""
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
