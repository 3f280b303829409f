"""PPO's networks and the policy function of a network, one object each per network.

brax's policy and value MLPs (``ag2jax.rl.ppo.network_factory``, as ``ppo.train`` builds
them) depend only on the observation size, the action size and the network settings of the
PPO config, so :func:`make_network` builds one object per (sizes, config) and
:func:`make_policy` one ``make_policy(params, deterministic)`` function per network: a
program kept per policy function (``ag2jax.eval.policy``) is then found again by a later
run of the same network. The params the policy function takes are brax's
``(normaliser, policy, value)``; :func:`inference_params_shapes` gives their shapes from the
networks alone.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs.base import Env
from brax.training import types
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import networks as ppo_networks

from ag2jax.config import PPOConfig
from ag2jax.rl import hyper
from ag2jax.rl.ppo import network_factory


def make_network(env: Env, cfg: PPOConfig) -> ppo_networks.PPONetworks:
    """brax's policy and value MLPs for ``env`` (``ppo.network_factory``, same as ``run_ppo``),
    one object per (observation size, action size, ``cfg``)."""
    return _networks(env.observation_size, env.action_size, cfg)


def make_policy(env: Env, cfg: PPOConfig) -> Callable[..., types.Policy]:
    """brax's ``make_policy(inference_params, deterministic)`` for ``env``'s network under
    ``cfg``: one function object per network (the shape-free hyper-parameters do not count:
    ``hyper.program_config``)."""
    return _policy(env.observation_size, env.action_size, hyper.program_config(cfg))


def inference_params_shapes(env: Env, cfg: PPOConfig) -> Any:
    """``jax.ShapeDtypeStruct``s of a run's ``(normaliser, policy, value)`` params, from the
    networks alone: nothing of ``env`` is traced (so this is safe on a thread beside one
    tracing ``env``)."""
    net = make_network(env, hyper.program_config(cfg))
    spec = specs.Array((env.observation_size,), jnp.float32)

    def params(key: jax.Array) -> tuple[Any, Any, Any]:
        kp, kv = jax.random.split(key)
        norm = running_statistics.init_state(spec)
        return strip_weak_type((norm, net.policy_network.init(kp), net.value_network.init(kv)))

    return jax.eval_shape(params, jax.random.PRNGKey(0))


def strip_weak_type(tree: Any) -> Any:
    """Leaves as arrays of their dtype without weak type (brax's ``_strip_weak_type``): a
    program's output then has its input's types (the trainer's epoch compiles once), and
    shapes derived here are those of the trainer's params."""
    return jax.tree.map(lambda x: jnp.asarray(x).astype(jnp.asarray(x).dtype), tree)


@functools.lru_cache(maxsize=8)
def _networks(obs_size: Any, action_size: int, cfg: PPOConfig) -> ppo_networks.PPONetworks:
    normalize = running_statistics.normalize if cfg.normalize_observations else _identity
    return network_factory(cfg)(obs_size, action_size, preprocess_observations_fn=normalize)


@functools.lru_cache(maxsize=8)
def _policy(obs_size: Any, action_size: int, cfg: PPOConfig) -> Callable[..., types.Policy]:
    return ppo_networks.make_inference_fn(_networks(obs_size, action_size, cfg))


def _identity(x, _):
    return x
