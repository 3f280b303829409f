"""ManiSkill scenes of Ag2Manip built from primitives: stack cube (n), clutter of six YCB-like
objects (o), peg and hole box (p), faucets (q, r).

Placement follows Ag2Manip's ``cfgs/task/maniskill/*.yaml`` (``shared/facts``): the moved
body's start, the base cube, the hole box (with its yaw) and the faucet roots are its numbers;
sizes, masses and the positions of the five clutter objects besides the mug are ours (its
assets are not released). Every family names its parts as ``ag2jax.scenes.objects`` does
(``object``, ``object_joint``, grasp geom ``handle``).

Contacts: the moved body, its support and the other free bodies collide with each other
(``collide=True``: boxes, capsules and spheres only, which MJX collides). Shapes a camera
should see round (the mug, the can, the plate, the faucet's column and spout) are visual
cylinders that never collide, each carried by a box collider in ``builder.COLLIDER_GROUP``
(no camera sees it); a scene with such colliders meets the proxy with its colliders alone
(``builder.let_proxy_collide``).

Masses: the env's push has a floor of 500 sigmoid(-1) = 134 N (the code's force rule); the
bodies the proxy moves weigh 2 kg (a 0.1 kg cube gains 22 m/s per control step under it and
cannot be stopped inside a 5 cm band).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco

from ag2jax.scenes import builder as B

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
_CYL = mujoco.mjtGeom.mjGEOM_CYLINDER


def table(
    w: mujoco.MjsBody, center: Vec3, half: tuple[float, float], mat: str, collide: bool = True
) -> None:
    """A table whose top (a box 1 cm thick, colliding if ``collide``) is centred at
    ``center``, on four legs, in front of a wall."""
    tx, ty, tz = center
    thx, thy = half
    B.box(w, "table_top", center, (thx, thy, 0.01), mat, collide=collide)
    for i, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
        x, y = tx + sx * (thx - 0.04), ty + sy * (thy - 0.04)
        B.capsule(w, f"table_leg_{i}", (x, y, 0.02), (x, y, tz - 0.02), 0.02, "dark")
    B.box(w, "back_wall", (tx, ty + 1.2, 1.5), (8.0, 0.02, 1.5), "wall")


def cylinder(
    body: mujoco.MjsBody, name: str, pos: Vec3, radius: float, half_h: float, mat: str
) -> mujoco.MjsGeom:
    """A massless visual (never colliding) cylinder along the body's z."""
    g = body.add_geom(type=_CYL, pos=list(pos), size=[radius, half_h, 0.0])
    g.name, g.material, g.group, g.contype, g.conaffinity = name, mat, B.SCENE_GROUP, 0, 0
    g.density = 0.0
    return g


def collider(body: mujoco.MjsBody, name: str, pos: Vec3, half: Vec3, mass: float) -> None:
    """A box collider no camera sees (``builder.COLLIDER_GROUP``) carrying the body's mass
    (a half-size of 0 in x makes it a sphere of radius ``half[1]``)."""
    if half[0] == 0.0:
        B.sphere(body, name, pos, half[1], "dark", True, B.COLLIDER_GROUP, mass)
    else:
        B.box(body, name, pos, half, "dark", collide=True, group=B.COLLIDER_GROUP, mass=mass)


def visual_box(body: mujoco.MjsBody, name: str, half: Vec3, mat: str) -> None:
    """A massless box no contact ever meets (the look of a body with its own collider)."""
    B.box(body, name, (0, 0, 0), half, mat, mass=0.0)


def free_body(
    w: mujoco.MjsBody, name: str, pos: Vec3, quat: Quat | None = None, gravity: bool = True
) -> mujoco.MjsBody:
    """A body on a free joint (``{name}_joint``, damping 1), gravity compensated unless
    ``gravity``."""
    body = w.add_body(name=name, pos=list(pos), quat=list(quat or (1.0, 0.0, 0.0, 0.0)))
    body.gravcomp = 0.0 if gravity else 1.0
    j = body.add_freejoint(name=f"{name}_joint" if name != "object" else "object_joint")
    j.damping = [1.0, 0.0, 0.0]
    return body


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a turn by ``yaw`` rad about world z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


