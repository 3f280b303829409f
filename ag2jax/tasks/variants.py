"""Held-out task variants: ``variant(name, seed) -> TaskConfig``, for evaluation only.

A variant is a perturbed copy of the registered task ``name``, called ``f"{name}@v{seed}"``,
drawn deterministically from ``(name, seed)`` (a NumPy generator seeded with ``seed`` and
the CRC-32 of ``name``; seed 0 is a perturbation like any other, never the task itself).
It never feeds training demos; a policy trained on the task is evaluated on it
(``benchmarks/success_table.py --variants K``). Distributions (independent draws):

- sizes: every component of the family's size fields times ``U(0.85, 1.15)``;
- placement: the family's position field plus ``U(-0.03, 0.03)`` m per axis (the peg's
  hole box: along the hole's axis only; the kitchen: x and y only);
- consistency: fields that follow them (a carcass keeps standing on the floor, a table top
  stays under the object that starts on it, a peg keeps its clearance in the hole), and the
  kitchen (a mesh MJCF) is shifted as a whole, never scaled: the per-family rules are in
  :mod:`ag2jax.tasks.variant_rules` (``SIZE_FIELDS``, ``POSITION_FIELDS``, ``DEPENDENT``);
  a free body starts at the task's ``init``, which a variant never changes;
- colours: the RGB of every palette material but the agent's
  (``ag2jax.scenes.builder.PALETTE``; the kitchen: its own materials too,
  ``variant_rules.base_colors``) plus ``U(-0.08, 0.08)`` per channel, clipped to
  [0, 1], alpha kept; carried by the params' extra ``colors`` field (the family's params
  class with that one field added, applied by ``ag2jax.scenes.objects.build_family``;
  the registered tasks' params have no such field, so their scenes are unchanged);
- cameras: each position plus ``U(-0.03, 0.03)`` m per axis; the view direction tilted by
  ``U(0, 3)`` degrees about a uniformly random axis perpendicular to it, the look-at point
  moved with it (same distance from the moved camera); field of view kept.

Unchanged: joint ranges, damping, friction, masses, the start/goal states, the success band,
the attach specs, the proxy start and workspace, episode length and timing; the scene has
the same bodies, joints and geoms (the same model structure and observation size).

A variant's params are not of the family's own class, so ``task_from_dict`` cannot rebuild
a variant from its JSON: variants are for evaluation, not for (resumable) training runs.
"""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np

from ag2jax.scenes.objects import FAMILIES
from ag2jax.tasks.config import Camera, TaskConfig
from ag2jax.tasks.registry import get, names
from ag2jax.tasks.variant_rules import (
    DEPENDENT,
    POSITION_FIELDS,
    SHIFT_M,
    SIZE_FIELDS,
    SIZE_SCALE,
    as_floats,
    base_colors,
    perturb_params,
)

COLOR_JITTER = 0.08  # +- per RGB channel
CAMERA_SHIFT_M = 0.03  # camera position, +- per axis
CAMERA_TILT_DEG = 3.0  # view direction tilt, at most
__all__ = [
    "CAMERA_SHIFT_M",
    "CAMERA_TILT_DEG",
    "COLOR_JITTER",
    "DEPENDENT",
    "POSITION_FIELDS",
    "SHIFT_M",
    "SIZE_FIELDS",
    "SIZE_SCALE",
    "tinted_class",
    "variant",
]
Rgba = tuple[str, float, float, float, float]
_TINTED: dict[type, type] = {}


def tinted_class(cls: type) -> type:
    """``cls`` (a family's frozen params dataclass) plus ``colors: tuple[(material, r, g, b,
    a), ...] = ()``, the palette overrides ``build_family`` applies; one class per family."""
    if cls not in _TINTED:
        field = dataclasses.field(default=())
        new = dataclasses.make_dataclass(
            f"Tinted{cls.__name__}",
            [("colors", tuple[Rgba, ...], field)],
            bases=(cls,),
            frozen=True,
        )
        new.__module__ = __name__
        globals()[new.__name__] = new  # picklable by name
        _TINTED[cls] = new
    return _TINTED[cls]


def variant(name: str, seed: int) -> TaskConfig:
    """The held-out variant ``seed`` (an int >= 0) of registered task ``name``, named
    ``f"{name}@v{seed}"`` (module docstring: what is perturbed and how)."""
    if name not in names():
        raise ValueError(f"variant: unknown task {name!r}; valid tasks: {', '.join(names())}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"variant: seed must be an int >= 0, got {seed!r}")
    task = get(name)
    if task.family not in SIZE_FIELDS:
        raise ValueError(
            f"variant: task {name!r} has family {task.family!r}, which has no variant rule; "
            f"families with one: {sorted(SIZE_FIELDS)}"
        )
    rng = np.random.default_rng([int(seed), zlib.crc32(name.encode())])
    params = perturb_params(task.family, task.params, rng)
    colors = tuple(_jitter_color(m, rgba, rng) for m, rgba in base_colors(task.family).items())
    params = tinted_class(FAMILIES[task.family][0])(**_fields(params), colors=colors)
    cameras = tuple(_jitter_camera(c, rng) for c in task.cameras)
    return dataclasses.replace(
        task,
        name=f"{name}@v{seed}",
        params=params,
        cameras=cameras,
        twin=None,
        description=f"{task.description} (held-out variant {seed} of {name})",
    )


def _fields(p: object) -> dict[str, object]:
    return {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}


def _jitter_color(
    material: str, rgba: tuple[float, ...], rng: np.random.Generator
) -> tuple[str, float, float, float, float]:
    rgb = np.clip(np.asarray(rgba[:3]) + rng.uniform(-COLOR_JITTER, COLOR_JITTER, 3), 0, 1)
    return (material, *as_floats(rgb), float(rgba[3]))


def _jitter_camera(cam: Camera, rng: np.random.Generator) -> Camera:
    """Position shifted, view direction tilted (module docstring); the look-at point follows."""
    pos0, look0 = np.asarray(cam.pos, float), np.asarray(cam.lookat, float)
    pos = pos0 + rng.uniform(-CAMERA_SHIFT_M, CAMERA_SHIFT_M, size=3)
    d = look0 - pos0
    u = rng.normal(size=3)
    u -= u.dot(d) / d.dot(d) * d
    u /= np.linalg.norm(u)
    tilt = np.radians(rng.uniform(0.0, CAMERA_TILT_DEG))
    d_new = np.cos(tilt) * d + np.sin(tilt) * np.linalg.norm(d) * u
    return dataclasses.replace(cam, pos=as_floats(pos), lookat=as_floats(pos + d_new))
