"""Automatic agent masks for human demonstration videos (``--masks auto``).

Needs ``mediapipe==0.10.21`` (the last release that ships its models), which pins numpy < 2
and so cannot share JAX's environment: ``make human-venv`` builds ``.venv-human`` for it, and
:mod:`ag2jax.data.mask_videos` runs there. Imported lazily so the rest of ag2jax works
without it.  Per frame the mask is the union of

* **hands**: for every detected hand, the filled convex hull of its 21 landmarks plus a forearm
  band: a rectangle starting at the wrist, as wide as the palm (index-MCP to pinky-MCP distance,
  times ``forearm_width_scale``), running along the forearm direction ``wrist - middle_MCP`` for
  ``forearm_length`` pixels (``None``: far enough to reach the image border), all dilated by
  ``dilate_px``;
* **person**: MediaPipe selfie segmentation probability > ``person_threshold``.

:func:`hand_mask` is the pure geometry step and needs no mediapipe.
"""

from __future__ import annotations

import math
import types

import cv2
import numpy as np

from ag2jax.data.video_io import Clip

# mediapipe 0.10.21 (the last release with its models in the wheel) pins numpy < 2, which JAX
# cannot use: it lives in its own environment (`make human-venv`, see ag2jax.data.mask_videos)
INSTALL_HINT = "make human-venv, then run ag2jax.data.mask_videos with .venv-human/bin/python"
MEDIAPIPE_REQUIREMENT = "mediapipe==0.10.21"
WRIST, INDEX_MCP, MIDDLE_MCP, PINKY_MCP = 0, 5, 9, 17
NUM_HAND_LANDMARKS = 21


class MissingExtraError(ImportError):
    """An optional dependency group of ag2jax is not installed."""


def require_mediapipe() -> types.ModuleType:
    """Import and return ``mediapipe``; :class:`MissingExtraError` (with the install command)
    if it is not installed."""
    try:
        import mediapipe  # noqa: PLC0415 - optional extra, imported lazily
    except ImportError as e:
        raise MissingExtraError(
            f"automatic human masks (--masks auto) need the optional extra "
            f"{MEDIAPIPE_REQUIREMENT}; install it with: {INSTALL_HINT}  (or pass --masks DIR with "
            f"your own mask videos/frame folders, or --masks none)"
        ) from e
    return mediapipe


def hand_mask(
    landmarks_xy: np.ndarray,
    hw: tuple[int, int],
    *,
    dilate_px: int = 3,
    forearm_length: float | None = None,
    forearm_width_scale: float = 1.0,
) -> np.ndarray:
    """Boolean ``[H,W]`` mask of one hand (+ forearm) from its 21 landmarks in pixels ``(x, y)``.

    See the module docstring for the geometry.  A degenerate hand (wrist on the middle MCP) gets
    no forearm band.
    """
    pts = np.asarray(landmarks_xy, np.float64)
    if pts.shape != (NUM_HAND_LANDMARKS, 2):
        raise ValueError(
            f"hand landmarks must be [{NUM_HAND_LANDMARKS}, 2] pixel (x, y), got shape {pts.shape}"
        )
    h, w = hw
    canvas = np.zeros((h, w), np.uint8)
    hull = cv2.convexHull(np.round(pts).astype(np.int32))
    cv2.fillConvexPoly(canvas, hull, 255)
    d = pts[WRIST] - pts[MIDDLE_MCP]
    norm = float(np.hypot(*d))
    if norm > 1e-6:
        d /= norm
        normal = np.array([-d[1], d[0]])
        palm = float(np.hypot(*(pts[INDEX_MCP] - pts[PINKY_MCP])))
        half = 0.5 * max(palm, 0.5 * norm) * forearm_width_scale
        length = math.hypot(h, w) if forearm_length is None else float(forearm_length)
        wrist = pts[WRIST]
        quad = np.stack(
            [
                wrist + normal * half,
                wrist - normal * half,
                wrist - normal * half + d * length,
                wrist + normal * half + d * length,
            ]
        )
        cv2.fillConvexPoly(canvas, np.round(quad).astype(np.int32), 255)
    if dilate_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * dilate_px + 1, 2 * dilate_px + 1))
        canvas = cv2.dilate(canvas, k)
    return canvas > 0


class HumanMaskSource:
    """:class:`~ag2jax.data.mask_sources.MaskSource` that detects hands and people per frame.

    Masks are computed on ``clip.frames`` themselves, so they always match the clip's shape.
    Frames are processed independently (``static_image_mode=True``) because clips are subsampled
    and consecutive clips are unrelated.
    """

    def __init__(
        self,
        *,
        hands: bool = True,
        person: bool = True,
        person_threshold: float = 0.5,
        dilate_px: int | None = None,
        forearm_length: float | None = None,
        forearm_width_scale: float = 1.0,
        min_detection_confidence: float = 0.5,
    ):
        if not (hands or person):
            raise ValueError("HumanMaskSource needs hands=True and/or person=True")
        mp = require_mediapipe()
        self._hands = (
            mp.solutions.hands.Hands(
                static_image_mode=True,
                max_num_hands=2,
                min_detection_confidence=min_detection_confidence,
            )
            if hands
            else None
        )
        self._person = (
            mp.solutions.selfie_segmentation.SelfieSegmentation(model_selection=0)
            if person
            else None
        )
        self.person_threshold = person_threshold
        self.dilate_px, self.forearm_length = dilate_px, forearm_length
        self.forearm_width_scale = forearm_width_scale

    def frame_mask(self, frame: np.ndarray) -> np.ndarray:
        """Boolean ``[H,W]`` agent mask of one uint8 RGB frame."""
        h, w = frame.shape[:2]
        mask = np.zeros((h, w), bool)
        dil = self.dilate_px if self.dilate_px is not None else max(1, round(3 * min(h, w) / 128))
        if self._hands is not None:
            res = self._hands.process(np.ascontiguousarray(frame))
            for hand in res.multi_hand_landmarks or []:
                xy = np.array([[lm.x * w, lm.y * h] for lm in hand.landmark], np.float64)
                mask |= hand_mask(
                    xy,
                    (h, w),
                    dilate_px=dil,
                    forearm_length=self.forearm_length,
                    forearm_width_scale=self.forearm_width_scale,
                )
        if self._person is not None:
            seg = self._person.process(np.ascontiguousarray(frame)).segmentation_mask
            if seg is not None:
                mask |= np.asarray(seg) > self.person_threshold
        return mask

    def __call__(self, clip: Clip) -> np.ndarray:
        return np.stack([self.frame_mask(f) for f in clip.frames])

    def close(self) -> None:
        for model in (self._hands, self._person):
            if model is not None:
                model.close()
