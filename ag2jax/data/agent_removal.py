"""Agent removal ("inpainting the agent out") from the frames of one clip, given its agent masks.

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

Unmasked pixels are returned unchanged.  The masks come from a mask source
(:mod:`ag2jax.data.mask_sources`, :mod:`ag2jax.data.human_masks`); the dataset writer
(:mod:`ag2jax.data.dataset_writer`) applies :func:`remove_agent` to every clip.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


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
