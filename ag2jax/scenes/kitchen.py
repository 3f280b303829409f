"""The FrankaKitchen scene: gymnasium-robotics' kitchen MJCF, robot removed, arranged as
Ag2Manip's FrankaKitchen tasks place its parts, edited with `mujoco.MjSpec` for MJX.

The MJCF is loaded from the installed ``gymnasium_robotics`` package by path (found with
``importlib.util.find_spec``, so the package itself is never imported), never downloaded.

Placement (Ag2Manip's ``cfgs/task/frankakitchen/*.yaml``, world z-up, yaw about z): the oven
and back walls at the origin of the kitchen's ``desk`` frame; the hinge cabinet at
(-1.0, -1.0, 2.62) and the microwave at (-0.892, -0.96, 2.025), both turned by 1.57 rad so
that they face +x from the side wall; the slide cabinet at (0.098, 0.28, 2.61); the kettle
at (-0.169, 0, 1.626) (kettle tasks: the task's start). The counters are not part of
Ag2Manip's scene and are left out. Each asset's frame is taken to be its gymnasium include
root (Ag2Manip's own asset files are not released).

Edits for MJX, per task part (``KitchenParams.part``):

- every joint but the part's is deleted (the rest of the kitchen is welded at its default
  pose; ``compiler.fusestatic`` then folds the static bodies into the world), and with them
  the oven's knob/burner/light equalities;
- visual geoms (group 0, the camera's) never collide; the kitchen's collision geoms are
  kept only for the part (its moving body and its carcass), moved to
  ``builder.COLLIDER_GROUP`` (no camera sees it), cylinders turned into capsules of the same
  radius and total length; they collide with the proxy only, except the kettle and the
  oven top it stands on (gravity with real contacts);
- the part's joint gets Ag2Manip's object joint properties (damping 1, friction 0.05);
- the part's moving body is renamed ``object``, its joint ``object_joint`` and its visual
  handle geom ``handle`` (attach points come from it), as every family does;
- textured materials get a plain colour (the renderer shades material colours only).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import os

import mujoco
import numpy as np

from ag2jax.scenes import builder as B

Vec3 = tuple[float, float, float]
_G = mujoco.mjtGeom

# Ag2Manip's placement: part root body -> (position, yaw)
PLACEMENT: dict[str, tuple[Vec3, float]] = {
    "desk": ((0.0, 0.0, 0.0), 0.0),
    "hingecabinet": ((-1.0, -1.0, 2.62), 1.57),
    "microwave": ((-0.892, -0.96, 2.025), 1.57),
    "slidecabinet": ((0.098, 0.28, 2.61), 0.0),
}
KETTLE_HOME: Vec3 = (-0.169, 0.0, 1.626)
PREFIX = "kitchen/"  # of every kitchen element's name in the task's scene
# plain colours for the textured materials
_TEXTURED_RGBA = {"wood": (0.62, 0.42, 0.24, 1.0), "metal": (0.70, 0.72, 0.75, 1.0)}


@dataclasses.dataclass(frozen=True)
class KitchenPart:
    """One manipulable part: its joint, moving body, carcass bodies (their own colliders
    stop the proxy), the local position of its visual handle geom on the moving body, and
    whether only box colliders of the carcass are kept (the oven: its top only)."""

    joint: str
    body: str
    carcass: tuple[str, ...]
    handle_pos: Vec3
    carcass_boxes_only: bool = False


PARTS: dict[str, KitchenPart] = {
    "hinge_cabinet": KitchenPart(
        "left_hinge_cabinet", "hingeleftdoor", ("hingecab",), (0.302, -0.128, 0.0)
    ),
    "microwave": KitchenPart("microwave", "microdoorroot", ("microroot",), (0.475, -0.108, 0.0)),
    "slide_cabinet": KitchenPart("slide_cabinet", "slidelink", ("slide",), (-0.183, -0.123, 0.0)),
    "kettle": KitchenPart("kettle", "kettle", ("ovenroot",), (0.0, 0.0, 0.259), True),
    "light_switch": KitchenPart("light_switch", "lightswitchroot", (), (0.0252, -0.06, 0.0)),
}


@dataclasses.dataclass(frozen=True)
class KitchenParams:
    """The kitchen with one manipulable part (``PARTS``); the kettle's resting position; the
    whole kitchen's shift ``offset`` (world, m; held-out variants move it, tasks keep 0)."""

    part: str = "hinge_cabinet"
    kettle_pos: Vec3 = KETTLE_HOME
    damping: float = 1.0  # Ag2Manip's object joint properties
    friction: float = 0.05
    offset: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if self.part not in PARTS:
            raise ValueError(f"KitchenParams.part: unknown {self.part!r}; valid: {sorted(PARTS)}")


