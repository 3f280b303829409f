"""Ray-cast renderer: agent-agnostic frames, state dependence, depth, goal images, errors."""

import cv2
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from ag2jax import envs
from ag2jax.render.goal import load_goal_image, render_goal, save_goal_images, save_png
from ag2jax.render.raycast import RayRenderer, RenderConfig, make_renderer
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
    # Move the proxy right in front of the camera, in view.
    near = _moved(env, {a: 0.0, a + 1: -0.4, a + 2: 1.0})
    far = _moved(env, {a: 0.3, a + 1: -0.8, a + 2: 1.3})
    fa, fb = render(near), render(far)
    for x, y in zip(fa, fb):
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
    r = env.renderer(RenderConfig(48, 48, chunk=1))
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
    with pytest.raises(ValueError, match="unknown render backend 'opengl'; valid: \\['ray'\\]"):
        make_renderer(env.mj_model, env.mjx_model, RenderConfig(backend="opengl"))
    with pytest.raises(ValueError, match="height"):
        RenderConfig(height=3)
    with pytest.raises(ValueError, match="fused_unroll must be an int >= 0"):
        RenderConfig(fused_unroll=-1)
    with pytest.raises(ValueError, match="one_pass_geoms must be an int >= 0"):
        RenderConfig(one_pass_geoms=True)
    save_png(tmp_path / "x.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(FileExistsError):
        save_png(tmp_path / "x.png", np.zeros((4, 4, 3), np.uint8))


def test_renderer_requires_a_material():
    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='sphere' size='0.1'/></worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="at least one material"):
        RayRenderer(m, mjx.put_model(m, impl="jax"))


@pytest.mark.parametrize("name", ["pull_drawer", "pick_up_cube"])  # boxes, planes, capsules, sphere
def test_fused_caster_matches_mjx_ray(name):
    env = envs.make(name)
    d = env.state_at(env.tm.qpos0)
    cam = env.task.camera("left")
    out = {}
    for caster in ("mjx", "fused"):
        r = env.renderer(RenderConfig(40, 40, caster=caster, show_agent=True))
        out[caster] = jax.jit(lambda dd: r.render(dd, cam))(d)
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


@pytest.mark.parametrize("name", ["pull_drawer", "pick_up_cube"])
def test_static_geoms_cast_once_give_the_same_frames(name):
    """CameraView (world-welded geoms cast once per camera) == casting every geom per frame."""
    env = envs.make(name)
    q = np.array(env.tm.qpos0)
    a = env.tm.object_qadr
    q_moved = q.copy()
    q_moved[a] += 0.12 if env.task.kind == "joint" else 0.05
    cached = env.renderer(RenderConfig(40, 40, caster="fused"))
    full = env.renderer(RenderConfig(40, 40, caster="fused", static_cache=False))
    for camera in ("front", "right"):
        cam = env.task.camera(camera)
        view = cached.view(cam)
        assert 0 < len(view._moving.ids) < len(cached._fused.ids)  # something is skipped
        assert view.num_static + len(view._moving.ids) == len(cached._fused.ids)
        frames = []
        for qpos in (q, q_moved):
            d = env.state_at(qpos)
            fa = jax.jit(lambda dd: cached.render(dd, cam))(d)
            fb = jax.jit(lambda dd: full.render(dd, cam))(d)
            np.testing.assert_array_equal(np.asarray(fa.geom_id), np.asarray(fb.geom_id))
            np.testing.assert_array_equal(np.asarray(fa.rgb), np.asarray(fb.rgb))
            np.testing.assert_allclose(np.asarray(fa.depth), np.asarray(fb.depth), atol=1e-5)
            frames.append(np.asarray(fa.rgb))
        assert np.any(frames[0] != frames[1])  # the moving object shows up in the cached view
    # a renderer made inside jit (as render_goal does) builds its view from the model too
    inside = jax.jit(
        lambda dd: env.renderer(RenderConfig(40, 40, caster="fused")).render(dd, cam).rgb
    )
    np.testing.assert_array_equal(np.asarray(inside(d)), frames[1])


