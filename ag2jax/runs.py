"""A training run's directory: its name, its stored config, its status and its metrics log.

Layout of ``<out_dir>/<task>-<camera>-s<seed>-<reward>`` (suffixed ``-1``, ``-2``, ... if
taken; never overwritten): ``config.json`` (resolved config; ``_task`` the whole TaskConfig,
``_goal`` where the reward's goal came from), ``status.json`` (running / interrupted /
failed with the exception's line / complete), ``goal.png`` (the goal image the reward
embeds), ``checkpoints/<step>/`` (orbax), ``metrics.csv`` + ``tb/`` (tensorboard),
``curve.png`` (reward and success vs env steps), ``eval.mp4`` (deterministic policy, agent
visible), ``proxy_trajectory.npz`` and ``summary.json`` (success over the evaluation
episodes). Every file rewritten during a run is written atomically (``ag2jax.io``).
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import time
from collections.abc import Callable, Mapping
from typing import Any

from ag2jax import tasks as tasks_lib
from ag2jax.config import TrainConfig
from ag2jax.io import (
    format_duration,
    plot_training_curve,
    read_float_csv,
    summary_writer,
    write_csv,
    write_json,
)
from ag2jax.tasks.config import (
    TaskConfig,
    data_differences,
    task_differences,
    task_from_dict,
    task_to_dict,
)

# reward, train_success: training episodes (the reward being optimised); success, progress:
# brax evaluation episodes (stochastic policy) on the same task; embedded: the training
# episodes' share of reward frames embedded (ag2jax.rl.still_frames; nan without it).
CSV_FIELDS = (
    "step",
    "reward",
    "train_success",
    "success",
    "progress",
    "sps",
    "elapsed_s",
    "embedded",
)
CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.csv"
GOAL_FILE = "goal.png"

Log = Callable[[str], None]


def new_run_dir(cfg: TrainConfig) -> pathlib.Path:
    """A fresh directory under ``cfg.out_dir`` (an existing one is never reused)."""
    base = cfg.run_name or f"{cfg.task.name}-{cfg.camera}-s{cfg.seed}-{cfg.reward}"
    root = pathlib.Path(cfg.out_dir).resolve()
    root.mkdir(parents=True, exist_ok=True)
    for i in range(10_000):
        p = root / (base if i == 0 else f"{base}-{i}")
        try:
            p.mkdir()
            return p
        except FileExistsError:
            continue
    raise FileExistsError(f"no free run directory name for {base!r} under {root}")


def write_run_config(
    run_dir: pathlib.Path,
    cfg: TrainConfig,
    encoder_path: pathlib.Path | None,
    encoder_cfg: Any,
    device: str,
    goal: Mapping[str, Any],
) -> None:
    """``config.json``: the config (with the encoder actually used), the whole TaskConfig
    (``_task``: a custom task is rebuilt from it, never from the registry), the goal's
    source (``_goal``: ``ag2jax.run_goal.Goal.record``) and derived sizes."""
    stored = {
        **cfg.to_dict(),
        "encoder": str(encoder_path) if encoder_path else cfg.encoder,
        "_task": task_to_dict(cfg.task),
        "_goal": dict(goal),
        "_resolved": {
            "total_steps": cfg.ppo.total_steps,
            "steps_per_epoch": cfg.ppo.steps_per_epoch,
            "device": device,
            "encoder_config": dataclasses.asdict(encoder_cfg) if encoder_cfg else None,
        },
    }
    write_json(run_dir / CONFIG_FILE, stored)


def read_stored_config(run_dir: pathlib.Path) -> dict[str, Any]:
    """The raw ``config.json`` of ``run_dir`` (``FileNotFoundError`` if none; a ValueError
    naming the file if it is not JSON)."""
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"--resume {run_dir}: not a run directory (no {CONFIG_FILE})")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e}); the run cannot be resumed") from None


def stored_task(stored: Mapping[str, Any], path: pathlib.Path, log: Log = print) -> TaskConfig:
    """The task a run trained on, rebuilt from ``config.json``'s ``_task``.

    A ValueError (one line) when it cannot be rebuilt exactly: fields missing/unknown, a
    name other than the config's ``task``, or a rebuilt task that differs from the stored
    one (naming the fields). A config written before ``_task`` existed holds only the name:
    the registry's task of that name is used, saying so. A stored task that differs from
    the registry's task of the same name (a custom task) is used as stored, saying so.
    """
    name = stored.get("task")
    if "_task" not in stored:
        log(
            f"note: {path} records only the task name {name!r} (written before whole tasks "
            "were stored): rebuilding it from the registry"
        )
        return tasks_lib.get(name)
    task = task_from_dict(stored["_task"], f"{path}: _task")
    if task.name != name:
        raise ValueError(f"{path}: _task is named {task.name!r} but task is {name!r}")
    diff = data_differences(stored["_task"], task_to_dict(task))
    if diff:
        raise ValueError(
            f"{path}: the task rebuilt from _task differs from the stored one in: "
            f"{'; '.join(diff)}; the run cannot be resumed exactly (start a new run)"
        )
    if name in tasks_lib.names() and tasks_lib.get(name) != task:
        diff = "; ".join(task_differences(tasks_lib.get(name), task))
        log(f"note: the run's task differs from the registry's {name!r} in: {diff}; using it")
    return task


def check_same_task(stored: TaskConfig, requested: TaskConfig, where: str) -> None:
    """A ValueError (one line naming the fields) unless ``requested`` is the stored task."""
    diff = task_differences(stored, requested)
    if diff:
        raise ValueError(
            f"{where}: the run's stored task differs from the requested {requested.name!r} in: "
            f"{'; '.join(diff)} (resume uses the stored task: drop the request, or start a "
            "new run)"
        )


def read_run_config(run_dir: pathlib.Path, log: Log = print) -> TrainConfig:
    """The :class:`TrainConfig` stored in ``run_dir``, its task rebuilt from ``_task``
    (:func:`stored_task`); ``FileNotFoundError`` if there is none."""
    stored = read_stored_config(run_dir)
    task = stored_task(stored, run_dir / CONFIG_FILE, log)
    return TrainConfig.from_dict({**stored, "task": task})


def metrics_row(step: int, m: dict[str, float], elapsed: float, T: int) -> dict[str, float]:
    """One ``metrics.csv`` row from brax's metrics of an epoch (``T``: episode length)."""
    nan = float("nan")
    return {
        "step": step,
        "reward": m.get("episode/sum_reward", nan),
        "train_success": m.get("episode/final_success", nan),
        "success": m.get("eval/episode_final_success", nan),
        "progress": m.get("eval/episode_progress", nan) / T,
        "sps": m.get("training/sps", nan),
        "elapsed_s": elapsed,
        "embedded": m.get("episode/embedded_per_step", nan),
    }


