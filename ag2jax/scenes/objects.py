"""Object families built from primitives: chest of drawers, door cabinet, slide cabinet,
light switch, cube on a table, dishwasher button.

Each family is a frozen ``*Params`` dataclass (sizes, placement, colours, joint properties) and a
``build_*`` function that adds it to a spec. Benchmark tasks use the defaults; the demo-video
generator varies the parameters procedurally. Parts are named alike for tasks to refer to:

- ``object``: the manipulated body; ``object_joint``: its slide/hinge joint (articulated
  families) or free joint (``cube``);
- ``handle``: the grasp geom on the object (attach points are derived from it).

:data:`FAMILIES` also holds the families of :mod:`ag2jax.scenes.task_families` (the real
kitchen, ManiSkill/PartManip scenes) and the demo-only ones (:data:`DEMO_FAMILIES`:
:mod:`ag2jax.scenes.demo_objects`, :mod:`ag2jax.scenes.demo_free_objects`; no task uses them).
Conventions: world z-up, these objects face -y (a task's ``front``); joint ranges, damping
and friction default to Ag2Manip's values (``shared/facts/ag2manip_tasks.json``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco

from ag2jax.scenes import builder as B
from ag2jax.scenes import demo_free_objects, demo_objects, task_families

Vec3 = tuple[float, float, float]


# ----------------------------------------------------------------------------- drawer
@dataclasses.dataclass(frozen=True)
class DrawerParams:
    """A three-drawer wooden chest on a plinth; the middle drawer slides out along -y."""

    center: Vec3 = (0.0, 0.0, 0.95)  # carcass centre
    half: Vec3 = (0.30, 0.25, 0.36)  # carcass half extents
    panel: float = 0.015  # panel half thickness
    travel: float = 0.5  # joint range [0, travel] (m)
    handle_half: Vec3 = (0.09, 0.015, 0.012)
    damping: float = 1.0
    friction: float = 0.5  # Ag2Manip's wood drawer joint friction
    mass: float = 2.0
    carcass_mat: str = "wood"
    front_mat: str = "wood_dark"
    handle_mat: str = "metal"
    interior_mat: str = "interior"


def build_drawer(spec: mujoco.MjSpec, p: DrawerParams) -> None:
    cx, cy, cz = p.center
    hx, hy, hz = p.half
    t = p.panel
    w = spec.worldbody
    B.carcass(w, "carcass", p.center, p.half, t, p.carcass_mat, "dark")
    if cz - hz > 0.01:
        B.box(
            w, "plinth", (cx, cy, (cz - hz) / 2), (hx - 0.01, hy - 0.01, (cz - hz) / 2), p.front_mat
        )
    slot = (2 * hz - 4 * t) / 3
    front_y = cy - hy
    front_half = (hx - 2 * t - 0.003, t, slot / 2 - 0.004)
    hhx, hhy, hhz = p.handle_half
    for k, label in ((0, "bottom"), (2, "top")):
        z = cz - hz + 2 * t + slot * (k + 0.5)
        B.box(w, f"front_{label}", (cx, front_y - t, z), front_half, p.front_mat)
        B.box(w, f"handle_{label}", (cx, front_y - 2 * t - hhy, z), p.handle_half, p.handle_mat)
    z_mid = cz - hz + 2 * t + slot * 1.5
    body = w.add_body(name="object", pos=[cx, front_y, z_mid])
    B.add_joint(body, "object_joint", "slide", (0, -1, 0), (0.0, p.travel), p.damping, p.friction)
    depth = 2 * hy - 3 * t
    inner_x = hx - 2 * t - 0.006
    m = p.mass
    B.box(body, "drawer_front", (0, -t, 0), front_half, p.front_mat, mass=0.4 * m)
    B.box(body, "handle", (0, -2 * t - hhy, 0), p.handle_half, p.handle_mat, mass=0.05 * m)
    B.box(
        body,
        "drawer_floor",
        (0, depth / 2, -slot / 2 + 2 * t),
        (inner_x, depth / 2, t),
        p.interior_mat,
        mass=0.25 * m,
    )
    for s, label in ((-1, "left"), (1, "right")):
        B.box(
            body,
            f"drawer_side_{label}",
            (s * (inner_x - t), depth / 2, -slot / 4),
            (t, depth / 2, slot / 4),
            p.carcass_mat,
            mass=0.15 * m,
        )


# ----------------------------------------------------------------------------- door
@dataclasses.dataclass(frozen=True)
class DoorParams:
    """A cabinet on a stand whose front door swings open about a vertical hinge (left edge)."""

    center: Vec3 = (0.0, 0.1, 1.45)
    half: Vec3 = (0.30, 0.20, 0.35)
    panel: float = 0.012
    travel: float = 1.7  # joint range [0, travel] (rad)
    handle_half: Vec3 = (0.012, 0.015, 0.08)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 2.0
    carcass_mat: str = "white"
    door_mat: str = "wood"
    handle_mat: str = "metal"
    interior_mat: str = "interior"


def build_door(spec: mujoco.MjSpec, p: DoorParams) -> None:
    cx, cy, cz = p.center
    hx, hy, hz = p.half
    t = p.panel
    w = spec.worldbody
    B.carcass(w, "carcass", p.center, p.half, t, p.carcass_mat, p.interior_mat)
    B.box(w, "shelf", (cx, cy, cz), (hx - 2 * t, hy - 2 * t, t), p.carcass_mat)
    B.box(w, "item", (cx + 0.3 * hx, cy, cz + t + 0.06), (0.05, 0.05, 0.06), "yellow")
    if cz - hz > 0.01:
        B.box(w, "stand", (cx, cy, (cz - hz) / 2), (hx - 0.02, hy - 0.02, (cz - hz) / 2), "dark")
    front_y = cy - hy
    body = w.add_body(name="object", pos=[cx - hx, front_y, cz])
    body.gravcomp = 1.0  # Ag2Manip ran this cabinet without gravity
    B.add_joint(body, "object_joint", "hinge", (0, 0, -1), (0.0, p.travel), p.damping, p.friction)
    B.box(body, "door", (hx, -t, 0), (hx - 0.004, t, hz - 0.004), p.door_mat, mass=0.95 * p.mass)
    hhx, hhy, hhz = p.handle_half
    B.box(
        body,
        "handle",
        (2 * hx - 0.07, -2 * t - hhy, 0),
        p.handle_half,
        p.handle_mat,
        mass=0.05 * p.mass,
    )


# ----------------------------------------------------------------------------- slide cabinet
@dataclasses.dataclass(frozen=True)
class SlideCabinetParams:
    """A wall-mounted two-bay cabinet whose sliding door moves along -x from the right bay."""

    center: Vec3 = (0.0, 0.15, 2.1)
    half: Vec3 = (0.50, 0.15, 0.20)
    panel: float = 0.012
    travel: float = 0.44
    handle_half: Vec3 = (0.012, 0.015, 0.07)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 2.0
    carcass_mat: str = "white"
    door_mat: str = "wood"
    handle_mat: str = "metal"
    interior_mat: str = "interior"
    wall_mat: str = "wall"


def build_slide_cabinet(spec: mujoco.MjSpec, p: SlideCabinetParams) -> None:
    cx, cy, cz = p.center
    hx, hy, hz = p.half
    t = p.panel
    w = spec.worldbody
    B.box(w, "wall", (cx, cy + hy + 0.02, cz), (hx + 0.8, 0.02, hz + 0.7), p.wall_mat)
    B.carcass(w, "carcass", p.center, p.half, t, p.carcass_mat, p.interior_mat)
    B.box(w, "carcass_divider", (cx, cy, cz), (t, hy, hz), p.carcass_mat)
    B.box(w, "item", (cx + hx / 2, cy, cz - hz + 2 * t + 0.07), (0.06, 0.06, 0.07), "red")
    front_y = cy - hy
    body = w.add_body(name="object", pos=[cx + hx / 2, front_y - 3 * t, cz])
    body.gravcomp = 1.0
    B.add_joint(body, "object_joint", "slide", (-1, 0, 0), (0.0, p.travel), p.damping, p.friction)
    B.box(body, "door", (0, 0, 0), (hx / 2 - 0.004, t, hz - 0.004), p.door_mat, mass=0.95 * p.mass)
    hhx, hhy, hhz = p.handle_half
    B.box(
        body,
        "handle",
        (-hx / 2 + 0.07, -t - hhy, 0),
        p.handle_half,
        p.handle_mat,
        mass=0.05 * p.mass,
    )


# ----------------------------------------------------------------------------- light switch
@dataclasses.dataclass(frozen=True)
class SwitchParams:
    """A lever switch on a kitchen backsplash above a stove top; the lever turns about -y."""

    plate: Vec3 = (-0.2, 0.08, 2.0)  # switch plate centre (on the wall)
    lever_half: Vec3 = (0.012, 0.012, 0.05)
    travel: tuple[float, float] = (-0.7, 0.0)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 0.05
    wall_mat: str = "wall"
    plate_mat: str = "white"
    lever_mat: str = "red"
    counter_mat: str = "dark"


def build_switch(spec: mujoco.MjSpec, p: SwitchParams) -> None:
    px, py, pz = p.plate
    w = spec.worldbody
    B.box(w, "backsplash", (px + 0.2, py + 0.03, pz + 0.05), (0.7, 0.02, 0.4), p.wall_mat)
    B.box(w, "stove_top", (px + 0.2, py - 0.30, pz - 0.38), (0.7, 0.32, 0.03), p.counter_mat)
    for i, dx in enumerate((-0.15, 0.15, 0.45)):
        B.box(
            w, f"burner_{i}", (px + 0.2 + dx, py - 0.30, pz - 0.345), (0.09, 0.09, 0.006), "metal"
        )
    B.box(w, "switch_plate", (px, py, pz), (0.05, 0.01, 0.07), p.plate_mat)
    body = w.add_body(name="object", pos=[px, py - 0.01, pz - 0.03])
    B.add_joint(body, "object_joint", "hinge", (0, -1, 0), p.travel, p.damping, p.friction)
    lx, ly, lz = p.lever_half
    B.box(body, "lever_hub", (0, -0.008, 0), (0.018, 0.008, 0.018), "dark", mass=0.3 * p.mass)
    B.box(body, "handle", (0, -0.016 - ly, lz), p.lever_half, p.lever_mat, mass=0.7 * p.mass)


# ----------------------------------------------------------------------------- cube
@dataclasses.dataclass(frozen=True)
class CubeParams:
    """A free cube on a table; Ag2Manip disabled its gravity (here: gravcomp). 2 kg: at 0.1 kg
    the force floor (134 N) threw it out of the scene, even for the oracle reward."""

    cube_pos: Vec3 = (0.0, 0.0, 1.234)
    cube_half: float = 0.02
    table_center: Vec3 = (0.0, 0.1, 1.204)
    table_half: tuple[float, float] = (0.4, 0.3)
    damping: float = 1.0
    mass: float = 2.0
    cube_mat: str = "red"
    table_mat: str = "wood"


def build_cube(spec: mujoco.MjSpec, p: CubeParams) -> None:
    tx, ty, tz = p.table_center
    thx, thy = p.table_half
    w = spec.worldbody
    B.box(w, "table_top", (tx, ty, tz), (thx, thy, 0.01), p.table_mat, collide=True)
    for i, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
        x, y = tx + sx * (thx - 0.04), ty + sy * (thy - 0.04)
        B.capsule(w, f"table_leg_{i}", (x, y, 0.02), (x, y, tz - 0.02), 0.02, "dark")
    B.box(w, "back_wall", (tx, ty + 1.2, 1.5), (8.0, 0.02, 1.5), "wall")
    body = w.add_body(name="object", pos=list(p.cube_pos))
    body.gravcomp = 1.0
    j = body.add_freejoint(name="object_joint")
    j.damping = [p.damping, 0.0, 0.0]  # MuJoCo 4: [linear, higher-order terms]
    h = p.cube_half
    B.box(body, "handle", (0, 0, 0), (h, h, h), p.cube_mat, collide=True, mass=p.mass)


# ----------------------------------------------------------------------------- button
@dataclasses.dataclass(frozen=True)
class ButtonParams:
    """A dishwasher's push button on its control strip, moving along +y (2 kg: CubeParams)."""

    body_center: Vec3 = (0.0, 0.3, 0.425)
    body_half: Vec3 = (0.3, 0.3, 0.425)
    button_x: float = 0.15
    button_half: Vec3 = (0.025, 0.012, 0.018)
    travel: tuple[float, float] = (-0.01, 0.03)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 2.0
    body_mat: str = "white"
    panel_mat: str = "metal"
    strip_mat: str = "dark"
    button_mat: str = "green"


