"""Proxy-agent env: scripted expert succeeds on every task, idle policy does not; phases,
forces, termination/truncation, the interaction radius and the NaN guard.

MJX compiles dominate CI time, so the MJX env is compiled once per scene here: one batched
step (:func:`_program`) for pull_drawer (a slide joint) and one for open_door (a hinge, the
proxy's contacts with it); the free body on MJX is tests/test_kitchen.py's kettle. Every
other primitive task's expert check runs on the MuJoCo-C replay (tests/proxy_cpu.py)."""

import copy
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from proxy_cpu import expert_and_idle

from ag2jax import envs, tasks
from ag2jax.envs.expert import expert_action
from ag2jax.envs.proxy_env import LOST_MARGIN, PARK_HEIGHT
from ag2jax.scenes import task_families
from ag2jax.tasks.model import PROXY_RADIUS

NEAR, FAR = 0.2, 0.10  # interaction radius: Ag2Manip's code, the paper's text (the default)


def _with_radius(env, radius):
    """``env`` attaching within ``radius`` (may be traced: one compiled step for several radii).
    ``ProxyEnv.step`` reads ``config.interact_radius`` and nothing else of the env depends on
    it, so with a float this is ``envs.make(task, interact_radius=radius)`` (checked below)."""
    cfg = copy.copy(env.config)
    object.__setattr__(cfg, "interact_radius", radius)  # frozen; its > 0 check is untraceable
    out = copy.copy(env)
    out.config = cfg
    return out


def _program(name):
    """(env, step): one jitted step of a batch, row i taking the expert's action where
    ``use_expert[i]`` (else ``a[i]``) and attaching within ``radius[i]``."""
    env = envs.make(name)

    def step(s, a, use_expert, radius):
        a = jnp.where(use_expert, expert_action(env, s), a)
        return _with_radius(env, radius).step(s, a)

    compiled = jax.jit(jax.vmap(step))

    def call(s, a, use_expert, radius):  # fixed dtypes (no weak types): one compile
        f32 = functools.partial(jnp.asarray, dtype=jnp.float32)
        return compiled(s, f32(a), jnp.asarray(use_expert, bool), f32(radius))

    return env, call


def _reset(env, n):
    """n start states, committed to the device as the step's outputs are (else the step's
    second call, on its own output, traces it again)."""
    s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), n))
    return jax.device_put(s, jax.devices()[0])


# the rows of each MJX episode: (action, use_expert, radius); row 0 the expert, row 1 idle
_ZERO, _INTO_DOOR = np.zeros(7), np.eye(7)[1]  # the door: pushed along +y, into it
_ROWS = {
    "pull_drawer": [(_ZERO, True, FAR), (_ZERO, False, FAR), (_ZERO, True, NEAR)],
    "open_door": [(_ZERO, True, FAR), (_ZERO, False, FAR), (_INTO_DOOR, False, FAR)],
}


def _episode(env, step, rows):
    """One episode of the batch ``rows`` ((action, use_expert, radius) each): per step
    [T, rows, ...] success, phase, done, truncation, obs, the servo target, the proxy's position
    and the object's q."""
    a, use, radius = (np.array(c) for c in zip(*rows))
    s = _reset(env, len(rows))
    pa, out = env.tm.proxy_qadr, []
    for _ in range(env.episode_length):
        s = step(s, a, use, radius)
        out.append(
            {
                "success": s.info["success"],
                "phase": s.info["phase"],
                "done": s.done,
                "truncation": s.info["truncation"],
                "obs": s.obs,
                "target": s.info["target"],
                "proxy": s.pipeline_state.qpos[:, pa : pa + 3],
                "q": s.pipeline_state.qpos[:, env.tm.object_qadr],
            }
        )
    return {k: np.stack([np.asarray(r[k]) for r in out]) for k in out[0]}


@pytest.fixture(scope="module")
def program():
    """name -> (env, step), compiled on first use, shared by this module's tests."""
    return functools.cache(_program)


@pytest.fixture(scope="module")
def episode(program):
    """name -> the episode of its ``_ROWS`` (row 0 the expert, row 1 do-nothing), run once."""
    return functools.cache(lambda name: _episode(*program(name), _ROWS[name]))


# the first ten primitive scenes; the real kitchen's tasks: tests/test_kitchen.py, the later
# ManiSkill / PartManip ones: tests/test_new_tasks.py (MuJoCo C replays, no MJX compile each).
PRIMITIVE = [n for n in tasks.all_names() if tasks.get(n).family not in task_families.FAMILIES]
MJX = ["pull_drawer", "open_door"]
CPU = [n for n in PRIMITIVE if n not in MJX]


@pytest.mark.parametrize("name", CPU)
def test_expert_succeeds_idle_does_not_on_the_cpu_replay(name):
    expert, _ = expert_and_idle(envs.make(name))  # the expert succeeds, do-nothing does not
    assert expert["phase"].max() == 1.0


