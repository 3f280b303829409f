"""What a pretraining run reports: ``metrics.csv`` rows, tensorboard scalars, progress lines.

A row is logged every ``log_every`` updates (and at the stop): ``step``, ``loss``, the loss
terms ``l_tcn`` / ``l_vip`` (``nan`` for the loss not trained) and ``l_reg``, and
``clips_per_s``, the throughput since the first update (compilation excluded; ``nan`` at the
first).  ``metrics.csv`` holds every row of the run, resumed parts included, in Python's float
text; it is rewritten atomically at each log step.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

import jax

from ag2jax.io import format_duration, write_csv
from ag2jax.vision.pretrain_config import PretrainConfig

CSV_FIELDS = ("step", "loss", "l_tcn", "l_vip", "l_reg", "clips_per_s")
Log = Callable[[str], None]


def make_logger(progress: bool) -> Log:
    """Progress lines to stderr, tagged with the process in a multi-process job."""
    if not progress:
        return lambda msg: None
    n_proc = jax.process_count()
    tag = f"[pretrain p{jax.process_index()}/{n_proc}]" if n_proc > 1 else "[pretrain]"
    return lambda msg: print(msg.replace("[pretrain]", tag, 1), file=sys.stderr, flush=True)


@dataclasses.dataclass
class Waits:
    """Seconds the update loop spent since the last logged row waiting for its next batch
    (``data``: the prefetch thread had not made it) and handing checkpoints to orbax
    (``save``: the state's copy to the host; the write itself is asynchronous), and when
    that span began: where an update's time goes besides the device."""

    data: float = 0.0
    save: float = 0.0
    since: float = dataclasses.field(default_factory=time.perf_counter)


@dataclasses.dataclass
class MetricsLog:
    """The logged rows of a run, mirrored to ``metrics.csv`` (``csv_path``, process 0 only),
    tensorboard (``writer``, process 0 only) and progress lines."""

    cfg: PretrainConfig
    rows: list[dict[str, float]]
    csv_path: pathlib.Path | None
    writer: Any  # tensorboardX.SummaryWriter | None
    log: Log

    def record(
        self,
        done: int,
        metrics: Mapping[str, jax.Array],
        t_ref: float,
        ref_step: int,
        waits: Waits | None = None,
    ) -> None:
        """Append the row of update ``done``; its throughput counts the updates after
        ``ref_step`` (done at time ``t_ref``), once this one's metrics have arrived. The
        progress line adds, with ``waits``, the seconds of the span since the last row and
        those of it spent waiting for data and in checkpoint saves."""
        nan = float("nan")
        m = {k: float(v) for k, v in jax.device_get(metrics).items()}
        elapsed = time.perf_counter() - t_ref
        rate = (done - ref_step) * self.cfg.batch_clips / elapsed if done > ref_step else nan
        row = {
            "step": float(done),
            "loss": m["loss"],
            "l_tcn": m.get("l_tcn", nan),
            "l_vip": m.get("l_vip", nan),
            "l_reg": m["l_reg"],
            "clips_per_s": rate,
        }
        self.rows.append(row)
        if self.csv_path is not None:
            write_csv(self.csv_path, self.rows, CSV_FIELDS)
        if self.writer is not None:
            for k, v in m.items():
                self.writer.add_scalar(f"pretrain/{k}", v, done)
            if math.isfinite(rate):
                self.writer.add_scalar("pretrain/clips_per_s", rate, done)
        left = (self.cfg.num_steps - done) * self.cfg.batch_clips
        eta = left / rate if rate > 0 else nan
        span = ""
        if waits is not None:
            span = (
                f" (last {time.perf_counter() - waits.since:.1f}s: data wait "
                f"{waits.data:.1f}s, checkpoint {waits.save:.1f}s)"
            )
        self.log(
            f"[pretrain] step {done}/{self.cfg.num_steps} loss {m['loss']:.4f} "
            f"{rate:.1f} clips/s ETA {format_duration(eta)}{span}"
        )
