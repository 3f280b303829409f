"""Agent removal ("inpainting the agent out") and the writer of the agent-agnostic dataset D^a.

Algorithm of :func:`remove_agent`, per clip of ``T`` frames with boolean agent masks ``M_t``:

1. **Dilate** every mask with an elliptical kernel of radius ``r`` pixels (default 5 px at 128 px,
   scaled linearly with ``min(H, W)``), so that blurred agent edges and shadows are covered too.
2. **Temporal median**: every masked pixel ``(t, y, x)`` is replaced by the per-channel median of
   that pixel's *unmasked* values in frames ``[t - w, t + w]`` (default ``w = 15``).  Masked values
   are pushed to the end of a sort along time and the median is read from the first ``k`` valid
   entries, so the whole step is vectorised in numpy; pixels are processed in chunks so the
   gathered window stays below ``max_window_bytes``.
3. **Spatial fallback**: pixels with no unmasked value in their window (the agent covered them
   during the whole window) are filled by ``cv2.inpaint`` (Telea) on the frame produced by step 2,
   so the inpainting also draws on the temporally restored neighbourhood.

Unmasked pixels are returned unchanged.  Masks come from a :class:`MaskSource`: simulator
segmentation (:class:`ArrayMaskSource`), user mask videos / frame folders matched by clip id
(:class:`FolderMaskSource`), or human hand/person detection (:mod:`ag2jax.data.human_masks`).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import pathlib
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from ag2jax.data.video_io import (
    MIN_FRAMES,
    VIDEO_EXTENSIONS,
    Clip,
    ClipReadError,
    SkippedClip,
    list_images,
    read_image_sequence,
    read_video,
    to_square,
)

log = logging.getLogger(__name__)

MANIFEST_FORMAT = "ag2jax-clips-v1"
MANIFEST_NAME = "manifest.json"
FRAME_NAME = "{:06d}.png"


@dataclass(frozen=True)
class AgentRemovalConfig:
    """Parameters of :func:`remove_agent` (see the module docstring for the algorithm)."""

    dilate_radius: float = 5.0  # pixels at ``reference_resolution``
    reference_resolution: int = 128
    scale_dilation: bool = True  # scale the radius with min(H, W) / reference_resolution
    temporal_window: int = 15  # +- frames searched for unmasked values
    inpaint_radius: int = 3  # cv2.inpaint (Telea) neighbourhood radius in pixels
    max_window_bytes: int = 64 << 20  # bound on the gathered [window, pixels, 3] float32 block

    def dilation_px(self, height: int, width: int) -> int:
        scale = min(height, width) / self.reference_resolution if self.scale_dilation else 1.0
        return max(0, int(round(self.dilate_radius * scale)))


def dilate_masks(masks: np.ndarray, radius: int) -> np.ndarray:
    """Dilate boolean masks ``[T,H,W]`` with an elliptical ``(2r+1)``-pixel kernel."""
    if radius <= 0:
        return masks.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return np.stack([cv2.dilate(m.astype(np.uint8), kernel) > 0 for m in masks])


def _masked_median(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Median over axis 0 of ``values [W,n,C]`` using only entries where ``valid [W,n]``.

    Every column must have at least one valid entry.  Invalid entries become +inf, sort to the
    end, and the median of the ``k`` valid ones is the mean of sorted positions ``(k-1)//2`` and
    ``k//2``.
    """
    v = np.where(valid[..., None], values, np.inf)
    v.sort(axis=0)
    k = valid.sum(axis=0)  # [n]
    lo = ((k - 1) // 2)[None, :, None]
    hi = (k // 2)[None, :, None]
    lo_v = np.take_along_axis(v, np.broadcast_to(lo, (1,) + v.shape[1:]), axis=0)[0]
    hi_v = np.take_along_axis(v, np.broadcast_to(hi, (1,) + v.shape[1:]), axis=0)[0]
    return 0.5 * (lo_v + hi_v)


def check_mask_shape(frames: np.ndarray, masks: np.ndarray, clip_id: str | None = None) -> None:
    """Raise ValueError unless ``masks.shape == frames.shape[:3]`` (``[T,H,W]``)."""
    if masks.shape != frames.shape[:3]:
        raise ValueError(
            f"agent mask shape {tuple(masks.shape)} does not match frame shape "
            f"{tuple(frames.shape[:3])} [T,H,W] for clip {clip_id!r}; masks must have "
            f"one [H,W] mask per frame"
        )


def remove_agent(
    frames: np.ndarray,
    masks: np.ndarray,
    cfg: AgentRemovalConfig | None = None,
    *,
    clip_id: str | None = None,
) -> np.ndarray:
    """Return a copy of ``frames`` (uint8 ``[T,H,W,3]``) with the agent in ``masks`` removed.

    ``masks`` is ``[T,H,W]`` bool or integer (nonzero = agent).  Pure numpy/cv2; the algorithm is
    described in the module docstring.
    """
    cfg = cfg or AgentRemovalConfig()
    frames, masks = np.asarray(frames), np.asarray(masks)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(
            f"frames must be uint8 [T,H,W,3], got {frames.dtype} {frames.shape} "
            f"for clip {clip_id!r}"
        )
    check_mask_shape(frames, masks, clip_id)
    t_len, h, w = masks.shape
    dil = dilate_masks(masks != 0, cfg.dilation_px(h, w))
    out = frames.copy()
    win = max(0, int(cfg.temporal_window))
    for t in range(t_len):
        ys, xs = np.nonzero(dil[t])
        if ys.size == 0:
            continue
        lo, hi = max(0, t - win), min(t_len, t + win + 1)
        chunk = max(1, cfg.max_window_bytes // ((hi - lo) * 3 * 4))
        hole = np.zeros((h, w), np.uint8)
        for s in range(0, ys.size, chunk):
            cy, cx = ys[s : s + chunk], xs[s : s + chunk]
            valid = ~dil[lo:hi, cy, cx]  # [W, n]
            has = valid.any(axis=0)
            if has.any():
                vals = frames[lo:hi, cy[has], cx[has]].astype(np.float32)  # [W, n', 3]
                med = _masked_median(vals, valid[:, has])
                out[t, cy[has], cx[has]] = np.clip(np.round(med), 0, 255).astype(np.uint8)
            hole[cy[~has], cx[~has]] = 255
        if hole.any():
            out[t] = cv2.inpaint(out[t], hole, float(cfg.inpaint_radius), cv2.INPAINT_TELEA)
    return out


# ----------------------------------------------------------------------------- mask sources


class MaskUnavailable(ClipReadError):
    """No usable mask for a clip; the writer skips and reports the clip."""


class MaskSource(Protocol):
    """Callable giving the agent masks ``[T,H,W]`` (nonzero = agent) aligned with ``clip.frames``.

    Raises :class:`MaskUnavailable` (or :class:`ClipReadError`) when a clip has no usable mask.
    """

    def __call__(self, clip: Clip) -> np.ndarray: ...


class ArrayMaskSource:
    """Masks already in memory, e.g. simulator segmentation: ``{clip_id: [T,H,W] array}``."""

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


# ----------------------------------------------------------------------------- dataset writer


def _safe_clip_id(clip_id: str) -> str | None:
    """Reason why ``clip_id`` cannot be a directory name, or None if it can."""
    if (
        not clip_id
        or clip_id in (".", "..")
        or "/" in clip_id
        or "\\" in clip_id
        or "\0" in clip_id
    ):
        return f"clip id {clip_id!r} is not usable as a directory name"
    return None


def _check_target(out_dir: pathlib.Path, overwrite: bool) -> None:
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise NotADirectoryError(f"output path exists and is not a directory: {out_dir}")
    if not any(out_dir.iterdir()):
        return
    manifest = out_dir / MANIFEST_NAME
    if not manifest.is_file():
        raise FileExistsError(
            f"output directory {out_dir} is not empty and holds no "
            f"{MANIFEST_NAME}; refusing to replace data that is not an ag2jax "
            f"dataset; choose a new or empty directory"
        )
    try:
        fmt = json.loads(manifest.read_text()).get("format")
    except (ValueError, AttributeError):
        fmt = None
    if fmt != MANIFEST_FORMAT:
        raise FileExistsError(
            f"{manifest} exists but its format is {fmt!r}, not "
            f"{MANIFEST_FORMAT!r}; refusing to replace it"
        )
    if not overwrite:
        raise FileExistsError(
            f"output directory {out_dir} already holds a dataset ({MANIFEST_NAME});"
            f" pass overwrite=True (--overwrite) to replace it"
        )


def _swap_into_place(tmp: pathlib.Path, out_dir: pathlib.Path) -> None:
    """Move the finished ``tmp`` dataset to ``out_dir``, replacing an old one only at the end."""
    if out_dir.exists() and not any(out_dir.iterdir()):
        out_dir.rmdir()
    if not out_dir.exists():
        tmp.rename(out_dir)
        return
    old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
    out_dir.rename(old)
    try:
        tmp.rename(out_dir)
    except OSError:
        old.rename(out_dir)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _write_frames(folder: pathlib.Path, frames: np.ndarray) -> None:
    folder.mkdir(parents=True)
    for i, f in enumerate(frames):
        path = folder / FRAME_NAME.format(i)
        if not cv2.imwrite(
            str(path), cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 3]
        ):
            raise OSError(f"cv2.imwrite failed for {path}")


def write_dataset(
    clips: Iterable[Clip],
    masks_source: MaskSource | Mapping[str, np.ndarray] | None,
    out_dir: str | pathlib.Path,
    resolution: int,
    *,
    removal: AgentRemovalConfig | None = None,
    overwrite: bool = False,
    extra_skipped: Iterable[SkippedClip] = (),
) -> dict:
    """Write D^a: ``out_dir/clips/<clip_id>/000000.png ...`` and ``out_dir/manifest.json``.

    Each clip's agent is removed with ``masks_source`` (``None`` = keep the agent, manifest says
    ``agent_removed: false``), frames are brought to ``resolution`` x ``resolution`` (centre crop +
    INTER_AREA if the reader did not already), and stored as PNG.  Clips whose mask is unavailable
    or whose id is unusable/duplicated, and clips of fewer than ``MIN_FRAMES`` frames, are skipped
    and reported; the manifest's ``skipped`` lists
    those plus ``clips.skipped`` (the reader's skips, read after iteration) and ``extra_skipped``.
    Everything is written into a temporary sibling directory that replaces ``out_dir`` only when
    complete.  An ``out_dir`` holding an ag2jax dataset is replaced only with ``overwrite=True``;
    a non-empty ``out_dir`` without one is never touched.  Returns the manifest dict.
    """
    out_dir = pathlib.Path(out_dir)
    if resolution < 1:
        raise ValueError(f"resolution must be a positive int, got {resolution}")
    if isinstance(masks_source, Mapping):
        masks_source = ArrayMaskSource(masks_source)
    removal = removal or AgentRemovalConfig()
    _check_target(out_dir, overwrite)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        entries: list[dict] = []
        skipped: list[SkippedClip] = []

        def skip(clip: Clip, reason: str) -> None:
            skipped.append(SkippedClip(clip.clip_id, clip.source, reason))
            log.warning("skipping clip %r (%s): %s", clip.clip_id, clip.source, reason)

        seen: set[str] = set()
        for clip in clips:
            bad = (
                _safe_clip_id(clip.clip_id)
                or ("duplicate clip id" if clip.clip_id in seen else None)
                or (
                    f"only {len(clip.frames)} frame(s); at least {MIN_FRAMES} are needed"
                    if len(clip.frames) < MIN_FRAMES
                    else None
                )
            )
            if bad:
                skip(clip, bad)
                continue
            frames = clip.frames
            if masks_source is not None:
                try:
                    masks = masks_source(clip)
                except ClipReadError as e:
                    skip(clip, f"agent mask unavailable: {e}")
                    continue
                frames = remove_agent(frames, masks, removal, clip_id=clip.clip_id)
            if frames.shape[1:3] != (resolution, resolution):
                frames = np.stack([to_square(f, resolution, clip.square) for f in frames])
            seen.add(clip.clip_id)
            _write_frames(tmp / "clips" / clip.clip_id, frames)
            entries.append(
                {"id": clip.clip_id, "num_frames": int(len(frames)), "source": clip.source}
            )
        all_skipped = [*getattr(clips, "skipped", []), *extra_skipped, *skipped]
        if not entries:
            details = (
                "; ".join(f"{s.clip_id}: {s.reason}" for s in all_skipped) or "input was empty"
            )
            raise ValueError(
                f"no clips to write to {out_dir} ({len(all_skipped)} skipped: {details})"
            )
        manifest = {
            "format": MANIFEST_FORMAT,
            "resolution": int(resolution),
            "agent_removed": masks_source is not None,
            "removal": dataclasses.asdict(removal) if masks_source is not None else None,
            "clips": entries,
            "skipped": [s.to_json() for s in all_skipped],
        }
        (tmp / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1))
        _check_target(out_dir, overwrite)  # nothing appeared meanwhile
        _swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest
