"""JAX compatibility shim for brax 0.14.2's PPO.

brax 0.14.2 (``brax.training.agents.ppo.train``) calls ``jax.device_put_replicated``, which
JAX removed in 0.10. :func:`device_put_replicated` re-defines it with ``jax.device_put`` and a
``NamedSharding``; :func:`install` puts it on the ``jax`` module only when it is missing, so a
JAX that still has the original keeps it.
"""

from __future__ import annotations

from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def device_put_replicated(x: Any, devices: Sequence[jax.Device]) -> Any:
    """Replicates pytree ``x`` over ``devices`` with a new leading device axis.

    Every leaf ``a`` becomes ``stack([a] * len(devices))`` of shape ``[D, *a.shape]``, laid out
    with one slice per device (``NamedSharding(Mesh(devices, ('d',)), P('d'))``), which is what
    ``jax.pmap`` expects as a replicated input.
    """
    devices = list(devices)
    if not devices:
        raise ValueError("device_put_replicated: need at least one device")
    sharding = NamedSharding(Mesh(np.asarray(devices), ("d",)), PartitionSpec("d"))

    def put(a):
        a = jnp.asarray(a)
        return jax.device_put(jnp.broadcast_to(a[None], (len(devices), *a.shape)), sharding)

    return jax.tree.map(put, x)


def install() -> bool:
    """Defines ``jax.device_put_replicated`` if this JAX lacks it; returns whether it did."""
    if hasattr(jax, "device_put_replicated"):
        return False
    jax.device_put_replicated = device_put_replicated
    return True
