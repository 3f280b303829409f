"""A fused ray caster for primitive scenes: same result as `mjx.ray`, many rays at once.

`mjx.ray` casts one ray; vmapped over every pixel, XLA materialises per-geom intermediates
in memory. Here all rays of a camera and all geoms of one type are intersected as a single
elementwise expression over [rays, geoms] followed by a min-reduction, which XLA fuses.
`FusedCaster.cast_lit` goes one step further for few geoms: each geom is intersected and
lit (Lambert term of its normal at the hit) on its own and folded into the nearest hit, so a
whole frame is one elementwise expression per ray with no [rays, geoms] intermediate and no
second shading pass.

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
SUPPORTED = (
    int(_G.mjGEOM_PLANE),
    int(_G.mjGEOM_SPHERE),
    int(_G.mjGEOM_CAPSULE),
    int(_G.mjGEOM_BOX),
)
_TINY = 1e-12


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


def _smallest_root(b, c):
    """Smallest t >= 0 of t^2 + 2 b t + c = 0 (inf if none)."""
    disc = b * b - c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = jnp.where(t0 >= 0, t0, t1)
    return jnp.where((disc >= 0) & (t >= 0), t, jnp.inf)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a):
    return jnp.sqrt(_dot(a, a))


# Vectors are 3-tuples of broadcastable arrays (x, y, z), not [..., 3] arrays: every expression
# below is then elementwise (no reduction over a size-3 axis), so XLA fuses a whole cast into
# one loop instead of materialising per-component intermediates.
def _plane(s, p, v):
    vz = v[2]
    t = -p[2] / jnp.where(vz < 0, vz, -1.0)
    x = p[0] + t * v[0]
    y = p[1] + t * v[1]
    inside = ((s[0] <= 0) | (jnp.abs(x) <= s[0])) & ((s[1] <= 0) | (jnp.abs(y) <= s[1]))
    return jnp.where((vz < -_TINY) & (t >= 0) & inside, t, jnp.inf)


def _sphere(s, p, v):
    return _smallest_root(_dot(p, v), _dot(p, p) - s[0] * s[0])


def _capsule(s, p, v):
    r, h = s[0], s[1]
    a = v[0] * v[0] + v[1] * v[1]
    b = p[0] * v[0] + p[1] * v[1]
    c = p[0] * p[0] + p[1] * p[1] - r * r
    a_safe = jnp.where(a > _TINY, a, 1.0)
    t_side = _smallest_root(b / a_safe, c / a_safe)
    best = jnp.where((a > _TINY) & (jnp.abs(p[2] + t_side * v[2]) <= h), t_side, jnp.inf)
    for sgn in (1.0, -1.0):
        q = (p[0], p[1], p[2] - sgn * h)
        t = _smallest_root(_dot(q, v), _dot(q, q) - r * r)
        on_cap = sgn * (p[2] + t * v[2]) >= h
        best = jnp.where(on_cap & (t < best), t, best)
    return best


def _box(s, p, v):
    t_near, t_far = -jnp.inf, jnp.inf
    for i in range(3):
        vi = jnp.where(jnp.abs(v[i]) < _TINY, jnp.where(v[i] < 0, -_TINY, _TINY), v[i])
        t1 = (-s[i] - p[i]) / vi
        t2 = (s[i] - p[i]) / vi
        t_near = jnp.maximum(t_near, jnp.minimum(t1, t2))
        t_far = jnp.minimum(t_far, jnp.maximum(t1, t2))
    hit = t_far >= jnp.maximum(t_near, 0.0)
    return jnp.where(hit, jnp.where(t_near >= 0, t_near, t_far), jnp.inf)


_INTERSECT = {
    int(_G.mjGEOM_PLANE): _plane,
    int(_G.mjGEOM_SPHERE): _sphere,
    int(_G.mjGEOM_CAPSULE): _capsule,
    int(_G.mjGEOM_BOX): _box,
}


def _unit(a):
    n = _norm(a) + 1e-9
    return (a[0] / n, a[1] / n, a[2] / n)


def _n_plane(s, q):
    zero = jnp.zeros_like(q[0])
    return (zero, zero, zero + 1.0)


def _n_sphere(s, q):
    return _unit(q)


def _n_capsule(s, q):
    return _unit((q[0], q[1], q[2] - jnp.clip(q[2], -s[1], s[1])))


def _n_ellipsoid(s, q):
    return _unit(tuple(q[i] / (s[i] * s[i] + 1e-9) for i in range(3)))


def _n_box(s, q):
    """The face normal of the axis where |q_i| / s_i is largest (the first of equal ones)."""
    r = [jnp.abs(q[i]) / (s[i] + 1e-9) for i in range(3)]
    ax = (r[0] >= r[1]) & (r[0] >= r[2])
    ay = ~ax & (r[1] >= r[2])
    az = ~ax & ~ay
    return tuple(jnp.where(a, jnp.sign(q[i]), 0.0) for i, a in enumerate((ax, ay, az)))


# Outward unit normal in the geom frame at a local surface point q, per geom type (the
# ellipsoid is not cast here, but the two-pass shading of ``raycast`` shades mjx.ray's hits).
NORMALS = {
    int(_G.mjGEOM_PLANE): _n_plane,
    int(_G.mjGEOM_SPHERE): _n_sphere,
    int(_G.mjGEOM_CAPSULE): _n_capsule,
    int(_G.mjGEOM_ELLIPSOID): _n_ellipsoid,
    int(_G.mjGEOM_BOX): _n_box,
}


class FusedCaster:
    """Casts a bundle of rays from one origin against a model's visible primitive geoms."""

    def __init__(
        self,
        m: mujoco.MjModel,
        groups: tuple[int, ...],
        ids: np.ndarray | None = None,
        unroll: int = 0,
    ):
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
        bad = sorted(
            {mujoco.mjtGeom(int(t)).name for t in m.geom_type[ids] if int(t) not in SUPPORTED}
        )
        if bad:
            raise ValueError(
                f"the fused ray caster handles plane/sphere/capsule/box geoms, the scene has "
                f"{bad}; use RenderConfig(caster='mjx')"
            )
        self._groups = [
            (t, ids[m.geom_type[ids] == t]) for t in SUPPORTED if np.any(m.geom_type[ids] == t)
        ]
        self.unrolled = len(ids) <= unroll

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

    def __call__(self, geom_xpos, geom_xmat, geom_size, origin, dirs):
        """(t [N], geom id [N]) for rays from ``origin`` ([3] shared, or [N, 3]) along ``dirs``
        ([N, 3], or [3] shared); t = -1 and id = -1 on a miss."""
        n = self._rays(origin, dirs)
        best_t = jnp.full((n,), jnp.inf, dirs.dtype)
        best_id = jnp.full((n,), -1, jnp.int32)
        groups = self._singles() if self.unrolled else self._groups
        for gtype, ids, _, p, v, s in self._local(
            groups, geom_xpos, geom_xmat, geom_size, origin, dirs
        ):
            t = jnp.broadcast_to(_INTERSECT[gtype](s, p, v), (n,) + np.shape(ids))  # [N] or [N, G]
            if (
                np.ndim(ids) == 0
            ):  # unrolled: no reduction, the cast stays one elementwise expression
                tk, gk = t, jnp.int32(ids)
            else:
                k = jnp.argmin(t, axis=1)
                tk = jnp.take_along_axis(t, k[:, None], 1)[:, 0]
                gk = jnp.asarray(ids, jnp.int32)[k]
            closer = tk < best_t
            best_t = jnp.where(closer, tk, best_t)
            best_id = jnp.where(closer, gk, best_id)
        miss = jnp.isinf(best_t)
        return jnp.where(miss, -1.0, best_t), jnp.where(miss, -1, best_id)

    def cast_lit(self, geom_xpos, geom_xmat, geom_size, origin, dirs, light, base=None):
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
            t = jnp.broadcast_to(_INTERSECT[gtype](s, p, v), (n,))
            t_safe = jnp.where(jnp.isinf(t), 0.0, t)
            q = tuple(p[i] + t_safe * v[i] for i in range(3))
            nrm = NORMALS[gtype](s, q)
            l_local = tuple(
                light[0] * rot[0, i] + light[1] * rot[1, i] + light[2] * rot[2, i] for i in range(3)
            )
            nl = _dot(nrm, l_local)
            lam = jnp.maximum(jnp.where(_dot(nrm, v) > 0, -nl, nl), 0.0)
            closer = t < best_t
            best_t = jnp.where(closer, t, best_t)
            best_id = jnp.where(closer, jnp.int32(gid), best_id)
            best_lam = jnp.where(closer, lam, best_lam)
        miss = jnp.isinf(best_t)
        return (
            jnp.where(miss, -1.0, best_t),
            jnp.where(miss, -1, best_id),
            jnp.where(miss, 0.0, best_lam),
        )


__all__ = ["FusedCaster", "NORMALS", "SUPPORTED", "static_geoms", "visible_geoms"]
