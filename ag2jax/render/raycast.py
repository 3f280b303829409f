"""A ray-cast renderer (`mjx.ray` semantics): shaded RGB, z-depth and geom id, inside jit.

Per pixel (one ray from the camera centre through the pixel):

    t, g   = ray(model, data, origin, dir)            # range and geom id (-1: miss)
    p      = origin + t dir,  n = outward normal of geom g at p (analytic per primitive)
    rgb    = albedo(g) (ambient + (1 - ambient) max(0, n . l) s)
    s      = 0 if a shadow ray from p towards the light hits a geom, else 1 (optional)
    depth  = t (dir . forward)   (z-depth in metres; +inf on a miss)

Lighting is one directional light ``l``; albedo is the geom's material colour.
``RenderConfig.caster`` picks how rays are cast: ``'mjx'`` (the class default) vmaps
`mjx.ray` over pixels; ``'fused'`` (the training default) intersects all rays with all
primitives in one fused expression (`ag2jax.render.primitives`; same results, tested against
`mjx.ray`; 3x faster on an H100 at 128 px). With the fused caster and a fixed camera, the
geoms welded to the world are cast once per camera (:class:`CameraView`), and without
shadows a frame that casts at most ``RenderConfig.one_pass_geoms`` geoms is cast and lit in
one pass (``FusedCaster.cast_lit``: n . l computed per geom in its own frame; the same frames).
Agent-agnostic by construction: geoms in ``AGENT_GROUP`` are filtered out of every ray
(primary and shadow) unless ``show_agent`` is set, so frames do not depend on the agent's
state at all (bit-identical when only the agent moves).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ag2jax.render.camera import camera_basis, camera_rays, ray_directions
from ag2jax.render.primitives import NORMALS, FusedCaster, static_geoms, visible_geoms
from ag2jax.scenes.builder import AGENT_GROUP
from ag2jax.tasks.config import Camera


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    height: int = 128
    width: int = 128
    shadows: bool = False
    show_agent: bool = False
    light_dir: tuple[float, float, float] = (-0.35, -0.6, 1.0)  # towards the light
    ambient: float = 0.35
    background: tuple[float, float, float] = (0.80, 0.86, 0.92)
    backend: str = "ray"
    caster: str = "mjx"  # 'mjx' (vmapped mjx.ray) or 'fused' (primitives.FusedCaster)
    static_cache: bool = (
        True  # fused caster, fixed camera: cast world-welded geoms once (CameraView)
    )
    chunk: int | None = None  # envs rendered at once by render_batch (None: all)
    fused_unroll: int = 0  # fused caster: cast each geom on its own when <= this many (FusedCaster)
    one_pass_geoms: int = (
        8  # fused caster, no shadows: cast and light in one pass when a frame casts
    )
    # at most this many geoms (FusedCaster.cast_lit; 0: never)

    def __post_init__(self):
        for k in ("height", "width"):
            v = getattr(self, k)
            if not isinstance(v, int) or not 8 <= v <= 4096:
                raise ValueError(f"RenderConfig.{k} must be an int in [8, 4096], got {v!r}")
        if not 0.0 <= self.ambient <= 1.0:
            raise ValueError(f"RenderConfig.ambient must be in [0, 1], got {self.ambient}")
        if self.caster not in ("fused", "mjx"):
            raise ValueError(f"RenderConfig.caster must be 'fused' or 'mjx', got {self.caster!r}")
        if not isinstance(self.static_cache, bool):
            raise ValueError(f"RenderConfig.static_cache must be a bool, got {self.static_cache!r}")
        for k in ("fused_unroll", "one_pass_geoms"):
            v = getattr(self, k)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(f"RenderConfig.{k} must be an int >= 0, got {v!r}")
        if self.chunk is not None and self.chunk < 1:
            raise ValueError(f"RenderConfig.chunk must be >= 1 or None, got {self.chunk}")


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

    ``types``: the geom types that can occur (static; default all five). Normals of other
    types are not computed (the result is the same: ``gtype`` selects one of them)."""
    s, q = (size[0], size[1], size[2]), (p[0], p[1], p[2])
    cases = [(t, jnp.stack(fn(s, q))) for t, fn in NORMALS.items() if types is None or t in types]
    n_plane = jnp.array([0.0, 0.0, 1.0])
    return jnp.select([gtype == t for t, _ in cases], [n for _, n in cases], n_plane)


