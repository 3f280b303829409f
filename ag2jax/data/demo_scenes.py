"""Procedural demo-scene sampling: family parameters, cameras, lighting, colours, trajectories.

Two demo sets share this code path (:data:`DEMO_SETS`):

* ``out_of_domain`` (the default): the demo-only families of :mod:`ag2jax.data.demo_tasks`
  (never evaluated), each in a sampled room, seen by wide-ranging cameras;
* ``in_domain`` (the ablation "in-domain demos"): the six evaluated families, parameters and
  cameras jittered around the benchmark's, rejected only near them.

Out-of-domain cameras (``a`` = the scene's anchor, front = -y; U uniform, N normal):

    lookat = a + N(0, 0.05^2 I),   r ~ U(0.5, 1.6) m,   az ~ U(-80, 80) deg,  el ~ U(0, 60) deg
    pos    = lookat + r (sin az cos el, -cos az cos el, sin el),   fovy ~ U(45, 95) deg

A camera is redrawn unless ``min_k |pos - c_k| >= EXCLUDED_CAMERA_RADIUS`` (0.25 m) over every
camera ``c_k`` of every registered benchmark task, it lies ``CAMERA_CLEARANCE`` (5 cm) inside
the room (above the floor, in front of the back wall, on the room side of the side wall) and
outside the furniture's bounds grown by ``CAMERA_CLEARANCE`` (camera constants and sampler:
:mod:`ag2jax.data.demo_cameras`; scene samplers: :mod:`ag2jax.data.demo_tasks`). No parameter
is rejected: no benchmark scene has these families.

In-domain distances (``d`` = benchmark default, ``v`` = sample):

    params:  D_p(v, d) = max_i |v_i - d_i| / (|d_i| + 0.05)   over every numeric field entry
    camera:  D_c = min over the family's benchmark cameras k of |pos - pos_k|   (m)

with params from :mod:`ag2jax.data.demo_vary`'s samplers and cameras = a benchmark camera
moved with the scene + N(0, 0.06^2 I). A sample is kept only if ``D_p >= MIN_PARAM_DIST`` and
``D_c >= MIN_CAMERA_DIST``.

Either set redraws a rejected sample at most ``MAX_TRIES`` times, then raises ``RuntimeError``.
Scene ranges keep the model's structure fixed per family (same geoms), so one compiled
renderer serves all variants.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ag2jax.data import demo_cameras, demo_tasks, demo_vary
from ag2jax.tasks import registry
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.variants import POSITION_FIELDS

MIN_PARAM_DIST = 0.05
MIN_CAMERA_DIST = 0.03
MAX_TRIES = 100
EVALUATED_FAMILIES = ("drawer", "door", "slide_cabinet", "switch", "cube", "button")
OOD_FAMILIES = ("lid", "flap", "knob", "sash", "push_box", "carry")
FAMILIES = EVALUATED_FAMILIES + OOD_FAMILIES  # every family a demo can show
DEMO_SETS = {"out_of_domain": OOD_FAMILIES, "in_domain": EVALUATED_FAMILIES}
DEFAULT_DEMO_SET = "out_of_domain"
# What the generated clips show: raised when a family's geometry or sampling changes them
# (1: the knob's short bar; 2: the knob as a lever). Recorded in demos.json and in an
# encoder's provenance, so an older demo folder is not reused and Table I cells of encoders
# made from other versions never count as one row.
DEMO_VERSION = 2
# Where each evaluated family's scene sits (its placement field, one table for demos and task
# variants): the camera follows this point when the scene moves.
_ANCHOR = POSITION_FIELDS
GRIP_STYLE = {
    "drawer": "wrap",
    "door": "wrap",
    "slide_cabinet": "wrap",
    "switch": "wrap",
    "cube": "wrap",
    "button": "poke",
    **demo_tasks.GRIP_STYLE,
}
# materials always given a random colour (others are jittered, see `_colors`)
_RANDOM_MATERIALS = {
    "in_domain": ("sleeve",),
    "out_of_domain": ("sleeve", "floor", "room_back", "room_side"),
}


def demo_set_of(families: Sequence[str]) -> str | None:
    """The demo set holding every one of ``families`` (None if none does)."""
    for name, fams in DEMO_SETS.items():
        if families and set(families) <= set(fams):
            return name
    return None


def family_tasks(family: str) -> list[TaskConfig]:
    """The tasks a demo of ``family`` imitates: the benchmark tasks of an evaluated family
    (their defaults are what in-domain demos avoid), else its demo-only tasks."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; valid: {', '.join(FAMILIES)}")
    if family in OOD_FAMILIES:
        return demo_tasks.family_tasks(family)
    return [registry.get(n) for n in registry.all_names() if registry.get(n).family == family]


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


