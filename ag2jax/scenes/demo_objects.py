"""Demo-only articulated object families (never benchmark tasks): a chest with a lifting lid,
an oven-like bottom-hinged flap, a rotary knob on a panel and a vertical sliding sash, each in
a room (floor, back and side wall); plus the room, table and object-body helpers that the
free-body demo families (:mod:`ag2jax.scenes.demo_free_objects`: a flat box pushed on a table,
a tall canister carried across a table) share. All six demo families are registered in
:data:`ag2jax.scenes.objects.DEMO_FAMILIES` (and :data:`ag2jax.scenes.objects.FAMILIES`).

Same conventions as :mod:`ag2jax.scenes.objects` (body ``object``, joint ``object_joint``,
grasp geom ``handle``; world z-up, fronts facing -y), boxes / capsules / spheres / planes
only. Joint axes (right-hand rule, q >= 0 opens unless said otherwise):

    lid   hinge about -x at the chest's back top edge: the front edge rises (q in [0, travel])
    flap  hinge about +x at the cabinet's front bottom edge: the top tips towards -y and down
    knob  hinge about -y (the panel normal) at the knob centre, q in [-travel, travel]
    sash  slide along +z from the bottom of the opening (q in [0, travel])
    push_box, carry  free joint (position moves, orientation stays; in demo_free_objects)

Every params class gives ``anchor()`` (where demo cameras look) and ``bounds()`` (an
axis-aligned box (lo, hi) holding the furniture at every joint state: cameras stay out of it).
The geom count of a family never depends on its parameters (one compiled renderer per family).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco

from ag2jax.scenes import builder as B

Vec3 = tuple[float, float, float]
Bounds = tuple[Vec3, Vec3]
ROOM_MATERIALS = {"room_back": (0.80, 0.78, 0.72, 1.0), "room_side": (0.68, 0.72, 0.78, 1.0)}


@dataclasses.dataclass(frozen=True)
class Room:
    """Back wall with its face on the plane y = ``back_y``; side wall with its face on
    x = ``side_x`` (the room lies towards x = 0 from it); both ``height`` tall, 8 m wide."""

    back_y: float = 1.0
    side_x: float = -1.5
    height: float = 2.6


def add_room(spec: mujoco.MjSpec, r: Room) -> None:
    """Adds the room's back and side walls (materials ``ROOM_MATERIALS``) to ``spec``."""
    for name, rgba in ROOM_MATERIALS.items():
        B.set_material(spec, name, rgba)
    w, h = spec.worldbody, r.height / 2
    B.box(w, "room_back", (0.0, r.back_y + 0.02, h), (4.0, 0.02, h), "room_back")
    s = 1.0 if r.side_x > 0 else -1.0
    B.box(w, "room_side", (r.side_x + s * 0.02, 0.0, h), (0.02, 4.0, h), "room_side")


def _stand(w, name: str, center: Vec3, half: Vec3, mat: str) -> None:
    """A block from the floor up to the bottom of the box (``center``, ``half``)."""
    cx, cy, cz = center
    top = cz - half[2]
    if top < 0.02:
        raise ValueError(f"{name}: the furniture must stand >= 2 cm above the floor, got {top}")
    B.box(w, name, (cx, cy, top / 2), (half[0] - 0.01, half[1] - 0.01, top / 2), mat)


def add_object(w: mujoco.MjsBody, pos: Vec3, mass: float, com: Vec3, half: Vec3) -> mujoco.MjsBody:
    """Adds the gravity-compensated ``object`` body with an explicit inertia: a solid box of half
    extents ``half`` centred at ``com`` (body frame), I = m/3 (hy^2 + hz^2, hx^2 + hz^2,
    hx^2 + hy^2). Explicit, so the inertial frame never depends on how MuJoCo diagonalises a
    nearly symmetric sum of geoms (which would change the compiled model's static structure)."""
    body = w.add_body(name="object", pos=list(pos))
    body.gravcomp = 1.0
    body.explicitinertial = True
    body.mass = mass
    body.ipos = list(com)
    x2, y2, z2 = (h * h for h in half)
    body.inertia = [mass / 3 * (y2 + z2), mass / 3 * (x2 + z2), mass / 3 * (x2 + y2)]
    return body


def add_table(w: mujoco.MjsBody, center: Vec3, half_xy: tuple[float, float], mat: str) -> None:
    """Adds a table top (colliding, 1 cm half thickness) on four capsule legs."""
    tx, ty, tz = center
    thx, thy = half_xy
    B.box(w, "table_top", (tx, ty, tz), (thx, thy, 0.01), mat, collide=True)
    for i, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
        x, y = tx + sx * (thx - 0.04), ty + sy * (thy - 0.04)
        B.capsule(w, f"table_leg_{i}", (x, y, 0.02), (x, y, tz - 0.02), 0.02, "dark")


