"""PPO's shape-free hyper-parameters as arrays: inputs of the compiled programs, not constants.

The learning rate, entropy cost, discount, GAE lambda, clipping epsilon and reward scaling
enter PPO only as scalars in arithmetic:

    L = -E[min(rho A, clip(rho, 1 - eps, 1 + eps) A)] + c_v E[(V - G)^2] - c_H E[H(pi)],
    A, G from GAE(gamma, lambda) on r * reward_scaling,    theta <- theta - lr * Adam(grad L)

so a program traced with them as float32 arguments computes what one with them baked in
computes, and runs that differ only in these values (a sweep, or a table's rows with other
PPO settings of the same sizes) share one executable. :func:`values` gives the arrays of a
config; :func:`program_config` the config with those fields at their defaults, which is what
identifies a compiled program (sizes, network, normalisation, gradient clipping stay part of
it: they change shapes or the optimizer's structure).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import optax
from brax.training import gradients
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks

from ag2jax.config import PPOConfig

FIELDS = (
    "learning_rate",
    "entropy_cost",
    "discounting",
    "gae_lambda",
    "clipping_epsilon",
    "reward_scaling",
)
Hyper = dict[str, jax.Array]


def values(cfg: PPOConfig) -> Hyper:
    """``cfg``'s shape-free hyper-parameters as float32 scalars (the programs' argument)."""
    return {f: jnp.float32(getattr(cfg, f)) for f in FIELDS}


def program_config(cfg: PPOConfig) -> PPOConfig:
    """``cfg`` with :data:`FIELDS` at their defaults: equal for configs whose programs are
    the same executable."""
    defaults = {f.name: f.default for f in dataclasses.fields(PPOConfig) if f.name in FIELDS}
    return dataclasses.replace(cfg, **defaults)


def make_optimizer(
    cfg: PPOConfig, learning_rate: float | jax.Array | None = None
) -> optax.GradientTransformation:
    """Adam at ``learning_rate`` (default ``cfg.learning_rate``; an array inside a traced
    program) after global-norm clipping to ``cfg.max_grad_norm`` (none when it is None), as
    brax's ``ppo.train`` builds it. The state's structure does not depend on the rate."""
    lr = cfg.learning_rate if learning_rate is None else learning_rate
    adam = optax.adam(learning_rate=lr)
    if cfg.max_grad_norm is None:
        return adam
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), adam)


def ppo_update(net: ppo_networks.PPONetworks, cfg: PPOConfig, hp: Hyper) -> Callable:
    """brax's PPO loss (advantages normalised) and its optax step at the hyper-parameters
    ``hp``: ``update(params, normalizer_params, data, key, optimizer_state=...) -> ((loss,
    metrics), params, optimizer_state)``, as ``gradients.gradient_update_fn`` returns it."""
    loss_fn = functools.partial(
        ppo_losses.compute_ppo_loss,
        ppo_network=net,
        entropy_cost=hp["entropy_cost"],
        discounting=hp["discounting"],
        reward_scaling=hp["reward_scaling"],
        gae_lambda=hp["gae_lambda"],
        clipping_epsilon=hp["clipping_epsilon"],
        normalize_advantage=True,
    )
    return gradients.gradient_update_fn(
        loss_fn, make_optimizer(cfg, hp["learning_rate"]), pmap_axis_name=None, has_aux=True
    )
