"""The in-domain ablation's parameter samplers: per evaluated family, ``VARY[family](default,
rng)`` jitters the benchmark default params (placement shifts, size scales; geom counts
unchanged). Samples too near the benchmark defaults are rejected by
:mod:`ag2jax.data.demo_scenes`' rules (``MIN_PARAM_DIST``, ``MIN_CAMERA_DIST``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ag2jax.scenes import objects as O


def _shift(v, rng, lo, hi):
    return tuple(float(x + rng.uniform(a, b)) for x, a, b in zip(v, lo, hi))


def _scale(v, rng, lo, hi):
    return tuple(float(x * rng.uniform(lo, hi)) for x in v)


def _vary_drawer(p: O.DrawerParams, rng) -> O.DrawerParams:
    half = _scale(p.half, rng, 0.85, 1.2)
    c = _shift(p.center, rng, (-0.15, -0.1, -0.1), (0.15, 0.1, 0.15))
    c = (c[0], c[1], max(c[2], half[2] + 0.05))  # keep the plinth (fixed geom count)
    return dataclasses.replace(
        p, center=c, half=half, handle_half=_scale(p.handle_half, rng, 0.7, 1.4)
    )


def _vary_door(p: O.DoorParams, rng) -> O.DoorParams:
    half = _scale(p.half, rng, 0.85, 1.2)
    c = _shift(p.center, rng, (-0.15, -0.1, -0.15), (0.15, 0.1, 0.1))
    c = (c[0], c[1], max(c[2], half[2] + 0.05))
    return dataclasses.replace(
        p, center=c, half=half, handle_half=_scale(p.handle_half, rng, 0.7, 1.4)
    )


def _vary_slide(p: O.SlideCabinetParams, rng) -> O.SlideCabinetParams:
    half = _scale(p.half, rng, 0.85, 1.15)
    return dataclasses.replace(
        p,
        center=_shift(p.center, rng, (-0.15, -0.05, -0.15), (0.15, 0.05, 0.1)),
        half=half,
        travel=p.travel * half[0] / p.half[0],
        handle_half=_scale(p.handle_half, rng, 0.7, 1.4),
    )


def _vary_switch(p: O.SwitchParams, rng) -> O.SwitchParams:
    return dataclasses.replace(
        p,
        plate=_shift(p.plate, rng, (-0.12, -0.03, -0.12), (0.12, 0.03, 0.1)),
        lever_half=_scale(p.lever_half, rng, 0.8, 1.4),
    )


def _vary_cube(p: O.CubeParams, rng) -> O.CubeParams:
    tc = _shift(p.table_center, rng, (-0.1, -0.08, -0.25), (0.1, 0.08, 0.1))
    th = _scale(p.table_half, rng, 0.8, 1.2)
    h = float(rng.uniform(0.015, 0.035))
    cube = (
        tc[0] + float(rng.uniform(-0.1, 0.1)),
        tc[1] - 0.1 + float(rng.uniform(-0.05, 0.05)),
        tc[2] + 0.01 + h,
    )
    return dataclasses.replace(p, table_center=tc, table_half=th, cube_half=h, cube_pos=cube)


def _vary_button(p: O.ButtonParams, rng) -> O.ButtonParams:
    half = _scale(p.body_half, rng, 0.85, 1.15)
    c = _shift(p.body_center, rng, (-0.15, -0.08, 0.0), (0.15, 0.08, 0.0))
    return dataclasses.replace(
        p,
        body_center=(c[0], c[1], half[2]),
        body_half=half,
        button_x=float(rng.uniform(-0.6, 0.6) * half[0]),
        button_half=_scale(p.button_half, rng, 0.8, 1.5),
    )


VARY: dict[str, Callable[[Any, np.random.Generator], Any]] = {
    "drawer": _vary_drawer,
    "door": _vary_door,
    "slide_cabinet": _vary_slide,
    "switch": _vary_switch,
    "cube": _vary_cube,
    "button": _vary_button,
}