# ----------------------------------------------------------------------------- lid
@dataclasses.dataclass(frozen=True)
class LidParams:
    """A chest on a stand; its lid turns up about the back top edge, a tab handle in front."""

    center: Vec3 = (0.1, 0.25, 0.55)
    half: Vec3 = (0.22, 0.16, 0.12)
    panel: float = 0.01
    travel: float = 1.9
    handle_half: Vec3 = (0.05, 0.012, 0.008)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 1.0
    room: Room = Room()

    def anchor(self) -> Vec3:
        return (self.center[0], self.center[1], self.center[2] + self.half[2])

    def bounds(self) -> Bounds:
        (cx, cy, cz), (hx, hy, hz) = self.center, self.half
        return (cx - hx, cy - hy - 0.05, 0.0), (cx + hx, cy + hy, cz + hz + 2 * hy + 0.05)


def build_lid(spec: mujoco.MjSpec, p: LidParams) -> None:
    (cx, cy, cz), (hx, hy, hz), t = p.center, p.half, p.panel
    w = spec.worldbody
    add_room(spec, p.room)
    _stand(w, "stand", p.center, p.half, "dark")
    B.box(w, "chest_bottom", (cx, cy, cz - hz + t), (hx, hy, t), "wood")
    for label, y in (("front", cy - hy + t), ("back", cy + hy - t)):
        B.box(w, f"chest_{label}", (cx, y, cz), (hx, t, hz), "wood")
    for label, x in (("left", cx - hx + t), ("right", cx + hx - t)):
        B.box(w, f"chest_{label}", (x, cy, cz), (t, hy, hz), "wood")
    body = add_object(w, (cx, cy + hy, cz + hz), p.mass, (0, -hy, t), (hx, hy, t))
    B.add_joint(body, "object_joint", "hinge", (-1, 0, 0), (0.0, p.travel), p.damping, p.friction)
    B.box(body, "lid", (0, -hy, t), (hx, hy, t), "wood_dark")
    hh = p.handle_half
    B.box(body, "handle", (0, -2 * hy - hh[1], t), hh, "metal")


# ----------------------------------------------------------------------------- flap
@dataclasses.dataclass(frozen=True)
class FlapParams:
    """An oven-like cabinet on a plinth; its front flap turns down about the bottom edge."""

    center: Vec3 = (0.0, 0.3, 0.75)
    half: Vec3 = (0.3, 0.25, 0.22)
    panel: float = 0.012
    travel: float = 1.5
    handle_half: Vec3 = (0.12, 0.012, 0.012)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 2.0
    room: Room = Room()

    def flap_half_height(self) -> float:
        return self.half[2] - 2 * self.panel - 0.002

    def anchor(self) -> Vec3:
        return (self.center[0], self.center[1] - self.half[1], self.center[2])

    def bounds(self) -> Bounds:
        (cx, cy, cz), (hx, hy, hz) = self.center, self.half
        reach = 2 * self.flap_half_height() + 0.06
        return (cx - hx, cy - hy - reach, 0.0), (cx + hx, cy + hy, cz + hz)


def build_flap(spec: mujoco.MjSpec, p: FlapParams) -> None:
    (cx, cy, cz), (hx, hy, hz), t = p.center, p.half, p.panel
    w = spec.worldbody
    add_room(spec, p.room)
    B.carcass(w, "oven", p.center, p.half, t, "white", "interior")
    _stand(w, "plinth", p.center, p.half, "wood")
    B.box(w, "rack", (cx, cy, cz - 0.2 * hz), (hx - 2 * t, hy - 2 * t, 0.004), "metal")
    fh = p.flap_half_height()
    hh = p.handle_half
    if 2 * fh - hh[2] - 0.03 <= 0:
        raise ValueError(f"flap: cabinet half height {hz} too small for its handle")
    fx = hx - 2 * t - 0.003
    body = add_object(w, (cx, cy - hy, cz - hz + 2 * t), p.mass, (0, -t, fh), (fx, t, fh))
    B.add_joint(body, "object_joint", "hinge", (1, 0, 0), (0.0, p.travel), p.damping, p.friction)
    B.box(body, "flap", (0, -t, fh), (fx, t, fh), "dark")
    pos = (0, -2 * t - hh[1], 2 * fh - hh[2] - 0.03)
    B.box(body, "handle", pos, hh, "metal")


# ----------------------------------------------------------------------------- knob
@dataclasses.dataclass(frozen=True)
class KnobParams:
    """A dial on the control panel of a cabinet; its bar turns about the panel normal."""

    panel_center: Vec3 = (0.1, 0.3, 0.9)
    panel_half: Vec3 = (0.25, 0.02, 0.08)
    depth: float = 0.3  # cabinet depth behind the panel (m)
    knob_x: float = 0.0  # knob offset along the panel
    hub_half: float = 0.027
    bar_half: Vec3 = (0.11, 0.016, 0.011)
    travel: float = 1.6
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 0.05
    room: Room = Room()

    def anchor(self) -> Vec3:
        px, py, pz = self.panel_center
        return (px + self.knob_x, py - self.panel_half[1], pz)

    def bounds(self) -> Bounds:
        (px, py, pz), (hx, hy, hz) = self.panel_center, self.panel_half
        lo = (px - hx - 0.02, py - hy - 0.1, 0.0)
        return lo, (px + hx + 0.02, py + hy + self.depth + 0.02, pz + hz + 0.02)


def build_knob(spec: mujoco.MjSpec, p: KnobParams) -> None:
    (px, py, pz), (hx, hy, hz), d = p.panel_center, p.panel_half, p.depth
    w = spec.worldbody
    add_room(spec, p.room)
    B.box(w, "panel", (px, py, pz), (hx, hy, hz), "white")
    cy, top = py + hy + d / 2, pz + hz
    B.box(w, "cabinet", (px, cy, top / 2), (hx, d / 2, top / 2), "wood")
    B.box(w, "worktop", (px, cy, top + 0.01), (hx + 0.02, d / 2 + 0.02, 0.01), "dark")
    h = p.hub_half
    x = px + p.knob_x
    B.box(w, "dial_mark", (x, py - hy - 0.001, pz + h + 0.025), (0.003, 0.001, 0.008), "red")
    body = add_object(w, (x, py - hy, pz), p.mass, (0, -h, 0), (p.bar_half[0], h, h))
    B.add_joint(
        body, "object_joint", "hinge", (0, -1, 0), (-p.travel, p.travel), p.damping, p.friction
    )
    B.box(body, "knob_hub", (0, -h, 0), (h, h, h), "dark")
    B.box(body, "handle", (0, -2 * h - p.bar_half[1], 0), p.bar_half, "metal")


# ----------------------------------------------------------------------------- sash
@dataclasses.dataclass(frozen=True)
class SashParams:
    """A framed hatch on a plinth whose panel slides up in front of the opening."""

    center: Vec3 = (0.0, 0.3, 1.0)
    half: Vec3 = (0.3, 0.15, 0.25)
    panel: float = 0.015
    travel: float = 0.35
    handle_half: Vec3 = (0.1, 0.012, 0.012)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 1.0
    room: Room = Room()

    def sash_half_height(self) -> float:
        return self.half[2] - 2 * self.panel

    def anchor(self) -> Vec3:
        return (self.center[0], self.center[1] - self.half[1], self.center[2])

    def bounds(self) -> Bounds:
        (cx, cy, cz), (hx, hy, hz) = self.center, self.half
        return (cx - hx, cy - hy - 0.08, 0.0), (cx + hx, cy + hy, cz + hz + self.travel)


def build_sash(spec: mujoco.MjSpec, p: SashParams) -> None:
    (cx, cy, cz), (hx, hy, hz), t = p.center, p.half, p.panel
    w = spec.worldbody
    add_room(spec, p.room)
    B.carcass(w, "frame", p.center, p.half, t, "wood", "interior")
    _stand(w, "plinth", p.center, p.half, "dark")
    sh = p.sash_half_height()
    body = add_object(w, (cx, cy - hy - t, cz - hz + 2 * t), p.mass, (0, -t, sh), (hx - t, t, sh))
    B.add_joint(body, "object_joint", "slide", (0, 0, 1), (0.0, p.travel), p.damping, p.friction)
    B.box(body, "sash", (0, -t, sh), (hx - t, t, sh), "white")
    hh = p.handle_half
    B.box(body, "handle", (0, -2 * t - hh[1], hh[2] + 0.03), hh, "metal")


# the articulated demo families (the free ones: demo_free_objects.FAMILIES; all six:
# objects.DEMO_FAMILIES)
FAMILIES: dict[str, tuple[type, Callable[[mujoco.MjSpec, object], None]]] = {
    "lid": (LidParams, build_lid),
    "flap": (FlapParams, build_flap),
    "knob": (KnobParams, build_knob),
    "sash": (SashParams, build_sash),
}