@pytest.mark.parametrize("static_cache", [True, False])
def test_fused_caster_variants_give_the_same_frames(static_cache):
    """Cast + light in one pass == cast, then shade == cast one geom at a time, then shade."""
    env = envs.make("pick_up_cube")  # planes, boxes, capsules, sphere
    cam = env.task.camera("front")
    q = np.array(env.tm.qpos0)
    q[env.tm.object_qadr] += 0.05
    d = env.state_at(q)
    variants = {
        "one_pass": dict(one_pass_geoms=64),
        "two_pass": dict(one_pass_geoms=0),
        "unrolled": dict(one_pass_geoms=0, fused_unroll=64),
    }
    frames = {}
    for name, kw in variants.items():
        r = env.renderer(RenderConfig(40, 40, caster="fused", static_cache=static_cache, **kw))
        caster = r.view(cam)._moving if static_cache else r._fused
        assert r.one_pass(caster) == (name == "one_pass") and caster.unrolled == (
            name == "unrolled"
        )
        frames[name] = jax.jit(lambda dd: r.render(dd, cam))(d)
    fa = frames["two_pass"]
    assert len(np.unique(np.asarray(fa.geom_id))) >= 3  # several geoms in view
    assert len(np.unique(np.asarray(fa.rgb).reshape(-1, 3), axis=0)) >= 4  # and several shades
    for name in ("one_pass", "unrolled"):
        fb = frames[name]
        np.testing.assert_array_equal(np.asarray(fa.geom_id), np.asarray(fb.geom_id))
        np.testing.assert_array_equal(np.asarray(fa.rgb), np.asarray(fb.rgb))
        np.testing.assert_allclose(np.asarray(fa.depth), np.asarray(fb.depth), atol=1e-5)


def test_one_pass_uses_a_swapped_in_light_and_geom_count_limit():
    """with_arrays(light=...) (procedural demos) lights the one-pass frame like the two-pass one;
    one_pass_geoms bounds the geoms a one-pass frame casts; shadows always take two passes."""
    env = envs.make("pull_drawer")
    cam = env.task.camera("right")
    d = env.state_at(np.array(env.tm.qpos0))
    light = np.array([0.3, -0.2, 0.7], np.float32)
    out = {}
    for k in (64, 0):
        base = env.renderer(RenderConfig(40, 40, caster="fused", one_pass_geoms=k))
        out[k] = jax.jit(lambda dd, lt: base.with_arrays(light=lt).render(dd, cam).rgb)(d, light)
    np.testing.assert_array_equal(np.asarray(out[64]), np.asarray(out[0]))
    default = env.renderer(RenderConfig(40, 40, caster="fused"))
    assert np.any(
        np.asarray(out[0]) != np.asarray(default.render(d, cam).rgb)
    )  # the light did change
    r = env.renderer(RenderConfig(40, 40, caster="fused", static_cache=False, one_pass_geoms=8))
    assert len(r._fused.ids) > 8 and not r.one_pass(r._fused)
    assert r.one_pass(r.view(cam)._moving) is False  # static_cache off: no view caster
    assert not env.renderer(RenderConfig(40, 40, caster="fused", shadows=True)).one_pass(r._fused)


def test_static_geoms_exclude_moving_and_mocap_bodies():
    from ag2jax.render.primitives import static_geoms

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
    env, _, _ = scene
    r = env.renderer(RenderConfig(32, 32, caster="fused"))
    assert (
        r.cfg.static_cache
        and not r.with_arrays(geom_size=np.asarray(env.mj_model.geom_size)).cfg.static_cache
    )
    assert r.with_arrays(
        light=np.array([0.0, 0.0, 1.0])
    ).cfg.static_cache  # light only: still cached