def build_button(spec: mujoco.MjSpec, p: ButtonParams) -> None:
    cx, cy, cz = p.body_center
    hx, hy, hz = p.body_half
    w = spec.worldbody
    B.box(w, "dishwasher", (cx, cy, cz), (hx, hy, hz), p.body_mat)
    B.box(w, "back_wall", (cx, cy + hy + 0.3, 1.0), (1.5, 0.02, 1.0), "wall")
    front_y = cy - hy
    strip_h = 0.045
    B.box(
        w,
        "front_panel",
        (cx, front_y - 0.01, cz - strip_h),
        (hx - 0.01, 0.01, hz - strip_h - 0.01),
        p.panel_mat,
    )
    strip_z = cz + hz - strip_h
    B.box(
        w,
        "control_strip",
        (cx, front_y - 0.01, strip_z),
        (hx - 0.01, 0.01, strip_h - 0.005),
        p.strip_mat,
    )
    B.box(w, "door_grip", (cx, front_y - 0.03, strip_z - 2 * strip_h), (0.2, 0.01, 0.01), "dark")
    bhx, bhy, bhz = p.button_half
    body = w.add_body(name="object", pos=[cx + p.button_x, front_y - 0.02 - bhy, strip_z])
    body.gravcomp = 1.0
    B.add_joint(body, "object_joint", "slide", (0, 1, 0), p.travel, p.damping, p.friction)
    B.box(body, "handle", (0, 0, 0), p.button_half, p.button_mat, mass=p.mass)


