"""Ray intersection with cylinders, convex hulls and triangles, and the hit's outward normal.

Vectors are 3-tuples of broadcastable arrays (x, y, z) as in `ag2jax.render.shapes`, so every
expression is elementwise and XLA fuses a cast into one loop. A ray is p + t v; each routine
returns the nearest t >= 0 (inf: no hit).

Cylinder (geom frame: axis z, radius r = size[0], half-height h = size[1])::

    side:  (p_x + t v_x)^2 + (p_y + t v_y)^2 = r^2, i.e. a t^2 + 2 b t + c = 0 with
           a = v_x^2 + v_y^2, b = p_x v_x + p_y v_y, c = p_x^2 + p_y^2 - r^2;
           the smallest root t >= 0 (the larger one when the origin is inside), kept if
           |p_z + t v_z| <= h (a ~ 0: the ray is parallel to the axis, no side hit)
    caps:  t = (+-h - p_z) / v_z, kept if t >= 0 and (p_x + t v_x)^2 + (p_y + t v_y)^2 <= r^2
    t = min(side, caps); outward normal at q: (0, 0, sign q_z) on a cap (|q_z| / h >= rho / r,
    rho = |q_xy|), else (q_x, q_y, 0) / rho.

Convex hull given as planes n_k . x <= e_k (unit outward n_k; the slab method over them)::

    per plane: den_k = n_k . v, t_k = (e_k - n_k . p) / den_k
    t_enter = max over planes facing the ray (den_k < 0) of t_k,
    t_exit  = min over back-facing planes (den_k > 0) of t_k;
    a plane parallel to the ray (den_k = 0) with p outside it (n_k . p > e_k) is a miss.
    hit if t_exit >= max(t_enter, 0): t = t_enter, or t_exit when the origin is inside
    (t_enter < 0); the normal is n_k of the plane that gives t (argmax / argmin).
    Padding planes n = 0, e = 1 constrain nothing.

Triangle (v0, v1, v2), Moller-Trumbore (two-sided)::

    e1 = v1 - v0, e2 = v2 - v0, P = v x e2, det = e1 . P   (|det| ~ 0: ray in the plane, miss)
    T = p - v0, u = (T . P) / det, Q = T x e1, w = (v . Q) / det, t = (e2 . Q) / det
    hit if u >= 0, w >= 0, u + w <= 1, t >= 0; normal (e1 x e2) / |e1 x e2|
    (outward for MuJoCo's counter-clockwise faces).
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

from ag2jax.render.shapes import dot

CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
MESH = int(mujoco.mjtGeom.mjGEOM_MESH)
_TINY = 1e-12
_DET_TINY = 1e-20


def cross(a: tuple, b: tuple) -> tuple:
    """a x b of two 3-tuples."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def ray_cylinder(s: tuple, p: tuple, v: tuple) -> jnp.ndarray:
    """Nearest t >= 0 of rays p + t v (geom frame) on a cylinder of radius s[0] and half-height
    s[1] (side quadratic and the two caps, see the module docstring); inf on a miss."""
    r, h = s[0], s[1]
    a = v[0] * v[0] + v[1] * v[1]
    a_safe = jnp.where(a > _TINY, a, 1.0)
    b = (p[0] * v[0] + p[1] * v[1]) / a_safe
    c = (p[0] * p[0] + p[1] * p[1] - r * r) / a_safe
    disc = b * b - c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t_side = jnp.where(t0 >= 0, t0, t1)
    side = (a > _TINY) & (disc >= 0) & (t_side >= 0) & (jnp.abs(p[2] + t_side * v[2]) <= h)
    best = jnp.where(side, t_side, jnp.inf)
    vz_ok = jnp.abs(v[2]) > _TINY
    vz = jnp.where(vz_ok, v[2], 1.0)
    for sgn in (1.0, -1.0):
        t = (sgn * h - p[2]) / vz
        x, y = p[0] + t * v[0], p[1] + t * v[1]
        cap = vz_ok & (t >= 0) & (x * x + y * y <= r * r)
        best = jnp.where(cap & (t < best), t, best)
    return best