@pytest.mark.parametrize("name", MJX)
def test_expert_succeeds_idle_does_not(episode, name):
    ep = episode(name)
    success, phase, done, trunc = (ep[k][:, :2] for k in ("success", "phase", "done", "truncation"))
    assert success[-1, 0] == 1.0, f"{name}: scripted expert failed"
    assert success[:, 1].max() == 0.0, f"{name}: do-nothing policy succeeded"
    assert phase[:, 0].max() == 1.0 and phase[:, 1].max() == 0.0  # only the expert attaches
    # done only at the horizon, and it is a truncation (bootstrap), not a failure
    assert done[:-1].sum() == 0 and np.all(done[-1] == 1.0) and np.all(trunc[-1] == 1.0)
    assert trunc[:-1].sum() == 0


def test_observation_layout_and_time_feature(program, episode):
    env, _ = program("pull_drawer")
    s = env.reset(jax.random.PRNGKey(0))
    assert s.obs.shape == (env.observation_size,) and s.obs.dtype == jnp.float32
    # the code's observation: proxy position, velocity, attached flag, object q and q_dot, t/T;
    # no vector to the attach point (privileged)
    assert env.observation_size == 3 + 3 + 1 + 2 + 1 and not env.config.attach_hint
    np.testing.assert_allclose(s.obs[:3], env.task.proxy_start, atol=1e-6)
    np.testing.assert_allclose(s.obs[7], env.task.init[0], atol=1e-6)  # object joint q
    assert float(s.obs[-1]) == 0.0
    obs = episode("pull_drawer")["obs"]  # [T, 3, obs]: every row, do-nothing included
    assert obs.dtype == np.float32 and obs.shape[2] == env.observation_size
    t = np.arange(1, env.episode_length + 1) / env.episode_length
    np.testing.assert_allclose(obs[:, 1, -1], t, rtol=1e-6)  # t/T keeps growing to the end
    np.testing.assert_allclose(obs[:, :, 6], episode("pull_drawer")["phase"])  # attached flag
    np.testing.assert_allclose(obs[:, :, :3], episode("pull_drawer")["proxy"], atol=1e-6)
    np.testing.assert_allclose(obs[:, :, 7], episode("pull_drawer")["q"], atol=1e-6)
    assert np.isfinite(obs).all()


def test_attach_hint_is_an_option():
    env = envs.make("pull_drawer", attach_hint=True)
    s = env.reset(jax.random.PRNGKey(0))
    assert env.observation_size == 13
    np.testing.assert_allclose(s.obs[6:9], env.nearest_attach(s.pipeline_state) - s.obs[:3])


def test_a_lost_free_object_ends_the_episode_only_with_the_option():
    """``end_lost_object``: a free body beyond the workspace grown by ``LOST_MARGIN`` ends the
    episode as a termination (done, not truncated); without the option, or on a joint task,
    nothing ends. Every free task starts well inside the grown workspace."""
    on, off = envs.make("pick_up_cube", end_lost_object=True), envs.make("pick_up_cube")
    s = on.reset(jax.random.PRNGKey(0))
    a = on.tm.object_qadr
    hi_x = on.task.workspace[1][0]
    for dx, lost in ((hi_x + LOST_MARGIN - 0.05, False), (hi_x + LOST_MARGIN + 0.05, True)):
        d = s.pipeline_state.replace(qpos=s.pipeline_state.qpos.at[a].set(dx))
        end_on, end_off = on._finish(d, dict(s.info)), off._finish(d, dict(s.info))
        assert float(end_on.done) == float(lost) and float(end_on.info["truncation"]) == 0.0
        assert float(end_off.done) == 0.0
    drawer = envs.make("pull_drawer", end_lost_object=True)
    assert not bool(drawer.object_lost(drawer.reset(jax.random.PRNGKey(0)).pipeline_state))
    for name in tasks.all_names():
        t = tasks.get(name)
        if t.kind == "free":
            lo, hi = np.asarray(t.workspace[0]), np.asarray(t.workspace[1])
            p = np.asarray(t.init[:3])
            assert np.all(p > lo - LOST_MARGIN + 0.1) and np.all(p < hi + LOST_MARGIN - 0.1), name


