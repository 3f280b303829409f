"""Functional, data-parallel encoder pretraining (time-contrastive or VIP) with exact resume.

An update is :func:`ag2jax.vision.pretrain_step.make_train_step`'s (Adam on the TCN/VIP loss,
batch sharded over all devices of the job, state replicated) applied to the batch of
:func:`ag2jax.vision.pretrain_data.make_batch`, a pure function of ``(seed, step)``; the
updates run ``cfg.updates_per_call`` at a time in one device call
(:func:`ag2jax.vision.pretrain_step.make_train_chunk`), and the next call's batches are read
on a host thread while the current call runs.

``pretrain`` writes under ``out_dir``: ``pretrain_config.json``, ``checkpoints/`` (orbax),
``metrics.csv`` (step, loss, l_tcn, l_vip, l_reg, clips_per_s), ``tb/`` (tensorboard events) and
the final encoder artifact ``encoder/`` (:func:`ag2jax.vision.encoder_artifact.save_encoder`).

Multi-process (``jax.distributed``, see :mod:`ag2jax.distributed`): every process runs the same
loop on its rows of each global batch.  Only process 0 writes the config, CSV, tensorboard
events and the final encoder; checkpoints are written collectively by orbax (``out_dir`` must be
on a file system every process sees); barriers order each process's reads before process 0
rewrites a file.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import pathlib
import time
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ag2jax.data.clips import ClipDataset
from ag2jax.distributed import barrier
from ag2jax.io import read_float_csv, summary_writer, write_csv, write_json
from ag2jax.vision.encoder_artifact import load_encoder, save_encoder
from ag2jax.vision.pretrain_config import PretrainConfig, check_resumable
from ag2jax.vision.pretrain_data import ChunkFeeder, check_dataset, global_batch, process_rows
from ag2jax.vision.pretrain_log import CSV_FIELDS, Log, MetricsLog, Waits, make_logger
from ag2jax.vision.pretrain_step import (
    DATA_AXIS,
    PretrainState,
    TrainChunk,
    abstract_state,
    init_state,
    make_mesh,
    make_train_chunk,
)


@dataclasses.dataclass
class PretrainResult:
    """What :func:`pretrain` returns: the final encoder and the run's logged metrics."""

    variables: dict[str, Any]  # {'params', 'batch_stats'} of the final encoder (host arrays)
    cfg: PretrainConfig
    metrics: list[dict[str, float]]  # logged rows of the whole run (including resumed parts)
    encoder_path: pathlib.Path
    final_step: int


@dataclasses.dataclass(frozen=True)
class _RunFiles:
    """Where a run in ``out`` keeps its files."""

    out: pathlib.Path
    encoder: pathlib.Path
    checkpoints: pathlib.Path
    config: pathlib.Path
    metrics: pathlib.Path

    @classmethod
    def under(cls, out: pathlib.Path) -> _RunFiles:
        names = ("encoder", "checkpoints", "pretrain_config.json", "metrics.csv")
        return cls(out, *(out / n for n in names))


def _broadcast_flag(flag: bool) -> bool:
    """``flag`` of process 0 on every process (identity in a single-process run)."""
    if jax.process_count() == 1:
        return flag
    from jax.experimental import multihost_utils

    return bool(multihost_utils.broadcast_one_to_all(np.asarray(flag, np.int32)))


def _refuse_overwrite(files: _RunFiles, resume: bool) -> None:
    """Without ``resume``, an ``out_dir`` holding checkpoints or an encoder is an error."""
    ckpt = files.checkpoints
    has_ckpt = ckpt.is_dir() and any(p.name.isdigit() for p in ckpt.iterdir())
    if not resume and (files.encoder.exists() or has_ckpt):
        finished = files.encoder.exists()
        what = "a finished run (encoder/)" if finished else "checkpoints of an earlier run"
        raise FileExistsError(
            f"{files.out} already holds {what}; pass resume=True to continue it "
            "or choose a fresh out_dir"
        )


def _check_divisible(cfg: PretrainConfig, mesh: Mesh) -> None:
    """The global batch must split evenly over the devices of the job."""
    n_dev, n_proc = mesh.devices.size, jax.process_count()
    if cfg.batch_clips % n_dev:
        where = f"{n_dev} devices of {n_proc} processes" if n_proc > 1 else f"{n_dev} local devices"
        raise ValueError(f"batch_clips={cfg.batch_clips} must be divisible by the {where}")


