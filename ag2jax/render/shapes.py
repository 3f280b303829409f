"""Ray-primitive intersection and surface normals, in the geom's frame.

In each geom's frame (rotation R, centre c), a ray o + t d becomes p + t v with
p = R^T (o - c), v = R^T d (|v| = 1). Nearest t >= 0 per primitive (inf: no hit):

    plane    (one-sided, +z face; size_xy 0: infinite):
             t = -p_z / v_z  if v_z < 0 and |p_xy + t v_xy| <= size_xy
    sphere   radius r:  t^2 + 2 (p.v) t + |p|^2 - r^2 = 0, smallest root >= 0
    capsule  radius r, half-length h: the side of the infinite cylinder x^2 + y^2 = r^2
             where |z| <= h, and the caps (spheres at z = +-h, only |z| >= h)
    box      half-sizes s: slabs with t1,2 = (-+s - p) / v,
             t_near = max_i min(t1_i, t2_i), t_far = min_i max(t1_i, t2_i);
             hit if t_far >= max(t_near, 0); t = t_near if t_near >= 0 else t_far
             (origin inside: exit)

Outward unit normals at a local surface point q: plane +z; sphere q/|q|; capsule q minus its
closest point on the axis segment; ellipsoid (q_i / s_i^2)_i normalised; box the face normal
of the axis where |q_i| / s_i is largest.
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco

_G = mujoco.mjtGeom
SUPPORTED = (
    int(_G.mjGEOM_PLANE),
    int(_G.mjGEOM_SPHERE),
    int(_G.mjGEOM_CAPSULE),
    int(_G.mjGEOM_BOX),
)
_TINY = 1e-12


def _smallest_root(b, c):
    """Smallest t >= 0 of t^2 + 2 b t + c = 0 (inf if none)."""
    disc = b * b - c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = jnp.where(t0 >= 0, t0, t1)
    return jnp.where((disc >= 0) & (t >= 0), t, jnp.inf)


def dot(a: tuple, b: tuple) -> jnp.ndarray:
    """a . b of two 3-tuples."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a):
    return jnp.sqrt(dot(a, a))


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
    return _smallest_root(dot(p, v), dot(p, p) - s[0] * s[0])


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
        t = _smallest_root(dot(q, v), dot(q, q) - r * r)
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


INTERSECT = {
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

__all__ = ["INTERSECT", "NORMALS", "SUPPORTED", "dot"]