class MetricsLog:
    """Receives brax's metrics after every epoch: appends a ``metrics.csv`` row (the file is
    rewritten atomically), writes tensorboard scalars and prints one progress line. On
    resume it keeps the rows up to the restored checkpoint's step and the elapsed time."""

    def __init__(
        self,
        run_dir: pathlib.Path,
        cfg: TrainConfig,
        episode_length: int,
        start_step: int,
        log: Callable[[str], None],
    ):
        self.run_dir, self.cfg, self.T, self.start_step, self.log = (
            run_dir,
            cfg,
            episode_length,
            start_step,
            log,
        )
        rows = read_float_csv(run_dir / METRICS_FILE, start_step, warn=log)
        blank = dict.fromkeys(CSV_FIELDS, float("nan"))  # a column a run of older code lacks
        self.rows = [{**blank, **r} for r in rows]
        self.history: list[dict[str, float]] = []
        self.elapsed0 = self.rows[-1]["elapsed_s"] if self.rows else 0.0
        self.t0 = time.time()
        self.tb = summary_writer(run_dir / "tb")

    @property
    def wall_s(self) -> float:
        """Seconds of training so far, earlier sessions of a resumed run included."""
        return self.elapsed0 + time.time() - self.t0

    def on_eval(self, step: int, m: dict[str, float]) -> None:
        if self.rows and step <= self.rows[-1]["step"]:
            return  # the restored checkpoint's step is already logged
        el = time.time() - self.t0
        row = metrics_row(step, m, self.elapsed0 + el, self.T)
        self.rows.append(row)
        self.history.append({"step": step, **m})
        for k, v in m.items():
            self.tb.add_scalar(k, v, step)
        self.tb.flush()
        write_csv(self.run_dir / METRICS_FILE, self.rows, CSV_FIELDS)
        done, total = step - self.start_step, self.cfg.ppo.total_steps
        eta = format_duration(el / done * (total - step)) if done > 0 else "(compiling)"
        self.log(
            f"[{step:>9d}/{total}] reward {row['reward']:8.3f}  success {row['success']:.2f} "
            f"(train {row['train_success']:.2f})  {row['sps']:8.0f} steps/s  "
            f"elapsed {format_duration(self.elapsed0 + el)}  ETA {eta}"
        )

    def close(self) -> None:
        """Closes tensorboard and draws ``curve.png``."""
        self.tb.close()
        c = self.cfg
        plot_training_curve(
            self.rows, self.run_dir / "curve.png", f"{c.task.name} / {c.camera} / {c.reward}"
        )
