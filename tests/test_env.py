"""Proxy-agent env: scripted expert succeeds on every task, idle policy does not; phases,
forces, termination/truncation and the NaN guard."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ag2jax import envs, tasks
from ag2jax.envs.expert import expert_action
from ag2jax.envs.rollout import rollout


def _expert_vs_idle(env):
    """One compile: a batch of two episodes, [expert, do-nothing]."""

    def run(use_expert):
        s = env.reset(jax.random.PRNGKey(0))
        pol = lambda st: jnp.where(use_expert, expert_action(env, st), 0.0)  # noqa: E731
        s, tr = rollout(env, pol, s)
        return s.info["success"], tr["metrics"]["phase"], tr["done"], s.info["truncation"]

    return jax.jit(jax.vmap(run))(jnp.array([True, False]))


@pytest.mark.parametrize("name", tasks.names())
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
    np.testing.assert_allclose(s.obs[:3], env.task.proxy_start, atol=1e-6)
    assert float(s.obs[-1]) == 0.0
    for _ in range(env.episode_length):
        s = step(s, jnp.zeros(3))
    assert float(s.obs[-1]) == pytest.approx(1.0)  # t/T keeps growing to the end
    assert bool(jnp.all(jnp.isfinite(s.obs)))


def test_exploration_moves_target_and_force_is_limited(drawer):
    env, step, reset = drawer
    s = reset(jax.random.PRNGKey(0))
    s1 = step(s, jnp.array([0.0, 0.0, 1.0]))
    dz = float(s1.info["target"][2] - s.info["target"][2])
    assert dz == pytest.approx(env.config.max_speed * env.dt, rel=1e-5)
    # Drive the expert until attached, then push with a huge action: force is capped.
    for _ in range(40):
        s = step(s, expert_action(env, s))
        if float(s.info["phase"]) == 1.0:
            break
    assert float(s.info["phase"]) == 1.0
    s2 = step(s, jnp.array([5.0, -7.0, 3.0]))
    f = s2.pipeline_state.xfrc_applied[env.tm.object_body, :3]
    assert float(jnp.linalg.norm(f)) <= env.max_force * (1 + 1e-5)
    # The proxy rides along with its attach point.
    c = env.attach_world(s2.pipeline_state)[s2.info["attach_idx"]]
    np.testing.assert_allclose(env.proxy_pos(s2.pipeline_state), c, atol=1e-5)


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
    s2 = jax.jit(jax.vmap(env.step))(s, jnp.ones((3, 3)))
    np.testing.assert_array_equal(np.asarray(s2.metrics["nan_reset"]), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(np.asarray(s2.done), [0.0, 1.0, 0.0])
    assert bool(jnp.all(jnp.isfinite(s2.obs))) and bool(
        jnp.all(jnp.isfinite(s2.pipeline_state.qpos))
    )
    assert int(s2.info["step"][1]) == 0 and int(s2.info["step"][0]) == 1
