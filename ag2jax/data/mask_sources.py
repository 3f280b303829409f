"""Mask sources: the agent masks ``[T,H,W]`` (nonzero = agent) aligned with a clip's frames.

Simulator segmentation arrives as arrays (:class:`ArrayMaskSource`); user masks as mask videos
or frame folders matched by clip id (:class:`FolderMaskSource`); human hands and people are
detected by :class:`ag2jax.data.human_masks.HumanMaskSource`.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping
from typing import Protocol

import numpy as np

from ag2jax.data.decode import ClipReadError, read_image_sequence, read_video, to_square
from ag2jax.data.files import VIDEO_EXTENSIONS, list_images
from ag2jax.data.video_io import Clip


class MaskUnavailable(ClipReadError):
    """No usable mask for a clip; the writer skips and reports the clip."""


class MaskSource(Protocol):
    """Callable giving the agent masks ``[T,H,W]`` (nonzero = agent) aligned with ``clip.frames``.

    Raises :class:`MaskUnavailable` (or :class:`ClipReadError`) when a clip has no usable mask.
    A source whose ``thread_safe`` attribute is true may be called from several threads at
    once (the dataset writer then removes the agent of several clips in parallel); one whose
    ``process_safe`` attribute is true is pickled to worker processes instead.
    """

    def __call__(self, clip: Clip) -> np.ndarray: ...


class ArrayMaskSource:
    """Masks already in memory, e.g. simulator segmentation: ``{clip_id: [T,H,W] array}``."""

    thread_safe = True

    def __init__(self, masks: Mapping[str, np.ndarray]):
        self.masks = masks

    def __call__(self, clip: Clip) -> np.ndarray:
        if clip.clip_id not in self.masks:
            raise MaskUnavailable(f"no mask array for clip {clip.clip_id!r}")
        return np.asarray(self.masks[clip.clip_id]) != 0


class FolderMaskSource:
    """User-supplied masks in ``root``, named like the clips' frames: a folder ``<root>/<clip_id>/``
    of mask images, or a mask video ``<root>/<clip_id>.<ext>``.

    Masks are read as grayscale at the clip's *native* size and frame count, checked against the
    clip (ValueError naming both ``[T,H,W]`` shapes and the clip id on mismatch), taken at the
    clip's kept ``frame_indices`` and mapped through the clip's square resize (a resized pixel is
    agent if any of its source pixels is).  Agent = value > ``image_threshold`` (default 0:
    nonzero) for images and > ``video_threshold`` (default 127) for videos, because lossy video
    codecs smear a binary mask's zeros into small positive values.
    """

    thread_safe = True  # reads files only
    process_safe = True  # small to pickle: a writer may call it in worker processes

    def __init__(
        self, root: str | pathlib.Path, *, image_threshold: int = 0, video_threshold: int = 127
    ):
        self.root = pathlib.Path(root)
        if not self.root.is_dir():
            raise FileNotFoundError(f"mask folder not found: {self.root}")
        self.image_threshold, self.video_threshold = image_threshold, video_threshold

    def _find_video(self, clip_id: str) -> pathlib.Path | None:
        for ext in VIDEO_EXTENSIONS:
            for cand in (ext, ext.upper()):
                p = self.root / f"{clip_id}{cand}"
                if p.is_file():
                    return p
        return None

    def __call__(self, clip: Clip) -> np.ndarray:
        folder = self.root / clip.clip_id
        video = self._find_video(clip.clip_id)
        if folder.is_dir() and list_images(folder):
            raw, _, n, hw = read_image_sequence(
                list_images(folder), indices=clip.frame_indices, color=False
            )
            agent = raw > self.image_threshold
        elif video is not None:
            raw, _, n, hw = read_video(video, indices=clip.frame_indices, color=False)
            agent = raw > self.video_threshold
        else:
            exts = ",".join(e[1:] for e in VIDEO_EXTENSIONS)
            raise MaskUnavailable(
                f"no mask for clip {clip.clip_id!r}: searched image folder "
                f"{folder}/ and videos {self.root / clip.clip_id}.{{{exts}}}"
            )
        t_native = clip.native_length if clip.native_length is not None else len(clip.frames)
        hw_native = clip.native_hw if clip.native_hw is not None else clip.frames.shape[1:3]
        if (n, *hw) != (t_native, *hw_native):
            raise ValueError(
                f"agent mask shape {(n, *hw)} does not match frame shape "
                f"{(t_native, *hw_native)} [T,H,W] for clip {clip.clip_id!r} "
                f"(mask source {folder if video is None else video})"
            )
        m = agent.astype(np.uint8) * 255
        return np.stack([to_square(mi, clip.resolution, clip.square) > 0 for mi in m])
