"""Demo-only free-body families (never benchmark tasks): a flat box pushed on a table and a
tall canister carried across a table, each in a room (floor, back and side wall).

Same conventions as :mod:`ag2jax.scenes.demo_objects` (body ``object`` on a free joint
``object_joint``: position moves, orientation stays; grasp geom ``handle``, which collides
with the table; world z-up), whose room, table and object-body helpers they share. Every
params class gives ``anchor()`` (where demo cameras look) and ``bounds()`` (an axis-aligned
box (lo, hi) holding the furniture: cameras stay out of it). The geom count of a family never
depends on its parameters (one compiled renderer per family).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco

from ag2jax.scenes import builder as B
from ag2jax.scenes.demo_objects import Bounds, Room, Vec3, add_object, add_room, add_table


# ----------------------------------------------------------------------------- push_box
@dataclasses.dataclass(frozen=True)
class PushBoxParams:
    """A flat, long box (a book, a tray) resting on a table, pushed in the table plane."""

    table_center: Vec3 = (0.2, 0.3, 0.72)
    table_half: tuple[float, float] = (0.5, 0.35)
    box_half: Vec3 = (0.12, 0.05, 0.025)
    box_pos: Vec3 = (0.2, 0.15, 0.755)
    damping: float = 1.0
    mass: float = 0.3
    room: Room = Room()

    def anchor(self) -> Vec3:
        return self.box_pos

    def bounds(self) -> Bounds:
        (tx, ty, tz), (hx, hy) = self.table_center, self.table_half
        return (tx - hx, ty - hy, 0.0), (tx + hx, ty + hy, tz + 0.01 + 2 * self.box_half[2])


def build_push_box(spec: mujoco.MjSpec, p: PushBoxParams) -> None:
    w = spec.worldbody
    add_room(spec, p.room)
    add_table(w, p.table_center, p.table_half, "wood")
    body = add_object(w, p.box_pos, p.mass, (0, 0, 0), p.box_half)
    j = body.add_freejoint(name="object_joint")
    j.damping = [p.damping, 0.0, 0.0]
    bx, by, bz = p.box_half
    B.box(body, "handle", (0, 0, 0), p.box_half, "blue", collide=True)
    B.box(body, "stripe", (0, 0, bz + 0.002), (0.8 * bx, 0.3 * by, 0.002), "yellow")


# ----------------------------------------------------------------------------- carry
@dataclasses.dataclass(frozen=True)
class CarryParams:
    """A tall canister on a table, carried to a mat elsewhere on the table."""

    table_center: Vec3 = (-0.1, 0.3, 0.75)
    table_half: tuple[float, float] = (0.45, 0.35)
    box_half: Vec3 = (0.03, 0.03, 0.09)
    box_pos: Vec3 = (-0.25, 0.25, 0.85)  # on the table: z = top + 0.01 + box_half z
    target: Vec3 = (0.1, 0.25, 0.856)  # put down on the mat: z = top + 0.016 + box_half z
    mat_half: tuple[float, float] = (0.07, 0.07)
    damping: float = 1.0
    mass: float = 0.3
    room: Room = Room()

    def anchor(self) -> Vec3:
        return tuple(0.5 * (a + b) for a, b in zip(self.box_pos, self.target))

    def bounds(self) -> Bounds:
        (tx, ty, tz), (hx, hy) = self.table_center, self.table_half
        return (tx - hx, ty - hy, 0.0), (tx + hx, ty + hy, tz + 0.02 + 2 * self.box_half[2])


def build_carry(spec: mujoco.MjSpec, p: CarryParams) -> None:
    w = spec.worldbody
    add_room(spec, p.room)
    add_table(w, p.table_center, p.table_half, "wood")
    tz = p.table_center[2]
    mat = (p.target[0], p.target[1], tz + 0.013)
    B.box(w, "mat", mat, (p.mat_half[0], p.mat_half[1], 0.003), "green", collide=True)
    body = add_object(w, p.box_pos, p.mass, (0, 0, 0), p.box_half)
    j = body.add_freejoint(name="object_joint")
    j.damping = [p.damping, 0.0, 0.0]
    bx, by, bz = p.box_half
    B.box(body, "handle", (0, 0, 0), p.box_half, "red", collide=True)
    r = 0.6 * min(bx, by)
    B.sphere(body, "cap", (0, 0, bz + 0.5 * r), r, "white")


FAMILIES: dict[str, tuple[type, Callable[[mujoco.MjSpec, object], None]]] = {
    "push_box": (PushBoxParams, build_push_box),
    "carry": (CarryParams, build_carry),
}
