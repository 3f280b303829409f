"""Procedural demo-scene sampling: family parameters, cameras, lighting, colours, trajectories,
with rejection of anything too close to a benchmark task instance.

Distances used for rejection (``d`` = benchmark default, ``v`` = sample):

    params:  D_p(v, d) = max_i |v_i - d_i| / (|d_i| + 0.05)   over every numeric field entry
    camera:  D_c = min over the family's benchmark cameras k of |pos - pos_k|   (m)

A sample is kept only if ``D_p >= MIN_PARAM_DIST`` and ``D_c >= MIN_CAMERA_DIST``; otherwise it
is redrawn (at most ``MAX_TRIES`` times, then ``RuntimeError``). Scene ranges keep the model's
structure fixed per family (same geoms), so one compiled renderer serves all variants.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ag2jax.scenes import objects as O
from ag2jax.tasks import registry
from ag2jax.tasks.config import TaskConfig

MIN_PARAM_DIST = 0.05
MIN_CAMERA_DIST = 0.03
MAX_TRIES = 100
FAMILIES = ("drawer", "door", "slide_cabinet", "switch", "cube", "button")
# Where each family's scene sits: the camera follows this point when the scene moves.
_ANCHOR = {
    "drawer": "center",
    "door": "center",
    "slide_cabinet": "center",
    "switch": "plate",
    "cube": "table_center",
    "button": "body_center",
}
GRIP_STYLE = {
    "drawer": "wrap",
    "door": "wrap",
    "slide_cabinet": "wrap",
    "switch": "wrap",
    "cube": "wrap",
    "button": "poke",
}


def family_tasks(family: str) -> list[TaskConfig]:
    """The benchmark tasks built on ``family`` (their defaults are what demos must avoid)."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; valid: {', '.join(FAMILIES)}")
    return [registry.get(n) for n in registry.names() if registry.get(n).family == family]


def numeric_vector(params: Any) -> np.ndarray:
    """All numeric field entries of a params dataclass, flattened in field order."""
    out: list[float] = []
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append(float(v))
        elif isinstance(v, tuple) and all(isinstance(x, (int, float)) for x in v):
            out.extend(float(x) for x in v)
    return np.asarray(out)


def param_distance(params: Any, default: Any) -> float:
    """D_p of the module docstring."""
    v, d = numeric_vector(params), numeric_vector(default)
    return float(np.max(np.abs(v - d) / (np.abs(d) + 0.05)))


def camera_distance(pos: np.ndarray, family: str) -> float:
    """D_c: distance (m) from ``pos`` to the nearest benchmark camera of ``family``'s tasks."""
    cams = np.array([c.pos for t in family_tasks(family) for c in t.cameras])
    return float(np.min(np.linalg.norm(cams - np.asarray(pos)[None], axis=-1)))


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


_VARY: dict[str, Callable[[Any, np.random.Generator], Any]] = {
    "drawer": _vary_drawer,
    "door": _vary_door,
    "slide_cabinet": _vary_slide,
    "switch": _vary_switch,
    "cube": _vary_cube,
    "button": _vary_button,
}


@dataclasses.dataclass(frozen=True)
class DemoSample:
    """Everything that defines one demo clip except its length and resolution."""

    task: str  # benchmark task whose family/direction the clip imitates
    family: str
    params: Any  # family params (procedural, rejected near defaults)
    q_start: tuple[float, ...]  # object state at the start (joint q, or free-body position)
    q_end: tuple[float, ...]
    cam_pos: tuple[float, float, float]
    cam_lookat: tuple[float, float, float]
    fovy: float
    light_dir: tuple[float, float, float]
    ambient: float  # A: ambient intensity
    diffuse: float  # D: diffuse intensity
    colors: dict[str, tuple[float, float, float]]  # material name -> RGB
    approach: tuple[float, float, float]  # pointing direction of the hand (unit)
    hand_scale: float
    timing: tuple[float, float, float]  # (reach end, grasp end, move end) as fractions
    tremor: float  # hand jitter amplitude (m)
    seed: int


def _camera(task: TaskConfig, family: str, params: Any, rng) -> tuple[tuple, tuple, float]:
    base = task.cameras[int(rng.choice(3, p=[0.6, 0.2, 0.2]))]
    move = np.subtract(getattr(params, _ANCHOR[family]), getattr(task.params, _ANCHOR[family]))
    pos = np.asarray(base.pos) + move + rng.normal(0, 0.06, 3)
    look = np.asarray(base.lookat) + move + rng.normal(0, 0.03, 3)
    return tuple(map(float, pos)), tuple(map(float, look)), float(base.fovy + rng.uniform(-6, 6))


