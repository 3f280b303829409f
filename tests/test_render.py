"""Ray-cast renderer: agent-agnostic frames, state dependence, depth, goal images, errors; the
fused caster against the mjx.ray reference, and its code paths against each other (frames)."""

import cv2
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from ag2jax import envs
from ag2jax.render import raycast
from ag2jax.render.goal import load_goal_image, render_goal, save_goal_images
from ag2jax.render.primitives import FusedCaster, static_geoms
from ag2jax.render.raycast import RayRenderer, RenderConfig
from ag2jax.tasks.config import Camera
from ag2jax.tasks.model import goal_qpos

CFG = RenderConfig(height=48, width=48)


@pytest.fixture(scope="module")
def scene():
    env = envs.make("pull_drawer")
    render = jax.jit(lambda d: env.renderer(CFG).render(d, env.task.camera("front")))
    render_agent = jax.jit(
        lambda d: env.renderer(CFG.__class__(48, 48, show_agent=True)).render(
            d, env.task.camera("front")
        )
    )
    return env, render, render_agent


def _moved(env, qpos_changes):
    q = np.array(env.tm.qpos0)
    for i, v in qpos_changes.items():
        q[i] = v
    return env.state_at(q)


def _reference(env, cfg: RenderConfig) -> RayRenderer:
    """The vmapped mjx.ray renderer of ``env``'s scene."""
    return RayRenderer(env.mj_model, env.mjx_model, cfg, reference=True)


def _assert_same_frame(fa, fb, depth_atol=1e-5):
    np.testing.assert_array_equal(np.asarray(fa.geom_id), np.asarray(fb.geom_id))
    np.testing.assert_array_equal(np.asarray(fa.rgb), np.asarray(fb.rgb))
    np.testing.assert_allclose(np.asarray(fa.depth), np.asarray(fb.depth), atol=depth_atol)


def test_shapes_and_dtypes(scene):
    env, render, _ = scene
    f = render(env.state_at(env.tm.qpos0))
    assert f.rgb.shape == (48, 48, 3) and f.rgb.dtype == jnp.uint8
    assert f.depth.shape == (48, 48) and f.depth.dtype == jnp.float32
    assert f.geom_id.shape == (48, 48) and f.geom_id.dtype == jnp.int32
    assert (
        int(f.geom_id.max()) >= 0 and len(np.unique(np.asarray(f.rgb).reshape(-1, 3), axis=0)) > 5
    )


def test_image_changes_when_drawer_opens(scene):
    env, render, _ = scene
    closed = np.asarray(render(env.state_at(env.tm.qpos0)).rgb, np.int32)
    opened = np.asarray(render(_moved(env, {env.tm.object_qadr: 0.4})).rgb, np.int32)
    assert (
        np.abs(closed - opened).max() > 50 and (np.abs(closed - opened).sum(-1) > 0).mean() > 0.02
    )


def test_frame_is_identical_when_only_the_proxy_moves(scene):
    env, render, render_agent = scene
    a = env.tm.proxy_qadr
    # Move the proxy right in front of the camera (0.35 m away: 3 px wide at 90 degrees, 48 px).
    near = _moved(env, {a: 0.0, a + 1: -1.2, a + 2: 1.55})
    far = _moved(env, {a: 0.3, a + 1: -0.8, a + 2: 1.3})
    ref = _reference(env, CFG)
    render_ref = jax.jit(lambda d: ref.render(d, env.task.camera("front")))
    for r in (render, render_ref):  # the fused caster and the mjx.ray reference
        for x, y in zip(r(near), r(far)):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    va, vb = render_agent(near), render_agent(far)
    assert np.any(np.asarray(va.rgb) != np.asarray(vb.rgb))  # the visible flag shows it


def test_depth_matches_a_known_distance():
    env = envs.make("pull_drawer")
    # Looking straight down at the empty floor from 1.25 m: z-depth is 1.25 everywhere.
    cam = Camera("down", (2.4, 2.4, 1.25), (2.4, 2.4, 0.0), fovy=30.0)
    f = jax.jit(lambda d: env.renderer(RenderConfig(32, 32)).render(d, cam))(
        env.state_at(env.tm.qpos0)
    )
    floor = mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert np.all(np.asarray(f.geom_id) == floor)
    np.testing.assert_allclose(np.asarray(f.depth), 1.25, atol=1e-4)