@dataclasses.dataclass(frozen=True)
class DemoSample:
    """Everything that defines one demo clip except its length and resolution."""

    task: str  # benchmark or demo-only task whose family/direction the clip imitates
    family: str
    params: Any  # family params (procedural; in-domain: rejected near the defaults)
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
    lift: float = 0.0  # free bodies: rise of the carried path at mid-way (m)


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


def _colors(
    material_rgb: dict[str, tuple], rng, random_names: tuple[str, ...] = ("sleeve",)
) -> dict[str, tuple[float, float, float]]:
    """Per material: jitter each channel by a factor U(0.75, 1.25) (+N(0, .03)); with p=0.3
    (always for ``random_names``) replace by a random colour U(0.05, 0.95)^3. Skin tones are
    drawn from a light-to-dark range."""
    out = {}
    for name, rgb in material_rgb.items():
        if name == "skin":
            tone = rng.uniform(0.0, 1.0)
            c = (1 - tone) * np.array([0.95, 0.76, 0.64]) + tone * np.array([0.42, 0.27, 0.18])
            c = c * rng.uniform(0.93, 1.07, 3)
        elif name in random_names or rng.uniform() < 0.3:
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
    cameras: str = demo_cameras.DEFAULT_CAMERAS,
) -> DemoSample:
    """One rejection-sampled demo of ``family`` (see the module docstring): in-domain for an
    evaluated family, out-of-domain for a demo-only one (its camera from the distribution
    ``cameras`` of `demo_cameras`; in-domain cameras are the benchmark's, jittered).

    ``vary(default_params, rng)`` overrides the family's parameter sampler (tests use it to
    force rejections).
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; valid: {', '.join(FAMILIES)}")
    ood = family in OOD_FAMILIES
    demo_cameras.check_cameras(cameras)
    if not ood and cameras != demo_cameras.DEFAULT_CAMERAS:
        raise ValueError(f"demo cameras {cameras!r} apply to demo-only families, not {family!r}")
    tasks = family_tasks(family)
    for _ in range(MAX_TRIES):
        task = tasks[int(rng.integers(len(tasks)))]
        if ood:
            params = vary(task.params, rng) if vary else demo_tasks.sample_params(task, rng)
            pos, look, fovy = demo_cameras.wide_camera(params, rng, cameras)
            if not demo_cameras.camera_ok(pos, params):
                continue
            q0, q1, lift = demo_tasks.trajectory(task, params, rng)
        else:
            params = (vary or demo_vary.VARY[family])(task.params, rng)
            pos, look, fovy = _camera(task, family, params, rng)
            if param_distance(params, task.params) < MIN_PARAM_DIST:
                continue
            if camera_distance(np.asarray(pos), family) < MIN_CAMERA_DIST:
                continue
            (q0, q1), lift = _trajectory(task, family, params, rng), 0.0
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
            colors=_colors(material_rgb, rng, _RANDOM_MATERIALS[demo_set_of((family,))]),
            approach=demo_tasks.approach(task, rng) if ood else _approach(family, rng),
            hand_scale=float(rng.uniform(0.9, 1.15)),
            timing=(t_reach, t_grasp, t_move),
            tremor=float(rng.uniform(0.0, 0.004)),
            seed=seed,
            lift=lift,
        )
    rules = (
        f"EXCLUDED_CAMERA_RADIUS={demo_cameras.EXCLUDED_CAMERA_RADIUS}, room and furniture "
        f"clearance {demo_cameras.CAMERA_CLEARANCE}"
        if ood
        else f"MIN_PARAM_DIST={MIN_PARAM_DIST}, MIN_CAMERA_DIST={MIN_CAMERA_DIST}"
    )
    raise RuntimeError(
        f"family {family!r}: no sample far enough from the benchmark in {MAX_TRIES} tries ({rules})"
    )
