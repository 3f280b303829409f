"""Goal images: the task's object in its goal state (or another object state a user gives),
rendered without the agent; and loading a user-supplied goal image (PNG/JPG) at the rollout's
resolution.

A user's goal image is read as RGB (truncation checked first, ``ag2jax.io.read_image_rgb``)
and resized to the rollout size with :data:`cv2.INTER_AREA` when it shrinks (averages the
pixels a target pixel covers, no aliasing) and :data:`cv2.INTER_LINEAR` when it grows; an image
of another aspect ratio is stretched to the square, and the record says so.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

import cv2
import jax
import numpy as np

from ag2jax.io import file_sha256, read_image_rgb, write_png
from ag2jax.render.raycast import RenderConfig
from ag2jax.tasks.config import CAMERA_NAMES, TaskConfig
from ag2jax.tasks.model import compile_task, goal_qpos

if TYPE_CHECKING:
    from ag2jax.envs.base import TaskEnv


def render_goal(
    env: TaskEnv,
    camera: str,
    cfg: RenderConfig = RenderConfig(),
    state: Sequence[float] | None = None,
) -> np.ndarray:
    """uint8 [H, W, 3] image of ``env``'s task at its goal state from ``camera`` (agent hidden);
    ``state``: another object state to show instead (see :func:`check_goal_state`)."""
    cam = env.task.camera(camera)
    if cfg.show_agent:
        raise ValueError(
            "goal images never show the agent; use a RenderConfig with show_agent=False"
        )
    d = env.state_at(goal_qpos(env.task, env.tm) if state is None else state_qpos(env, state))
    return np.asarray(jax.jit(lambda dd: env.renderer(cfg).render(dd, cam).rgb)(d))


def state_qpos(env: TaskEnv, state: Sequence[float]) -> np.ndarray:
    """qpos with the object at ``state`` (joint position, or the free body's position; the
    proxy where it starts: it is not rendered)."""
    state = check_goal_state(env.task, state)
    q = env.tm.qpos0.copy()
    q[env.tm.object_qadr : env.tm.object_qadr + len(state)] = state
    return q


def object_state_bounds(task: TaskConfig) -> tuple[np.ndarray, np.ndarray, str]:
    """(low, high, what) of the object states of ``task``: its joint's range for joint tasks,
    the task workspace for a free body's position."""
    if task.kind == "free":
        lo, hi = task.workspace
        return np.asarray(lo, float), np.asarray(hi, float), "the task workspace (m)"
    m, tm = compile_task(task)
    lo, hi = m.jnt_range[tm.object_joint]
    return np.array([lo]), np.array([hi]), f"the range of joint {task.object_joint!r}"


def check_goal_state(task: TaskConfig, state: Sequence[float]) -> tuple[float, ...]:
    """``state`` as a tuple when it is an object state of ``task`` (1 value, the joint
    position, for joint tasks; x, y, z of the free body for free ones) inside
    :func:`object_state_bounds`; else a ValueError naming the valid size or range."""
    from ag2jax.config.train import check_goal_state_size

    state = check_goal_state_size(task, state)
    lo, hi, what = object_state_bounds(task)
    if not np.all((lo - 1e-9 <= state) & (state <= hi + 1e-9)):
        raise ValueError(
            f"goal_state {list(state)} of task {task.name!r} is outside {what}: "
            f"[{', '.join(f'{v:g}' for v in lo)}] to [{', '.join(f'{v:g}' for v in hi)}]"
        )
    return state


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


def resize_interpolation(src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> tuple[int, str]:
    """(OpenCV flag, its name) used to resize a goal image from ``src_hw`` to ``dst_hw``:
    INTER_AREA when any side shrinks, INTER_LINEAR otherwise."""
    if src_hw[0] > dst_hw[0] or src_hw[1] > dst_hw[1]:
        return cv2.INTER_AREA, "INTER_AREA"
    return cv2.INTER_LINEAR, "INTER_LINEAR"


def read_goal_image(
    path: str | os.PathLike, size: int | tuple[int, int]
) -> tuple[np.ndarray, dict]:
    """(RGB uint8 image resized to ``size`` (int: square; or (height, width)), record): a
    user's PNG/JPG goal image and what a run keeps of it (absolute path, SHA-256, original
    size, interpolation, whether the aspect ratio changed). A bad file is one error line
    naming it (:func:`ag2jax.io.read_image_rgb`)."""
    path = pathlib.Path(path)
    img = read_image_rgb(path, "goal image")
    h, w = (size, size) if isinstance(size, int) else size
    src = tuple(int(v) for v in img.shape[:2])
    interp, interp_name = resize_interpolation(src, (h, w))
    if src != (h, w):
        img = cv2.resize(img, (w, h), interpolation=interp)
    record = {
        "source": "image",
        "path": str(path.resolve()),
        "sha256": file_sha256(path),
        "original_size": list(src),  # (height, width)
        "resized_to": [h, w],
        "interpolation": interp_name if src != (h, w) else None,
        "stretched": abs(src[0] * w - src[1] * h) > 0.01 * src[0] * w,
    }
    return img, record


def load_goal_image(path: str | os.PathLike, size: int | tuple[int, int]) -> np.ndarray:
    """Reads a PNG/JPG as RGB uint8 resized to ``size`` (int: square; or (height, width))."""
    return read_goal_image(path, size)[0]
