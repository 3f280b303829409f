"""A ray-cast renderer (`mjx.ray` semantics): shaded RGB, z-depth and geom id, inside jit.

Per pixel (one ray from the camera centre through the pixel):

    t, g   = ray(model, data, origin, dir)            # range and geom id (-1: miss)
    p      = origin + t dir,  n = outward normal of geom g at p (analytic per primitive)
    rgb    = albedo(g) (ambient + (1 - ambient) max(0, n . l) s)
    s      = 0 if a shadow ray from p towards the light hits a geom, else 1 (optional)
    depth  = t (dir . forward)   (z-depth in metres; +inf on a miss)

Lighting is one directional light ``l``; albedo is the geom's material colour.

Rays are cast by the fused primitive caster (`ag2jax.render.primitives.FusedCaster`: all rays
against all geoms of one type in a single fused expression; the same hits as `mjx.ray`)
whenever every visible geom is a plane, sphere, capsule, box, cylinder or mesh (static meshes
exactly, moving ones as their convex hulls; `ag2jax.render.meshes`). A scene with another
visible geom type (ellipsoid, height field, SDF) falls back to vmapping `mjx.ray` over the
pixels (which skips cylinders), and so does ``RayRenderer(..., reference=True)``, the reference
the fused caster is tested against; ``RayRenderer.caster`` says which one a renderer uses
('fused' or 'mjx'). With the fused caster a fixed camera casts the geoms welded to the world
once (:class:`~ag2jax.render.view.CameraView`), and without shadows a frame that casts at most
``ONE_PASS_MAX_GEOMS`` geoms is cast and lit in one pass (``FusedCaster.cast_lit``: n . l
computed per geom in its own frame); the frames are the same as casting first and shading
second.

Agent-agnostic by construction: geoms in ``AGENT_GROUP`` are filtered out of every ray
(primary and shadow) unless ``show_agent`` is set, so frames do not depend on the agent's
state at all (bit-identical when only the agent moves).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax.typing import ArrayLike
from mujoco import mjx

from ag2jax.render.camera import camera_basis, ray_directions
from ag2jax.render.primitives import (
    NORMALS,
    SUPPORTED,
    FusedCaster,
    mesh_caster,
    visible_geoms,
)
from ag2jax.render.view import CameraView
from ag2jax.scenes.builder import AGENT_GROUP, COLLIDER_GROUP
from ag2jax.tasks.config import Camera

# cast_lit folds the geoms in one at a time; past a few geoms, one vectorised cast per geom
# type followed by a shading pass over the nearest hits does less work per ray.
ONE_PASS_MAX_GEOMS = 8


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    """What a frame looks like: size, shadows, agent visibility, light and colours. The caster
    is not a setting: it follows from the scene (``RayRenderer.caster``)."""

    height: int = 128
    width: int = 128
    shadows: bool = False
    show_agent: bool = False
    light_dir: tuple[float, float, float] = (-0.35, -0.6, 1.0)  # towards the light
    ambient: float = 0.35
    background: tuple[float, float, float] = (0.80, 0.86, 0.92)

    def __post_init__(self):
        for k in ("height", "width"):
            v = getattr(self, k)
            if not isinstance(v, int) or not 8 <= v <= 4096:
                raise ValueError(f"RenderConfig.{k} must be an int in [8, 4096], got {v!r}")
        if not 0.0 <= self.ambient <= 1.0:
            raise ValueError(f"RenderConfig.ambient must be in [0, 1], got {self.ambient}")


class Frame(NamedTuple):
    rgb: jnp.ndarray  # uint8 [..., H, W, 3]
    depth: jnp.ndarray  # float32 [..., H, W], z-depth (m), +inf where nothing is hit
    geom_id: jnp.ndarray  # int32 [..., H, W], -1 where nothing is hit


def geom_albedo(m: mujoco.MjModel) -> np.ndarray:
    """[ngeom, 3] RGB per geom: its material colour if it has one, else its own rgba."""
    rgb = m.geom_rgba[:, :3].copy()
    has_mat = m.geom_matid >= 0
    rgb[has_mat] = m.mat_rgba[m.geom_matid[has_mat], :3]
    return rgb.astype(np.float32)


def _local_normal(gtype, size, p, types=None):
    """Outward normal [3] in the geom frame at local surface point ``p`` [3] of a geom of
    (traced) type ``gtype`` (``primitives.NORMALS``).

    ``types``: the geom types that can occur (static; default all of ``NORMALS``). Normals of
    other types are not computed (the result is the same: ``gtype`` selects one of them).
    Meshes get +z here; ``MeshCaster.normals`` replaces theirs."""
    s, q = (size[0], size[1], size[2]), (p[0], p[1], p[2])
    cases = [(t, jnp.stack(fn(s, q))) for t, fn in NORMALS.items() if types is None or t in types]
    n_plane = jnp.array([0.0, 0.0, 1.0])
    if not cases:
        return n_plane
    return jnp.select([gtype == t for t, _ in cases], [n for _, n in cases], n_plane)


class RayRenderer:
    """Renders a single `mjx.Data` (vmap or `render_batch` for many) from any camera.

    ``caster``: ``'fused'`` (`FusedCaster`) when every visible geom is a primitive it casts,
    else ``'mjx'`` (vmapped `mjx.ray`); ``reference=True`` always takes ``'mjx'``.
    ``groups``: the geom-group mask of every ray; ``geom_ids``: the geoms a ray can hit.
    """

    def __init__(
        self,
        m: mujoco.MjModel,
        mx: mjx.Model,
        cfg: RenderConfig = RenderConfig(),
        reference: bool = False,
    ):
        if m.nmat == 0:
            raise ValueError("the model needs at least one material (mjx.ray indexes mat_rgba)")
        self.m, self.mx, self.cfg = m, mx, cfg
        groups = [1] * mujoco.mjNGROUP
        groups[COLLIDER_GROUP] = 0  # collision-only geoms of loaded MJCF scenes
        if not cfg.show_agent:
            groups[AGENT_GROUP] = 0
        self.groups: tuple[int, ...] = tuple(groups)
        self.geom_ids: np.ndarray = visible_geoms(m, self.groups)
        types = {int(t) for t in m.geom_type[self.geom_ids]}
        fused = not reference and types <= set(SUPPORTED)
        self.caster: Literal["fused", "mjx"] = "fused" if fused else "mjx"
        self._fused = FusedCaster(m, self.groups) if fused else None
        self._meshes = self._fused.meshes if fused else mesh_caster(m, self.geom_ids)
        self._types = tuple(sorted(types))
        self._static_layer = fused
        self._albedo = jnp.asarray(geom_albedo(m))
        self._gtype = jnp.asarray(m.geom_type)
        self._gsize = jnp.asarray(m.geom_size, jnp.float32)
        light = np.asarray(cfg.light_dir, np.float32)
        self._light = jnp.asarray(light / np.linalg.norm(light))
        self._bg = jnp.asarray(cfg.background, jnp.float32)
        self._views: dict = {}

    @property
    def albedo(self) -> jnp.ndarray:
        """Per-geom RGB [ngeom, 3]."""
        return self._albedo

    @property
    def geom_size(self) -> jnp.ndarray:
        """Per-geom sizes [ngeom, 3] the rays are cast against."""
        return self._gsize

    @property
    def light(self) -> jnp.ndarray:
        """Direction towards the light [3] (unit length unless swapped by `with_arrays`)."""
        return self._light

    @property
    def static_layer(self) -> bool:
        """Whether a fixed camera's :class:`CameraView` casts the world-welded geoms once: the
        fused caster with the MuJoCo model's geoms (not swapped by `with_arrays`)."""
        return self._static_layer

    def with_arrays(
        self,
        mx: mjx.Model | None = None,
        albedo: ArrayLike | None = None,
        geom_size: ArrayLike | None = None,
        light: ArrayLike | None = None,
    ) -> RayRenderer:
        """A copy rendering with (possibly traced) arrays swapped in, for procedural scenes.

        ``mx``: another MJX model of the same structure; ``albedo``: per-geom RGB [ngeom, 3];
        ``geom_size``: [ngeom, 3]; ``light``: direction towards the light scaled by its
        intensity (the default light is unit length), used as given. Swapping ``mx`` or
        ``geom_size`` turns the static layer off (the scene may differ from the MuJoCo model's).
        """
        r = copy.copy(self)
        r._views = {}
        if mx is not None or geom_size is not None:
            r._static_layer = False
        if mx is not None:
            r.mx = mx
        if albedo is not None:
            r._albedo = jnp.asarray(albedo, jnp.float32)
        if geom_size is not None:
            r._gsize = jnp.asarray(geom_size, jnp.float32)
        if light is not None:
            r._light = jnp.asarray(light, jnp.float32)
        return r

    def one_pass(self, num_geoms: int) -> bool:
        """Whether a frame casting ``num_geoms`` geoms is cast and lit in one pass
        (``FusedCaster.cast_lit``): the fused caster, no shadows, at most
        ``ONE_PASS_MAX_GEOMS`` geoms. The frame is the same either way."""
        return self.caster == "fused" and not self.cfg.shadows and num_geoms <= ONE_PASS_MAX_GEOMS

    def _cast(self, d: mjx.Data, origin, dirs):
        """(range, geom id) per ray; ``origin`` [3] or [N, 3], ``dirs`` [N, 3] or [3]."""
        if self._fused is not None:
            return self._fused(d.geom_xpos, d.geom_xmat, self._gsize, origin, dirs)
        origins = jnp.broadcast_to(origin, (max(origin.size, dirs.size) // 3, 3))
        dirs = jnp.broadcast_to(dirs, origins.shape)
        return jax.vmap(lambda o, v: mjx.ray(self.mx, d, o, v, self.groups))(origins, dirs)

    def render_rays(
        self, d: mjx.Data, origin: jax.Array, dirs: jax.Array, forward: jax.Array
    ) -> Frame:
        """Renders rays ``dirs`` [H*W, 3] from ``origin`` [3] for one env's data, casting
        every visible geom."""
        if self.one_pass(len(self.geom_ids)):
            dist, gid, lam = self._fused.cast_lit(
                d.geom_xpos, d.geom_xmat, self._gsize, origin, dirs, self._light
            )
            return self.frame(dirs, forward, dist, gid, lam)
        dist, gid = self._cast(d, origin, dirs)
        return self.shade(d, origin, dirs, forward, dist, gid)

    def shade(
        self,
        d: mjx.Data,
        origin: jax.Array,
        dirs: jax.Array,
        forward: jax.Array,
        dist: jax.Array,
        gid: jax.Array,
    ) -> Frame:
        """The frame of primary hits (``dist``, ``gid`` [H*W]; gid -1: miss) of rays ``dirs``
        [H*W, 3] from ``origin`` [3]: lambert = max(0, n . l) with n the geom's outward normal
        at the hit turned to face the camera; 0 where a shadow ray hits a geom (shadows)."""
        g = jnp.maximum(gid, 0)
        p = origin[None] + dist[:, None] * dirs
        rot = d.geom_xmat[g]  # [N, 3, 3]
        p_local = jnp.einsum("nji,nj->ni", rot, p - d.geom_xpos[g])
        n_local = jax.vmap(lambda t, sz, q: _local_normal(t, sz, q, self._types))(
            self._gtype[g], self._gsize[g], p_local
        )
        n = jnp.einsum("nij,nj->ni", rot, n_local)
        if self._meshes is not None:  # mesh hits: the hit face's normal
            n = self._meshes.normals(d.geom_xpos, d.geom_xmat, origin, dirs, p, gid, n)
        n = jnp.where((jnp.sum(n * dirs, -1) > 0)[:, None], -n, n)  # face the camera
        lambert = jnp.maximum(jnp.sum(n * self._light[None], -1), 0.0)
        if self.cfg.shadows:
            sdist, _ = self._cast(d, p + 5e-3 * n, self._light)
            lambert = jnp.where(sdist > 1e-3, 0.0, lambert)
        return self.frame(dirs, forward, dist, gid, lambert)

    def frame(
        self,
        dirs: jax.Array,
        forward: jax.Array,
        dist: jax.Array,
        gid: jax.Array,
        lambert: jax.Array,
    ) -> Frame:
        """rgb = albedo (ambient + (1 - ambient) lambert), depth = dist (dirs . forward) and
        id of the hits (gid -1: miss: background, +inf, -1), as [H, W] images."""
        cfg = self.cfg
        hit = gid >= 0
        g = jnp.maximum(gid, 0)
        shade = cfg.ambient + (1.0 - cfg.ambient) * lambert
        rgb = jnp.where(hit[:, None], self._albedo[g] * shade[:, None], self._bg[None])
        depth = jnp.where(hit, dist * (dirs @ forward), jnp.inf)
        H, W = cfg.height, cfg.width
        rgb8 = jnp.round(jnp.clip(rgb, 0.0, 1.0) * 255.0).astype(jnp.uint8)
        return Frame(
            rgb8.reshape(H, W, 3),
            depth.reshape(H, W).astype(jnp.float32),
            gid.reshape(H, W).astype(jnp.int32),
        )

    def render(self, d: mjx.Data, cam: Camera) -> Frame:
        """One env, one fixed camera (through the camera's cached :class:`CameraView`)."""
        return self.view(cam).render(d)

    def view(self, cam: Camera) -> CameraView:
        """This renderer bound to the fixed camera ``cam`` (see :class:`CameraView`); cached."""
        key = (cam.pos, cam.lookat, cam.fovy)
        if key not in self._views:
            self._views[key] = CameraView(self, cam)
        return self._views[key]

    def render_pose(self, d: mjx.Data, pos: ArrayLike, lookat: ArrayLike, fovy: ArrayLike) -> Frame:
        """One env, a camera pose given as (traced) arrays: for camera jitter."""
        dirs = ray_directions(pos, lookat, fovy, self.cfg.height, self.cfg.width)
        fwd, _, _ = camera_basis(pos, lookat)
        return self.render_rays(d, jnp.asarray(pos, jnp.float32), dirs, fwd)

    def render_batch(self, d: mjx.Data, cam: Camera) -> Frame:
        """A batch of envs (leading axis of ``d``) from one fixed camera."""
        return jax.vmap(self.view(cam).render)(d)