def test_exploration_moves_target_and_force_is_limited(program):
    env, step = program("pull_drawer")
    n, radius = 3, np.full(3, FAR)
    expert, own = np.ones(n, bool), np.zeros(n, bool)
    s = _reset(env, n)
    up = np.zeros((n, 7))
    up[0, 2] = 1.0
    s1 = step(s, up, own, radius)
    dz = float(s1.info["target"][0, 2] - s.info["target"][0, 2])
    assert dz == pytest.approx(env.config.max_speed * env.dt, rel=1e-5)
    # Drive the expert until attached, then push with a huge action: one force rule, capped
    # at max_force sigmoid(1) (actions are clipped to [-1, 1]), along a[3:6], at the COM.
    for _ in range(40):
        s = step(s, np.zeros((n, 7)), expert, radius)
        if float(s.info["phase"][0]) == 1.0:
            break
    assert float(s.info["phase"][0]) == 1.0
    huge = np.tile([0.0, 0.0, 0.0, 5.0, -7.0, 3.0, 9.0], (n, 1))
    s2 = jax.tree.map(lambda x: x[0], step(s, huge, own, radius))  # row 0
    f = s2.pipeline_state.xfrc_applied[env.tm.object_body]
    cap = env.config.max_force * float(jax.nn.sigmoid(1.0))
    np.testing.assert_allclose(float(jnp.linalg.norm(f[:3])), cap, rtol=1e-5)
    np.testing.assert_allclose(f[:3] / cap, np.array([1.0, -1.0, 1.0]) / np.sqrt(3), rtol=1e-5)
    assert float(jnp.abs(f[3:]).max()) == 0.0  # no torque: applied at the centre of mass
    # The attached proxy is parked out of the scene; the target reports the attach point.
    park_z = env.task.workspace[1][2] + PARK_HEIGHT
    assert float(env.proxy_pos(s2.pipeline_state)[2]) == pytest.approx(park_z)
    c = env.attach_world(s2.pipeline_state)[s2.info["attach_idx"]]
    np.testing.assert_allclose(s2.info["target"], c, atol=1e-5)


def test_interactable_radius_is_configurable(program, episode):
    """The expert attaches earlier at Ag2Manip's code's 0.2 m than at the default 0.10 m: rows
    2 and 0 of one pull_drawer episode (the same compiled step, the radius an input)."""
    env, _ = program("pull_drawer")
    near = envs.make("pull_drawer", interact_radius=NEAR)
    assert env.config.interact_radius == FAR and near.config.interact_radius == NEAR
    assert _with_radius(env, NEAR).config == near.config  # the only difference make() makes
    phase = episode("pull_drawer")["phase"]
    assert phase[:, 0].max() == 1.0 and phase[:, 2].max() == 1.0
    first = np.argmax(phase > 0.5, axis=0)
    assert first[2] < first[0], first
    with pytest.raises(ValueError, match="unknown ProxyEnvConfig field"):
        envs.make("pull_drawer", radius=0.2)


def test_nan_resets_only_that_env(program):
    env, step = program("pull_drawer")
    s = _reset(env, 3)
    bad_qvel = s.pipeline_state.qvel.at[1, env.tm.object_dadr].set(jnp.nan)
    s = s.replace(pipeline_state=s.pipeline_state.replace(qvel=bad_qvel))
    s2 = step(s, np.ones((3, env.action_size)), np.zeros(3, bool), np.full(3, FAR))
    np.testing.assert_array_equal(np.asarray(s2.metrics["nan_reset"]), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(np.asarray(s2.done), [0.0, 1.0, 0.0])
    assert bool(jnp.all(jnp.isfinite(s2.obs))) and bool(
        jnp.all(jnp.isfinite(s2.pipeline_state.qpos))
    )
    assert int(s2.info["step"][1]) == 0 and int(s2.info["step"][0]) == 1


def test_proxy_stops_at_a_closed_door(program, episode):
    """The 2 cm sphere collides with the scene: pushed into the closed cabinet door for 40
    steps (its target ends behind the door), it stays in front of the door's surface and the
    door, at its joint limit, stays shut. It does not attach (the handle is > 0.1 m away)."""
    env, _ = program("open_door")
    p = env.task.params
    front = p.center[1] - p.half[1] - 2 * p.panel  # world y of the door's outer face
    ep = {k: v[:40, 2] for k, v in episode("open_door").items()}  # row 2, the first 40 steps
    y = float(ep["proxy"][-1, 1])  # the proxy's world y after 40 steps
    assert float(ep["target"][-1, 1]) > front + 0.3  # the servo target is behind the door
    assert ep["phase"].max() == 0.0
    assert front - PROXY_RADIUS - 0.05 < y < front - PROXY_RADIUS + 0.01, y
    assert abs(float(ep["q"][-1])) < 0.02  # still shut


def test_expert_succeeds_on_a_held_out_variant():
    """A variant (sizes, placement, colours, cameras perturbed; band unchanged) stays solvable:
    the scripted expert succeeds and doing nothing does not (all 20 variants 0-1 of the 10
    tasks: benchmarks/results/README.md, tenth session; one here for CI time, on the C replay)."""
    env = envs.make(tasks.variant("open_door", 1))
    assert env.task != tasks.get("open_door")
    expert, _ = expert_and_idle(env)
    assert expert["phase"].max() == 1.0
