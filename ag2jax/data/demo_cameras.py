"""Cameras of the out-of-domain demo set (:mod:`ag2jax.data.demo_tasks`' families): a wide
camera distribution and the rule that keeps every sample away from the benchmark's cameras.

Distribution (``a`` = the scene's ``params.anchor()``, front = -y; U uniform, N normal):

    lookat = a + N(0, 0.05^2 I),   r ~ U(r_lo, r_hi),   az ~ U(-80, 80) deg,  el ~ U(0, 60) deg
    pos    = lookat + r (sin az cos el, -cos az cos el, sin el),   fovy ~ U(45, 95) deg

with ``(r_lo, r_hi)`` of the distribution (:data:`CAMERA_DISTANCES`): 'wide' (the default)
0.5-1.6 m; 'near' 0.35-0.9 m, at arm's length as egocentric video sees what the hands touch (a
small part, a knob's bar or a carried canister, then changes several times more pixels:
`benchmarks/static_frames.py`).

Exclusion ball: a camera is kept (:func:`camera_ok`) only if
``min_k |pos - c_k| >= EXCLUDED_CAMERA_RADIUS`` (0.25 m) over every camera ``c_k`` of every
registered benchmark task, it lies ``CAMERA_CLEARANCE`` (5 cm) inside the room (above the
floor, in front of the back wall, on the room side of the side wall) and outside the
furniture's ``params.bounds()`` grown by ``CAMERA_CLEARANCE``; :mod:`ag2jax.data.demo_scenes`
redraws it otherwise.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import numpy.typing as npt

from ag2jax.tasks import registry

EXCLUDED_CAMERA_RADIUS = 0.25  # m, around every benchmark camera
CAMERA_DISTANCES = {"wide": (0.5, 1.6), "near": (0.35, 0.9)}  # m, the range of r (module doc)
DEFAULT_CAMERAS = "wide"
CAMERA_CLEARANCE = 0.05  # m, from walls, floor and furniture


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


@functools.cache
def benchmark_cameras() -> np.ndarray:
    """[K, 3] positions of every camera of every registered benchmark task."""
    return np.array([c.pos for n in registry.names() for c in registry.get(n).cameras])


def excluded_distance(pos: npt.ArrayLike) -> float:
    """Distance (m) from ``pos`` to the nearest camera of any benchmark task."""
    return float(np.min(np.linalg.norm(benchmark_cameras() - np.asarray(pos)[None], axis=-1)))


def check_cameras(cameras: str) -> str:
    """``cameras`` if it names a distribution of :data:`CAMERA_DISTANCES`, else a one-line
    ValueError naming them."""
    if cameras not in CAMERA_DISTANCES:
        raise ValueError(f"unknown demo cameras {cameras!r}; valid: {', '.join(CAMERA_DISTANCES)}")
    return cameras


def wide_camera(
    params: Any, rng: np.random.Generator, cameras: str = DEFAULT_CAMERAS
) -> tuple[tuple, tuple, float]:
    """``(pos, lookat, fovy)`` looking at ``params.anchor()`` (distribution ``cameras``, checked
    by its caller `demo_scenes.sample_demo`: module doc)."""
    look = np.asarray(params.anchor()) + rng.normal(0.0, 0.05, 3)
    r = _u(rng, *CAMERA_DISTANCES[cameras])
    az, el = np.deg2rad(_u(rng, -80.0, 80.0)), np.deg2rad(_u(rng, 0.0, 60.0))
    pos = look + r * np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    return tuple(map(float, pos)), tuple(map(float, look)), _u(rng, 45.0, 95.0)


def camera_ok(pos: npt.ArrayLike, params: Any) -> bool:
    """Outside every benchmark camera's excluded ball, inside the room, outside the furniture."""
    p, c, room = np.asarray(pos), CAMERA_CLEARANCE, params.room
    if excluded_distance(p) < EXCLUDED_CAMERA_RADIUS or p[2] < c or p[1] > room.back_y - c:
        return False
    if (p[0] > room.side_x - c) if room.side_x > 0 else (p[0] < room.side_x + c):
        return False
    lo, hi = (np.asarray(b) for b in params.bounds())
    return not bool(np.all((p > lo - c) & (p < hi + c)))