def test_batch_render_matches_single(scene):
    env, render, _ = scene
    ds = jax.tree.map(
        lambda a, b: jnp.stack([a, b]),
        env.state_at(env.tm.qpos0),
        _moved(env, {env.tm.object_qadr: 0.3}),
    )
    r = env.renderer(RenderConfig(48, 48))
    batch = jax.jit(lambda d: r.render_batch(d, env.task.camera("front")))(ds)
    assert batch.rgb.shape == (2, 48, 48, 3)
    np.testing.assert_array_equal(
        np.asarray(batch.rgb[0]), np.asarray(render(env.state_at(env.tm.qpos0)).rgb)
    )


def test_goal_images_saved_and_loaded(tmp_path, scene):
    env, render, _ = scene
    paths = save_goal_images(env, tmp_path / "pull_drawer", cfg=CFG)
    assert sorted(paths) == ["front", "left", "right"]
    goal = load_goal_image(paths["front"], 48)
    start = np.asarray(render(env.state_at(env.tm.qpos0)).rgb)
    np.testing.assert_array_equal(goal, render_goal(env, "front", CFG))
    assert np.abs(goal.astype(int) - start).max() > 50
    np.testing.assert_array_equal(
        goal, np.asarray(render(env.state_at(goal_qpos(env.task, env.tm))).rgb)
    )
    with pytest.raises(FileExistsError):
        save_goal_images(env, tmp_path / "pull_drawer", cfg=CFG)
    # A user JPG at another size is resized to the rollout resolution.
    cv2.imwrite(str(tmp_path / "user.jpg"), np.full((100, 80, 3), 200, np.uint8))
    assert load_goal_image(tmp_path / "user.jpg", 48).shape == (48, 48, 3)


def test_bad_goal_images_and_config_raise_clear_errors(tmp_path, scene):
    env, _, _ = scene
    (tmp_path / "broken.png").write_bytes(b"not an image at all")
    with pytest.raises(ValueError, match="could not be read as an image"):
        load_goal_image(tmp_path / "broken.png", 32)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_goal_image(tmp_path / "missing.png", 32)
    with pytest.raises(ValueError, match="unknown camera 'top'"):
        render_goal(env, "top", CFG)
    with pytest.raises(ValueError, match="never show the agent"):
        render_goal(env, "front", RenderConfig(48, 48, show_agent=True))
    with pytest.raises(ValueError, match="height"):
        RenderConfig(height=3)
    with pytest.raises(ValueError, match="ambient"):
        RenderConfig(ambient=1.5)


def test_renderer_requires_a_material():
    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='sphere' size='0.1'/></worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="at least one material"):
        RayRenderer(m, mjx.put_model(m, impl="jax"))


def test_the_tasks_render_with_the_fused_caster_by_default():
    for name in ("pull_drawer", "pick_up_cube", "press_button", "open_door"):
        env = envs.make(name)
        for show_agent in (False, True):
            assert env.renderer(RenderConfig(show_agent=show_agent)).caster == "fused", name
        assert env.renderer().caster == "fused"
        assert _reference(env, RenderConfig()).caster == "mjx"


def test_a_scene_with_other_geom_types_falls_back_to_mjx_ray():
    """Ellipsoids (and meshes) are cast with mjx.ray, visibly (``caster``); a hidden one (agent
    group, agent not shown) leaves the fused caster in charge."""
    xml = """<mujoco><asset><material name="m" rgba=".6 .3 .2 1"/></asset><worldbody>
      <geom name="floor" type="plane" size="2 2 .1" material="m"/>
      <body pos="0 0 .2"><joint type="slide"/>
        <geom name="ell" type="ellipsoid" size=".2 .15 .2" rgba=".2 .5 .8 1" group="{g}"/></body>
    </worldbody></mujoco>"""
    cam = Camera("c", (1.0, -1.0, 1.0), (0.0, 0.0, 0.2), fovy=40.0)
    m = mujoco.MjModel.from_xml_string(xml.format(g=0))
    mx = mjx.put_model(m, impl="jax")
    with pytest.raises(ValueError, match="handles plane/sphere/capsule/box.*ELLIPSOID"):
        FusedCaster(m, (1,) * mujoco.mjNGROUP)
    r = RayRenderer(m, mx, RenderConfig(32, 32))
    assert r.caster == "mjx" and r.view(cam).num_static == 0
    d = mjx.kinematics(mx, mjx.make_data(mx, impl="jax"))
    f = jax.jit(lambda dd: r.render(dd, cam))(d)
    ell = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ell")
    assert (np.asarray(f.geom_id) == ell).mean() > 0.05
    hidden = mujoco.MjModel.from_xml_string(xml.format(g=raycast.AGENT_GROUP))
    mxh = mjx.put_model(hidden, impl="jax")
    assert RayRenderer(hidden, mxh, RenderConfig(32, 32)).caster == "fused"
    assert RayRenderer(hidden, mxh, RenderConfig(32, 32, show_agent=True)).caster == "mjx"


