"""Small helpers on top of `mujoco.MjSpec` for scenes made of MJX-friendly primitives.

Everything here builds geometry from planes, boxes, capsules and spheres only (MJX's JAX
collision pipeline has no cylinder-box / cylinder-mesh pairs), and every scene carries a
material palette (``mjx.ray`` indexes ``mat_rgba`` and crashes on a model without materials).

Geoms never collide with each other unless built with ``collide=True``: articulated parts
are held by their joint limits, and only free objects need contacts with their support. The
proxy sphere collides with every scene geom (:func:`let_proxy_collide`: contype
``PROXY_BIT`` on the sphere, that bit in every scene geom's conaffinity), so one contact pair
per scene geom and no scene-scene pairs: the MJX collision pass stays small.

Geom groups: ``SCENE_GROUP`` (0) is everything a camera sees; ``AGENT_GROUP`` (5) is the
agent (proxy sphere, later the robot), which the renderer excludes unless asked;
``COLLIDER_GROUP`` (3) holds collision-only geoms of loaded MJCF scenes (the real kitchen),
which no camera sees.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

SCENE_GROUP = 0
AGENT_GROUP = 5
COLLIDER_GROUP = 3
PROXY_BIT = 4  # contype of the proxy sphere (the Panda's grasp contacts use bit 2)

# name -> RGBA. Scenes may add their own materials; these are always present.
PALETTE: dict[str, tuple[float, float, float, float]] = {
    "floor": (0.55, 0.55, 0.58, 1.0),
    "wall": (0.85, 0.83, 0.78, 1.0),
    "wood": (0.62, 0.42, 0.24, 1.0),
    "wood_dark": (0.42, 0.27, 0.14, 1.0),
    "white": (0.92, 0.92, 0.90, 1.0),
    "metal": (0.70, 0.72, 0.75, 1.0),
    "dark": (0.18, 0.18, 0.20, 1.0),
    "red": (0.85, 0.15, 0.12, 1.0),
    "green": (0.20, 0.70, 0.25, 1.0),
    "blue": (0.15, 0.35, 0.85, 1.0),
    "yellow": (0.95, 0.80, 0.15, 1.0),
    "interior": (0.30, 0.55, 0.75, 1.0),
    "agent": (0.95, 0.35, 0.75, 1.0),
}

_GEOM = mujoco.mjtGeom
_LIMITED = mujoco.mjtLimited.mjLIMITED_TRUE


def new_spec(timestep: float, model_name: str) -> mujoco.MjSpec:
    """An empty spec with the palette, MJX-friendly solver options and a floor-less world."""
    spec = mujoco.MjSpec()
    spec.modelname = model_name
    spec.compiler.degree = False  # all angles in radians
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.iterations = 4
    spec.option.ls_iterations = 8
    for name, rgba in PALETTE.items():
        spec.add_material(name=name, rgba=list(rgba))
    return spec


def set_material(spec: mujoco.MjSpec, name: str, rgba: Sequence[float]) -> None:
    """Overrides (or adds) a palette colour, used to vary appearance procedurally."""
    mat = spec.material(name)
    if mat is None:
        spec.add_material(name=name, rgba=list(rgba))
    else:
        mat.rgba = list(rgba)


def _geom_common(geom, name: str, material: str, collide: bool, group: int, mass: float | None):
    geom.name = name
    geom.material = material
    geom.group = group
    geom.contype = 1 if collide else 0
    geom.conaffinity = 1 if collide else 0
    if mass is not None:
        geom.mass = mass
    return geom


def box(
    body: mujoco.MjsBody,
    name: str,
    pos: Sequence[float],
    half: Sequence[float],
    material: str,
    collide: bool = False,
    group: int = SCENE_GROUP,
    mass: float | None = None,
    quat: Sequence[float] | None = None,
) -> mujoco.MjsGeom:
    """Adds a box with half-sizes ``half`` at ``pos`` (body frame)."""
    if min(half) <= 0:
        raise ValueError(f"box {name!r}: half-sizes must be positive, got {tuple(half)}")
    g = body.add_geom(type=_GEOM.mjGEOM_BOX, pos=list(pos), size=list(half))
    if quat is not None:
        g.quat = list(quat)
    return _geom_common(g, name, material, collide, group, mass)


def capsule(
    body: mujoco.MjsBody,
    name: str,
    p0: Sequence[float],
    p1: Sequence[float],
    radius: float,
    material: str,
    collide: bool = False,
    group: int = SCENE_GROUP,
    mass: float | None = None,
) -> mujoco.MjsGeom:
    """Adds a capsule between points ``p0`` and ``p1`` (body frame)."""
    g = body.add_geom(type=_GEOM.mjGEOM_CAPSULE, fromto=list(p0) + list(p1), size=[radius, 0, 0])
    return _geom_common(g, name, material, collide, group, mass)


def sphere(
    body: mujoco.MjsBody,
    name: str,
    pos: Sequence[float],
    radius: float,
    material: str,
    collide: bool = False,
    group: int = SCENE_GROUP,
    mass: float | None = None,
) -> mujoco.MjsGeom:
    g = body.add_geom(type=_GEOM.mjGEOM_SPHERE, pos=list(pos), size=[radius, 0, 0])
    return _geom_common(g, name, material, collide, group, mass)


def floor(
    spec: mujoco.MjSpec, half_extent: float = 3.0, material: str = "floor", collide: bool = False
) -> mujoco.MjsGeom:
    g = spec.worldbody.add_geom(type=_GEOM.mjGEOM_PLANE, size=[half_extent, half_extent, 0.1])
    return _geom_common(g, "floor", material, collide, SCENE_GROUP, None)


def carcass(
    body: mujoco.MjsBody,
    name: str,
    center: Sequence[float],
    half: Sequence[float],
    t: float,
    side_mat: str,
    back_mat: str,
) -> None:
    """Adds an open-front box centred at ``center`` (half extents ``half``): top, bottom,
    left and right panels of ``side_mat`` and a back panel of ``back_mat``, all of half
    thickness ``t``, named ``{name}_top``, ``_bottom``, ``_left``, ``_right``, ``_back``."""
    cx, cy, cz = center
    hx, hy, hz = half
    box(body, f"{name}_top", (cx, cy, cz + hz - t), (hx, hy, t), side_mat)
    box(body, f"{name}_bottom", (cx, cy, cz - hz + t), (hx, hy, t), side_mat)
    box(body, f"{name}_left", (cx - hx + t, cy, cz), (t, hy, hz), side_mat)
    box(body, f"{name}_right", (cx + hx - t, cy, cz), (t, hy, hz), side_mat)
    box(body, f"{name}_back", (cx, cy + hy - t, cz), (hx, t, hz), back_mat)


def add_joint(
    body: mujoco.MjsBody,
    name: str,
    kind: str,
    axis: Sequence[float],
    range_: Sequence[float],
    damping: float,
    frictionloss: float,
    pos: Sequence[float] = (0, 0, 0),
) -> mujoco.MjsJoint:
    """Adds a limited slide or hinge joint (the articulated task part)."""
    types = {"slide": mujoco.mjtJoint.mjJNT_SLIDE, "hinge": mujoco.mjtJoint.mjJNT_HINGE}
    if kind not in types:
        raise ValueError(f"joint {name!r}: kind must be one of {sorted(types)}, got {kind!r}")
    return body.add_joint(
        name=name,
        type=types[kind],
        axis=list(axis),
        pos=list(pos),
        range=list(range_),
        limited=_LIMITED,
        damping=damping,
        frictionloss=frictionloss,
    )


def add_proxy(
    spec: mujoco.MjSpec,
    radius: float,
    workspace_lo: Sequence[float],
    workspace_hi: Sequence[float],
    kp: float,
    kv: float,
    mass: float = 1.0,
) -> None:
    """The proxy agent: a sphere on three world-aligned slide joints with PD position servos.

    The body sits at the world origin, so the three joint positions *are* the sphere's world
    position. The joints are unlimited: the env keeps the servo target inside the workspace
    box and parks the sphere outside the scene while it is attached (as Ag2Manip's code
    does). The sphere collides with the scene (contype ``PROXY_BIT``; see
    :func:`let_proxy_collide`) and lives in ``AGENT_GROUP`` so cameras can leave it out.
    Gravity is compensated (it floats).
    """
    del workspace_lo, workspace_hi  # the env clips the target; no joint limit constraint
    body = spec.worldbody.add_body(name="proxy", pos=[0, 0, 0])
    body.gravcomp = 1.0
    for i, axis_name in enumerate("xyz"):
        axis = np.eye(3)[i]
        body.add_joint(
            name=f"proxy_{axis_name}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=list(axis),
            limited=mujoco.mjtLimited.mjLIMITED_FALSE,
            armature=0.01,
        )
        act = spec.add_actuator(
            name=f"proxy_{axis_name}",
            target=f"proxy_{axis_name}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.set_to_position(kp=kp, kv=kv)
    g = sphere(body, "proxy_sphere", (0, 0, 0), radius, "agent", group=AGENT_GROUP, mass=mass)
    g.contype, g.conaffinity = PROXY_BIT, 0


def cylinder_to_capsule(g: mujoco.MjsGeom) -> None:
    """A cylinder geom (radius r, half-height h) as the capsule of the same radius and total
    length (half-height h - r, at least 1 mm): MJX has no cylinder-box / cylinder-mesh
    collisions. Other geoms are left as they are."""
    if g.type == _GEOM.mjGEOM_CYLINDER:
        r, h = float(g.size[0]), float(g.size[1])
        g.type, g.size = _GEOM.mjGEOM_CAPSULE, [r, max(h - r, 1e-3), 0.0]


def capsule_colliders(spec: mujoco.MjSpec) -> None:
    """Every colliding cylinder keeps its look and mass but stops colliding; a massless capsule
    of the same radius and total length (:func:`cylinder_to_capsule`) in ``COLLIDER_GROUP``
    (no camera sees it) collides in its place with the same contact bits and parameters: a
    scene whose bodies MJX pairs with a cylinder (the Panda's box pads) then loads in MJX
    (no cylinder-box pairs)."""
    for b in spec.bodies:
        for g in list(b.geoms):
            if g.type != _GEOM.mjGEOM_CYLINDER or not (g.contype or g.conaffinity):
                continue
            c = b.add_geom(
                name=f"{g.name}_capsule" if g.name else "",
                type=_GEOM.mjGEOM_CYLINDER,
                size=g.size,
                pos=g.pos,
                quat=g.quat,
                fromto=g.fromto,
                group=COLLIDER_GROUP,
                contype=g.contype,
                conaffinity=g.conaffinity,
                condim=g.condim,
                priority=g.priority,
                friction=g.friction,
                solref=g.solref,
                solimp=g.solimp,
                margin=g.margin,
                gap=g.gap,
                mass=0.0,
                material="",
                rgba=[0.0, 0.0, 0.0, 0.0],
            )
            cylinder_to_capsule(c)
            g.contype = g.conaffinity = 0


def let_proxy_collide(spec: mujoco.MjSpec) -> None:
    """Every scene geom (not the agent's) gets ``PROXY_BIT`` in its conaffinity: the proxy
    sphere then stops at walls, carcasses and closed doors and can push objects, while
    scene geoms keep their own contacts (contype unchanged). A scene with collision-only
    geoms (``COLLIDER_GROUP``) meets the proxy with those alone (its visual geoms never
    collide)."""
    colliders = any(g.group == COLLIDER_GROUP for g in spec.geoms)
    for g in spec.geoms:
        if g.group != AGENT_GROUP and (not colliders or g.group == COLLIDER_GROUP):
            g.conaffinity = g.conaffinity | PROXY_BIT
