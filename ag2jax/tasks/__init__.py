"""Task registry: ``ag2jax.tasks.get(name)``, ``ag2jax.tasks.names()`` and held-out
variants ``ag2jax.tasks.variant(name, seed)`` (`ag2jax.tasks.variants`); a user's own task
from a file: ``ag2jax.tasks.load_task(path)``, also ``get('path/to/task.json')``
(`ag2jax.tasks.user_tasks`)."""

from ag2jax.tasks.config import CAMERA_NAMES, AttachSpec, Camera, TaskConfig
from ag2jax.tasks.registry import all_names, names
from ag2jax.tasks.user_tasks import get, load_task
from ag2jax.tasks.variants import variant

__all__ = [
    "CAMERA_NAMES",
    "AttachSpec",
    "Camera",
    "TaskConfig",
    "all_names",
    "get",
    "load_task",
    "names",
    "variant",
]