def _trajectory(task: TaskConfig, family: str, params: Any, rng) -> tuple[tuple, tuple]:
    if task.kind == "free":
        start = np.asarray(params.cube_pos)
        end = start + np.array(
            [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.03), rng.uniform(0.1, 0.22)]
        )
        return tuple(map(float, start)), tuple(map(float, end))
    q0, q1 = task.init[0], task.goal[0]
    if family == "slide_cabinet":  # travel scales with the sampled door width
        scale = params.travel / task.params.travel
        q0, q1 = q0 * scale, q1 * scale
    frac = rng.uniform(0.65, 1.0)
    return (float(q0),), (float(q0 + frac * (q1 - q0)),)


def _colors(material_rgb: dict[str, tuple], rng) -> dict[str, tuple[float, float, float]]:
    """Per material: jitter each channel by a factor U(0.75, 1.25) (+N(0, .03)); with p=0.3
    replace by a random colour. Skin tones are drawn from a light-to-dark range."""
    out = {}
    for name, rgb in material_rgb.items():
        if name == "skin":
            tone = rng.uniform(0.0, 1.0)
            c = (1 - tone) * np.array([0.95, 0.76, 0.64]) + tone * np.array([0.42, 0.27, 0.18])
            c = c * rng.uniform(0.93, 1.07, 3)
        elif name == "sleeve" or rng.uniform() < 0.3:
            c = rng.uniform(0.05, 0.95, 3)
        else:
            c = np.asarray(rgb[:3]) * rng.uniform(0.75, 1.25, 3) + rng.normal(0, 0.03, 3)
        out[name] = tuple(float(x) for x in np.clip(c, 0.0, 1.0))
    return out


def _approach(family: str, rng) -> tuple[float, float, float]:
    """Unit pointing direction: from the side (yaw 30-70 deg off +y, either side), pitch -25..15
    deg; the cube is approached from above-front-side."""
    yaw = np.deg2rad(rng.uniform(30, 70)) * rng.choice([-1.0, 1.0])
    pitch = np.deg2rad(rng.uniform(-60, -35) if family == "cube" else rng.uniform(-25, 15))
    if family == "button":
        yaw = np.deg2rad(rng.uniform(20, 45)) * rng.choice([-1.0, 1.0])
    a = np.array([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), np.sin(pitch)])
    return tuple(float(x) for x in a / np.linalg.norm(a))


def sample_demo(
    family: str,
    rng: np.random.Generator,
    material_rgb: dict[str, tuple],
    seed: int = 0,
    vary: Callable[[Any, np.random.Generator], Any] | None = None,
) -> DemoSample:
    """One rejection-sampled demo of ``family`` (see the module docstring).

    ``vary`` overrides the family's parameter sampler (tests use it to force rejections).
    """
    tasks = family_tasks(family)
    vary = vary or _VARY[family]
    for _ in range(MAX_TRIES):
        task = tasks[int(rng.integers(len(tasks)))]
        params = vary(task.params, rng)
        pos, look, fovy = _camera(task, family, params, rng)
        if param_distance(params, task.params) < MIN_PARAM_DIST:
            continue
        if camera_distance(np.asarray(pos), family) < MIN_CAMERA_DIST:
            continue
        q0, q1 = _trajectory(task, family, params, rng)
        light = np.array([rng.uniform(-0.8, 0.8), rng.uniform(-1.0, -0.2), rng.uniform(0.5, 1.2)])
        t_reach = rng.uniform(0.2, 0.35)
        t_grasp = t_reach + rng.uniform(0.05, 0.1)
        t_move = rng.uniform(0.8, 0.92)
        return DemoSample(
            task=task.name,
            family=family,
            params=params,
            q_start=q0,
            q_end=q1,
            cam_pos=pos,
            cam_lookat=look,
            fovy=fovy,
            light_dir=tuple(map(float, light / np.linalg.norm(light))),
            ambient=float(rng.uniform(0.2, 0.5)),
            diffuse=float(rng.uniform(0.45, 0.8)),
            colors=_colors(material_rgb, rng),
            approach=_approach(family, rng),
            hand_scale=float(rng.uniform(0.9, 1.15)),
            timing=(t_reach, t_grasp, t_move),
            tremor=float(rng.uniform(0.0, 0.004)),
            seed=seed,
        )
    raise RuntimeError(
        f"family {family!r}: no sample far enough from the benchmark defaults in "
        f"{MAX_TRIES} tries (MIN_PARAM_DIST={MIN_PARAM_DIST}, "
        f"MIN_CAMERA_DIST={MIN_CAMERA_DIST})"
    )
