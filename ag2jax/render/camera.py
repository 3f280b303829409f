"""Pinhole camera rays.

For a camera at ``pos`` looking at ``lookat`` with world up ``z``:

    f = (lookat - pos)/|.|,  r = f x z /|.|,  u = r x f
    pixel (i, j) of an H x W image, centre-sampled:
        x = (2 (j + 0.5)/W - 1) tan(fovy/2) W/H,  y = (1 - 2 (i + 0.5)/H) tan(fovy/2)
        dir(i, j) = (f + x r + y u)/|.|

Row 0 is the top of the image. The z-depth of a hit at range t along dir is t (dir . f).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ag2jax.tasks.config import Camera


def camera_basis(pos: ArrayLike, lookat: ArrayLike) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """(forward, right, up) unit vectors; jit-able in ``pos``/``lookat`` (camera jitter)."""
    pos, lookat = jnp.asarray(pos, jnp.float32), jnp.asarray(lookat, jnp.float32)
    f = lookat - pos
    f = f / jnp.linalg.norm(f)
    world_up = jnp.array([0.0, 0.0, 1.0], jnp.float32)
    # Looking straight up/down: fall back to +y as the up reference.
    world_up = jnp.where(jnp.abs(f @ world_up) > 0.999, jnp.array([0.0, 1.0, 0.0]), world_up)
    r = jnp.cross(f, world_up)
    r = r / jnp.linalg.norm(r)
    u = jnp.cross(r, f)
    return f, r, u


def ray_directions(
    pos: ArrayLike, lookat: ArrayLike, fovy_deg: ArrayLike, height: int, width: int
) -> jnp.ndarray:
    """Unit ray directions [H*W, 3] (row-major, row 0 at the top)."""
    f, r, u = camera_basis(pos, lookat)
    t = jnp.tan(jnp.deg2rad(jnp.asarray(fovy_deg, jnp.float32)) / 2)
    xs = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * (width / height)
    ys = 1.0 - 2.0 * (np.arange(height) + 0.5) / height
    x, y = np.meshgrid(xs, ys)  # [H, W]
    x = jnp.asarray(x.reshape(-1, 1), jnp.float32) * t
    y = jnp.asarray(y.reshape(-1, 1), jnp.float32) * t
    d = f[None] + x * r[None] + y * u[None]
    return d / jnp.linalg.norm(d, axis=-1, keepdims=True)


def pose_rays(
    pos: ArrayLike, lookat: ArrayLike, fovy_deg: ArrayLike, height: int, width: int
) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """(origin [3], directions [H*W, 3], forward [3]) of a camera pose; jit-able in the pose
    (a camera that is an input of a compiled program)."""
    f, _, _ = camera_basis(pos, lookat)
    return jnp.asarray(pos, jnp.float32), ray_directions(pos, lookat, fovy_deg, height, width), f


def camera_rays(
    cam: Camera, height: int, width: int
) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """(origin [3], directions [H*W, 3], forward [3]) for a fixed `Camera`."""
    return pose_rays(cam.pos, cam.lookat, cam.fovy, height, width)
