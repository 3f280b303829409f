"""A run's ``status.json`` (running / interrupted / failed / complete), whether ``--resume``
can continue a run, and the block printed when a run ends.

``RunStatus`` wraps a training session: 'running' inside, then 'complete', 'interrupted'
(Ctrl-C, SystemExit) or 'failed' (the exception's first line kept), each with the newest
checkpoint's step. A run that failed before its first checkpoint cannot be resumed.
"""

from __future__ import annotations

import datetime
import json
import os
import pathlib
import shlex
from collections.abc import Mapping
from typing import Any

from ag2jax.config import TrainConfig
from ag2jax.io import format_duration, write_json

STATUS_FILE = "status.json"
STATES = ("running", "interrupted", "failed", "complete")


def exception_line(exc: BaseException, limit: int = 300) -> str:
    """``'Type: first line of the message'``, at most ``limit`` characters."""
    msg = str(exc).strip().splitlines()
    line = f"{type(exc).__name__}: {msg[0]}" if msg else type(exc).__name__
    return line if len(line) <= limit else line[: limit - 3] + "..."


def write_status(run_dir: pathlib.Path, state: str, **fields: Any) -> pathlib.Path:
    """``status.json`` = ``{"state": state, "time": ISO time, **fields}`` (atomically)."""
    if state not in STATES:
        raise ValueError(f"unknown run state {state!r}; valid: {list(STATES)}")
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return write_json(run_dir / STATUS_FILE, {"state": state, "time": now, **fields})


def read_status(run_dir: pathlib.Path) -> dict[str, Any] | None:
    """``status.json`` of a run (None for runs without one: older or killed before it)."""
    path = run_dir / STATUS_FILE
    if not path.is_file():
        return None
    try:
        status = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(status, dict) or status.get("state") not in STATES:
        raise ValueError(f"{path}: no valid 'state' (one of {list(STATES)}): {status!r}")
    return status


def checkpoint_steps(run_dir: pathlib.Path) -> list[int]:
    """Steps of the run's complete checkpoints, oldest first."""
    from ag2jax.rl.ppo import list_checkpoints

    return [s for s, _ in list_checkpoints(run_dir)]


def newest_checkpoint(run_dir: pathlib.Path) -> int | None:
    """The step of the run's newest complete checkpoint; None without one (or without the
    directory)."""
    steps = checkpoint_steps(run_dir) if run_dir.is_dir() else []
    return steps[-1] if steps else None


class RunStatus:
    """``with RunStatus(run_dir, step):`` keeps ``status.json`` up to date around a training
    session: 'running' inside the block, then 'complete' (the block ended), 'interrupted'
    (Ctrl-C, SystemExit) or 'failed' (any other exception, its line kept), each with the
    newest checkpoint's step. The exception itself always propagates."""

    def __init__(self, run_dir: pathlib.Path, start_step: int = 0):
        self.run_dir, self.start_step = run_dir, start_step

    def __enter__(self) -> RunStatus:
        write_status(self.run_dir, "running", start_step=self.start_step, pid=os.getpid())
        return self

    def __exit__(self, tp, exc, tb) -> bool:
        if exc is None:
            write_status(self.run_dir, "complete", last_checkpoint=newest_checkpoint(self.run_dir))
            return False
        state = "interrupted" if isinstance(exc, (KeyboardInterrupt, SystemExit)) else "failed"
        try:
            write_status(
                self.run_dir,
                state,
                error=exception_line(exc),
                last_checkpoint=newest_checkpoint(self.run_dir),
            )
        except OSError as e:  # e.g. the full disk that failed the run: keep the run's error
            exc.add_note(f"(could not record the failure in {self.run_dir / STATUS_FILE}: {e})")
        return False


def check_resumable(
    run_dir: pathlib.Path, cfg: TrainConfig, steps: list[int]
) -> dict[str, Any] | None:
    """The run's status when ``--resume run_dir`` can continue it (checkpoint ``steps``);
    else one line saying why not and what to do: a complete run (FileExistsError), or a run
    that failed before its first checkpoint (ValueError: nothing to resume)."""
    status = read_status(run_dir)
    state = status["state"] if status else None
    done = steps and steps[-1] >= cfg.ppo.total_steps and (run_dir / "summary.json").is_file()
    if state == "complete" or done:
        raise FileExistsError(
            f"--resume {run_dir}: the run is already complete (summary.json, "
            f"{steps[-1] if steps else 0} steps); start a new run instead"
        )
    if state == "failed" and not steps:
        raise ValueError(
            f"--resume {run_dir}: the run failed before its first checkpoint "
            f"({status.get('error')}); there is nothing to resume: start a new run "
            f"(python -m ag2jax train --task {cfg.task.name} ...)"
        )
    return status


# ----------------------------------------------------------------------------- end of a run
def _shown(path: pathlib.Path) -> str:
    """``path`` relative to the working directory when inside it, else absolute; quoted for
    a shell."""
    path = pathlib.Path(path)
    try:
        text = str(path.resolve().relative_to(pathlib.Path.cwd().resolve())) or "."
    except ValueError:
        text = str(path)
    return shlex.quote(text)


def format_run_summary(run_dir: pathlib.Path, summary: Mapping[str, Any]) -> str:
    """The short block ``python -m ag2jax train`` prints at the end of a run: success of the
    evaluation, where the video, curve and checkpoints are, and the commands that come next
    (retargeting the proxy skill, the success table of the runs beside this one)."""
    run_dir = pathlib.Path(run_dir)
    det = "success" if summary["deterministic_success"] else "failure"
    lines = [
        f"run complete: {summary['task']} / {summary['camera']} / {summary['reward']} reward, "
        f"seed {summary['seed']}, {summary['steps']} env steps"
        + (f", {format_duration(summary['wall_s'])}" if "wall_s" in summary else ""),
        f"  success      {summary['successes']}/{summary['episodes']} evaluation episodes "
        f"(stochastic policy); deterministic policy: {det}",
        f"  video        {_shown(run_dir / summary['video'])}",
        f"  curve        {_shown(run_dir / 'curve.png')}",
        f"  checkpoints  {_shown(run_dir / 'checkpoints')}",
    ]
    rt = summary.get("retarget")
    if rt is not None:
        outcome = "robot success" if rt.get("robot_success") else "robot failure"
        where = rt.get("error") or _shown(run_dir / "retarget" / "result.json")
        lines.append(f"  retarget     {outcome} ({where})")
    lines.append("next:")
    if "proxy_trajectory" in summary and rt is None:
        lines.append(
            f"  python -m ag2jax retarget {_shown(run_dir)}"
            "   # replay the proxy skill on a Franka Panda"
        )
    lines.append(
        f"  python benchmarks/success_table.py --collect {_shown(run_dir.parent)}"
        "   # table of the finished runs there"
    )
    return "\n".join(lines)