@pytest.mark.parametrize("name", ["pull_drawer", "pick_up_cube"])  # boxes, planes, capsules, sphere
def test_fused_caster_matches_mjx_ray(name):
    env = envs.make(name)
    d = env.state_at(env.tm.qpos0)
    cam = env.task.camera("left")
    cfg = RenderConfig(40, 40, show_agent=True)
    out = {}
    for caster, r in (("mjx", _reference(env, cfg)), ("fused", env.renderer(cfg))):
        assert r.caster == caster
        out[caster] = jax.jit(lambda dd, r=r: r.render(dd, cam))(d)
    np.testing.assert_array_equal(np.asarray(out["mjx"].geom_id), np.asarray(out["fused"].geom_id))
    np.testing.assert_allclose(
        np.asarray(out["mjx"].depth), np.asarray(out["fused"].depth), atol=1e-4
    )
    assert len(np.unique(np.asarray(out["fused"].geom_id))) >= 4


def test_shadows_darken_the_floor_behind_objects(scene):
    env, render, _ = scene
    shadowed = env.renderer(RenderConfig(48, 48, shadows=True))
    d = env.state_at(env.tm.qpos0)
    a = np.asarray(render(d).rgb, np.int32)
    b = np.asarray(
        jax.jit(lambda dd: shadowed.render(dd, env.task.camera("front")))(d).rgb, np.int32
    )
    assert np.all(b <= a) and (a - b).max() > 30


def _uncached(r: RayRenderer) -> RayRenderer:
    """``r`` with its own geom sizes swapped in: no static layer, every geom cast per frame."""
    return r.with_arrays(geom_size=r.geom_size)


@pytest.mark.parametrize("name", ["pull_drawer", "pick_up_cube"])
def test_static_geoms_cast_once_give_the_same_frames(name):
    """CameraView (world-welded geoms cast once per camera) == casting every geom per frame."""
    env = envs.make(name)
    q = np.array(env.tm.qpos0)
    a = env.tm.object_qadr
    q_moved = q.copy()
    q_moved[a] += 0.12 if env.task.kind == "joint" else 0.05
    cached = env.renderer(RenderConfig(40, 40))
    full = _uncached(cached)
    for camera in ("front", "right"):
        cam = env.task.camera(camera)
        view = cached.view(cam)
        assert 0 < view.num_moving < len(cached.geom_ids)  # something is skipped
        assert view.num_static + view.num_moving == len(cached.geom_ids)
        assert full.view(cam).num_static == 0
        frames = []
        for qpos in (q, q_moved):
            d = env.state_at(qpos)
            fa = jax.jit(lambda dd, c=cam: cached.render(dd, c))(d)
            fb = jax.jit(lambda dd, c=cam: full.render(dd, c))(d)
            _assert_same_frame(fa, fb)
            frames.append(np.asarray(fa.rgb))
        assert np.any(frames[0] != frames[1])  # the moving object shows up in the cached view
    # a renderer made inside jit (as render_goal does) builds its view from the model too
    inside = jax.jit(lambda dd: env.renderer(RenderConfig(40, 40)).render(dd, cam).rgb)
    np.testing.assert_array_equal(np.asarray(inside(d)), frames[1])


def test_a_fixed_camera_view_is_built_as_one_program():
    """A fixed camera's view (its rays and the static layer cast along them) is one XLA program
    run at once (`ag2jax.eager.now`), not one per operation (101 for this scene and size in a
    fresh process before; now the program and ~20 constants of the casters), also when
    the view is built inside a program being traced; the frames are the same."""
    from ag2jax.eval import compiles

    env = envs.make("pull_drawer")
    cfg = RenderConfig(23, 29)  # a size no other test uses: no ray program is in memory
    cam = env.task.camera("front")
    d = env.state_at(np.array(env.tm.qpos0))
    c0 = compiles.counts()
    view = env.renderer(cfg).view(cam)
    assert view.num_static > 0 and 1 <= (compiles.counts() - c0).programs <= 24
    fresh = lambda: RayRenderer(env.mj_model, env.mjx_model, cfg)  # noqa: E731 (views not cached)
    inside = jax.jit(lambda dd: fresh().render(dd, cam).rgb)
    c1 = compiles.counts()
    lowered = inside.lower(d)  # tracing builds the view: its one program runs now
    assert (compiles.counts() - c1).programs <= 24
    np.testing.assert_array_equal(np.asarray(lowered.compile()(d)), np.asarray(view.render(d).rgb))


