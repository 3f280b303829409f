"""Family ``mjcf``: a task scene from a user's own MJCF file, loaded with `mujoco.MjSpec`.

The task names the object by the scene's own names (``TaskConfig.object_body`` /
``object_joint``; attach points from named geoms, ``AttachSpec.geom``). The scene is added to
the task's spec (floor, palette, proxy: ``ag2jax.tasks.model.build_spec``) as follows:

- removed, because the env owns them: actuators (the env's ``ctrl`` is the proxy's 3-vector),
  keyframes (the proxy adds 3 qpos), sensors, cameras (the task's are used); textures (the
  renderer shades material and geom colours only: a textured material keeps its ``rgba``).
  Tendons are refused (MjSpec cannot re-point their wraps to the renamed joints and sites,
  below). The scene's ``<option>`` is ignored:
  the task's timing and the project's solver settings hold (gravity on, -9.81 m/s^2 along z);
- a ground plane of the scene (a plane geom of its world body) replaces ag2jax's floor;
- geom groups keep their meaning: group 3 (``builder.COLLIDER_GROUP``, MuJoCo Menagerie's
  collision group) is hidden from cameras and, if the scene has any, the proxy meets those
  geoms alone; group 5 is the agent's and refused. Contacts between scene geoms are the
  scene's own (contype/conaffinity); the proxy collides with every (collision) geom;
- MJX check: every geom pair that collides must have an MJX collision function (MJX has no
  box-cylinder or mesh-cylinder pairs, among others); otherwise a one-line error names the
  two geoms. ``cylinders_as_capsules`` turns each colliding cylinder into a capsule of the
  same radius and total length first (the kitchen's edit, ``ag2jax.scenes.kitchen``);
- names: the scene is attached with the prefix ``scene/`` (``MjSpec.attach``), then bodies,
  joints, geoms and sites get the scene's own names back, and so do the references to them
  (excludes, contact pairs, equalities, light targets); they must not be ag2jax's
  (``RESERVED``). Materials, meshes and default classes keep the prefix.

``sha256`` pins the file: a scene that changed since its task was defined (a resumed run
whose MJCF was edited) is refused. Files the MJCF includes or its meshes are not hashed.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco

from ag2jax.io import file_sha256
from ag2jax.scenes import builder as B

PREFIX = "scene/"
RESERVED = ("floor", "proxy", "proxy_x", "proxy_y", "proxy_z", "proxy_sphere")
_G = mujoco.mjtGeom


@dataclasses.dataclass(frozen=True)
class MjcfParams:
    """The scene file ``path`` (absolute: ``ag2jax.tasks.load_task`` resolves it against the
    task file's folder), its hex SHA-256 (``''``: not pinned) and whether colliding cylinders
    become capsules (module docstring)."""

    path: str = ""
    sha256: str = ""
    cylinders_as_capsules: bool = False

    def __post_init__(self):
        if not isinstance(self.path, str) or not self.path:
            raise ValueError(
                f"MjcfParams.path: the MJCF scene file must be given, got {self.path!r}"
            )
        if not isinstance(self.cylinders_as_capsules, bool):
            raise ValueError(
                f"MjcfParams.cylinders_as_capsules must be true or false, "
                f"got {self.cylinders_as_capsules!r}"
            )


def load_scene(p: MjcfParams) -> mujoco.MjSpec:
    """The user's scene as an MjSpec, edited and checked for MJX (module docstring)."""
    if not os.path.isfile(p.path):
        raise FileNotFoundError(f"MJCF scene {p.path} does not exist")
    if p.sha256 and file_sha256(p.path) != p.sha256:
        raise ValueError(
            f"MJCF scene {p.path} changed since its task was defined (sha256 "
            f"{p.sha256[:12]}..., now {file_sha256(p.path)[:12]}...): restore it, or load the "
            "task file again for a new run"
        )
    try:
        k = mujoco.MjSpec.from_file(p.path)
    except ValueError as e:
        raise ValueError(f"MJCF scene {p.path}: {_first_line(e)}") from None
    if len(k.tendons):
        raise ValueError(f"MJCF scene {p.path}: tendons are not supported in a user scene")
    for items in (k.actuators, k.keys, k.sensors, k.cameras, k.textures):
        for x in list(items):
            k.delete(x)
    for mat in k.materials:
        mat.textures = [""] * len(mat.textures)
    for g in k.geoms:
        if g.group == B.AGENT_GROUP:
            raise ValueError(
                f"MJCF scene {p.path}: geom {g.name or '(unnamed)'!r} is in group "
                f"{B.AGENT_GROUP}, the agent's (hidden from the reward's camera); use 0-4"
            )
        if p.cylinders_as_capsules and _collides(g):
            B.cylinder_to_capsule(g)
    try:
        m = k.compile()
    except ValueError as e:
        raise ValueError(f"MJCF scene {p.path}: {_first_line(e)}") from None
    check_mjx_pairs(m, p.path)  # the scene alone (also for tasks built in code)
    return k


def _first_line(e: Exception) -> str:
    lines = [s.strip() for s in str(e).splitlines() if s.strip()]
    return " ".join(lines[:2]) if lines else type(e).__name__


def _collides(g: mujoco.MjsGeom) -> bool:
    return bool(g.contype) or bool(g.conaffinity)


def check_mjx_pairs(m: mujoco.MjModel, where: str) -> None:
    """A ValueError naming the first geom pair MJX would collide but has no function for
    (the pairs of MJX's own broad phase, ``mjx._src.collision_driver.geom_pairs``);
    ``where`` names the scene in the message."""
    from mujoco.mjx._src import collision_driver as cd

    for g1, g2, _ in cd.geom_pairs(m):
        t1, t2 = (mujoco.mjtGeom(int(m.geom_type[g])) for g in (g1, g2))
        if t2 == _G.mjGEOM_SDF or cd.has_collision_fn(t1, t2):
            continue
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}" for g in (g1, g2)]
        raise ValueError(
            f"scene {where}: MJX has no collision for geoms {names[0]!r} "
            f"({t1.name[7:].lower()}) and {names[1]!r} ({t2.name[7:].lower()}); make one a "
            "box/capsule/sphere (or set cylinders_as_capsules), or keep them apart "
            "(contype/conaffinity 0, or an <exclude>)"
        )


