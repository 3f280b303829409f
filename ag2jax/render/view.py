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
        with jax.ensure_compile_time_eval():
            self._origin, self._dirs, self._fwd = pose_rays(
                pos, lookat, fovy, cfg.height, cfg.width
            )
            if renderer.static_layer:
                self._cast_static_layer(renderer)

    def _cast_static_layer(self, r: RayRenderer) -> None:
        m = r.m
        static = static_geoms(m, r.geom_ids)
        moving = np.setdiff1d(r.geom_ids, static)
        d0 = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d0)
        xpos = jnp.asarray(d0.geom_xpos, jnp.float32)
        xmat = jnp.asarray(d0.geom_xmat.reshape(-1, 3, 3), jnp.float32)
        gsize = jnp.asarray(m.geom_size, jnp.float32)  # static layer: the model's own sizes
        caster = FusedCaster(m, r.groups, static)
        self._moving = FusedCaster(m, r.groups, moving)
        self._one_pass = r.one_pass(len(moving))
        if self._one_pass:  # the static layer's Lambert term too (no shadows)
            t, g, self._static_lam = caster.cast_lit(
                xpos, xmat, gsize, self._origin, self._dirs, r.light
            )
        else:
            t, g = caster(xpos, xmat, gsize, self._origin, self._dirs)
        self._static_dist, self._static_id = t, g  # the caster's (-1, -1) on a miss
        self._static_t = jnp.where(g >= 0, t, jnp.inf)  # for the nearer-hit test
        self.num_static, self.num_moving = len(static), len(moving)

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
