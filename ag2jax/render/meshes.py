"""Mesh geoms for the fused ray caster: static meshes exactly, moving meshes as convex hulls.

A mesh geom's vertices (``m.mesh_vert`` rows ``mesh_vertadr[k] ...``, ``k = geom_dataid``) are
in the geom's frame (MuJoCo moves the geom's pose by the mesh's own offset at compile time), so
a geom at (c, R) has world vertices c + R x. Both kinds are cast in the world frame:

- static geoms (welded to the world; cast once per camera by the static layer of
  :class:`~ag2jax.render.view.CameraView`): every triangle of the mesh (``m.mesh_face``), all
  static meshes concatenated, by Moller-Trumbore (``solids.ray_triangles``): the exact surface,
  non-convex ones included. Rays are cast against ``TRIANGLE_CHUNK_ELEMS / rays`` triangles at
  a time, so a cast done eagerly (the static layer) keeps its intermediates small.
- moving geoms: the convex hull of the mesh's vertices (``solids.hull_planes``, what MJX
  collides with), as planes n . x <= e, padded with n = 0, e = 1 to the largest count of the
  scene so every geom has the same number P; world planes are n_w = R n, e_w = e + n_w . c.
  Slab method over them (``solids.ray_hull``), as one [rays, geoms, P] expression.

Mesh geoms ignore ``geom_size`` (their shape is the model's mesh data).
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

from ag2jax.eager import now, traced
from ag2jax.render.solids import cross, hull_planes, ray_hull, ray_triangles

TRIANGLE_CHUNK_ELEMS = 1 << 22


def _world(xmat, x, xpos=None):
    """R x (+ c) for per-row rotations ``xmat`` [K, 3, 3] and points ``x`` [K, ..., 3]."""
    extra = (slice(None),) + (None,) * (x.ndim - 2)
    return tuple(
        sum(xmat[extra + (i, j)] * x[..., j] for j in range(3))
        + (0.0 if xpos is None else xpos[extra + (i,)])
        for i in range(3)
    )


class MeshCaster:
    """Rays against the mesh geoms ``tri_ids`` (static: their triangles) and ``hull_ids``
    (moving: their convex hulls) of model ``m``."""

    def __init__(self, m: mujoco.MjModel, tri_ids: np.ndarray, hull_ids: np.ndarray):
        self.tri_ids = np.asarray(tri_ids, int)
        self.hull_ids = np.asarray(hull_ids, int)
        v0, e1, e2, owner = [], [], [], []
        for g in self.tri_ids:
            k = m.geom_dataid[g]
            vert = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
            tri = vert[m.mesh_face[m.mesh_faceadr[k] : m.mesh_faceadr[k] + m.mesh_facenum[k]]]
            v0.append(tri[:, 0])
            e1.append(tri[:, 1] - tri[:, 0])
            e2.append(tri[:, 2] - tri[:, 0])
            owner.append(np.full(len(tri), g))
        self._tri = None
        if len(self.tri_ids):
            self._tri = tuple(np.concatenate(x).astype(np.float32) for x in (v0, e1, e2))
            self._tri_geom = np.concatenate(owner).astype(np.int32)
            d0 = mujoco.MjData(m)
            mujoco.mj_kinematics(m, d0)  # the static geoms' poses (for ``normals``)
            self._static_pose = (d0.geom_xpos.astype(np.float32), d0.geom_xmat.reshape(-1, 3, 3))
        planes = []
        for g in self.hull_ids:
            k = m.geom_dataid[g]
            planes.append(
                hull_planes(m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]])
            )
        self.num_planes = max((len(e) for _, e in planes), default=0)
        nrm = np.zeros((len(planes), self.num_planes, 3), np.float32)
        off = np.ones((len(planes), self.num_planes), np.float32)
        for i, (n, e) in enumerate(planes):
            nrm[i, : len(e)], off[i, : len(e)] = n, e
        self._hull = (nrm, off)

    @staticmethod
    def _rays(origin, dirs):
        o, v = origin.reshape(-1, 3), dirs.reshape(-1, 3)
        return tuple(o[:, None, i] for i in range(3)), tuple(v[:, None, i] for i in range(3))

    def cast_triangles(
        self,
        geom_xpos: jnp.ndarray,
        geom_xmat: jnp.ndarray,
        origin: jnp.ndarray,
        dirs: jnp.ndarray,
        n: int,
        normals: bool = False,
    ) -> tuple[jnp.ndarray, jnp.ndarray, tuple | None]:
        """Nearest static-mesh triangle per ray: (t [n] (inf: miss), geom id [n], the
        triangle's unit world normal as a 3-tuple of [n] (None unless ``normals``)); ties go to
        the first triangle in the order of ``tri_ids``."""
        owner = self._tri_geom
        rot, c = geom_xmat[owner], geom_xpos[owner]
        v0 = _world(rot, jnp.asarray(self._tri[0]), c)
        e1 = _world(rot, jnp.asarray(self._tri[1]))
        e2 = _world(rot, jnp.asarray(self._tri[2]))
        p, v = self._rays(origin, dirs)
        best_t = jnp.full((n,), jnp.inf, dirs.dtype)
        best_k = jnp.zeros((n,), jnp.int32)
        size = max(1, TRIANGLE_CHUNK_ELEMS // n)
        for lo in range(0, len(owner), size):
            sl = slice(lo, lo + size)
            t = ray_triangles(*(tuple(x[sl][None] for x in a) for a in (v0, e1, e2)), p, v)
            t = jnp.broadcast_to(t, (n, t.shape[1]))
            k = jnp.argmin(t, axis=1)
            tk = jnp.min(t, axis=1)
            closer = tk < best_t
            best_t = jnp.where(closer, tk, best_t)
            best_k = jnp.where(closer, (k + lo).astype(jnp.int32), best_k)
        gid = jnp.asarray(owner)[best_k]
        if not normals:
            return best_t, gid, None
        nrm = _unit(tuple(x[best_k] for x in cross(e1, e2)))
        return best_t, gid, nrm

    def _world_planes(self, geom_xpos, geom_xmat):
        rot, c = geom_xmat[self.hull_ids], geom_xpos[self.hull_ids]
        nrm = _world(rot, jnp.asarray(self._hull[0]))  # 3-tuple of [G, P]
        off = jnp.asarray(self._hull[1]) + sum(nrm[i] * c[:, None, i] for i in range(3))
        return nrm, off

    def cast_hulls(
        self,
        geom_xpos: jnp.ndarray,
        geom_xmat: jnp.ndarray,
        origin: jnp.ndarray,
        dirs: jnp.ndarray,
        n: int,
        normals: bool = False,
    ) -> tuple[jnp.ndarray, jnp.ndarray, tuple | None]:
        """Nearest moving-mesh hull per ray: (t [n] (inf: miss), geom id [n], the hit plane's
        unit world normal as a 3-tuple of [n] (None unless ``normals``)); ties go to the first
        geom of ``hull_ids``."""
        nrm, off = self._world_planes(geom_xpos, geom_xmat)
        p, v = self._rays(origin, dirs)
        p, v = tuple(x[..., None] for x in p), tuple(x[..., None] for x in v)
        t, nh = ray_hull(tuple(x[None] for x in nrm), off[None], p, v, normals)
        t = jnp.broadcast_to(t, (n, len(self.hull_ids)))
        k = jnp.argmin(t, axis=1)
        tk = jnp.min(t, axis=1)
        gid = jnp.asarray(self.hull_ids, jnp.int32)[k]
        if not normals:
            return tk, gid, None
        pick = tuple(
            jnp.take_along_axis(jnp.broadcast_to(x, t.shape), k[:, None], 1)[:, 0] for x in nh
        )
        return tk, gid, pick

    def normals(
        self,
        geom_xpos: jnp.ndarray,
        geom_xmat: jnp.ndarray,
        origin: jnp.ndarray,
        dirs: jnp.ndarray,
        p: jnp.ndarray,
        gid: jnp.ndarray,
        n: jnp.ndarray,
    ) -> jnp.ndarray:
        """``n`` [N, 3] (world normals of primary hits) with those of mesh hits (``gid`` a mesh
        geom, ``p`` [N, 3] the hit point) replaced: a hull's, the normal of the plane nearest
        ``p`` (max of n_k . p - e_k); a static mesh's, the normal of the triangle the ray
        (``origin``, ``dirs``) hits first among static meshes at the model's static poses,
        computed once at trace time when the rays are constants (a fixed camera)."""
        if len(self.hull_ids):
            lookup = np.full(len(geom_xpos), 0, np.int32)
            lookup[self.hull_ids] = np.arange(len(self.hull_ids))
            nrm, off = self._world_planes(geom_xpos, geom_xmat)
            j = jnp.asarray(lookup)[jnp.maximum(gid, 0)]
            nj = jnp.stack(nrm, -1)[j]  # [N, P, 3]
            k = jnp.argmax(jnp.einsum("npi,ni->np", nj, p) - off[j], axis=1)
            hull_n = jnp.take_along_axis(nj, k[:, None, None], 1)[:, 0]
            n = jnp.where(jnp.isin(gid, self.hull_ids)[:, None], hull_n, n)
        if self._tri is not None:
            pose = tuple(np.asarray(x, np.float32) for x in self._static_pose)

            def tri_normals(origin, dirs, xpos, xmat):
                _, _, tn = self.cast_triangles(xpos, xmat, origin, dirs, len(gid), True)
                return jnp.stack(tn, -1)

            args = (origin, dirs, *pose)  # a fixed camera's rays: one program, run now
            tri_n = tri_normals(*args) if traced(origin, dirs) else now(tri_normals, *args)
            n = jnp.where(jnp.isin(gid, self.tri_ids)[:, None], tri_n, n)
        return n


def _unit(a):
    s = 1.0 / (jnp.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) + 1e-20)
    return (a[0] * s, a[1] * s, a[2] * s)


__all__ = ["MeshCaster", "TRIANGLE_CHUNK_ELEMS"]
