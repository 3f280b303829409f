"""The out-of-domain demo set: demo-only tasks (household articulations and motions that are
never evaluated), their scene sampling, hand approach and object motion (their cameras:
:mod:`ag2jax.data.demo_cameras`).

Each is a `TaskConfig` (scene family + default params, joint kind, attach geom, nominal start
and goal) kept out of the benchmark registry (:mod:`ag2jax.tasks.registry`), plus, per family,
a parameter sampler and the rule that turns a sampled scene into the clip's start/end state.
The families are those of :mod:`ag2jax.scenes.demo_objects` and
:mod:`ag2jax.scenes.demo_free_objects`. The cameras, proxy start, workspace, tolerance and
expert force of these configs only satisfy `TaskConfig`: demo clips sample their own cameras
(:mod:`ag2jax.data.demo_cameras`) and no policy is trained on them.

Sampled quantities (U = uniform, all lengths in m, angles in rad unless marked deg):

    sizes, placements  per family below (x in [-0.7, 0.7], y in [-0.1, 0.5], heights vary)
    room               back wall 0.02-0.6 behind the furniture, side wall 0.3-1.3 beside it
                       (left or right), walls 2.2-3.0 tall
    joint clips        s = travel / default travel (the sampled joint range),
                       q0 = s init, q1 = q0 + f (s goal - q0),  f ~ U(0.6, 1)
    push_box           start on the far side of the table against the push direction d,
                       end = start + U(0.12, 0.28) d + U(-0.04, 0.04) d_perp (kept on the table)
    carry              start and mat 0.15-0.35 apart on the table; the path rises by a lift
                       h ~ U(0.1, 0.25) at mid-way (see `demo_render`)
    cameras            `demo_cameras.wide_camera`; kept by `demo_cameras.camera_ok`
    hand approach      yaw off the nominal direction n (+y into the front; a push: d) by
                       +-U(20, 60) deg (wrap) or +-U(0, 30) deg (poke), pitch `APPROACH_PITCH`
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ag2jax.scenes import demo_free_objects as F
from ag2jax.scenes import demo_objects as D
from ag2jax.scenes import objects as O
from ag2jax.tasks import registry
from ag2jax.tasks.config import AttachSpec, Camera, TaskConfig

GRIP_STYLE = {f: "wrap" for f in O.DEMO_FAMILIES} | {"push_box": "poke"}
# pitch range of the hand's pointing direction (deg, < 0: pointing down)
APPROACH_PITCH = {
    "lid": (-55.0, -25.0),
    "flap": (-30.0, 5.0),
    "knob": (-20.0, 15.0),
    "sash": (-25.0, 10.0),
    "push_box": (-40.0, -15.0),
    "carry": (-20.0, 5.0),
}
_BAR = (AttachSpec("handle", "bar"),)


def _views(anchor) -> tuple[Camera, Camera, Camera]:
    """Nominal front/left/right views: 1.1 m from the anchor, 30 deg up, azimuth 0, -45, 45."""
    a = np.asarray(anchor)
    cams = []
    for name, az in (("front", 0.0), ("left", -45.0), ("right", 45.0)):
        az, el = np.deg2rad(az), np.deg2rad(30.0)
        d = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
        cams.append(Camera(name, tuple(map(float, a + 1.1 * d)), tuple(map(float, a))))
    return tuple(cams)


def _task(name: str, family: str, init, goal, attach=_BAR, description: str = "") -> TaskConfig:
    params = O.DEMO_FAMILIES[family][0]()
    lo, hi = (np.asarray(b) for b in params.bounds())
    anchor = np.asarray(params.anchor())
    return TaskConfig(
        name=name,
        suite="demo",
        paper_id="",
        family=family,
        params=params,
        kind="free" if family in ("push_box", "carry") else "joint",
        init=tuple(map(float, init)),
        goal=tuple(map(float, goal)),
        tol=0.05,
        attach=attach,
        cameras=_views(anchor),
        proxy_start=tuple(map(float, anchor + np.array([0.0, -0.3, 0.1]))),
        workspace=(tuple(map(float, lo - 0.4)), tuple(map(float, hi + 0.4))),
        expert_force=10.0,
        description=description,
    )


def _pair(name: str, twin: str, family: str, init, goal, text: str, twin_text: str) -> list:
    a = _task(name, family, init, goal, description=text)
    b = _task(twin, family, goal, init, description=twin_text)
    return [dataclasses.replace(a, twin=twin), dataclasses.replace(b, twin=name)]


_BOX, _CAN = F.PushBoxParams().box_pos, F.CarryParams()
TASKS: dict[str, TaskConfig] = {
    t.name: t
    for t in [
        *_pair("open_lid", "close_lid", "lid", (0.0,), (1.3,), "Lift the lid.", "Shut the lid."),
        *_pair("open_flap", "close_flap", "flap", (0.0,), (1.3,), "Fold down.", "Fold up."),
        _task("turn_knob_ccw", "knob", (0.0,), (1.4,), description="Turn the dial left."),
        _task("turn_knob_cw", "knob", (0.0,), (-1.4,), description="Turn the dial right."),
        *_pair("raise_sash", "lower_sash", "sash", (0.0,), (0.3,), "Slide up.", "Slide down."),
        _task(
            "push_box_away",
            "push_box",
            _BOX,
            np.add(_BOX, (0.0, 0.25, 0.0)),
            (AttachSpec("handle", "faces", faces=("-y",)),),
            "Push the box away along the table.",
        ),
        _task(
            "push_box_aside",
            "push_box",
            _BOX,
            np.add(_BOX, (-0.25, 0.0, 0.0)),
            (AttachSpec("handle", "faces", faces=("+x",)),),
            "Push the box to the left along the table.",
        ),
        _task("carry_canister", "carry", _CAN.box_pos, _CAN.target, description="Carry it."),
    ]
}
_clash = set(TASKS) & set(registry.names())
if _clash:
    raise RuntimeError(f"demo-only task names {sorted(_clash)} are benchmark tasks")


def names() -> list[str]:
    """Names of the demo-only tasks, sorted."""
    return sorted(TASKS)


def lookup(name: str) -> TaskConfig:
    """The demo-only task ``name``, else the benchmark task of that name."""
    return TASKS[name] if name in TASKS else registry.get(name)


def family_tasks(family: str) -> list[TaskConfig]:
    """The demo-only tasks built on ``family`` (sorted by name)."""
    return [TASKS[n] for n in names() if TASKS[n].family == family]


def push_direction(task: TaskConfig) -> np.ndarray:
    """Unit horizontal direction from ``task.init`` to ``task.goal`` (free bodies)."""
    d = np.subtract(task.goal, task.init) * np.array([1.0, 1.0, 0.0])
    return d / np.linalg.norm(d)


def knuckle_axis(task: TaskConfig) -> np.ndarray | None:
    """Knuckle direction in the object frame where the handle's long axis is not it: a push
    with the fingertips keeps the palm down, x_H = d x z (d the push direction)."""
    if task.name in TASKS and GRIP_STYLE[task.family] == "poke":
        return np.cross(push_direction(task), (0.0, 0.0, 1.0))
    return None


# ----------------------------------------------------------------------------- samplers
def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


def _room(p: Any, rng) -> Any:
    (lx, _, _), (hx, hy, _) = p.bounds()
    side = _u(rng, 0.3, 1.3)
    side_x = hx + side if rng.uniform() < 0.5 else lx - side
    room = D.Room(back_y=hy + _u(rng, 0.02, 0.6), side_x=side_x, height=_u(rng, 2.2, 3.0))
    return dataclasses.replace(p, room=room)


def _place(rng, half_z: float, lift: tuple[float, float]) -> tuple[float, float, float]:
    return (_u(rng, -0.7, 0.7), _u(rng, -0.1, 0.5), half_z + _u(rng, *lift))


def _lid(task, rng) -> D.LidParams:
    half = (_u(rng, 0.14, 0.32), _u(rng, 0.1, 0.22), _u(rng, 0.07, 0.16))
    hh = (_u(rng, 0.03, 0.07), _u(rng, 0.008, 0.016), _u(rng, 0.005, 0.01))
    return D.LidParams(
        _place(rng, half[2], (0.05, 0.8)), half, _u(rng, 0.006, 0.014), _u(rng, 1.3, 2.1), hh
    )


def _flap(task, rng) -> D.FlapParams:
    half = (_u(rng, 0.22, 0.4), _u(rng, 0.18, 0.32), _u(rng, 0.15, 0.3))
    hh = (_u(rng, 0.06, 0.15), _u(rng, 0.008, 0.016), _u(rng, 0.008, 0.014))
    c = _place(rng, half[2], (0.05, 0.9))
    return D.FlapParams(c, half, _u(rng, 0.008, 0.016), _u(rng, 1.1, 1.6), hh)


def _knob(task, rng) -> D.KnobParams:
    half = (_u(rng, 0.15, 0.4), _u(rng, 0.01, 0.03), _u(rng, 0.05, 0.12))
    return D.KnobParams(
        panel_center=(_u(rng, -0.7, 0.7), _u(rng, -0.1, 0.5), _u(rng, 0.6, 1.2)),
        panel_half=half,
        depth=_u(rng, 0.2, 0.5),
        knob_x=_u(rng, -0.6, 0.6) * (half[0] - 0.06),
        hub_half=_u(rng, 0.02, 0.035),
        # a lever as long as the other families' handles: a shorter bar's turn hardly changes
        # the frames once the hand is removed (`benchmarks/static_frames.py`)
        bar_half=(_u(rng, 0.08, 0.14), _u(rng, 0.012, 0.02), _u(rng, 0.008, 0.014)),
        travel=_u(rng, 1.0, 2.2),
    )


def _sash(task, rng) -> D.SashParams:
    half = (_u(rng, 0.2, 0.4), _u(rng, 0.1, 0.22), _u(rng, 0.15, 0.3))
    t = _u(rng, 0.01, 0.02)
    hh = (_u(rng, 0.05, 0.6 * half[0]), _u(rng, 0.008, 0.016), _u(rng, 0.008, 0.014))
    travel = _u(rng, 0.5, 0.9) * 2 * (half[2] - 2 * t)
    return D.SashParams(_place(rng, half[2], (0.3, 0.9)), half, t, travel, hh)


def _table(rng) -> tuple[tuple[float, float, float], tuple[float, float]]:
    return (
        (_u(rng, -0.6, 0.6), _u(rng, 0.0, 0.5), _u(rng, 0.55, 0.95)),
        (_u(rng, 0.35, 0.6), _u(rng, 0.28, 0.45)),
    )


def _on_table(xy, table, half, margin: float = 0.02) -> np.ndarray:
    """``xy`` clipped so a body of half extents ``half`` stays ``margin`` inside the top."""
    (tx, ty, _), (thx, thy) = table
    lim = np.array([thx - half[0] - margin, thy - half[1] - margin])
    return np.clip(np.asarray(xy) - (tx, ty), -lim, lim) + (tx, ty)


def _push_box(task, rng) -> F.PushBoxParams:
    table = _table(rng)
    half = (_u(rng, 0.06, 0.16), _u(rng, 0.03, 0.08), _u(rng, 0.012, 0.05))
    if rng.uniform() < 0.5:
        half = (half[1], half[0], half[2])
    d = push_direction(task)[:2]
    perp = np.array([-d[1], d[0]])
    ext = np.abs(d) @ table[1], np.abs(perp) @ table[1]
    off = -_u(rng, 0.25, 0.55) * ext[0] * d + _u(rng, -0.5, 0.5) * ext[1] * perp
    xy = np.add(table[0][:2], off)
    xy = _on_table(xy, table, half)
    z = table[0][2] + 0.01 + half[2]
    return F.PushBoxParams(table[0], table[1], half, (float(xy[0]), float(xy[1]), z))


def _carry(task, rng) -> F.CarryParams:
    table = _table(rng)
    half = (_u(rng, 0.02, 0.035), _u(rng, 0.02, 0.035), _u(rng, 0.06, 0.13))
    mat = (_u(rng, 0.05, 0.09), _u(rng, 0.05, 0.09))
    (tx, ty, tz), (thx, thy) = table
    start = np.array([tx + _u(rng, -1, 1) * (thx - 0.1), ty + _u(rng, -1, 1) * (thy - 0.1)])
    ang, dist = _u(rng, 0, 2 * np.pi), _u(rng, 0.15, 0.35)
    for sign in (1.0, -1.0):
        end = _on_table(start + sign * dist * np.array([np.cos(ang), np.sin(ang)]), table, mat)
        if np.linalg.norm(end - start) >= 0.12:
            break
    z0 = tz + 0.01 + half[2]
    return F.CarryParams(
        table[0],
        table[1],
        half,
        (float(start[0]), float(start[1]), z0),
        (float(end[0]), float(end[1]), z0 + 0.006),
        mat,
    )


_SAMPLE: dict[str, Callable[[TaskConfig, np.random.Generator], Any]] = {
    "lid": _lid,
    "flap": _flap,
    "knob": _knob,
    "sash": _sash,
    "push_box": _push_box,
    "carry": _carry,
}


def sample_params(task: TaskConfig, rng: np.random.Generator) -> Any:
    """Procedural params of ``task``'s family (sizes, placement, travel, room)."""
    return _room(_SAMPLE[task.family](task, rng), rng)


