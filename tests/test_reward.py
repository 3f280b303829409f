"""Shaped visual reward: formula values, sign, modes, compat shim, wrapper truncation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ag2jax.config import REWARD_MODES, check_reward_mode
from ag2jax.envs import OracleReward
from ag2jax.rl import compat
from ag2jax.rl.reward import make_reward, shaped_reward


def test_shaped_reward_values():
    beta = -10.0
    # no change -> 0; closer to the goal (S > beta) amplified by 1 + alpha
    assert float(shaped_reward(-10.0, beta)) == pytest.approx(0.0, abs=1e-7)
    assert float(shaped_reward(-8.0, beta, alpha=3.0)) == pytest.approx(
        np.exp(4 * 0.2) - 1, rel=1e-5
    )
    assert float(shaped_reward(-12.0, beta, alpha=3.0)) == pytest.approx(np.exp(-0.2) - 1, rel=1e-5)
    assert float(shaped_reward(0.0, beta, alpha=0.0)) == pytest.approx(np.e - 1, rel=1e-5)
    # |beta| (not beta): dividing by the negative beta would flip the sign
    assert float(shaped_reward(-8.0, beta)) > 0 > float(shaped_reward(-12.0, beta))
    # |beta| floor: float noise on a degenerate (near-constant) encoder stays ~0
    assert abs(float(shaped_reward(-2.73e-6, -2.90e-6, eps=1e-3))) < 1e-3


def test_shaped_reward_monotone_and_bounded():
    s = jnp.linspace(-20.0, 0.0, 101)
    r = shaped_reward(s, jnp.full_like(s, -10.0))
    assert bool(jnp.all(jnp.diff(r) > 0))  # closer to the goal -> larger reward
    assert bool(jnp.all(r > -1.0))
    r2 = jax.jit(jax.vmap(shaped_reward, (0, 0, None)))(s, jnp.full_like(s, -5.0), 3.0)
    assert r2.shape == s.shape and bool(jnp.all(jnp.isfinite(r2)))


def test_reward_modes_and_errors():
    assert REWARD_MODES == ("shaped", "similarity", "oracle")
    with pytest.raises(ValueError, match="valid"):
        check_reward_mode("dense")
    with pytest.raises(ValueError, match="unknown reward mode 'dense'"):
        make_reward("dense")
    with pytest.raises(ValueError, match="needs an encoder"):
        make_reward("shaped")
    assert isinstance(make_reward("oracle"), OracleReward)


def test_oracle_reward_is_dense():
    from ag2jax.envs import ProxyEnv

    env = ProxyEnv("pull_drawer", reward=OracleReward())
    s = env.reset(jax.random.PRNGKey(0))
    r, _ = env.reward_fn(env, s.pipeline_state, s.info)
    assert 0.0 < float(r) < 0.5  # reach term only: the drawer has not moved
    assert isinstance(ProxyEnv("pull_drawer").reward_fn, OracleReward)  # the one default
    with pytest.raises(AttributeError):  # built whole: the reward is never swapped afterwards
        env.reward_fn = OracleReward()


def test_device_put_replicated_compat():
    devs = jax.local_devices()[:1]
    tree = {"a": jnp.arange(3.0), "b": jnp.ones((2, 2), jnp.int32)}
    out = compat.device_put_replicated(tree, devs)
    assert out["a"].shape == (1, 3) and out["b"].shape == (1, 2, 2)
    np.testing.assert_array_equal(out["a"][0], tree["a"])
    had = hasattr(jax, "device_put_replicated")
    assert compat.install() is (not had)
    assert hasattr(jax, "device_put_replicated")
    with pytest.raises(ValueError):
        compat.device_put_replicated(tree, [])


def test_wrapper_truncates_and_resets_whole_state():
    from ag2jax.envs import ProxyEnv
    from ag2jax.rl.wrappers import wrap_for_training

    env = ProxyEnv("pull_drawer")
    w = wrap_for_training(env, episode_length=env.episode_length)
    st = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    step = jax.jit(w.step)
    act = jnp.ones((2, env.action_size))
    dones, truncs = [], []
    for _ in range(env.episode_length):
        st = step(st, act)
        dones.append(np.asarray(st.done))
        truncs.append(np.asarray(st.info["truncation"]))
    assert np.all(dones[-1] == 1) and np.all(truncs[-1] == 1)  # horizon: truncation, bootstrap
    assert np.all(np.stack(dones[:-1]) == 0)
    assert np.all(np.asarray(st.info["step"]) == 0)  # env info reset, not just obs
    np.testing.assert_allclose(
        np.asarray(st.info["target"]), np.broadcast_to(env.task.proxy_start, (2, 3))
    )
    assert np.all(np.asarray(st.info["steps"]) == env.episode_length)
    with pytest.raises(ValueError, match="action_repeat"):
        wrap_for_training(env, action_repeat=2)