# ----------------------------------------------------------------------------- stack cube (n)
@dataclasses.dataclass(frozen=True)
class StackCubeParams:
    """A free cube (gravity off, as in Ag2Manip) beside a fixed base cube on a table."""

    cube_pos: Vec3 = (-0.1, 0.0, 1.234)
    base_pos: Vec3 = (0.1, 0.0, 1.234)
    cube_half: float = 0.02
    table_center: Vec3 = (0.0, 0.1, 1.204)
    table_half: tuple[float, float] = (0.4, 0.3)
    mass: float = 2.0
    cube_mat: str = "red"
    base_mat: str = "green"
    table_mat: str = "wood"


def build_stack_cube(spec: mujoco.MjSpec, p: StackCubeParams) -> None:
    w = spec.worldbody
    table(w, p.table_center, p.table_half, p.table_mat)
    h = p.cube_half
    B.box(w, "base_cube", p.base_pos, (h, h, h), p.base_mat, collide=True)
    body = free_body(w, "object", p.cube_pos, gravity=False)
    B.box(body, "handle", (0, 0, 0), (h, h, h), p.cube_mat, collide=True, mass=p.mass)


# ----------------------------------------------------------------------------- clutter (o)
@dataclasses.dataclass(frozen=True)
class ClutterParams:
    """A mug (the target) among an apple, a fork, a plate, a sugar box and a tomato soup can
    on a table, all free with gravity on (YCB-like sizes; the mug's handle faces -y)."""

    mug_pos: Vec3 = (-0.2, -0.2, 1.249)
    mug_radius: float = 0.04
    mug_half_h: float = 0.035
    mug_mass: float = 2.0
    apple_pos: Vec3 = (-0.05, -0.22, 1.252)
    fork_pos: Vec3 = (-0.33, -0.25, 1.219)
    plate_pos: Vec3 = (0.1, -0.05, 1.224)
    sugar_pos: Vec3 = (-0.32, -0.02, 1.3015)
    can_pos: Vec3 = (-0.12, -0.02, 1.2645)
    table_center: Vec3 = (0.0, 0.1, 1.204)
    table_half: tuple[float, float] = (0.5, 0.4)
    table_mat: str = "wood"


def build_clutter(spec: mujoco.MjSpec, p: ClutterParams) -> None:
    w = spec.worldbody
    table(w, p.table_center, p.table_half, p.table_mat, collide=False)
    collider(w, "table_collider", p.table_center, (*p.table_half, 0.01), 0.0)
    r, hh = p.mug_radius, p.mug_half_h
    mug = free_body(w, "object", p.mug_pos)
    cylinder(mug, "mug", (0, 0, 0), r, hh, "white")
    collider(mug, "mug_collider", (0, 0, 0), (r, r, hh), p.mug_mass)
    B.box(mug, "handle", (0, -r - 0.012, 0), (0.006, 0.012, 0.6 * hh), "white", mass=0.0)
    apple = free_body(w, "apple", p.apple_pos)
    B.sphere(apple, "apple", (0, 0, 0), 0.038, "red", mass=0.0)
    collider(apple, "apple_collider", (0, 0, 0), (0.0, 0.038, 0.0), 0.07)
    fork = free_body(w, "fork", p.fork_pos, yaw_quat(0.4))
    visual_box(fork, "fork", (0.09, 0.012, 0.005), "metal")
    collider(fork, "fork_collider", (0, 0, 0), (0.09, 0.012, 0.005), 0.03)
    plate = free_body(w, "plate", p.plate_pos)
    cylinder(plate, "plate", (0, 0, 0), 0.1, 0.01, "white")
    collider(plate, "plate_collider", (0, 0, 0), (0.09, 0.09, 0.01), 0.28)
    sugar = free_body(w, "sugar_box", p.sugar_pos, yaw_quat(-0.3))
    visual_box(sugar, "sugar_box", (0.045, 0.024, 0.0875), "yellow")
    collider(sugar, "sugar_box_collider", (0, 0, 0), (0.045, 0.024, 0.0875), 0.5)
    can = free_body(w, "soup_can", p.can_pos)
    cylinder(can, "soup_can", (0, 0, 0), 0.0335, 0.0505, "red")
    collider(can, "soup_can_collider", (0, 0, 0), (0.0335, 0.0335, 0.0505), 0.35)


