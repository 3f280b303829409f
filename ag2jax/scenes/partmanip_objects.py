"""PartManip scenes of Ag2Manip built from primitives: the dishwasher door (s, u) and the pot
lid (x).

The dishwasher is the press-button task's (``ag2jax.scenes.objects.ButtonParams``: the same
carcass, 0.6 x 0.6 x 0.85 m, standing on the floor), here with its front door on a hinge
along its bottom edge (joint_0: q = 0 closed, q > 0 tips the door's top out towards -y).
The pot stands on a low table in front of the LiftLid camera; its lid slides up along z
(joint_0). Both moving parts are gravity compensated: Ag2Manip ran the lid without gravity
(``shared/facts``); the dishwasher's setting is not given, and with gravity the door would
fall open from its upright start by itself. Sizes are ours (the PartNet-Mobility assets are
not released); the joints carry Ag2Manip's damping 1 and friction 0.05.
"""

from __future__ import annotations

import dataclasses

import mujoco

from ag2jax.scenes import builder as B
from ag2jax.scenes.maniskill_objects import cylinder

Vec3 = tuple[float, float, float]


# ----------------------------------------------------------------------------- dishwasher
@dataclasses.dataclass(frozen=True)
class DishwasherParams:
    """A dishwasher whose front door turns down about its bottom edge (axis +x)."""

    body_center: Vec3 = (0.0, 0.3, 0.425)
    body_half: Vec3 = (0.3, 0.3, 0.425)
    panel: float = 0.012
    strip_h: float = 0.045  # control strip above the door
    travel: tuple[float, float] = (0.0, 1.57)
    handle_half: Vec3 = (0.15, 0.012, 0.012)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 3.0
    body_mat: str = "white"
    door_mat: str = "metal"
    handle_mat: str = "dark"
    interior_mat: str = "interior"


def build_dishwasher(spec: mujoco.MjSpec, p: DishwasherParams) -> None:
    cx, cy, cz = p.body_center
    hx, hy, hz = p.body_half
    t = p.panel
    w = spec.worldbody
    inner_top = cz + hz - 2 * p.strip_h  # the door's height ends under the control strip
    B.carcass(w, "carcass", (cx, cy, cz), (hx, hy, hz), t, p.body_mat, p.interior_mat)
    B.box(w, "back_wall", (cx, cy + hy + 0.3, 1.0), (1.5, 0.02, 1.0), "wall")
    front_y = cy - hy
    B.box(w, "control_strip", (cx, front_y + t, cz + hz - p.strip_h), (hx, t, p.strip_h), "dark")
    rack_z = cz - 0.1
    B.box(w, "rack", (cx, cy, rack_z), (hx - 3 * t, hy - 3 * t, 0.006), "metal")
    for i, dx in enumerate((-0.15, 0.0, 0.15)):
        B.box(w, f"plate_{i}", (cx + dx, cy, rack_z + 0.1), (0.005, 0.1, 0.1), "white")
    door_h = inner_top - (cz - hz)
    body = w.add_body(name="object", pos=[cx, front_y - t, cz - hz])
    body.gravcomp = 1.0
    B.add_joint(body, "object_joint", "hinge", (1, 0, 0), p.travel, p.damping, p.friction)
    B.box(
        body,
        "door",
        (0, 0, door_h / 2),
        (hx - 0.004, t, door_h / 2 - 0.002),
        p.door_mat,
        mass=0.95 * p.mass,
    )
    hhx, hhy, hhz = p.handle_half
    B.box(
        body,
        "handle",
        (0, -t - hhy, door_h - 0.06),
        p.handle_half,
        p.handle_mat,
        mass=0.05 * p.mass,
    )


# ----------------------------------------------------------------------------- pot lid
@dataclasses.dataclass(frozen=True)
class PotParams:
    """A pot on a low table; its lid (with a knob on top) lifts along +z."""

    pot_pos: Vec3 = (0.0, 0.2, 0.58)  # pot centre
    radius: float = 0.12
    half_h: float = 0.08
    travel: tuple[float, float] = (0.0, 0.3)
    knob_half: Vec3 = (0.04, 0.012, 0.012)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 0.5
    pot_mat: str = "dark"
    lid_mat: str = "metal"
    knob_mat: str = "wood_dark"
    table_mat: str = "wood"


def build_pot(spec: mujoco.MjSpec, p: PotParams) -> None:
    x, y, z = p.pot_pos
    w = spec.worldbody
    top = z - p.half_h
    B.box(w, "table_top", (x, y, top - 0.015), (0.35, 0.3, 0.015), p.table_mat)
    B.box(w, "table_stand", (x, y, (top - 0.03) / 2), (0.3, 0.25, (top - 0.03) / 2), "white")
    B.box(w, "back_wall", (x, y + 1.0, 1.0), (1.5, 0.02, 1.0), "wall")
    cylinder(w, "pot", (x, y, z), p.radius, p.half_h, p.pot_mat)
    for s in (-1, 1):
        B.box(
            w,
            f"pot_handle_{s}",
            (x + s * (p.radius + 0.03), y, z + 0.04),
            (0.03, 0.02, 0.008),
            p.pot_mat,
        )
    body = w.add_body(name="object", pos=[x, y, z + p.half_h])
    body.gravcomp = 1.0
    B.add_joint(body, "object_joint", "slide", (0, 0, 1), p.travel, p.damping, p.friction)
    lid = cylinder(body, "lid", (0, 0, 0.008), p.radius + 0.005, 0.008, p.lid_mat)
    lid.mass = p.mass
    kx, ky, kz = p.knob_half
    B.box(body, "handle", (0, 0, 0.016 + 0.02 + kz), p.knob_half, p.knob_mat, mass=0.02)
    B.box(body, "knob_stem", (0, 0, 0.026), (0.008, 0.008, 0.01), p.knob_mat, mass=0.01)


FAMILIES = {
    "dishwasher": (DishwasherParams, build_dishwasher),
    "pot": (PotParams, build_pot),
}