class RayRenderer:
    """Renders a single `mjx.Data` (vmap or `render_batch` for many) from any camera."""

    def __init__(self, m: mujoco.MjModel, mx: mjx.Model, cfg: RenderConfig = RenderConfig()):
        if m.nmat == 0:
            raise ValueError("the model needs at least one material (mjx.ray indexes mat_rgba)")
        self.m, self.mx, self.cfg = m, mx, cfg
        groups = [1] * mujoco.mjNGROUP
        if not cfg.show_agent:
            groups[AGENT_GROUP] = 0
        self._groups = tuple(groups)
        self._albedo = jnp.asarray(geom_albedo(m))
        self._gtype = jnp.asarray(m.geom_type)
        self._gsize = jnp.asarray(m.geom_size, jnp.float32)
        light = np.asarray(cfg.light_dir, np.float32)
        self._light = jnp.asarray(light / np.linalg.norm(light))
        self._bg = jnp.asarray(cfg.background, jnp.float32)
        self._fused = (
            FusedCaster(m, self._groups, unroll=cfg.fused_unroll) if cfg.caster == "fused" else None
        )
        self._types = tuple(sorted({int(t) for t in m.geom_type[visible_geoms(m, self._groups)]}))
        self._views: dict = {}

    def with_config(self, **changes) -> RayRenderer:
        return RayRenderer(self.m, self.mx, dataclasses.replace(self.cfg, **changes))

    def with_arrays(
        self, mx: mjx.Model | None = None, albedo=None, geom_size=None, light=None
    ) -> RayRenderer:
        """A copy rendering with (possibly traced) arrays swapped in, for procedural scenes.

        ``mx``: another MJX model of the same structure; ``albedo``: per-geom RGB [ngeom, 3];
        ``geom_size``: [ngeom, 3]; ``light``: direction towards the light scaled by its
        intensity (the default light is unit length), used as given.
        """
        r = copy.copy(self)
        r._views = {}
        if mx is not None or geom_size is not None:  # the scene may move: no static cache
            r.cfg = dataclasses.replace(self.cfg, static_cache=False)
        if mx is not None:
            r.mx = mx
        if albedo is not None:
            r._albedo = jnp.asarray(albedo, jnp.float32)
        if geom_size is not None:
            r._gsize = jnp.asarray(geom_size, jnp.float32)
        if light is not None:
            r._light = jnp.asarray(light, jnp.float32)
        return r

    def _cast(self, d, origin, dirs):
        """(range, geom id) per ray; ``origin`` [3] or [N, 3], ``dirs`` [N, 3] or [3]."""
        if self._fused is not None:
            return self._fused(d.geom_xpos, d.geom_xmat, self._gsize, origin, dirs)
        origins = jnp.broadcast_to(origin, (max(origin.size, dirs.size) // 3, 3))
        dirs = jnp.broadcast_to(dirs, origins.shape)
        return jax.vmap(lambda o, v: mjx.ray(self.mx, d, o, v, self._groups))(origins, dirs)

    def one_pass(self, caster: FusedCaster | None) -> bool:
        """Whether a frame casting ``caster``'s geoms is cast and lit in one pass
        (``FusedCaster.cast_lit``): the fused caster, no shadows, and at most
        ``RenderConfig.one_pass_geoms`` geoms. The result is the same either way; which is
        faster depends on the device and the geom count (``benchmarks/throughput.py``)."""
        return (
            caster is not None
            and not self.cfg.shadows
            and len(caster.ids) <= self.cfg.one_pass_geoms
        )

    def render_rays(self, d: mjx.Data, origin, dirs, forward) -> Frame:
        """Renders rays ``dirs`` [H*W, 3] from ``origin`` [3] for one env's data."""
        if self.one_pass(self._fused):
            dist, gid, lam = self._fused.cast_lit(
                d.geom_xpos, d.geom_xmat, self._gsize, origin, dirs, self._light
            )
            return self._frame(dirs, forward, dist, gid, lam)
        dist, gid = self._cast(d, origin, dirs)
        return self._shade(d, origin, dirs, forward, dist, gid)

    def _shade(self, d: mjx.Data, origin, dirs, forward, dist, gid) -> Frame:
        """The frame of primary hits (``dist``, ``gid``; gid -1: miss) of rays ``dirs``."""
        cfg = self.cfg
        g = jnp.maximum(gid, 0)
        p = origin[None] + dist[:, None] * dirs
        rot = d.geom_xmat[g]  # [N, 3, 3]
        p_local = jnp.einsum("nji,nj->ni", rot, p - d.geom_xpos[g])
        n_local = jax.vmap(lambda t, sz, q: _local_normal(t, sz, q, self._types))(
            self._gtype[g], self._gsize[g], p_local
        )
        n = jnp.einsum("nij,nj->ni", rot, n_local)
        n = jnp.where((jnp.sum(n * dirs, -1) > 0)[:, None], -n, n)  # face the camera
        lambert = jnp.maximum(jnp.sum(n * self._light[None], -1), 0.0)
        if cfg.shadows:
            sdist, _ = self._cast(d, p + 5e-3 * n, self._light)
            lambert = jnp.where(sdist > 1e-3, 0.0, lambert)
        return self._frame(dirs, forward, dist, gid, lambert)

    def _frame(self, dirs, forward, dist, gid, lambert) -> Frame:
        """rgb = albedo (ambient + (1 - ambient) lambert), depth and id of the hits (gid -1: miss)."""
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

    def render_pose(self, d: mjx.Data, pos, lookat, fovy) -> Frame:
        """One env, a camera pose given as (traced) arrays: for camera jitter."""
        dirs = ray_directions(pos, lookat, fovy, self.cfg.height, self.cfg.width)
        fwd, _, _ = camera_basis(pos, lookat)
        return self.render_rays(d, jnp.asarray(pos, jnp.float32), dirs, fwd)

    def render_batch(self, d: mjx.Data, cam: Camera) -> Frame:
        """A batch of envs (leading axis of ``d``) from one camera; chunked if cfg.chunk."""
        one = self.view(cam).render
        if self.cfg.chunk is None:
            return jax.vmap(one)(d)
        return jax.lax.map(one, d, batch_size=self.cfg.chunk)


class CameraView:
    """A renderer bound to one fixed camera; with the fused caster, the static scene is cast once.

    Geoms welded to the world (``primitives.static_geoms``) are at the same pose in every
    state, so for a fixed camera their nearest hit per pixel, (t_s, g_s), is a constant. Each
    frame then only casts the remaining (moving) geoms, (t_m, g_m), and takes per pixel

        (t, g) = (t_m, g_m)  if g_m >= 0 and (g_s < 0 or t_m < t_s),  else (t_s, g_s)

    before shading, which is what casting all geoms gives (up to float rounding of the static
    poses: computed once by MuJoCo's forward kinematics instead of per state by MJX). In the
    PartManip drawer scene 11 of the 16 visible geoms are static. With the ``mjx`` caster or
    ``RenderConfig.static_cache=False`` every frame casts all geoms (``render_rays``).

    The static layer comes from the MuJoCo model (``with_arrays`` turns ``static_cache`` off
    when it swaps the model or the geom sizes), so a view can be built inside ``jit`` too.
    """

    def __init__(self, renderer: RayRenderer, cam: Camera):
        self.renderer, self.camera = renderer, cam
        cfg = renderer.cfg
        with jax.ensure_compile_time_eval():
            self._origin, self._dirs, self._fwd = camera_rays(cam, cfg.height, cfg.width)
            self._moving, self.num_static = None, 0
            if renderer._fused is not None and cfg.static_cache:
                m = renderer.m
                static = static_geoms(m, renderer._fused.ids)
                moving = np.setdiff1d(renderer._fused.ids, static)
                d0 = mujoco.MjData(m)
                mujoco.mj_kinematics(m, d0)
                xpos = jnp.asarray(d0.geom_xpos, jnp.float32)
                xmat = jnp.asarray(d0.geom_xmat.reshape(-1, 3, 3), jnp.float32)
                gsize = jnp.asarray(m.geom_size, jnp.float32)  # static_cache: sizes not swapped
                caster = FusedCaster(m, renderer._groups, static)
                self._moving = FusedCaster(m, renderer._groups, moving, unroll=cfg.fused_unroll)
                if renderer.one_pass(
                    self._moving
                ):  # the static layer's lambert term too (no shadows)
                    t, g, self._static_lam = caster.cast_lit(
                        xpos, xmat, gsize, self._origin, self._dirs, renderer._light
                    )
                else:
                    t, g = caster(xpos, xmat, gsize, self._origin, self._dirs)
                self._static_dist, self._static_id = t, g  # the caster's (-1, -1) on a miss
                self._static_t = jnp.where(g >= 0, t, jnp.inf)  # for the nearer-hit test
                self.num_static = len(static)

    def render(self, d: mjx.Data) -> Frame:
        """One env's frame from this view's camera."""
        r = self.renderer
        if self._moving is None:
            return r.render_rays(d, self._origin, self._dirs, self._fwd)
        if r.one_pass(self._moving):
            dist, gid, lam = self._moving.cast_lit(
                d.geom_xpos,
                d.geom_xmat,
                r._gsize,
                self._origin,
                self._dirs,
                r._light,
                base=(self._static_t, self._static_id, self._static_lam),
            )
            return r._frame(self._dirs, self._fwd, dist, gid, lam)
        t, g = self._moving(d.geom_xpos, d.geom_xmat, r._gsize, self._origin, self._dirs)
        mine = (g >= 0) & (t < self._static_t)
        dist = jnp.where(mine, t, self._static_dist)
        gid = jnp.where(mine, g, self._static_id)
        return r._shade(d, self._origin, self._dirs, self._fwd, dist, gid)


_BACKENDS = {"ray": RayRenderer}


def make_renderer(m: mujoco.MjModel, mx: mjx.Model, cfg: RenderConfig = RenderConfig()):
    """The renderer of ``cfg.backend``. Backends share RayRenderer's methods."""
    if cfg.backend not in _BACKENDS:
        raise ValueError(f"unknown render backend {cfg.backend!r}; valid: {sorted(_BACKENDS)}")
    return _BACKENDS[cfg.backend](m, mx, cfg)
