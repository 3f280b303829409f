"""Jit-able camera rendering (agent hidden by default) and goal images."""

from ag2jax.render.raycast import Frame, RayRenderer, RenderConfig
from ag2jax.render.view import CameraView

__all__ = ["CameraView", "Frame", "RayRenderer", "RenderConfig"]
