"""Goal images: the task's object in its goal state, rendered without the agent; and loading
a user-supplied goal image (PNG/JPG) at the rollout's resolution."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

import cv2
import jax
import numpy as np

from ag2jax.io import write_png
from ag2jax.render.raycast import RenderConfig
from ag2jax.tasks.config import CAMERA_NAMES
from ag2jax.tasks.model import goal_qpos

if TYPE_CHECKING:
    from ag2jax.envs.base import TaskEnv


def render_goal(env: TaskEnv, camera: str, cfg: RenderConfig = RenderConfig()) -> np.ndarray:
    """uint8 [H, W, 3] image of ``env``'s task at its goal state from ``camera`` (agent hidden)."""
    cam = env.task.camera(camera)
    if cfg.show_agent:
        raise ValueError(
            "goal images never show the agent; use a RenderConfig with show_agent=False"
        )
    d = env.state_at(goal_qpos(env.task, env.tm))
    return np.asarray(jax.jit(lambda dd: env.renderer(cfg).render(dd, cam).rgb)(d))


def save_goal_images(
    env: TaskEnv,
    out_dir: str | os.PathLike,
    cameras: Sequence[str] = CAMERA_NAMES,
    cfg: RenderConfig = RenderConfig(),
    overwrite: bool = False,
) -> dict[str, pathlib.Path]:
    """Renders and saves ``goal_<camera>.png`` for each camera under ``out_dir``."""
    out_dir = pathlib.Path(out_dir)
    return {
        cam: write_png(out_dir / f"goal_{cam}.png", render_goal(env, cam, cfg), overwrite=overwrite)
        for cam in cameras
    }


def load_goal_image(path: str | os.PathLike, size: int | tuple[int, int]) -> np.ndarray:
    """Reads a PNG/JPG as RGB uint8 resized to ``size`` (int: square; or (height, width))."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"goal image {path} does not exist")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"goal image {path} could not be read as an image (PNG/JPG expected)")
    h, w = (size, size) if isinstance(size, int) else size
    if img.shape[:2] != (h, w):
        interp = cv2.INTER_AREA if img.shape[0] > h else cv2.INTER_LINEAR
        img = cv2.resize(img, (w, h), interpolation=interp)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
