"""Jit-able camera rendering (agent hidden by default) and goal images."""

from ag2jax.render.raycast import Frame, RayRenderer, RenderConfig, make_renderer

__all__ = ["Frame", "RayRenderer", "RenderConfig", "make_renderer"]