def build_mjcf(spec: mujoco.MjSpec, p: MjcfParams) -> None:
    """Adds the user's scene ``p.path`` to ``spec`` (module docstring)."""
    k = load_scene(p)
    names = {x.name for items in (k.bodies, k.joints, k.geoms, k.sites) for x in items if x.name}
    taken = set(RESERVED) | {x.name for items in (spec.bodies, spec.geoms) for x in items}
    clash = sorted((names & taken) - {"world", "floor"})
    if clash:
        raise ValueError(
            f"MJCF scene {p.path}: name(s) {clash} are ag2jax's; rename them (reserved: "
            f"{sorted(taken - {'world'})})"
        )
    ground = any(g.type == _G.mjGEOM_PLANE for g in k.worldbody.geoms)
    floor = spec.geom("floor")
    if ground and floor is not None:
        spec.delete(floor)
    elif "floor" in names:
        raise ValueError(f"MJCF scene {p.path}: 'floor' is ag2jax's floor's name; rename it")
    spec.attach(k, frame=spec.worldbody.add_frame(), prefix=PREFIX)
    _own_names(spec)


def _strip(name: str) -> str:
    return name[len(PREFIX) :] if name.startswith(PREFIX) else name


def _own_names(spec: mujoco.MjSpec) -> None:
    """The attached scene's bodies, joints, geoms and sites named as in its file, and the
    references to them with them (every ``scene/`` element is the scene's)."""
    for items in (spec.bodies, spec.joints, spec.geoms, spec.sites):
        for x in items:
            x.name = _strip(x.name)
    for e in spec.excludes:
        e.bodyname1, e.bodyname2 = _strip(e.bodyname1), _strip(e.bodyname2)
    for e in spec.pairs:
        e.geomname1, e.geomname2 = _strip(e.geomname1), _strip(e.geomname2)
    for e in spec.equalities:
        e.name1, e.name2 = _strip(e.name1), _strip(e.name2)
    for light in spec.lights:
        light.targetbody = _strip(light.targetbody)
