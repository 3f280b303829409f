"""Proxy-agent env: scripted expert succeeds on every task, idle policy does not; phases,
forces, termination/truncation and the NaN guard."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from proxy_cpu import expert_and_idle

from ag2jax import envs, tasks
from ag2jax.envs.expert import expert_action
from ag2jax.envs.rollout import rollout
from ag2jax.scenes import task_families


def _expert_vs_idle(env):
    """One compile: a batch of two episodes, [expert, do-nothing]."""

    def run(use_expert):
        s = env.reset(jax.random.PRNGKey(0))
        pol = lambda st: jnp.where(use_expert, expert_action(env, st), 0.0)  # noqa: E731
        s, tr = rollout(env, pol, s)
        return s.info["success"], tr["metrics"]["phase"], tr["done"], s.info["truncation"]

    return jax.jit(jax.vmap(run))(jnp.array([True, False]))


# the first ten primitive scenes; the real kitchen's tasks: tests/test_kitchen.py, the later
# ManiSkill / PartManip ones: tests/test_new_tasks.py (MuJoCo C replays, no MJX compile each).
# MJX: one task per family (each task's env compiles on its own); its twin on the C replay.
PRIMITIVE = [n for n in tasks.all_names() if tasks.get(n).family not in task_families.FAMILIES]
ONE_PER_FAMILY = list({tasks.get(n).family: n for n in reversed(PRIMITIVE)}.values())
TWINS = [n for n in PRIMITIVE if n not in ONE_PER_FAMILY]


@pytest.mark.parametrize("name", TWINS)
def test_twin_expert_succeeds_idle_does_not_on_the_cpu_replay(name):
    expert_and_idle(envs.make(name))  # asserts the expert succeeds and do-nothing does not


@pytest.mark.parametrize("name", ONE_PER_FAMILY)
def test_expert_succeeds_idle_does_not(name):
    env = envs.make(name)
    success, phase, done, trunc = map(np.asarray, _expert_vs_idle(env))
    assert success[0] == 1.0, f"{name}: scripted expert failed"
    assert success[1] == 0.0, f"{name}: do-nothing policy succeeded"
    assert phase[0].max() == 1.0 and phase[1].max() == 0.0  # only the expert attaches
    # done only at the horizon, and it is a truncation (bootstrap), not a failure
    assert done[0, :-1].sum() == 0 and done[0, -1] == 1.0 and trunc[0] == 1.0


@pytest.fixture(scope="module")
def drawer():
    env = envs.make("pull_drawer")
    return env, jax.jit(env.step), jax.jit(env.reset)


def test_observation_layout_and_time_feature(drawer):
    env, step, reset = drawer
    s = reset(jax.random.PRNGKey(0))
    assert s.obs.shape == (env.observation_size,) and s.obs.dtype == jnp.float32
    # the code's observation: proxy position, velocity, attached flag, object q and q_dot, t/T;
    # no vector to the attach point (privileged)
    assert env.observation_size == 3 + 3 + 1 + 2 + 1 and not env.config.attach_hint
    np.testing.assert_allclose(s.obs[:3], env.task.proxy_start, atol=1e-6)
    np.testing.assert_allclose(s.obs[7], env.task.init[0], atol=1e-6)  # object joint q
    assert float(s.obs[-1]) == 0.0
    for _ in range(env.episode_length):
        s = step(s, jnp.zeros(env.action_size))
    assert float(s.obs[-1]) == pytest.approx(1.0)  # t/T keeps growing to the end
    assert bool(jnp.all(jnp.isfinite(s.obs)))


def test_attach_hint_is_an_option():
    env = envs.make("pull_drawer", attach_hint=True)
    s = env.reset(jax.random.PRNGKey(0))
    assert env.observation_size == 13
    np.testing.assert_allclose(s.obs[6:9], env.nearest_attach(s.pipeline_state) - s.obs[:3])


def test_exploration_moves_target_and_force_is_limited(drawer):
    env, step, reset = drawer
    s = reset(jax.random.PRNGKey(0))
    s1 = step(s, jnp.zeros(7).at[2].set(1.0))
    dz = float(s1.info["target"][2] - s.info["target"][2])
    assert dz == pytest.approx(env.config.max_speed * env.dt, rel=1e-5)
    # Drive the expert until attached, then push with a huge action: one force rule, capped
    # at max_force sigmoid(1) (actions are clipped to [-1, 1]), along a[3:6], at the COM.
    for _ in range(40):
        s = step(s, expert_action(env, s))
        if float(s.info["phase"]) == 1.0:
            break
    assert float(s.info["phase"]) == 1.0
    s2 = step(s, jnp.array([0.0, 0.0, 0.0, 5.0, -7.0, 3.0, 9.0]))
    f = s2.pipeline_state.xfrc_applied[env.tm.object_body]
    cap = env.config.max_force * float(jax.nn.sigmoid(1.0))
    np.testing.assert_allclose(float(jnp.linalg.norm(f[:3])), cap, rtol=1e-5)
    np.testing.assert_allclose(f[:3] / cap, np.array([1.0, -1.0, 1.0]) / np.sqrt(3), rtol=1e-5)
    assert float(jnp.abs(f[3:]).max()) == 0.0  # no torque: applied at the centre of mass
    # The attached proxy is parked out of the scene; the target reports the attach point.
    from ag2jax.envs.proxy_env import PARK_HEIGHT

    park_z = env.task.workspace[1][2] + PARK_HEIGHT
    assert float(env.proxy_pos(s2.pipeline_state)[2]) == pytest.approx(park_z)
    c = env.attach_world(s2.pipeline_state)[s2.info["attach_idx"]]
    np.testing.assert_allclose(s2.info["target"], c, atol=1e-5)


def test_interactable_radius_is_configurable():
    near = envs.make("pull_drawer", interact_radius=0.2)  # Ag2Manip's code
    far = envs.make("pull_drawer")  # the default: the paper's text, 0.10 m

    def attach_step(env):
        s = env.reset(jax.random.PRNGKey(0))
        _, tr = rollout(env, lambda st: expert_action(env, st), s, steps=30)
        return int(np.argmax(np.asarray(tr["metrics"]["phase"]) > 0.5))

    assert attach_step(near) < attach_step(far)
    with pytest.raises(ValueError, match="unknown ProxyEnvConfig field"):
        envs.make("pull_drawer", radius=0.2)


def test_nan_resets_only_that_env(drawer):
    env, _, _ = drawer
    s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 3))
    bad_qvel = s.pipeline_state.qvel.at[1, env.tm.object_dadr].set(jnp.nan)
    s = s.replace(pipeline_state=s.pipeline_state.replace(qvel=bad_qvel))
    s2 = jax.jit(jax.vmap(env.step))(s, jnp.ones((3, env.action_size)))
    np.testing.assert_array_equal(np.asarray(s2.metrics["nan_reset"]), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(np.asarray(s2.done), [0.0, 1.0, 0.0])
    assert bool(jnp.all(jnp.isfinite(s2.obs))) and bool(
        jnp.all(jnp.isfinite(s2.pipeline_state.qpos))
    )
    assert int(s2.info["step"][1]) == 0 and int(s2.info["step"][0]) == 1


def test_proxy_stops_at_a_closed_door():
    """The 2 cm sphere collides with the scene: pushed into the closed cabinet door for 40
    steps (its target ends behind the door), it stays in front of the door's surface and the
    door, at its joint limit, stays shut. It does not attach (the handle is > 0.1 m away)."""
    from ag2jax.tasks.model import PROXY_RADIUS

    env = envs.make("open_door")
    p = env.task.params
    front = p.center[1] - p.half[1] - 2 * p.panel  # world y of the door's outer face
    s0 = env.reset(jax.random.PRNGKey(0))
    s, _ = jax.jit(lambda s: rollout(env, lambda st: jnp.zeros(7).at[1].set(1.0), s, steps=40))(s0)
    y = float(env.proxy_pos(s.pipeline_state)[1])
    assert float(s.info["target"][1]) > front + 0.3  # the servo target is behind the door
    assert float(s.info["phase"]) == 0.0
    assert front - PROXY_RADIUS - 0.05 < y < front - PROXY_RADIUS + 0.01, y
    assert abs(float(env.object_state(s.pipeline_state)[0])) < 0.02  # still shut


def test_expert_succeeds_on_a_held_out_variant():
    """A variant (sizes, placement, colours, cameras perturbed; band unchanged) stays solvable:
    the scripted expert succeeds and doing nothing does not (all 20 variants 0-1 of the 10
    tasks: benchmarks/results/README.md, tenth session; one here for CI time)."""
    env = envs.make(tasks.variant("open_door", 1))
    success, phase, _, _ = map(np.asarray, _expert_vs_idle(env))
    assert success.tolist() == [1.0, 0.0] and phase[0].max() == 1.0