def _write_config(path: pathlib.Path, cfg: PretrainConfig, primary: bool) -> None:
    """Check ``cfg`` against the config of the run being resumed, then (re)write it."""
    if path.exists():
        check_resumable(json.loads(path.read_text()), cfg, path)
    barrier("ag2jax_pretrain_config_checked")  # all have read the old config before it changes
    if primary:
        write_json(path, cfg.to_dict())


def _restore_or_init(
    mngr: ocp.CheckpointManager, cfg: PretrainConfig, mesh: Mesh, files: _RunFiles, log: Log
) -> PretrainState:
    """The state of the latest checkpoint, or a fresh one."""
    latest = mngr.latest_step()
    if latest is None:
        return init_state(cfg, mesh)
    state = mngr.restore(latest, args=ocp.args.StandardRestore(abstract_state(cfg, mesh)))
    log(f"[pretrain] resumed from {files.checkpoints} at step {latest}")
    return state


def _budget_spent(
    cfg: PretrainConfig, done: int, max_seconds: float | None, t_start: float
) -> bool:
    """Whether the time budget is spent after update ``done``.  Every process must stop at the
    same step, so process 0's clock decides; in a multi-process job only at log steps (the
    decision is a collective)."""
    if max_seconds is None or done >= cfg.num_steps:
        return False
    if jax.process_count() > 1 and done % cfg.log_every:
        return False
    return _broadcast_flag(time.perf_counter() - t_start >= max_seconds)


def _train(
    cfg: PretrainConfig,
    dataset: ClipDataset,
    mesh: Mesh,
    mngr: ocp.CheckpointManager,
    state: PretrainState,
    start: int,
    metrics_log: MetricsLog,
    max_seconds: float | None,
) -> PretrainState:
    """Updates ``start .. cfg.num_steps`` (or until the time budget is spent), logging every
    ``log_every`` and checkpointing every ``ckpt_every`` updates and at the stop."""
    log = metrics_log.log
    train_chunk: TrainChunk = make_train_chunk(cfg, mesh)
    sharding = NamedSharding(mesh, PartitionSpec(None, DATA_AXIS))
    repl = NamedSharding(mesh, PartitionSpec())
    rows_here = process_rows(NamedSharding(mesh, PartitionSpec(DATA_AXIS)), cfg.batch_clips)
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    feeder = ChunkFeeder(cfg, dataset, rows_here)

    def chunk_end(step: int) -> int:
        """End of the call that starts at update ``step``: K updates on, but never past a
        log or checkpoint step or the end (those steps stay what they were per update)."""
        ends = (step + cfg.updates_per_call, cfg.num_steps)
        return min(*ends, *(step - step % k + k for k in (cfg.log_every, cfg.ckpt_every)))

    def prefetch(step: int) -> concurrent.futures.Future | None:
        if step >= cfg.num_steps:
            return None
        return pool.submit(feeder, step, chunk_end(step) - step)

    try:
        pending = prefetch(start)
        t_start = t_ref = time.perf_counter()
        ref_step, s = start, start
        waits = Waits()
        while s < cfg.num_steps:
            done = chunk_end(s)
            t_wait = time.perf_counter()
            frames = pending.result()
            waits.data += time.perf_counter() - t_wait
            pending = prefetch(done)
            batch = global_batch(frames, rows_here, cfg.batch_clips, sharding, axis=1)
            n = jax.device_put(np.int32(done - s), repl)
            state, metrics = train_chunk(state, batch, n)
            if s == start:  # exclude compilation from the throughput
                jax.block_until_ready(metrics)
                took = time.perf_counter() - t_ref
                log(f"[pretrain] first call ({done - s} updates, incl. compile) took {took:.1f}s")
                t_ref, ref_step = time.perf_counter(), done
                waits = Waits()
            s = done
            budget_hit = _budget_spent(cfg, done, max_seconds, t_start)
            if done % cfg.log_every == 0 or done == cfg.num_steps or budget_hit:
                metrics_log.record(done, metrics, t_ref, ref_step, waits)
                waits = Waits()
            if done % cfg.ckpt_every == 0 or done == cfg.num_steps or budget_hit:
                t_save = time.perf_counter()
                mngr.save(done, args=ocp.args.StandardSave(state))
                waits.save += time.perf_counter() - t_save
            if budget_hit:
                log(
                    f"[pretrain] time budget of {max_seconds:.0f}s spent: stopping at step "
                    f"{done}/{cfg.num_steps} (checkpointed; resume continues)"
                )
                break
        mngr.wait_until_finished()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return state


