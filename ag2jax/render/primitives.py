"""A fused ray caster for primitive scenes: same result as `mjx.ray`, many rays at once.

`mjx.ray` casts one ray; vmapped over every pixel, XLA materialises per-geom intermediates
in memory. Here all rays of a camera and all geoms of one type are intersected as a single
elementwise expression over [rays, geoms] followed by a min-reduction, which XLA fuses.
`FusedCaster.cast_lit` goes one step further for few geoms: each geom is intersected and
lit (Lambert term of its normal at the hit) on its own and folded into the nearest hit, so a
whole frame is one elementwise expression per ray with no [rays, geoms] intermediate and no
second shading pass. The per-primitive math is in `ag2jax.render.shapes`.

Cylinders are cast like the other primitives (``solids.ray_cylinder``: side quadratic + caps).
Mesh geoms (`ag2jax.render.meshes.MeshCaster`) are cast in the world frame after the
primitives: static ones (welded to the world) exactly, triangle by triangle (Moller-Trumbore),
so in a :class:`~ag2jax.render.view.CameraView` they land in the static layer cast once;
moving ones as their convex hulls (slab method over the hull's planes). Per-type groups
(and the mesh data) exist only for the types present among the cast geoms, so a scene without
cylinders or meshes compiles to exactly the ops it did before they were supported.

Geoms are filtered like `mjx.ray` (group mask, transparent geoms skipped). Types other than
plane/sphere/capsule/box/cylinder/mesh raise here; `ag2jax.render.raycast.RayRenderer` casts a
scene with such visible geoms (ellipsoids, height fields, SDFs) with `mjx.ray` instead (which
skips cylinders).
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

from ag2jax.render import shapes
from ag2jax.render.meshes import MeshCaster
from ag2jax.render.shapes import dot
from ag2jax.render.solids import CYLINDER, MESH, cylinder_normal, ray_cylinder

SUPPORTED = (*shapes.SUPPORTED, CYLINDER, MESH)  # MESH last: cast after the primitives
INTERSECT = {**shapes.INTERSECT, CYLINDER: ray_cylinder}
NORMALS = {**shapes.NORMALS, CYLINDER: cylinder_normal}


def visible_geoms(m: mujoco.MjModel, groups: tuple[int, ...]) -> np.ndarray:
    """Ids of geoms a ray can hit: group enabled and not fully transparent."""
    enabled = np.asarray(groups, bool)[np.clip(m.geom_group, 0, mujoco.mjNGROUP - 1)]
    alpha = np.where(
        m.geom_matid >= 0, m.mat_rgba[np.maximum(m.geom_matid, 0), 3], m.geom_rgba[:, 3]
    )
    return np.nonzero(enabled & (alpha != 0))[0]


def static_geoms(m: mujoco.MjModel, ids: np.ndarray) -> np.ndarray:
    """The subset of geom ``ids`` that can never move: their body is welded to the world
    (``body_weldid == 0``) and no body on the way is a mocap body."""
    ids = np.asarray(ids, int)

    def fixed(b: int) -> bool:
        if m.body_weldid[b] != 0:
            return False
        while b != 0:
            if m.body_mocapid[b] >= 0:
                return False
            b = m.body_parentid[b]
        return True

    return np.array([g for g in ids if fixed(int(m.geom_bodyid[g]))], int)


def mesh_caster(m: mujoco.MjModel, ids: np.ndarray) -> MeshCaster | None:
    """The mesh geoms among ``ids`` as a :class:`MeshCaster` (static ones by their triangles,
    moving ones by their convex hulls), or None if there are none."""
    ids = np.asarray(ids, int)
    mesh = ids[m.geom_type[ids] == MESH]
    if not len(mesh):
        return None
    static = static_geoms(m, mesh)
    return MeshCaster(m, static, np.setdiff1d(mesh, static))


class FusedCaster:
    """Casts a bundle of rays from one origin against a model's visible primitive and mesh geoms."""

    def __init__(self, m: mujoco.MjModel, groups: tuple[int, ...], ids: np.ndarray | None = None):
        """``ids``: cast only against these of the visible geoms (default: all visible).

        Each geom type is intersected as one [rays, geoms] expression followed by an argmin
        (static meshes as one [rays, triangles] expression, moving ones as [rays, geoms, hull
        planes]; ``meshes``, None without mesh geoms); ties go to the lower position in the
        type-grouped order, meshes last (in ``cast_lit`` too)."""
        vis = visible_geoms(m, groups)
        ids = vis if ids is None else np.intersect1d(vis, np.asarray(ids, int))
        self.ids = ids
        bad = sorted(
            {mujoco.mjtGeom(int(t)).name for t in m.geom_type[ids] if int(t) not in SUPPORTED}
        )
        if bad:
            raise ValueError(
                f"the fused ray caster handles plane/sphere/capsule/box/cylinder/mesh geoms, the "
                f"scene has {bad}; RayRenderer casts such scenes with mjx.ray"
            )
        self._groups = [
            (t, ids[m.geom_type[ids] == t])
            for t in SUPPORTED
            if t != MESH and np.any(m.geom_type[ids] == t)
        ]
        self.meshes: MeshCaster | None = mesh_caster(m, ids)

    def _mesh_casts(self):
        """The mesh groups' cast functions, in order: static triangles, then moving hulls."""
        if self.meshes is None:
            return []
        mc = self.meshes
        return [
            fn
            for ids, fn in ((mc.tri_ids, mc.cast_triangles), (mc.hull_ids, mc.cast_hulls))
            if len(ids)
        ]

    def _local(self, groups, geom_xpos, geom_xmat, geom_size, origin, dirs):
        """Per group (type, ids): the rays in each geom's frame, p = R^T (o - c) and
        v = R^T d, as 3-tuples of [M|N, G] arrays, and the half-sizes as a 3-tuple of [G]
        (a group of one geom given as an int id: [M|N] arrays and scalars, no geom axis)."""
        origin = origin.reshape(-1, 3)
        dirs = dirs.reshape(-1, 3)
        for gtype, ids in groups:
            rot = geom_xmat[ids]  # [G, 3, 3] (or [3, 3])
            c = geom_xpos[ids]
            size = geom_size[ids]
            if np.ndim(ids) == 0:
                rot, c, size = rot[None], c[None], size[None]
            o, dv = origin[:, None], dirs[:, None]
            rc = [
                c[:, 0] * rot[:, 0, i] + c[:, 1] * rot[:, 1, i] + c[:, 2] * rot[:, 2, i]
                for i in range(3)
            ]
            p = [
                o[..., 0] * rot[None, :, 0, i]
                + o[..., 1] * rot[None, :, 1, i]
                + o[..., 2] * rot[None, :, 2, i]
                - rc[i][None]
                for i in range(3)
            ]
            v = [
                dv[..., 0] * rot[None, :, 0, i]
                + dv[..., 1] * rot[None, :, 1, i]
                + dv[..., 2] * rot[None, :, 2, i]
                for i in range(3)
            ]
            s = [size[:, i] for i in range(3)]
            if np.ndim(ids) == 0:
                p, v, s, rot = [x[:, 0] for x in p], [x[:, 0] for x in v], [x[0] for x in s], rot[0]
            yield gtype, ids, rot, tuple(p), tuple(v), tuple(s)

    @staticmethod
    def _rays(origin, dirs) -> int:
        return max(
            origin.shape[0] if origin.ndim == 2 else 1, dirs.shape[0] if dirs.ndim == 2 else 1
        )

    def _singles(self):
        """The geoms one at a time, as (type, int id), in the type-grouped order."""
        return [(t, int(i)) for t, ids in self._groups for i in ids]

    def __call__(
        self,
        geom_xpos: jnp.ndarray,
        geom_xmat: jnp.ndarray,
        geom_size: jnp.ndarray,
        origin: jnp.ndarray,
        dirs: jnp.ndarray,
    ) -> tuple[jnp.ndarray, jnp.ndarray]:
        """(t [N], geom id [N]) for rays from ``origin`` ([3] shared, or [N, 3]) along ``dirs``
        ([N, 3], or [3] shared); t = -1 and id = -1 on a miss."""
        n = self._rays(origin, dirs)
        best_t = jnp.full((n,), jnp.inf, dirs.dtype)
        best_id = jnp.full((n,), -1, jnp.int32)
        for gtype, ids, _, p, v, s in self._local(
            self._groups, geom_xpos, geom_xmat, geom_size, origin, dirs
        ):
            t = jnp.broadcast_to(INTERSECT[gtype](s, p, v), (n, len(ids)))  # [N, G]
            k = jnp.argmin(t, axis=1)
            tk = jnp.take_along_axis(t, k[:, None], 1)[:, 0]
            gk = jnp.asarray(ids, jnp.int32)[k]
            closer = tk < best_t
            best_t = jnp.where(closer, tk, best_t)
            best_id = jnp.where(closer, gk, best_id)
        for cast in self._mesh_casts():
            tk, gk, _ = cast(geom_xpos, geom_xmat, origin, dirs, n)
            closer = tk < best_t
            best_t = jnp.where(closer, tk, best_t)
            best_id = jnp.where(closer, gk, best_id)
        miss = jnp.isinf(best_t)
        return jnp.where(miss, -1.0, best_t), jnp.where(miss, -1, best_id)

    def cast_lit(
        self,
        geom_xpos: jnp.ndarray,
        geom_xmat: jnp.ndarray,
        geom_size: jnp.ndarray,
        origin: jnp.ndarray,
        dirs: jnp.ndarray,
        light: jnp.ndarray,
        base: tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray] | None = None,
    ) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
        """Cast and light in one elementwise pass: (t, geom id, lambert) per ray.

        For each geom on its own (in the same order as ``__call__``, so ties resolve alike):
        t, the local hit q = p + t v, the outward normal n(q) in the geom frame, turned to face
        the ray (-n if n.v > 0), and ``lambert = max(0, n . R^T l)`` for the direction ``l``
        [3] towards the light, which equals the world-frame n_w . l; the nearest hit's values
        are kept. ``base``: (t [N] with inf on a miss, id [N], lambert [N]) of hits to start
        from (the static layer of a :class:`~ag2jax.render.raycast.CameraView`). A miss gives
        t = -1, id = -1, lambert = 0."""
        n = self._rays(origin, dirs)
        if base is None:
            best_t = jnp.full((n,), jnp.inf, dirs.dtype)
            best_id = jnp.full((n,), -1, jnp.int32)
            best_lam = jnp.zeros((n,), dirs.dtype)
        else:
            best_t, best_id, best_lam = base
        for gtype, gid, rot, p, v, s in self._local(
            self._singles(), geom_xpos, geom_xmat, geom_size, origin, dirs
        ):
            t = jnp.broadcast_to(INTERSECT[gtype](s, p, v), (n,))
            t_safe = jnp.where(jnp.isinf(t), 0.0, t)
            q = tuple(p[i] + t_safe * v[i] for i in range(3))
            nrm = NORMALS[gtype](s, q)
            l_local = tuple(
                light[0] * rot[0, i] + light[1] * rot[1, i] + light[2] * rot[2, i] for i in range(3)
            )
            nl = dot(nrm, l_local)
            lam = jnp.maximum(jnp.where(dot(nrm, v) > 0, -nl, nl), 0.0)
            closer = t < best_t
            best_t = jnp.where(closer, t, best_t)
            best_id = jnp.where(closer, jnp.int32(gid), best_id)
            best_lam = jnp.where(closer, lam, best_lam)
        for cast in self._mesh_casts():  # in the world frame: n_w . l
            dw = tuple(dirs.reshape(-1, 3)[:, i] for i in range(3))
            t, gk, nrm = cast(geom_xpos, geom_xmat, origin, dirs, n, normals=True)
            nl = dot(nrm, tuple(light[i] for i in range(3)))
            lam = jnp.maximum(jnp.where(dot(nrm, dw) > 0, -nl, nl), 0.0)
            closer = t < best_t
            best_t = jnp.where(closer, t, best_t)
            best_id = jnp.where(closer, gk, best_id)
            best_lam = jnp.where(closer, lam, best_lam)
        miss = jnp.isinf(best_t)
        return (
            jnp.where(miss, -1.0, best_t),
            jnp.where(miss, -1, best_id),
            jnp.where(miss, 0.0, best_lam),
        )


__all__ = [
    "FusedCaster",
    "INTERSECT",
    "NORMALS",
    "SUPPORTED",
    "mesh_caster",
    "static_geoms",
    "visible_geoms",
]
