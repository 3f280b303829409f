"""Task registry: ``ag2jax.tasks.get(name)``, ``ag2jax.tasks.names()`` and held-out
variants ``ag2jax.tasks.variant(name, seed)`` (`ag2jax.tasks.variants`)."""

from ag2jax.tasks.config import CAMERA_NAMES, AttachSpec, Camera, TaskConfig
from ag2jax.tasks.registry import all_names, get, names
from ag2jax.tasks.variants import variant

__all__ = [
    "CAMERA_NAMES",
    "AttachSpec",
    "Camera",
    "TaskConfig",
    "all_names",
    "get",
    "names",
    "variant",
]