def _save_final(
    state: PretrainState, cfg: PretrainConfig, files: _RunFiles, primary: bool, log: Log
) -> dict[str, Any]:
    """The final variables (host arrays), written to ``encoder/`` by process 0."""
    variables = jax.device_get({"params": state.params, "batch_stats": state.batch_stats})
    barrier("ag2jax_pretrain_trained")  # all processes saw the old encoder before it is replaced
    if primary:
        enc = files.encoder
        if enc.exists():
            log(
                f"[pretrain] replacing the encoder of the earlier, shorter run at {enc} "
                "(resume extended it)"
            )
        save_encoder(enc, variables, cfg.encoder, overwrite=enc.exists())
        log(f"[pretrain] wrote {enc}")
    barrier("ag2jax_pretrain_encoder_written")
    return variables


def pretrain(
    cfg: PretrainConfig,
    dataset: ClipDataset,
    out_dir: str | pathlib.Path,
    resume: bool = True,
    progress: bool = True,
    max_seconds: float | None = None,
) -> PretrainResult:
    """Train the encoder for ``cfg.num_steps`` updates; the final encoder goes to
    ``out_dir/encoder``.

    ``max_seconds`` is a wall-clock budget for the updates of this call (compilation included):
    once it is spent the run checkpoints, writes ``encoder/`` at the step reached and returns
    (``final_step < cfg.num_steps``; it says so); calling again with ``resume=True`` continues.
    The budget only decides where a run stops, never what an update computes.

    Checkpoints every ``ckpt_every`` updates and at the end.  With ``resume=True`` a run continues
    from the latest checkpoint of ``out_dir`` (same config required, ``num_steps``/``log_every``/
    ``ckpt_every`` may change) and reproduces the uninterrupted trajectory exactly; a finished run
    with ``num_steps`` already reached is just loaded.  With ``resume=False`` an ``out_dir`` holding
    checkpoints or an encoder is refused (``FileExistsError``) instead of overwritten.
    """
    t_setup = time.perf_counter()
    files = _RunFiles.under(pathlib.Path(out_dir))
    _refuse_overwrite(files, resume)
    check_dataset(cfg, dataset)
    mesh = make_mesh()
    _check_divisible(cfg, mesh)
    primary = jax.process_index() == 0
    files.out.mkdir(parents=True, exist_ok=True)
    _write_config(files.config, cfg, primary)
    log = make_logger(progress)
    # async: a checkpoint copies the state to host memory, then writes it beside the updates
    options = ocp.CheckpointManagerOptions(
        max_to_keep=3, create=True, enable_async_checkpointing=True
    )
    with ocp.CheckpointManager(files.checkpoints.absolute(), options=options) as mngr:
        state = _restore_or_init(mngr, cfg, mesh, files, log)
        start = int(state.step)
        rows = read_float_csv(files.metrics, upto_step=start)
        if max_seconds is not None and not max_seconds > 0:
            raise ValueError(f"max_seconds={max_seconds!r} must be > 0 (or None for no budget)")
        if start >= cfg.num_steps and files.encoder.exists():
            variables, _ = load_encoder(files.encoder)
            log(
                f"[pretrain] {files.out} already finished ({start} >= {cfg.num_steps} steps); "
                f"loaded {files.encoder}"
            )
            return PretrainResult(jax.device_get(variables), cfg, rows, files.encoder, start)
        barrier("ag2jax_pretrain_csv_read")  # all have read the CSV before process 0 rewrites it
        if primary:  # drop rows logged after the checkpoint we resumed from
            write_csv(files.metrics, rows, CSV_FIELDS)
        tb_dir = str(files.out / "tb")
        purge = start + 1 if start else None
        writer = summary_writer(tb_dir, purge_step=purge) if primary else None
        try:
            metrics_log = MetricsLog(cfg, rows, files.metrics if primary else None, writer, log)
            log(f"[pretrain] set up in {time.perf_counter() - t_setup:.1f}s (state, checkpoints)")
            state = _train(cfg, dataset, mesh, mngr, state, start, metrics_log, max_seconds)
        finally:
            if writer is not None:
                writer.close()
    variables = _save_final(state, cfg, files, primary, log)
    return PretrainResult(variables, cfg, rows, files.encoder, int(state.step))
