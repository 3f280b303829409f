"""A fused ray caster for primitive scenes: same result as `mjx.ray`, many rays at once.

`mjx.ray` casts one ray; vmapped over every pixel, XLA materialises per-geom intermediates
in memory. Here all rays of a camera and all geoms of one type are intersected as a single
elementwise expression over [rays, geoms] followed by a min-reduction, which XLA fuses.

In each geom's frame (rotation R, centre c), a ray o + t d becomes p + t v with
p = R^T (o - c), v = R^T d (|v| = 1). Nearest t >= 0 per primitive:

    plane   (one-sided, +z face):  t = -p_z / v_z  if v_z < 0, |p_xy + t v_xy| <= size_xy (size 0: infinite)
    sphere  radius r:               t^2 + 2 (p.v) t + |p|^2 - r^2 = 0, smallest root >= 0
    capsule radius r, half-length h: the side of the infinite cylinder x^2 + y^2 = r^2 where
                                    |z| <= h, and the caps (spheres at z = +-h, only |z| >= h)
    box     half-sizes s:           slabs: t_near = max_i min(t1_i, t2_i), t_far = min_i max(t1_i, t2_i)
                                    with t1,2 = (-+s - p) / v; hit if t_far >= max(t_near, 0);
                                    t = t_near if t_near >= 0 else t_far (origin inside: exit)

Geoms are filtered like `mjx.ray` (group mask, transparent geoms skipped). Types other than
plane/sphere/capsule/box raise: use the `mjx` caster for meshes and ellipsoids.
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

_G = mujoco.mjtGeom
SUPPORTED = (int(_G.mjGEOM_PLANE), int(_G.mjGEOM_SPHERE), int(_G.mjGEOM_CAPSULE), int(_G.mjGEOM_BOX))
_TINY = 1e-12


def visible_geoms(m: mujoco.MjModel, groups: tuple[int, ...]) -> np.ndarray:
    """Ids of geoms a ray can hit: group enabled and not fully transparent."""
    enabled = np.asarray(groups, bool)[np.clip(m.geom_group, 0, mujoco.mjNGROUP - 1)]
    alpha = np.where(m.geom_matid >= 0, m.mat_rgba[np.maximum(m.geom_matid, 0), 3], m.geom_rgba[:, 3])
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


def _smallest_root(b, c):
    """Smallest t >= 0 of t^2 + 2 b t + c = 0 (inf if none)."""
    disc = b * b - c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = jnp.where(t0 >= 0, t0, t1)
    return jnp.where((disc >= 0) & (t >= 0), t, jnp.inf)


def _plane(size, p, v):
    vz = v[..., 2]
    t = -p[..., 2] / jnp.where(vz < 0, vz, -1.0)
    x = p[..., 0] + t * v[..., 0]
    y = p[..., 1] + t * v[..., 1]
    inside = ((size[:, 0] <= 0) | (jnp.abs(x) <= size[:, 0])) & ((size[:, 1] <= 0) | (jnp.abs(y) <= size[:, 1]))
    return jnp.where((vz < -_TINY) & (t >= 0) & inside, t, jnp.inf)


def _sphere(size, p, v):
    r = size[:, 0]
    return _smallest_root(jnp.sum(p * v, -1), jnp.sum(p * p, -1) - r * r)


def _capsule(size, p, v):
    r, h = size[:, 0], size[:, 1]
    a = v[..., 0] ** 2 + v[..., 1] ** 2
    b = p[..., 0] * v[..., 0] + p[..., 1] * v[..., 1]
    c = p[..., 0] ** 2 + p[..., 1] ** 2 - r * r
    a_safe = jnp.where(a > _TINY, a, 1.0)
    t_side = _smallest_root(b / a_safe, c / a_safe)
    t_side = jnp.where((a > _TINY) & (jnp.abs(p[..., 2] + t_side * v[..., 2]) <= h), t_side, jnp.inf)
    best = t_side
    for s in (1.0, -1.0):
        q = p - jnp.stack([jnp.zeros_like(h), jnp.zeros_like(h), s * h], -1)
        t = _smallest_root(jnp.sum(q * v, -1), jnp.sum(q * q, -1) - r * r)
        on_cap = s * (p[..., 2] + t * v[..., 2]) >= h
        best = jnp.where(on_cap & (t < best), t, best)
    return best


def _box(size, p, v):
    v_safe = jnp.where(jnp.abs(v) < _TINY, jnp.where(v < 0, -_TINY, _TINY), v)
    t1 = (-size - p) / v_safe
    t2 = (size - p) / v_safe
    t_near = jnp.max(jnp.minimum(t1, t2), -1)
    t_far = jnp.min(jnp.maximum(t1, t2), -1)
    hit = t_far >= jnp.maximum(t_near, 0.0)
    return jnp.where(hit, jnp.where(t_near >= 0, t_near, t_far), jnp.inf)


_INTERSECT = {int(_G.mjGEOM_PLANE): _plane, int(_G.mjGEOM_SPHERE): _sphere,
              int(_G.mjGEOM_CAPSULE): _capsule, int(_G.mjGEOM_BOX): _box}


class FusedCaster:
    """Casts a bundle of rays from one origin against a model's visible primitive geoms."""

    def __init__(self, m: mujoco.MjModel, groups: tuple[int, ...], ids: np.ndarray | None = None,
                 unroll: int = 0):
        """``ids``: cast only against these of the visible geoms (default: all visible).

        ``unroll``: with at most this many geoms, each geom is intersected on its own and
        folded into a running nearest hit (one elementwise expression per ray, no [rays, geoms]
        intermediate and no reduction, so XLA fuses the whole cast into one loop); with more,
        each geom type is one [rays, geoms] expression followed by an argmin. Both give the same
        hits; ties go to the lower position in the type-grouped order in both. Which is faster
        depends on the device (on CPU the vectorised form; ``RenderConfig.fused_unroll``)."""
        if not isinstance(unroll, int) or isinstance(unroll, bool) or unroll < 0:
            raise ValueError(f"FusedCaster unroll must be an int >= 0, got {unroll!r}")
        vis = visible_geoms(m, groups)
        ids = vis if ids is None else np.intersect1d(vis, np.asarray(ids, int))
        self.ids = ids
        bad = sorted({mujoco.mjtGeom(int(t)).name for t in m.geom_type[ids] if int(t) not in SUPPORTED})
        if bad:
            raise ValueError(f"the fused ray caster handles plane/sphere/capsule/box geoms, the scene has "
                             f"{bad}; use RenderConfig(caster='mjx')")
        self._groups = [(t, ids[m.geom_type[ids] == t]) for t in SUPPORTED
                        if np.any(m.geom_type[ids] == t)]
        self.unrolled = len(ids) <= unroll

    def __call__(self, geom_xpos, geom_xmat, geom_size, origin, dirs):
        """(t [N], geom id [N]) for rays from ``origin`` ([3] shared, or [N, 3]) along ``dirs``
        ([N, 3], or [3] shared); t = -1 and id = -1 on a miss."""
        n = max(origin.shape[0] if origin.ndim == 2 else 1, dirs.shape[0] if dirs.ndim == 2 else 1)
        origin = origin.reshape(-1, 3)
        dirs = dirs.reshape(-1, 3)
        best_t = jnp.full((n,), jnp.inf, dirs.dtype)
        best_id = jnp.full((n,), -1, jnp.int32)

        def to_local(x, rot):   # R^T x for x [M, 3] -> [M, G, 3], elementwise so XLA fuses it
            return (x[:, None, 0:1] * rot[None, :, 0, :] + x[:, None, 1:2] * rot[None, :, 1, :]
                    + x[:, None, 2:3] * rot[None, :, 2, :])

        groups = ([(t, ids[j:j + 1]) for t, ids in self._groups for j in range(len(ids))]
                  if self.unrolled else self._groups)
        for gtype, ids in groups:
            rot = geom_xmat[ids]                                        # [G, 3, 3]
            c = geom_xpos[ids]
            p = to_local(origin, rot) - jnp.einsum("gji,gj->gi", rot, c)[None]   # [1|N, G, 3]
            v = to_local(dirs, rot)                                     # [N|1, G, 3]
            shape = (n, len(ids), 3)
            t = _INTERSECT[gtype](geom_size[ids], jnp.broadcast_to(p, shape),
                                  jnp.broadcast_to(v, shape))          # [N, G]
            if len(ids) == 1:   # unrolled: no reduction, the cast stays one elementwise expression
                tk, gk = t[:, 0], jnp.int32(ids[0])
            else:
                k = jnp.argmin(t, axis=1)
                tk = jnp.take_along_axis(t, k[:, None], 1)[:, 0]
                gk = jnp.asarray(ids, jnp.int32)[k]
            closer = tk < best_t
            best_t = jnp.where(closer, tk, best_t)
            best_id = jnp.where(closer, gk, best_id)
        miss = jnp.isinf(best_t)
        return jnp.where(miss, -1.0, best_t), jnp.where(miss, -1, best_id)


__all__ = ["FusedCaster", "SUPPORTED", "static_geoms", "visible_geoms"]
