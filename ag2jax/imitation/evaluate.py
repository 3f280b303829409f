"""Closed-loop evaluation of a learned policy: successes out of K episodes.

Episode j of evaluation seed s starts the arm at q_ready + dq_0 with
dq_0 ~ N(0, start_std^2) from ``numpy.random.default_rng(EVAL_SEED_BASE + 1000 s + j)`` (never a
demonstration's start), runs the deterministic policy a_t = pi(f(o_t), p_t) on the
robot-visible frame o_t for the whole horizon and counts a success when the env's latched
success flag is set (the task's success band was entered at some step).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.imitation.demos import record
from ag2jax.imitation.features import FrozenEncoder
from ag2jax.imitation.policy import Policy
from ag2jax.imitation.robot import ImitationRobot

EVAL_SEED_BASE = 10_000


def eval_starts(episodes: int, seed: int, start_std: float) -> np.ndarray:
    """dq_0 [K, 7] of the module docstring."""
    return np.stack(
        [
            np.random.default_rng(EVAL_SEED_BASE + 1000 * seed + j).normal(0.0, start_std, 7)
            for j in range(episodes)
        ]
    )


@functools.cache
def _act_fn(hidden: tuple[int, ...]):
    """The jitted deterministic policy; the normalisation is an argument (one program for
    every policy of a shape)."""

    def act(norm, params, z, prop):
        return Policy(norm[0], norm[1], hidden).apply(params, jnp.concatenate([z, prop], -1))

    return jax.jit(act)


def evaluate(
    robot: ImitationRobot,
    encoder: FrozenEncoder,
    policy: Policy,
    params: dict,
    episodes: int,
    seed: int,
    start_std: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(latched success [K], final task progress [K]) of ``episodes`` evaluation episodes."""
    act = _act_fn(tuple(policy.hidden))
    norm = (jnp.asarray(policy.mean), jnp.asarray(policy.std))

    def pol(t, s, o):
        prop, vis, _ = o
        return act(norm, params, jnp.asarray(encoder(np.asarray(vis))), prop)

    states = robot.starts(eval_starts(episodes, seed, start_std))
    final, (_, _, _, prog, _) = record(robot, pol, states, robot.horizon)
    return np.asarray(final.info["success"]) > 0.5, prog[-1]