@pytest.mark.parametrize("static_layer", [True, False])
def test_one_pass_and_two_pass_give_the_same_frames(static_layer, monkeypatch):
    """Cast + light in one pass (``FusedCaster.cast_lit``) == cast, then shade."""
    env = envs.make("pick_up_cube")  # planes, boxes, capsules, sphere
    cam = env.task.camera("front")
    q = np.array(env.tm.qpos0)
    q[env.tm.object_qadr] += 0.05
    d = env.state_at(q)
    frames = {}
    for name, limit in (("one_pass", 64), ("two_pass", 0)):
        monkeypatch.setattr(raycast, "ONE_PASS_MAX_GEOMS", limit)
        r = env.renderer(RenderConfig(40, 40))
        r = r if static_layer else _uncached(r)
        view = r.view(cam)
        assert (view.num_static > 0) == static_layer
        assert r.one_pass(view.num_moving) == (name == "one_pass")
        frames[name] = jax.jit(lambda dd, r=r: r.render(dd, cam))(d)
    fa = frames["two_pass"]
    assert len(np.unique(np.asarray(fa.geom_id))) >= 3  # several geoms in view
    assert len(np.unique(np.asarray(fa.rgb).reshape(-1, 3), axis=0)) >= 4  # and several shades
    _assert_same_frame(fa, frames["one_pass"])


def test_one_pass_uses_a_swapped_in_light_and_geom_count_limit(monkeypatch):
    """with_arrays(light=...) (procedural demos) lights the one-pass frame like the two-pass one;
    ONE_PASS_MAX_GEOMS bounds the geoms a one-pass frame casts; shadows always take two passes."""
    env = envs.make("pull_drawer")
    cam = env.task.camera("right")
    d = env.state_at(np.array(env.tm.qpos0))
    light = np.array([0.3, -0.2, 0.7], np.float32)
    out = {}
    for k in (64, 0):
        monkeypatch.setattr(raycast, "ONE_PASS_MAX_GEOMS", k)
        base = env.renderer(RenderConfig(40, 40))
        out[k] = jax.jit(lambda dd, lt, b=base: b.with_arrays(light=lt).render(dd, cam).rgb)(
            d, light
        )
    monkeypatch.undo()
    np.testing.assert_array_equal(np.asarray(out[64]), np.asarray(out[0]))
    default = env.renderer(RenderConfig(40, 40))
    assert np.any(
        np.asarray(out[0]) != np.asarray(default.render(d, cam).rgb)
    )  # the light did change
    n = raycast.ONE_PASS_MAX_GEOMS
    assert len(default.geom_ids) > n  # the uncached frame casts every geom: two passes
    assert default.one_pass(n) and not default.one_pass(n + 1)
    assert not env.renderer(RenderConfig(40, 40, shadows=True)).one_pass(1)
    assert not _reference(env, RenderConfig(40, 40)).one_pass(1)  # mjx.ray: cast, then shade


def test_static_geoms_exclude_moving_and_mocap_bodies():
    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody>
      <geom name="floor" type="plane" size="1 1 .1"/>
      <body name="fixed"><geom name="a" type="box" size=".1 .1 .1"/>
        <body name="fixed_child"><geom name="b" type="sphere" size=".1"/></body></body>
      <body name="hinged"><joint type="hinge"/><geom name="c" type="box" size=".1 .1 .1"/></body>
      <body name="mocap" mocap="true"><geom name="d" type="box" size=".1 .1 .1"/>
        <body name="mocap_child"><geom name="e" type="box" size=".1 .1 .1"/></body></body>
    </worldbody></mujoco>""")
    names = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in static_geoms(m, range(m.ngeom))
    ]
    assert names == ["floor", "a", "b"]


def test_a_scene_swapped_in_by_with_arrays_is_not_cached(scene):
    """Swapped geom sizes reach the static geoms too (no stale static layer); a swapped light
    keeps the static layer (it is lit with the swapped light)."""
    env, _, _ = scene
    cam = env.task.camera("front")
    r = env.renderer(RenderConfig(32, 32))
    static = static_geoms(env.mj_model, r.geom_ids)
    sizes = np.array(env.mj_model.geom_size, np.float32)
    sizes[static] *= 1.3
    grown = r.with_arrays(geom_size=sizes)
    lit = r.with_arrays(light=np.array([0.0, 0.0, 1.0]))
    assert r.static_layer and lit.static_layer and not grown.static_layer
    d = env.state_at(env.tm.qpos0)
    ids = [np.asarray(jax.jit(lambda dd, x=x: x.render(dd, cam).geom_id)(d)) for x in (r, grown)]
    assert np.any(ids[0] != ids[1])