def kitchen_asset_dir() -> str:
    """``.../gymnasium_robotics/envs/assets/kitchen_franka`` of the installed package,
    located without importing it (must exist)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(
            "gymnasium_robotics is not installed: the FrankaKitchen MJCF ships with it"
        )
    path = os.path.join(spec.submodule_search_locations[0], "envs", "assets", "kitchen_franka")
    if not os.path.isfile(os.path.join(path, "kitchen_assets", "kitchen_env_model.xml")):
        raise FileNotFoundError(f"FrankaKitchen MJCF not found under {path}")
    return path


def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _is_collider(g: mujoco.MjsGeom) -> bool:
    return g.group == 4 or bool(g.contype) or bool(g.conaffinity)


def _subtree(body: mujoco.MjsBody) -> list[mujoco.MjsBody]:
    out = [body]
    for child in body.bodies:
        out += _subtree(child)
    return out


def _load(asset_dir: str) -> mujoco.MjSpec:
    """The kitchen MJCF without the robot, keyframe, cameras, actuators and textures."""
    d = os.path.join(asset_dir, "kitchen_assets")
    k = mujoco.MjSpec.from_file(os.path.join(d, "kitchen_env_model.xml"))
    for b in list(k.worldbody.bodies):
        if b.name not in ("desk", "kettle"):  # the robot's (unnamed) base body
            k.delete(b)
    if any(not b.name for b in k.bodies if b is not k.worldbody):
        raise RuntimeError("kitchen MJCF: every body must be named (parts are found by name)")
    for items in (k.actuators, k.equalities, k.keys, k.cameras, k.textures):
        for x in list(items):
            k.delete(x)
    for g in list(k.worldbody.geoms):  # the kitchen's own floor plane
        k.delete(g)
    used = {g.meshname for g in k.geoms if g.type == _G.mjGEOM_MESH}
    for mesh in list(k.meshes):
        if mesh.name not in used:
            k.delete(mesh)
        elif not os.path.isabs(mesh.file):
            mesh.file = os.path.join(d, k.compiler.meshdir, mesh.file)
    for mat in k.materials:
        if any(mat.textures):
            kind = "wood" if "wood" in mat.name else "metal"
            mat.textures = [""] * len(mat.textures)
            mat.rgba = list(_TEXTURED_RGBA[kind])
    k.njmax = k.nconmax = k.nuser_actuator = -1
    return k


def build_kitchen(spec: mujoco.MjSpec, p: KitchenParams) -> None:
    """Adds the kitchen with part ``p.part`` movable to ``spec`` (module docstring)."""
    part = PARTS[p.part]
    k = _load(kitchen_asset_dir())
    desk = k.body("desk")
    for name, (pos, yaw) in PLACEMENT.items():
        body = k.body(name)
        body.pos, body.quat = list(pos), _yaw_quat(yaw)
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT  # drop the MJCF's euler
    for b in list(desk.bodies):
        if b.name == "counters1":
            k.delete(b)
    k.body("kettle").pos = list(p.kettle_pos)
    moving = k.body(part.body)
    carcass = set(part.carcass)
    mine = {x.name for x in _subtree(moving)}
    for j in list(k.joints):
        if j.name != part.joint:
            k.delete(j)
    handle = None
    for body in k.bodies:
        ours = body.name in mine
        keep = ours or body.name in carcass
        for g in list(body.geoms):
            if not _is_collider(g):
                g.group, g.contype, g.conaffinity, g.density = B.SCENE_GROUP, 0, 0, 0.0
                near = np.allclose(g.pos, part.handle_pos, atol=1e-4)
                if (
                    ours
                    and handle is None
                    and near
                    and g.type in (_G.mjGEOM_CYLINDER, _G.mjGEOM_CAPSULE)
                ):
                    handle = g
                continue
            if not keep or (not ours and part.carcass_boxes_only and g.type != _G.mjGEOM_BOX):
                k.delete(g)
                continue
            _as_collider(g, p.part == "kettle")
    if handle is None:
        raise RuntimeError(f"kitchen part {p.part!r}: no handle geom at {part.handle_pos}")
    handle.name = "handle"
    joint = k.joint(part.joint)
    moving.name, joint.name = "object", "object_joint"
    if joint.type != mujoco.mjtJoint.mjJNT_FREE:
        joint.damping, joint.frictionloss = [p.damping, 0.0, 0.0], p.friction
    k.option.timestep = spec.option.timestep  # the parent's options hold
    k.compiler.fusestatic = spec.compiler.fusestatic = True
    spec.attach(k, frame=spec.worldbody.add_frame(pos=list(p.offset)), prefix=PREFIX)
    spec.body(PREFIX + "object").name = "object"
    spec.joint(PREFIX + "object_joint").name = "object_joint"
    spec.geom(PREFIX + "handle").name = "handle"


def _as_collider(g: mujoco.MjsGeom, contacts: bool) -> None:
    """A kept collision geom: hidden from cameras, a capsule if it was a cylinder, colliding
    with the proxy only (``contacts``: also with each other, for the kettle on the oven)."""
    B.cylinder_to_capsule(g)
    g.group = B.COLLIDER_GROUP
    g.contype, g.conaffinity = (1, 1) if contacts else (0, 0)


@functools.cache
def kitchen_materials() -> dict[str, tuple[float, float, float, float]]:
    """The kitchen's own materials as the task's scene names them (``PREFIX`` + name) -> RGBA
    (the textured ones: their plain colour)."""
    k = _load(kitchen_asset_dir())
    return {PREFIX + m.name: tuple(float(x) for x in m.rgba) for m in k.materials}


def kitchen_front(part: str) -> Vec3:
    """The direction the part faces (world): +x for the side-wall cabinet and microwave."""
    if part not in PARTS:
        raise ValueError(f"unknown kitchen part {part!r}; valid: {sorted(PARTS)}")
    return (1.0, 0.0, 0.0) if part in ("hinge_cabinet", "microwave") else (0.0, -1.0, 0.0)
