"""The goal a run's visual reward embeds: the task's goal state rendered (default), a user's
goal image (``--goal-image``: read, checked, resized; a resumed run uses its own
``goal.png``), or a user's object state rendered (``--goal-state``). Success is always the
task's own band. ``Goal.record`` is kept in ``config.json`` as ``_goal``.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable
from typing import Any

import numpy as np

from ag2jax import runs
from ag2jax.config import TrainConfig
from ag2jax.envs.base import TaskEnv
from ag2jax.io import file_sha256, read_image_rgb
from ag2jax.render.goal import check_goal_state, read_goal_image, render_goal
from ag2jax.render.raycast import RenderConfig
from ag2jax.rl.reward import make_reward
from ag2jax.rl.still_frames import chunks_for

Log = Callable[[str], None]


@dataclasses.dataclass(frozen=True)
class Goal:
    """The goal the visual reward embeds. ``record`` (kept in ``config.json`` as ``_goal``):
    ``source`` 'task' (the task's goal state, rendered), 'image' (a user's PNG/JPG: path,
    SHA-256, sizes, interpolation) or 'state' (a user's object state, rendered); ``rgb``:
    the user's image at the run's ``image_size`` (source 'image' only)."""

    record: dict[str, Any]
    rgb: np.ndarray | None = None


def resolve_goal(cfg: TrainConfig, run_dir: pathlib.Path | None = None, log: Log = print) -> Goal:
    """The reward's goal of a run: ``cfg.goal_image`` read and resized (on resume: the run's
    own ``goal.png``), ``cfg.goal_state`` checked against the task's object range, or the
    task's goal. Bad input is one error line naming the file or the valid range."""
    if cfg.goal_image is not None:
        return stored_goal_image(cfg, run_dir, log) if run_dir else user_goal_image(cfg, log)
    if cfg.goal_state is not None:
        return Goal({"source": "state", "state": list(check_goal_state(cfg.task, cfg.goal_state))})
    return Goal({"source": "task"})


def user_goal_image(cfg: TrainConfig, log: Log) -> Goal:
    """``cfg.goal_image`` at ``cfg.image_size`` px and its record (a stretch is said)."""
    rgb, record = read_goal_image(cfg.goal_image, cfg.image_size)
    if record["stretched"]:
        h, w = record["original_size"]
        log(
            f"note: goal image {cfg.goal_image} is {w}x{h} px, not square: stretched to "
            f"{cfg.image_size}x{cfg.image_size} (crop it to the camera's square view to avoid this)"
        )
    return Goal(record, rgb)


def stored_goal_image(cfg: TrainConfig, run_dir: pathlib.Path, log: Log) -> Goal:
    """The goal image a resumed run trained on: its ``goal.png`` (the user's file may have
    changed or gone since; a change is said)."""
    record = runs.read_stored_config(run_dir).get("_goal") or {}
    if record.get("source") != "image":
        raise ValueError(
            f"{run_dir / runs.CONFIG_FILE}: goal_image is set but _goal records no image "
            f"({record!r}); start a new run"
        )
    path = run_dir / runs.GOAL_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"--resume {run_dir}: {runs.GOAL_FILE}, the goal image this run trained on, is "
            "missing; start a new run with --goal-image"
        )
    rgb = read_image_rgb(path, "the run's goal image")
    if rgb.shape != (cfg.image_size, cfg.image_size, 3):
        raise ValueError(
            f"{path} is {rgb.shape[1]}x{rgb.shape[0]} px, not the run's image_size "
            f"{cfg.image_size}: it is not this run's goal image; start a new run"
        )
    src = pathlib.Path(record["path"])
    if src.is_file() and file_sha256(src) != record["sha256"]:
        log(f"note: {src} changed since the run started; resuming with the stored {path}")
    return Goal(record, rgb)


def describe_goal(record: dict[str, Any]) -> str:
    """One phrase naming where the reward's goal comes from (for the run header)."""
    if record["source"] == "image":
        h, w = record["original_size"]
        return f"image {record['path']} ({w}x{h} px, sha256 {record['sha256'][:12]})"
    if record["source"] == "state":
        return f"object state {record['state']} (rendered)"
    return "the task's goal state (rendered)"


def goal_state_reward(cfg: TrainConfig, encoder: tuple[Any, Any] | None) -> Callable:
    """The visual reward builder whose goal image is the env's task rendered with its object
    at ``cfg.goal_state`` (agent hidden, ``cfg.image_size`` px, from ``cfg.camera``)."""
    rcfg = RenderConfig(cfg.image_size, cfg.image_size)

    def build(env: TaskEnv):
        goal = render_goal(env, cfg.camera, rcfg, cfg.goal_state)
        return make_reward(
            cfg.reward,
            cfg.camera,
            encoder,
            cfg.image_size,
            cfg.alpha,
            goal,
            cfg.reward_sees_agent,
            cfg.encoder_impl,
            chunks_for(cfg.still_frame_chunks),
        )(env)

    return build