FAMILIES: dict[str, tuple[type, Callable[[mujoco.MjSpec, object], None]]] = {
    "drawer": (DrawerParams, build_drawer),
    "door": (DoorParams, build_door),
    "slide_cabinet": (SlideCabinetParams, build_slide_cabinet),
    "switch": (SwitchParams, build_switch),
    "cube": (CubeParams, build_cube),
    "button": (ButtonParams, build_button),
}
# demo-only families (never benchmark tasks), buildable by the same `build_family`
DEMO_FAMILIES = demo_objects.FAMILIES | demo_free_objects.FAMILIES  # all six
FAMILIES.update(task_families.FAMILIES)  # the real kitchen, the later tasks' scenes
if set(FAMILIES) & set(DEMO_FAMILIES):
    raise RuntimeError("a demo-only family reuses a benchmark family name")
FAMILIES.update(DEMO_FAMILIES)


def build_family(spec: mujoco.MjSpec, family: str, params: object | None = None) -> None:
    """Adds object family ``family`` (with ``params`` or its defaults) to ``spec``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown object family {family!r}; valid: {sorted(FAMILIES)}")
    cls, fn = FAMILIES[family]
    if params is None:
        params = cls()
    if not isinstance(params, cls):
        raise TypeError(f"family {family!r} needs {cls.__name__}, got {type(params).__name__}")
    fn(spec, params)
    for material, *rgba in getattr(params, "colors", ()):  # ag2jax.tasks.variants' tints
        B.set_material(spec, material, rgba)
