"""Advantage-weighted regression (Peng et al. 2019) with the encoder's goal similarity as the
advantage, and plain behaviour cloning as its uniform-weight special case.

For transition t of a demonstration (frames o_t, o_{t+1}; goal image o_g; frozen encoder f):

    S(z, z_g) = -|| z - z_g ||_2                           (negative L2 distance)
    A_t       = S(z_{t+1}, z_g) - S(z_t, z_g)             (progress towards the goal)
    A^_t      = A_t / max(std_D(A), 1e-6 mean_D |S|)      (std over every transition of the
                                                            task's dataset D: one scale per
                                                            (encoder, task), so one
                                                            temperature serves every encoder;
                                                            the floor keeps the float noise of
                                                            an encoder whose embeddings do not
                                                            change from becoming weights)
    w_t       = min(exp(A^_t / tau), w_max) / mean_D(min(exp(A^ / tau), w_max))

with tau = :data:`TEMPERATURE` and w_max = :data:`MAX_WEIGHT` for every encoder. The policy pi
(deterministic, `ag2jax.imitation.policy`) minimises the weighted regression loss, the
log-likelihood of a unit-variance Gaussian up to constants:

    L_AWR(theta) = mean_t w_t || pi_theta(x_t) - a_t ||^2
    L_BC(theta)  = mean_t     || pi_theta(x_t) - a_t ||^2

so w = 1 is behaviour cloning. Training is a pure function: ``TrainState`` in, ``TrainState``
out, ``steps`` Adam updates on minibatches drawn uniformly with replacement, one jitted scan.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ag2jax.imitation.policy import Policy

TEMPERATURE = 1.0
MAX_WEIGHT = 20.0


def similarity(z: np.ndarray, z_goal: np.ndarray) -> np.ndarray:
    """S = -||z - z_g||_2 over the last axis."""
    return -np.linalg.norm(np.asarray(z) - np.asarray(z_goal), axis=-1)


def advantages(z: np.ndarray, z_goal: np.ndarray) -> tuple[np.ndarray, float]:
    """(A_t = S(z_{t+1}) - S(z_t) [N, T], mean |S|) for embeddings ``z`` [N, T+1, D]."""
    s = similarity(z, z_goal)
    return s[:, 1:] - s[:, :-1], float(np.mean(np.abs(s)))


def awr_weights(
    adv: np.ndarray,
    sim_scale: float,
    temperature: float = TEMPERATURE,
    max_weight: float = MAX_WEIGHT,
) -> np.ndarray:
    """w_t of the module docstring (same shape as ``adv``, mean 1); ``sim_scale``: mean_D |S|."""
    if temperature <= 0 or max_weight <= 0:
        raise ValueError(f"temperature and max_weight must be > 0, got {temperature}, {max_weight}")
    a = np.asarray(adv, np.float64)
    scale = max(a.std(), 1e-6 * float(sim_scale), 1e-12)
    w = np.minimum(np.exp(a / scale / temperature), max_weight)
    return (w / w.mean()).astype(np.float32)


class TrainState(NamedTuple):
    params: dict
    opt_state: optax.OptState
    step: jax.Array


def bc_loss(policy: Policy, params: dict, x: jax.Array, a: jax.Array) -> jax.Array:
    """L_BC on a minibatch: mean squared action error."""
    return jnp.mean(jnp.sum(jnp.square(policy.apply(params, x) - a), -1))


def awr_loss(policy: Policy, params: dict, x: jax.Array, a: jax.Array, w: jax.Array) -> jax.Array:
    """L_AWR on a minibatch: the squared action error weighted by ``w``."""
    return jnp.mean(w * jnp.sum(jnp.square(policy.apply(params, x) - a), -1))


def init_state(policy: Policy, opt: optax.GradientTransformation, key: jax.Array) -> TrainState:
    params = policy.init(key)
    return TrainState(params, opt.init(params), jnp.zeros((), jnp.int32))


def train(
    policy: Policy,
    opt: optax.GradientTransformation,
    state: TrainState,
    x: jax.Array,
    a: jax.Array,
    w: jax.Array | None,
    key: jax.Array,
    steps: int,
    batch: int,
) -> tuple[TrainState, jax.Array]:
    """``steps`` updates of L_AWR (``w`` [M]) or, with ``w=None``, of L_BC on the transitions
    ``x`` [M, F], ``a`` [M, 8]; returns the new state and the loss per step [steps]."""
    m = x.shape[0]

    def loss(params, idx):
        if w is None:
            return bc_loss(policy, params, x[idx], a[idx])
        return awr_loss(policy, params, x[idx], a[idx], w[idx])

    def body(s: TrainState, k):
        idx = jax.random.randint(k, (batch,), 0, m)
        value, grads = jax.value_and_grad(loss)(s.params, idx)
        updates, opt_state = opt.update(grads, s.opt_state, s.params)
        return TrainState(optax.apply_updates(s.params, updates), opt_state, s.step + 1), value

    return jax.lax.scan(body, state, jax.random.split(key, steps))


def fit(
    policy: Policy,
    x: np.ndarray,
    a: np.ndarray,
    w: np.ndarray | None,
    seed: int,
    steps: int,
    batch: int = 256,
    lr: float = 1e-3,
) -> tuple[dict, np.ndarray]:
    """A fresh policy trained by :func:`train` (Adam, ``lr``): (params, loss per step). The
    input normalisation enters the program as an argument: one compilation serves every
    policy of a shape (each encoder's and seed's)."""
    k_init, k_train = jax.random.split(jax.random.PRNGKey(seed))
    run, opt = _fit_fn(tuple(policy.hidden), steps, batch, lr, w is not None)
    state = init_state(policy, opt, k_init)
    wj = None if w is None else jnp.asarray(w, jnp.float32)
    norm = (jnp.asarray(policy.mean), jnp.asarray(policy.std))
    state, losses = run(norm, state, jnp.asarray(x), jnp.asarray(a), wj, k_train)
    return state.params, np.asarray(losses)


@functools.cache
def _fit_fn(
    hidden: tuple[int, ...], steps: int, batch: int, lr: float, weighted: bool
) -> tuple[Callable, optax.GradientTransformation]:
    opt = optax.adam(lr)

    def run(norm, s, x, a, w, k):
        policy = Policy(norm[0], norm[1], hidden)
        return train(policy, opt, s, x, a, w if weighted else None, k, steps, batch)

    return jax.jit(run), opt
