"""A renderer bound to one fixed camera; with the fused caster, the static scene is cast once.

Geoms welded to the world (``primitives.static_geoms``) are at the same pose in every state,
so for a fixed camera their nearest hit per pixel, (t_s, g_s), is a constant. Each frame then
only casts the remaining (moving) geoms, (t_m, g_m), and takes per pixel

    (t, g) = (t_m, g_m)  if g_m >= 0 and (g_s < 0 or t_m < t_s),  else (t_s, g_s)

before shading, which is what casting all geoms gives (up to float rounding of the static
poses: computed once by MuJoCo's forward kinematics instead of per state by MJX). When the
frame is cast and lit in one pass, the static layer keeps its Lambert term too and the moving
geoms are folded in on top of it (``FusedCaster.cast_lit(base=...)``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ag2jax.eager import now, traced
from ag2jax.render.camera import pose_rays
from ag2jax.render.primitives import FusedCaster, static_geoms
from ag2jax.tasks.config import Camera

if TYPE_CHECKING:
    from ag2jax.render.raycast import Frame, RayRenderer


class CameraView:
    """``renderer`` bound to the fixed camera ``camera``.

    ``num_static`` / ``num_moving``: the geoms cast once per view / every frame. Without a
    static layer (``renderer.static_layer`` off: the ``mjx`` caster, or a scene swapped in by
    ``with_arrays``) ``num_static`` is 0 and every frame casts all geoms. The static layer comes
    from the MuJoCo model, so a view can be built inside ``jit`` too, also of a pose given as
    traced arrays (``pose=(pos, lookat, fovy)`` instead of ``cam``: a camera that is an input
    of the compiled program; its static layer is then cast where the view is built, once per
    call of that program when built outside its loops).
    """

    def __init__(
        self,
        renderer: RayRenderer,
        cam: Camera | None,
        pose: tuple[jax.Array, jax.Array, jax.Array] | None = None,
    ):
        if (cam is None) == (pose is None):
            raise ValueError("CameraView needs exactly one of a Camera and a pose")
        self.renderer, self.camera = renderer, cam
        cfg = renderer.cfg
        self.num_static, self.num_moving = 0, len(renderer.geom_ids)
        self._moving: FusedCaster | None = None
        pos, lookat, fovy = pose if cam is None else (cam.pos, cam.lookat, cam.fovy)
        with jax.ensure_compile_time_eval():  # the casters' arrays: concrete in any trace
            static = self._static_casters(renderer) if renderer.static_layer else None

        def layer(pos, lookat, fovy):
            rays = pose_rays(pos, lookat, fovy, cfg.height, cfg.width)
            return rays, (None if static is None else self._cast_static(static, *rays[:2]))

        if traced(pos, lookat, fovy):  # a pose that is an input: staged where the view is built
            rays, cast = layer(pos, lookat, fovy)
        else:  # a fixed camera: one program, run now (its results are constants)
            rays, cast = now(layer, *(np.asarray(x, np.float32) for x in (pos, lookat, fovy)))
        self._origin, self._dirs, self._fwd = rays
        if cast is not None:
            self._static_dist, self._static_id, self._static_t, self._static_lam = cast

    def _static_casters(self, r: RayRenderer) -> tuple:
        """(the static layer's caster, the model's static geom poses and sizes); sets the moving
        geoms' caster and the view's geom counts."""
        m = r.m
        static = static_geoms(m, r.geom_ids)
        moving = np.setdiff1d(r.geom_ids, static)
        d0 = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d0)
        poses = tuple(
            np.asarray(x, np.float32)
            for x in (d0.geom_xpos, d0.geom_xmat.reshape(-1, 3, 3), m.geom_size)
        )  # the static layer: the model's own sizes
        self._moving = FusedCaster(m, r.groups, moving)
        self._one_pass = r.one_pass(len(moving))
        self.num_static, self.num_moving = len(static), len(moving)
        return FusedCaster(m, r.groups, static), poses

    def _cast_static(self, static: tuple, origin: jax.Array, dirs: jax.Array) -> tuple:
        """(t_s, g_s, t_s where hit else inf, the Lambert term in one-pass mode else None)."""
        caster, (xpos, xmat, gsize) = static
        lam = None
        if self._one_pass:  # the static layer's Lambert term too (no shadows)
            t, g, lam = caster.cast_lit(xpos, xmat, gsize, origin, dirs, self.renderer.light)
        else:
            t, g = caster(xpos, xmat, gsize, origin, dirs)
        return t, g, jnp.where(g >= 0, t, jnp.inf), lam  # the caster's (-1, -1) on a miss

    def render(self, d: mjx.Data) -> Frame:
        """One env's frame from this view's camera."""
        r = self.renderer
        if self._moving is None:
            return r.render_rays(d, self._origin, self._dirs, self._fwd)
        if self._one_pass:
            dist, gid, lam = self._moving.cast_lit(
                d.geom_xpos,
                d.geom_xmat,
                r.geom_size,
                self._origin,
                self._dirs,
                r.light,
                base=(self._static_t, self._static_id, self._static_lam),
            )
            return r.frame(self._dirs, self._fwd, dist, gid, lam)
        t, g = self._moving(d.geom_xpos, d.geom_xmat, r.geom_size, self._origin, self._dirs)
        mine = (g >= 0) & (t < self._static_t)
        dist = jnp.where(mine, t, self._static_dist)
        gid = jnp.where(mine, g, self._static_id)
        return r.shade(d, self._origin, self._dirs, self._fwd, dist, gid)
