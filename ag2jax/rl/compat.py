"""JAX compatibility shim for brax 0.14.2's PPO.

brax 0.14.2 (``brax.training.agents.ppo.train``) calls ``jax.device_put_replicated``, which
JAX removed in 0.10. :func:`device_put_replicated` re-defines it with ``jax.device_put`` and a
``NamedSharding``; :func:`install` puts it on the ``jax`` module only when it is missing, so a
JAX that still has the original keeps it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

# brax's pmap axis name (brax.training.agents.ppo.train._PMAP_AXIS_NAME). pmap outputs are laid
# out on a mesh with this axis name; using the same name makes the replicated training state's
# sharding identical to that of later pmap outputs, so the pmapped epoch compiles only once.
PMAP_AXIS = "i"


def device_put_replicated(x: Any, devices: Sequence[jax.Device], axis_name: str = PMAP_AXIS) -> Any:
    """Replicates pytree ``x`` over ``devices`` with a new leading device axis.

    Every leaf ``a`` becomes ``stack([a] * len(devices))`` of shape ``[D, *a.shape]``, laid out
    with one slice per device (``NamedSharding(Mesh(devices, (axis_name,)), P(axis_name))``),
    which is what ``jax.pmap`` expects as a replicated input.
    """
    devices = list(devices)
    if not devices:
        raise ValueError("device_put_replicated: need at least one device")
    sharding = NamedSharding(Mesh(np.asarray(devices), (axis_name,)), PartitionSpec(axis_name))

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
