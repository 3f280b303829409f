"""Cylinders and meshes in the fused caster: against MuJoCo's own C ray caster (`mj_ray`, which
hits cylinders; `mjx.ray` skips them), the static layer, and one-pass vs two-pass shading."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from proxy_cpu import mj_ray_frame

from ag2jax.render import raycast
from ag2jax.render.camera import camera_basis, ray_directions
from ag2jax.render.meshes import MeshCaster
from ag2jax.render.raycast import RayRenderer, RenderConfig
from ag2jax.render.solids import cylinder_normal, hull_planes, ray_cylinder, ray_hull
from ag2jax.tasks.config import Camera

# An L-shaped (non-convex) prism: the L of the unit squares (0,0), (1,0), (0,1), extruded in z.
_L = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
_L_VERT = [(x * 0.15, y * 0.15, z) for z in (0.0, 0.2) for x, y in _L]
_L_CAP = [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)]  # the L fanned from its corner (0, 0)
_L_FACE = (
    [(a, c, b) for a, b, c in _L_CAP]  # bottom, facing -z
    + [(a + 6, b + 6, c + 6) for a, b, c in _L_CAP]  # top, facing +z
    + [
        f
        for i in range(6)
        for f in ((i, (i + 1) % 6, (i + 1) % 6 + 6), (i, (i + 1) % 6 + 6, i + 6))
    ]
)
_FRUSTUM = [
    (sx * a, sy * a, z) for z, a in ((-0.1, 0.14), (0.1, 0.07)) for sx in (-1, 1) for sy in (-1, 1)
]


def _flat(xs) -> str:
    return " ".join(str(v) for x in xs for v in x)


XML = f"""<mujoco><default><geom contype="0" conaffinity="0"/></default>
  <asset><material name="m" rgba=".6 .6 .6 1"/>
  <mesh name="ell" vertex="{_flat(_L_VERT)}" face="{_flat(_L_FACE)}"/>
  <mesh name="frustum" vertex="{_flat(_FRUSTUM)}"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 .1" material="m"/>
    <geom name="cyl_static" type="cylinder" size=".1 .14" pos=".3 .15 .14" euler="20 0 30"/>
    <geom name="mesh_static" type="mesh" mesh="ell" pos="-.4 -.05 0" euler="0 0 25"/>
    <body name="swing" pos="0 -.25 .3"><joint type="hinge" axis="1 0 0"/>
      <geom name="cyl_moving" type="cylinder" size=".08 .14" euler="0 90 0"/></body>
    <body name="free" pos="-.05 .3 .25"><freejoint/>
      <geom name="mesh_moving" type="mesh" mesh="frustum"/></body>
  </worldbody></mujoco>"""

CAMS = [  # all five geoms in view; the second looks down on the L's notch
    Camera("side", (-0.1, -0.8, 0.7), (-0.1, 0.0, 0.1), fovy=45.0),
    Camera("top", (-0.45, -0.1, 0.85), (-0.3, 0.0, 0.0), fovy=45.0),
]
RES = 24


@pytest.fixture(scope="module")
def scene():
    """(model, MJX model, MjData, MJX data, {camera name: mj_ray's (geom id, z-depth)})."""
    m = mujoco.MjModel.from_xml_string(XML)
    mx = mjx.put_model(m, impl="jax")
    q = np.array(m.qpos0)
    q[0] = 0.7  # the hinge
    q[4:8] = np.array([0.9, 0.2, 0.3, 0.2]) / np.linalg.norm([0.9, 0.2, 0.3, 0.2])
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    dx = mjx.put_data(m, d, impl="jax")  # the same poses, without tracing mjx.kinematics
    return m, mx, d, dx, {cam.name: _mj_ray(m, d, cam) for cam in CAMS}


def _gid(m, name):
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)


def _mj_ray(m, d, cam):
    """(geom id [H, W], z-depth [H, W]) by `mujoco.mj_ray` through each pixel."""
    return mj_ray_frame(m, d, cam, RES)


def test_the_scene_is_cast_fused_with_meshes_split_static_and_moving(scene):
    m, mx, d, _, refs = scene
    r = RayRenderer(m, mx, RenderConfig(RES, RES))
    assert r.caster == "fused"
    ell = _gid(m, "mesh_static")
    assert r._fused.meshes.tri_ids.tolist() == [ell]
    assert r._fused.meshes.hull_ids.tolist() == [_gid(m, "mesh_moving")]
    assert r._fused.meshes.num_planes == 6  # the frustum's hull: 6 faces (coplanar merged)
    view = r.view(CAMS[0])
    assert view.num_static == 3 and view.num_moving == 2  # floor, cylinder, L mesh cast once
    assert RayRenderer(m, mx, RenderConfig(RES, RES), reference=True).caster == "mjx"
    for name in ("cyl_static", "cyl_moving", "mesh_static", "mesh_moving", "floor"):
        assert (refs["side"][0] == _gid(m, name)).sum() >= 10, name
    # where the L's convex hull would be hit before what mj_ray hits: the notch, cast exactly
    cam = CAMS[1]
    xpos, xmat = (jnp.asarray(x, jnp.float32) for x in (d.geom_xpos, d.geom_xmat))
    dirs = ray_directions(cam.pos, cam.lookat, cam.fovy, RES, RES)
    t, _, _ = MeshCaster(m, [], [ell]).cast_hulls(
        xpos, xmat.reshape(-1, 3, 3), jnp.asarray(cam.pos), dirs, RES * RES
    )
    fwd = np.asarray(camera_basis(cam.pos, cam.lookat)[0])
    hull_depth = (np.asarray(t) * (np.asarray(dirs) @ fwd)).reshape(RES, RES)
    ref_id, ref_depth = refs["top"]
    assert ((hull_depth < ref_depth - 1e-3) & (ref_id != ell)).sum() >= 10


@pytest.mark.parametrize("cam", CAMS, ids=lambda c: c.name)
def test_fused_cylinders_and_meshes_match_mj_ray(scene, cam):
    """Static layer (fixed camera) and all geoms per frame (camera pose as arrays) alike."""
    m, mx, _, dx, refs = scene
    ref_id, ref_depth = refs[cam.name]
    r = RayRenderer(m, mx, RenderConfig(RES, RES))
    for f in (r.render(dx, cam), r.render_pose(dx, cam.pos, cam.lookat, cam.fovy)):
        gid, depth = np.asarray(f.geom_id), np.asarray(f.depth)
        same = gid == ref_id
        assert same.mean() >= 0.99, same.mean()
        hit = same & (gid >= 0)
        np.testing.assert_allclose(depth[hit], ref_depth[hit], rtol=1e-3)


def test_one_pass_and_two_pass_shade_meshes_alike(scene, monkeypatch):
    """cast_lit's per-face normals (static layer included) == shade's normals of the hits;
    shadow rays (from the hits towards the light) are cast against the meshes too."""
    m, mx, _, dx, _ = scene
    cam = CAMS[0]
    frames = {}
    for limit in (64, 0):
        monkeypatch.setattr(raycast, "ONE_PASS_MAX_GEOMS", limit)
        r = RayRenderer(m, mx, RenderConfig(RES, RES))
        assert r.one_pass(2) == (limit > 0)
        frames[limit] = jax.jit(lambda dd, r=r: r.render(dd, cam))(dx)
    a, b = frames[64], frames[0]
    np.testing.assert_array_equal(np.asarray(a.geom_id), np.asarray(b.geom_id))
    np.testing.assert_allclose(np.asarray(a.depth), np.asarray(b.depth), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(a.rgb, int), np.asarray(b.rgb, int), atol=1)
    monkeypatch.undo()
    shadowed = RayRenderer(m, mx, RenderConfig(RES, RES, shadows=True))  # shadow rays hit meshes
    sh = jax.jit(lambda dd: shadowed.render(dd, cam))(dx)
    np.testing.assert_array_equal(np.asarray(sh.geom_id), np.asarray(b.geom_id))
    assert np.all(np.asarray(sh.rgb) <= np.asarray(b.rgb)) and np.any(sh.rgb != b.rgb)
    rgb = np.asarray(frames[0].rgb).reshape(-1, 3)
    ids = np.asarray(frames[0].geom_id).reshape(-1)
    for name in ("mesh_static", "mesh_moving", "cyl_static"):  # several lit faces each
        assert len(np.unique(rgb[ids == _gid(m, name)], axis=0)) >= 2, name


def test_cylinder_and_hull_primitives():
    s = (jnp.float32(0.5), jnp.float32(1.0))
    rays = [  # (origin, direction, t)
        ((3.0, 0.0, 0.2), (-1.0, 0.0, 0.0), 2.5),  # side
        ((0.1, 0.0, 4.0), (0.0, 0.0, -1.0), 3.0),  # top cap, along the axis
        ((0.0, 0.0, 0.0), (0.0, 0.6, 0.8), 0.5 / 0.6),  # inside: exits through the side
        ((3.0, 0.0, 1.5), (-1.0, 0.0, 0.0), np.inf),  # above the cylinder
    ]
    for o, v, t in rays:
        p, vv = tuple(jnp.float32(x) for x in o), tuple(jnp.float32(x) for x in v)
        np.testing.assert_allclose(float(ray_cylinder(s, p, vv)), t, rtol=1e-6)
    n = cylinder_normal(s, (jnp.float32(0.0), jnp.float32(0.5), jnp.float32(0.3)))
    np.testing.assert_allclose([float(x) for x in n], [0.0, 1.0, 0.0], atol=1e-6)
    n = cylinder_normal(s, (jnp.float32(0.2), jnp.float32(0.1), jnp.float32(-1.0)))
    np.testing.assert_allclose([float(x) for x in n], [0.0, 0.0, -1.0], atol=1e-6)
    cube = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    nrm, off = hull_planes(cube)
    assert len(off) == 6 and np.allclose(off, 1.0)
    hn = tuple(jnp.asarray(nrm[:, i], jnp.float32) for i in range(3))
    for o, v, t, nz in (
        ((0.2, 0.1, 5.0), (0, 0, -1.0), 4.0, 1.0),
        ((0, 0, 0), (0, 0, -1.0), 1.0, -1),
    ):
        p, vv = tuple(jnp.float32(x) for x in o), tuple(jnp.float32(x) for x in v)
        th, nh = ray_hull(hn, jnp.asarray(off, jnp.float32), p, vv, normals=True)
        np.testing.assert_allclose(float(th), t, rtol=1e-6)
        np.testing.assert_allclose(float(nh[2]), nz, atol=1e-6)
