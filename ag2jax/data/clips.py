"""Clip-dataset protocol used by encoder pretraining, an in-memory implementation and a toy
generator.

A clip dataset exposes ``num_clips``, ``lengths`` (frames per clip, each >= 3) and
``frames(clip_index, frame_indices) -> uint8 [n, H, W, 3]`` at the training resolution.
A dataset held in memory also exposes ``array`` (uint8 [sum(lengths), H, W, 3], the clips
one after another) and ``offsets`` (int64 [num_clips + 1], clip ``c`` is
``array[offsets[c]:offsets[c + 1]]``): :func:`gather_frames` then reads a whole batch with one
indexing operation instead of one call per clip (which, beside a thread holding the
interpreter lock, waits for the lock at every call).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import cv2
import numpy as np


@runtime_checkable
class ClipDataset(Protocol):
    """Random access to frames of video clips (all frames at one square resolution)."""

    num_clips: int
    lengths: np.ndarray

    def frames(self, clip_index: int, frame_indices: np.ndarray) -> np.ndarray:
        """uint8 [len(frame_indices), H, W, 3] frames of clip ``clip_index``."""
        ...


def resize_frames(frames: np.ndarray, resolution: int) -> np.ndarray:
    """Resize uint8 [T, H, W, 3] frames to [T, resolution, resolution, 3] (cv2, area/linear filter).

    Non-square frames are stretched to a square; frames already at the resolution are returned
    as is.
    """
    t, h, w, _ = frames.shape
    if (h, w) == (resolution, resolution):
        return frames
    interp = cv2.INTER_AREA if resolution < min(h, w) else cv2.INTER_LINEAR
    out = np.empty((t, resolution, resolution, 3), np.uint8)
    for n in range(t):
        out[n] = cv2.resize(frames[n], (resolution, resolution), interpolation=interp)
    return out


class InMemoryClips:
    """:class:`ClipDataset` over a list of uint8 [T_c, H, W, 3] arrays held in memory.

    ``resolution`` (optional) resizes every clip once at construction; otherwise all clips must
    already share one square resolution.
    """

    def __init__(self, clips: Sequence[np.ndarray], resolution: int | None = None) -> None:
        if len(clips) == 0:
            raise ValueError("InMemoryClips needs at least one clip")
        stored = []
        for c, clip in enumerate(clips):
            clip = np.asarray(clip)
            if clip.dtype != np.uint8 or clip.ndim != 4 or clip.shape[-1] != 3:
                raise ValueError(
                    f"clip {c} must be uint8 [T, H, W, 3], got {clip.dtype} {clip.shape}"
                )
            if clip.shape[0] < 3:
                raise ValueError(f"clip {c} has {clip.shape[0]} frames; every clip needs >= 3")
            stored.append(resize_frames(clip, resolution) if resolution is not None else clip)
        shapes = {s.shape[1:] for s in stored}
        if len(shapes) != 1 or next(iter(shapes))[0] != next(iter(shapes))[1]:
            raise ValueError(
                "clips must share one square frame size (pass resolution=...), "
                f"got {sorted(shapes)}"
            )
        self.array = np.concatenate(stored)
        self.resolution = int(stored[0].shape[1])
        self.num_clips = len(stored)
        self.lengths = np.array([s.shape[0] for s in stored], np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)]).astype(np.int64)

    def frames(self, clip_index: int, frame_indices: np.ndarray) -> np.ndarray:
        if not 0 <= int(clip_index) < self.num_clips:
            raise IndexError(f"clip_index {clip_index} out of range [0, {self.num_clips})")
        idx = np.asarray(frame_indices, np.int64)
        n = self.lengths[clip_index]
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise IndexError(
                f"frame indices {idx.tolist()} out of range [0, {n}) for clip {clip_index}"
            )
        return self.array[self.offsets[int(clip_index)] + idx]


def gather_frames(
    dataset: ClipDataset, clip_ids: np.ndarray, frame_idx: np.ndarray, resolution: int
) -> np.ndarray:
    """uint8 ``[*S, F, resolution, resolution, 3]``: frames ``frame_idx[..., f]`` of clips
    ``clip_ids`` (shape ``S``, e.g. ``[B]`` or ``[K, B]``; ``frame_idx`` is ``[*S, F]``).

    One indexing operation over ``dataset.array`` for a dataset held in memory at
    ``resolution`` (module docstring), else one ``dataset.frames`` call per clip."""
    clip_ids = np.asarray(clip_ids, np.int64)
    frame_idx = np.asarray(frame_idx, np.int64)
    shape = (*frame_idx.shape, resolution, resolution, 3)
    array = getattr(dataset, "array", None)
    if array is not None and array.shape[1:] == shape[-3:] and array.dtype == np.uint8:
        lengths = np.asarray(dataset.lengths)
        if clip_ids.size and (clip_ids.min() < 0 or clip_ids.max() >= len(lengths)):
            raise IndexError(f"clip indices {clip_ids.min()}..{clip_ids.max()} out of range "
                             f"[0, {len(lengths)})")  # fmt: skip
        if clip_ids.size and (
            frame_idx.min() < 0 or np.any(frame_idx >= lengths[clip_ids][..., None])
        ):
            raise IndexError("frame indices out of range of their clips' lengths")
        flat = dataset.offsets[clip_ids][..., None] + frame_idx
        return np.take(array, flat.reshape(-1), axis=0).reshape(shape)
    out = np.empty(shape, np.uint8).reshape(-1, *shape[-4:])
    for b, (c, idx) in enumerate(zip(clip_ids.reshape(-1), frame_idx.reshape(-1, shape[-4]))):
        f = np.asarray(dataset.frames(int(c), idx))
        if f.shape != out.shape[1:] or f.dtype != np.uint8:
            raise ValueError(
                f"dataset.frames({int(c)}, ...) returned {f.dtype} {f.shape}; "
                f"expected uint8 {out.shape[1:]} "
                f"(the dataset must serve frames at resolution {resolution})"
            )
        out[b] = f
    return out.reshape(shape)


def moving_bar_clips(num_clips: int, length: int, size: int, seed: int = 0) -> list[np.ndarray]:
    """Toy clips whose content changes smoothly with time: a bright vertical bar sweeping across.

    Clip ``c`` has its own bar colour, width and background (plus small pixel noise); at frame ``t``
    the bar's left edge sits at ``round(t * (size - width) / (length - 1))``.  Returns uint8
    [length, size, size, 3] arrays.
    """
    rng = np.random.default_rng(seed)
    clips = []
    xs = np.arange(size)[None, :]
    for _ in range(num_clips):
        colour = rng.integers(128, 256, 3)
        background = rng.integers(0, 96, 3)
        width = int(rng.integers(max(2, size // 8), max(3, size // 4)))
        travel = (size - width) * np.linspace(0.0, 1.0, length)
        left = np.round(travel)[:, None]
        mask = (xs >= left) & (xs < left + width)  # [T, W]
        img = np.where(mask[:, None, :, None], colour, background)  # [T, 1, W, 3]
        img = np.broadcast_to(img, (length, size, size, 3)).astype(np.uint8)
        noise = rng.integers(0, 8, img.shape, dtype=np.uint8)
        clips.append(np.clip(img.astype(np.int16) + noise, 0, 255).astype(np.uint8))
    return clips