# ----------------------------------------------------------------------------- peg (p)
@dataclasses.dataclass(frozen=True)
class PegParams:
    """A square peg (free, gravity off) and a box with a square hole along its local x
    (free, gravity off), both turned by ``yaw`` about z, on a table (top at z = 1.2)."""

    peg_pos: Vec3 = (-0.15, -0.1, 1.223)
    peg_half: Vec3 = (0.1, 0.023, 0.023)
    box_pos: Vec3 = (0.1, 0.0, 1.308)
    box_half: Vec3 = (0.06, 0.1, 0.108)
    hole_half: float = 0.033  # 1 cm of clearance around the peg
    yaw: float = 0.523
    peg_mass: float = 2.0
    box_mass: float = 10.0
    table_center: Vec3 = (0.0, 0.1, 1.19)
    table_half: tuple[float, float] = (0.4, 0.3)
    peg_mat: str = "wood"
    box_mat: str = "blue"
    table_mat: str = "wood_dark"


def build_peg(spec: mujoco.MjSpec, p: PegParams) -> None:
    w = spec.worldbody
    table(w, p.table_center, p.table_half, p.table_mat)
    hx, hy, hz = p.box_half
    s = p.hole_half
    hole = free_body(w, "hole_box", p.box_pos, yaw_quat(p.yaw), gravity=False)
    m = p.box_mass / 4
    for k in (-1, 1):  # slabs above and below the hole, walls left and right of it
        z, y = k * (s + hz) / 2, k * (s + hy) / 2
        B.box(hole, f"hole_slab_{k}", (0, 0, z), (hx, hy, (hz - s) / 2), p.box_mat, True, mass=m)
        B.box(hole, f"hole_wall_{k}", (0, y, 0), (hx, (hy - s) / 2, s), p.box_mat, True, mass=m)
    peg = free_body(w, "object", p.peg_pos, yaw_quat(p.yaw), gravity=False)
    B.box(peg, "handle", (0, 0, 0), p.peg_half, p.peg_mat, collide=True, mass=p.peg_mass)
    tip = (0.011, p.peg_half[1] + 0.001, p.peg_half[2] + 0.001)  # a red band round the tip
    # its mass: density 1000 at the task's peg (held-out variants resize the band, not it)
    B.box(peg, "peg_tip", (p.peg_half[0] - 0.01, 0, 0), tip, "red", mass=1000 * 0.022 * 0.048**2)


# ----------------------------------------------------------------------------- faucet (q, r)
@dataclasses.dataclass(frozen=True)
class FaucetParams:
    """A faucet on a sink counter; its lever turns about the vertical column (joint_turn).

    ``root`` is the faucet's origin (the column's top, where the lever sits)."""

    root: Vec3 = (-0.3, -0.3, 1.4)
    column_radius: float = 0.025
    column_half_h: float = 0.12
    spout_length: float = 0.14
    lever_half: Vec3 = (0.012, 0.06, 0.01)
    travel: tuple[float, float] = (-1.57, 1.57)
    damping: float = 1.0
    friction: float = 0.05
    mass: float = 0.2
    metal_mat: str = "metal"
    lever_mat: str = "metal"
    counter_mat: str = "white"


def build_faucet(spec: mujoco.MjSpec, p: FaucetParams) -> None:
    w = spec.worldbody
    x, y, z = p.root
    base_z = z - 2 * p.column_half_h
    B.box(w, "counter", (x, y + 0.15, base_z - 0.02), (0.35, 0.3, 0.02), p.counter_mat)
    B.box(w, "basin", (x, y - 0.12, base_z - 0.015), (0.2, 0.13, 0.006), "dark")
    B.box(w, "splash_wall", (x, y + 0.46, base_z + 0.2), (0.35, 0.01, 0.2), "wall")
    r = p.column_radius
    cylinder(w, "column", (x, y, z - p.column_half_h), r, p.column_half_h, p.metal_mat)
    spout = w.add_body(name="spout", pos=[x, y, z - 0.04], quat=[0.7071068, 0.7071068, 0, 0])
    cylinder(spout, "spout", (0, 0, p.spout_length / 2), 0.6 * r, p.spout_length / 2, "metal")
    body = w.add_body(name="object", pos=[x, y, z])
    body.gravcomp = 1.0
    B.add_joint(body, "object_joint", "hinge", (0, 0, 1), p.travel, p.damping, p.friction)
    cylinder(body, "lever_hub", (0, 0, 0.012), 1.1 * r, 0.012, p.lever_mat).mass = 0.3 * p.mass
    lx, ly, lz = p.lever_half
    B.box(body, "handle", (0, -ly, 0.03), p.lever_half, p.lever_mat, mass=0.7 * p.mass)


FAMILIES = {
    "stack_cube": (StackCubeParams, build_stack_cube),
    "clutter": (ClutterParams, build_clutter),
    "peg": (PegParams, build_peg),
    "faucet": (FaucetParams, build_faucet),
}
