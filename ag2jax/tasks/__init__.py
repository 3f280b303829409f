"""Task registry: ``ag2jax.tasks.get(name)`` and ``ag2jax.tasks.names()``."""

from ag2jax.tasks.config import CAMERA_NAMES, AttachSpec, Camera, TaskConfig
from ag2jax.tasks.registry import get, names

__all__ = ["CAMERA_NAMES", "AttachSpec", "Camera", "TaskConfig", "get", "names"]