def trajectory(task: TaskConfig, params: Any, rng: np.random.Generator) -> tuple:
    """``(q_start, q_end, lift)`` of one clip of ``task`` in scene ``params`` (module doc)."""
    if task.family == "carry":
        return tuple(params.box_pos), tuple(params.target), _u(rng, 0.1, 0.25)
    if task.family == "push_box":
        d = push_direction(task)
        perp = np.array([-d[1], d[0], 0.0])
        start = np.asarray(params.box_pos)
        end = start + _u(rng, 0.12, 0.28) * d + _u(rng, -0.04, 0.04) * perp
        end[:2] = _on_table(end[:2], (params.table_center, params.table_half), params.box_half)
        return tuple(map(float, start)), tuple(map(float, end)), 0.0
    s = params.travel / task.params.travel
    q0, q1 = s * task.init[0], s * task.goal[0]
    return (float(q0),), (float(q0 + _u(rng, 0.6, 1.0) * (q1 - q0)),), 0.0


# ----------------------------------------------------------------------------- hand
def approach(task: TaskConfig, rng: np.random.Generator) -> tuple[float, float, float]:
    """Unit pointing direction of the hand (module docstring)."""
    n = push_direction(task) if task.kind == "free" and task.family == "push_box" else None
    n = np.array([0.0, 1.0, 0.0]) if n is None else n
    lo, hi = (0.0, 30.0) if GRIP_STYLE[task.family] == "poke" else (20.0, 60.0)
    yaw = np.deg2rad(_u(rng, lo, hi)) * rng.choice([-1.0, 1.0])
    pitch = np.deg2rad(_u(rng, *APPROACH_PITCH[task.family]))
    c, s = np.cos(yaw), np.sin(yaw)
    h = np.array([c * n[0] - s * n[1], s * n[0] + c * n[1]]) * np.cos(pitch)
    a = np.array([h[0], h[1], np.sin(pitch)])
    return tuple(float(x) for x in a / np.linalg.norm(a))
