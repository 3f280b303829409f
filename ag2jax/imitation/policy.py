"""The image-conditioned policy: frozen-encoder features of the robot-camera frame and the
proprioception in, an 8-D joint-delta action out.

    x      = [ (z - mu_z) / sd_z ,  (p - mu_p) / sd_p ]       (statistics of the training set)
    pi(x)  = tanh(W_3 relu(W_2 relu(W_1 x + b_1) + b_2) + b_3)  in [-1, 1]^8

z: the frozen encoder's embedding of the robot-visible frame, p: the 18 proprioceptive values
of `ag2jax.imitation.robot`. Deterministic: evaluation takes a = pi(x).
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

ACTION_SIZE = 8


class _MLP(nn.Module):
    hidden: tuple[int, ...]

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for h in self.hidden:
            x = nn.relu(nn.Dense(h)(x))
        return jnp.tanh(nn.Dense(ACTION_SIZE)(x))


@dataclasses.dataclass(frozen=True, eq=False)
class Policy:
    """The MLP of the module docstring with its input normalisation (``mean``, ``std`` [F])."""

    mean: np.ndarray
    std: np.ndarray
    hidden: tuple[int, ...] = (256, 256)

    @classmethod
    def for_inputs(cls, x: np.ndarray, hidden: tuple[int, ...] = (256, 256)) -> Policy:
        """A policy normalising with the statistics of its training inputs ``x`` [M, F]."""
        x = np.asarray(x, np.float64)
        return cls(x.mean(0).astype(np.float32), (x.std(0) + 1e-6).astype(np.float32), hidden)

    @property
    def net(self) -> _MLP:
        return _MLP(tuple(self.hidden))

    def init(self, key: jax.Array) -> dict:
        return self.net.init(key, jnp.zeros((1, len(self.mean)), jnp.float32))

    def apply(self, params: dict, x: jax.Array) -> jax.Array:
        """Actions [..., 8] for raw inputs ``x`` [..., F]."""
        return self.net.apply(params, (x - self.mean) / self.std)


def inputs(z: np.ndarray, proprio: np.ndarray) -> np.ndarray:
    """The raw policy input [..., D + 18]: embedding and proprioception side by side."""
    return np.concatenate([np.asarray(z, np.float32), np.asarray(proprio, np.float32)], -1)