def cylinder_normal(s: tuple, q: tuple) -> tuple:
    """Outward unit normal at local surface point ``q`` of a cylinder (radius s[0], half-height
    s[1]): a cap's (0, 0, sign q_z) where |q_z| / h >= rho / r, else the radial (q_xy, 0) / rho."""
    rho = jnp.sqrt(q[0] * q[0] + q[1] * q[1])
    cap = jnp.abs(q[2]) / (s[1] + 1e-9) >= rho / (s[0] + 1e-9)
    inv = 1.0 / (rho + 1e-9)
    zero = jnp.zeros_like(rho)
    return (
        jnp.where(cap, zero, q[0] * inv),
        jnp.where(cap, zero, q[1] * inv),
        jnp.where(cap, jnp.sign(q[2]), zero),
    )


def ray_hull(
    nrm: tuple, off: jnp.ndarray, p: tuple, v: tuple, normals: bool = False
) -> tuple[jnp.ndarray, tuple | None]:
    """Slab method over a convex hull's planes ``nrm . x <= off`` (``nrm``: 3-tuple of
    [..., P], ``off`` [..., P]; ``p``, ``v``: 3-tuples broadcasting against [..., 1]).

    (t [...] (inf on a miss), the unit normal of the plane hit as a 3-tuple of [...], or
    None unless ``normals``)."""
    num = off - dot(nrm, p)
    den = dot(nrm, v)
    front, back = den < -_TINY, den > _TINY
    tp = num / jnp.where(front | back, den, 1.0)
    t_front = jnp.where(front, tp, -jnp.inf)
    t_back = jnp.where(back, tp, jnp.inf)
    t_enter = jnp.max(t_front, axis=-1)
    t_exit = jnp.min(t_back, axis=-1)
    outside = jnp.any(~front & ~back & (num < 0), axis=-1)
    hit = ~outside & (t_exit >= jnp.maximum(t_enter, 0.0))
    entering = t_enter >= 0
    t = jnp.where(hit, jnp.where(entering, t_enter, t_exit), jnp.inf)
    if not normals:
        return t, None
    k = jnp.where(entering, jnp.argmax(t_front, axis=-1), jnp.argmin(t_back, axis=-1))[..., None]
    n = tuple(jnp.take_along_axis(jnp.broadcast_to(c, tp.shape), k, axis=-1)[..., 0] for c in nrm)
    return t, n


def ray_triangles(v0: tuple, e1: tuple, e2: tuple, p: tuple, v: tuple) -> jnp.ndarray:
    """Moller-Trumbore: t [..., F] of rays p + t v against triangles (v0, v0 + e1, v0 + e2)
    (3-tuples broadcasting to [..., F]); inf where a ray misses a triangle."""
    pv = cross(v, e2)
    det = dot(e1, pv)
    ok = jnp.abs(det) > _DET_TINY
    inv = 1.0 / jnp.where(ok, det, 1.0)
    tv = (p[0] - v0[0], p[1] - v0[1], p[2] - v0[2])
    u = dot(tv, pv) * inv
    qv = cross(tv, e1)
    w = dot(v, qv) * inv
    t = dot(e2, qv) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= 0)
    return jnp.where(hit, t, jnp.inf)


def hull_planes(vert: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planes (unit outward normals [P, 3], offsets [P]) of the convex hull of points ``vert``
    [V, 3] (``n . x <= e`` inside), coplanar facets merged; by ``scipy.spatial.ConvexHull``
    (joggled for a flat point set)."""
    from scipy.spatial import ConvexHull, QhullError

    vert = np.asarray(vert, np.float64)
    try:
        eq = ConvexHull(vert).equations  # n . x + b <= 0 inside
    except QhullError:  # flat (or degenerate) point set: a joggled, paper-thin hull
        eq = ConvexHull(vert, qhull_options="QJ").equations
    scale = max(float(np.abs(vert).max()), 1e-9)
    key = np.round(np.concatenate([eq[:, :3], eq[:, 3:] / scale], 1), 6)
    _, first = np.unique(key, axis=0, return_index=True)
    eq = eq[np.sort(first)]
    return eq[:, :3], -eq[:, 3]


__all__ = [
    "CYLINDER",
    "MESH",
    "cross",
    "cylinder_normal",
    "hull_planes",
    "ray_cylinder",
    "ray_hull",
    "ray_triangles",
]
