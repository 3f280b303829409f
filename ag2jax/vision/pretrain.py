"""Functional, data-parallel encoder pretraining (time-contrastive or VIP) with exact resume.

One update at step ``s``:

1. host: ``key_s = fold_in(data_key(seed), s)`` picks ``batch_clips`` distinct clips and, per clip,
   the frame indices (``i<j<k`` for TCN, ``(s, t, t+1, g)`` for VIP); frames are read from the
   dataset and stacked to uint8 ``[B, F, R, R, 3]``.  The batch is a pure function of
   ``(seed, s)``, so a resumed run sees exactly the batches of an uninterrupted one.
2. device: the batch is sharded over a 1-D mesh of all devices of the job on the clip axis, the
   state is replicated; embeddings use training-mode BatchNorm (statistics over the global batch,
   GSPMD inserts the cross-device reductions); negatives are drawn from ``state.rng``; the loss
   gradient updates the params with Adam (optax).

``pretrain`` writes under ``out_dir``: ``pretrain_config.json``, ``checkpoints/`` (orbax),
``metrics.csv`` (step, loss, l_tcn, l_vip, l_reg, clips_per_s), ``tb/`` (tensorboard events) and
the final encoder artifact ``encoder/`` (:func:`ag2jax.vision.resnet.save_encoder`).

Multi-process (``jax.distributed``, see :mod:`ag2jax.distributed`): every process computes the
same global index set for step ``s`` and reads only the clips of the rows its own devices hold
(:func:`process_rows`); the global batch is assembled with ``jax.make_array_from_callback``.
Only process 0 writes the config, CSV, tensorboard events and the final encoder; checkpoints are
written collectively by orbax (``out_dir`` must be on a file system every process sees).
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import functools
import json
import math
import os
import pathlib
import sys
import time
from collections.abc import Mapping
from typing import Any

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax
import orbax.checkpoint as ocp
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ag2jax.checks import is_positive_int
from ag2jax.distributed import barrier
from ag2jax.data.clips import ClipDataset, gather_frames
from ag2jax.vision.losses import (
    sample_frame_indices,
    sample_negative_indices,
    sample_vip_indices,
    tcn_loss,
    vip_loss,
)
from ag2jax.vision.resnet import (
    EncoderConfig,
    build_encoder,
    embed_train,
    load_encoder,
    save_encoder,
)

DATA_AXIS = "data"
VALID_LOSSES = ("tcn", "vip")
CSV_FIELDS = ("step", "loss", "l_tcn", "l_vip", "l_reg", "clips_per_s")
# Fields that may change between a run and its resumption (they do not alter the trajectory).
_RESUMABLE_FIELDS = ("num_steps", "log_every", "ckpt_every")


@dataclasses.dataclass(frozen=True)
class PretrainConfig:
    """Pretraining hyper-parameters; ``lambda_*`` weight the loss terms (see ``ag2jax.vision.losses``)."""

    encoder: EncoderConfig = EncoderConfig()
    batch_clips: int = 64
    lr: float = 1e-4
    resolution: int = 128
    num_steps: int = 20_000
    log_every: int = 100
    ckpt_every: int = 1_000
    loss: str = "tcn"
    lambda_tcn: float = 1.0
    lambda_vip: float = 1.0
    lambda_l1: float = 1e-5
    lambda_l2: float = 1e-5
    num_negatives: int = 3
    gamma: float = 0.98
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.encoder, Mapping):
            object.__setattr__(self, "encoder", EncoderConfig.from_dict(self.encoder))
        if self.loss not in VALID_LOSSES:
            raise ValueError(
                f"PretrainConfig.loss={self.loss!r}; valid choices: {', '.join(VALID_LOSSES)}"
            )
        for name in (
            "batch_clips",
            "resolution",
            "num_steps",
            "log_every",
            "ckpt_every",
            "num_negatives",
        ):
            v = getattr(self, name)
            if not is_positive_int(v, (int, np.integer)):
                raise ValueError(f"PretrainConfig.{name}={v!r} must be a positive integer")
        if self.batch_clips < self.num_negatives + 1:
            raise ValueError(
                f"PretrainConfig.batch_clips={self.batch_clips} must be >= num_negatives + 1 = "
                f"{self.num_negatives + 1} "
                "(negatives come from other clips of the batch)"
            )
        if not self.lr > 0:
            raise ValueError(f"PretrainConfig.lr={self.lr!r} must be > 0")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"PretrainConfig.gamma={self.gamma!r} must lie in (0, 1)")

    @property
    def frames_per_clip(self) -> int:
        return 3 if self.loss == "tcn" else 4

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["encoder"] = self.encoder.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PretrainConfig:
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown PretrainConfig fields {sorted(unknown)}")
        return cls(**d)


@flax.struct.dataclass
class PretrainState:
    """Everything an update needs; a pytree, so it is jitted, sharded and checkpointed whole."""

    params: Any
    batch_stats: Any
    opt_state: Any
    step: jax.Array  # int32 scalar: number of updates applied
    rng: jax.Array  # uint32[2] key for the in-step negative sampling


@dataclasses.dataclass
class PretrainResult:
    variables: dict[str, Any]  # {'params', 'batch_stats'} of the final encoder (host arrays)
    cfg: PretrainConfig
    metrics: list[dict[str, float]]  # logged rows of the whole run (including resumed parts)
    encoder_path: pathlib.Path
    final_step: int


def make_mesh(devices: list[jax.Device] | None = None) -> Mesh:
    """1-D mesh (axis ``'data'``) over ``devices`` (default: all devices of all processes)."""
    return Mesh(np.asarray(devices if devices is not None else jax.devices()), (DATA_AXIS,))


def make_optimizer(cfg: PretrainConfig) -> optax.GradientTransformation:
    return optax.adam(cfg.lr)


def _root_key(seed: int, stream: int) -> jax.Array:
    return jax.random.fold_in(jax.random.PRNGKey(seed), stream)


def objective(
    cfg: PretrainConfig, z: jax.Array, neg_idx: jax.Array
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The configured loss on embeddings ``z`` [B, F, D] with negatives ``neg_idx`` [B, N]."""
    if cfg.loss == "tcn":
        return tcn_loss(
            z, neg_idx, lambda_tcn=cfg.lambda_tcn, lambda_l1=cfg.lambda_l1, lambda_l2=cfg.lambda_l2
        )
    return vip_loss(
        z,
        neg_idx,
        gamma=cfg.gamma,
        lambda_vip=cfg.lambda_vip,
        lambda_l1=cfg.lambda_l1,
        lambda_l2=cfg.lambda_l2,
    )


def batch_loss(
    variables: Mapping[str, Any], frames: jax.Array, neg_idx: jax.Array, cfg: PretrainConfig
) -> tuple[jax.Array, tuple[dict[str, jax.Array], Any]]:
    """Loss of uint8 ``frames`` [B, F, R, R, 3] with training-mode BN; ``(loss, (metrics, new_batch_stats))``."""
    b, f = frames.shape[:2]
    z, new_stats = embed_train(variables, frames.reshape(b * f, *frames.shape[2:]), cfg.encoder)
    loss, metrics = objective(cfg, z.reshape(b, f, -1), neg_idx)
    return loss, (metrics, new_stats)


def _init_state(cfg: PretrainConfig) -> PretrainState:
    dummy = jnp.zeros((1, cfg.resolution, cfg.resolution, 3), jnp.uint8)
    variables = build_encoder(cfg.encoder).init(_root_key(cfg.seed, 0), dummy, train=False)
    params = variables["params"]
    return PretrainState(
        params=params,
        batch_stats=variables["batch_stats"],
        opt_state=make_optimizer(cfg).init(params),
        step=jnp.zeros((), jnp.int32),
        rng=_root_key(cfg.seed, 2),
    )


def _step_key(cfg: PretrainConfig) -> PretrainConfig:
    """``cfg`` with the fields that do not affect an update normalised, for compile caching."""
    return dataclasses.replace(cfg, num_steps=1, log_every=1, ckpt_every=1, seed=0)


@functools.lru_cache(maxsize=8)
def _init_fn(cfg: PretrainConfig, devices: tuple[jax.Device, ...]):
    repl = NamedSharding(make_mesh(list(devices)), PartitionSpec())
    return jax.jit(functools.partial(_init_state, cfg), out_shardings=repl)


def init_state(cfg: PretrainConfig, mesh: Mesh | None = None) -> PretrainState:
    """Fresh state (deterministic in ``cfg.seed``), replicated over ``mesh``."""
    mesh = mesh or make_mesh()
    key = dataclasses.replace(
        cfg, num_steps=1, log_every=1, ckpt_every=1
    )  # fields irrelevant to the init
    return _init_fn(key, tuple(mesh.devices.flat))()


def abstract_state(cfg: PretrainConfig, mesh: Mesh) -> PretrainState:
    """Shapes/dtypes/shardings of the state, without computing it (used as the restore target)."""
    repl = NamedSharding(mesh, PartitionSpec())
    shapes = jax.eval_shape(functools.partial(_init_state, cfg))
    return jax.tree.map(lambda s: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=repl), shapes)


@functools.lru_cache(maxsize=8)
def _train_step_fn(cfg: PretrainConfig, devices: tuple[jax.Device, ...]):
    mesh = make_mesh(list(devices))
    repl = NamedSharding(mesh, PartitionSpec())
    data = NamedSharding(mesh, PartitionSpec(DATA_AXIS))
    tx = make_optimizer(cfg)

    def step(
        state: PretrainState, batch: Mapping[str, jax.Array]
    ) -> tuple[PretrainState, dict[str, jax.Array]]:
        frames = batch["frames"]
        rng, k_neg = jax.random.split(state.rng)
        neg_idx = sample_negative_indices(k_neg, frames.shape[0], cfg.num_negatives)

        def loss_fn(params):
            return batch_loss(
                {"params": params, "batch_stats": state.batch_stats}, frames, neg_idx, cfg
            )

        (loss, (metrics, new_stats)), grads = jax.value_and_grad(loss_fn, has_aux=True)(
            state.params
        )
        updates, opt_state = tx.update(grads, state.opt_state, state.params)
        new_state = PretrainState(
            params=optax.apply_updates(state.params, updates),
            batch_stats=new_stats,
            opt_state=opt_state,
            step=state.step + 1,
            rng=rng,
        )
        grad_norm = jnp.sqrt(sum(jnp.sum(jnp.square(g)) for g in jax.tree.leaves(grads)))
        return new_state, {"loss": loss, "grad_norm": grad_norm, **metrics}

    return jax.jit(step, in_shardings=(repl, data), out_shardings=(repl, repl), donate_argnums=(0,))


def make_train_step(cfg: PretrainConfig, mesh: Mesh | None = None):
    """Jitted ``train_step(state, batch) -> (state, metrics)``; ``batch = {'frames': uint8 [B, F, R, R, 3]}``.

    Data parallel over ``mesh`` (default: all devices of the job): batch sharded on the clip axis,
    state replicated; the input state is donated.  ``B`` must be divisible by the device count.
    Compiled functions are cached per configuration.
    """
    mesh = mesh or make_mesh()
    return _train_step_fn(_step_key(cfg), tuple(mesh.devices.flat))


@functools.partial(jax.jit, static_argnames=("batch_clips", "loss"))
def _sample_indices(key: jax.Array, lengths: jax.Array, batch_clips: int, loss: str):
    k_clip, k_frame = jax.random.split(key)
    clip_ids = jax.random.choice(k_clip, lengths.shape[0], (batch_clips,), replace=False)
    sampler = sample_frame_indices if loss == "tcn" else sample_vip_indices
    return clip_ids.astype(jnp.int32), sampler(k_frame, lengths[clip_ids])


def _host_device() -> jax.Device:
    try:
        return jax.local_devices(backend="cpu")[0]
    except (
        RuntimeError
    ):  # CPU backend disabled (e.g. JAX_PLATFORMS=cuda): sample on the default device
        return jax.local_devices()[0]


def sample_batch_indices(
    cfg: PretrainConfig, lengths: np.ndarray, step: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(clip_ids [B], frame_idx [B, F])`` for update ``step``: a pure function of ``(cfg.seed, step, lengths)``.

    Clips are distinct within a batch (so in-batch negatives never come from the same clip).
    Computed on the host CPU device.
    """
    if len(lengths) < cfg.batch_clips:
        raise ValueError(
            f"dataset has {len(lengths)} clips but batch_clips={cfg.batch_clips} distinct clips are needed"
        )
    dev = _host_device()
    key = jax.device_put(jax.random.fold_in(_root_key(cfg.seed, 1), step), dev)
    clip_ids, frame_idx = _sample_indices(
        key, jax.device_put(np.asarray(lengths, np.int32), dev), cfg.batch_clips, cfg.loss
    )
    return np.asarray(clip_ids), np.asarray(frame_idx)


def make_batch(
    cfg: PretrainConfig, dataset: ClipDataset, step: int, rows: tuple[int, int] | None = None
) -> np.ndarray:
    """Host batch of update ``step``: uint8 [batch_clips, frames_per_clip, R, R, 3].

    ``rows=(lo, hi)`` returns only rows ``lo:hi`` of the global batch (only those clips are read).
    """
    clip_ids, frame_idx = sample_batch_indices(cfg, np.asarray(dataset.lengths), step)
    if rows is not None:
        clip_ids, frame_idx = clip_ids[rows[0] : rows[1]], frame_idx[rows[0] : rows[1]]
    return gather_frames(dataset, clip_ids, frame_idx, cfg.resolution)


def process_rows(sharding: NamedSharding, batch_size: int) -> tuple[int, int]:
    """``(lo, hi)``: the rows of a ``batch_size`` global batch held by this process's devices under ``sharding``.

    The span covering all of this process's shards (contiguous for a 1-D mesh over ``jax.devices()``);
    the whole batch in a single-process run.
    """
    spans = [
        idx[0].indices(batch_size)[:2] if idx else (0, batch_size)
        for idx in sharding.addressable_devices_indices_map((batch_size,)).values()
    ]
    return min(lo for lo, _ in spans), max(hi for _, hi in spans)


def global_batch(
    local: np.ndarray, rows: tuple[int, int], batch_size: int, sharding: NamedSharding
) -> jax.Array:
    """The global ``jax.Array`` [batch_size, ...] from this process's rows ``rows`` (``local``)."""
    lo = rows[0]

    def shard(idx: tuple[slice, ...]) -> np.ndarray:
        start, stop = idx[0].indices(batch_size)[:2] if idx else (0, batch_size)
        return local[start - lo : stop - lo]

    return jax.make_array_from_callback((batch_size, *local.shape[1:]), sharding, shard)


def _broadcast_flag(flag: bool) -> bool:
    """``flag`` of process 0 on every process (identity in a single-process run)."""
    if jax.process_count() == 1:
        return flag
    from jax.experimental import multihost_utils

    return bool(multihost_utils.broadcast_one_to_all(np.asarray(flag, np.int32)))


def _check_dataset(cfg: PretrainConfig, dataset: ClipDataset) -> None:
    lengths = np.asarray(dataset.lengths)
    if int(dataset.num_clips) != len(lengths):
        raise ValueError(
            f"dataset.num_clips={dataset.num_clips} but len(dataset.lengths)={len(lengths)}"
        )
    if len(lengths) < cfg.batch_clips:
        raise ValueError(
            f"dataset has {len(lengths)} clips; batch_clips={cfg.batch_clips} distinct clips are needed"
        )
    if lengths.min() < 3:
        bad = int(np.argmin(lengths))
        raise ValueError(f"clip {bad} has {int(lengths[bad])} frames; every clip needs >= 3")


def _check_resume_config(path: pathlib.Path, cfg: PretrainConfig) -> None:
    saved = json.loads(path.read_text())
    now = cfg.to_dict()
    diff = sorted(
        k
        for k in set(saved) | set(now)
        if k not in _RESUMABLE_FIELDS and saved.get(k) != now.get(k)
    )
    if diff:
        details = ", ".join(f"{k}: {saved.get(k)!r} -> {now.get(k)!r}" for k in diff)
        raise ValueError(
            f"{path} was written by a run with a different config ({details}); use a fresh out_dir"
        )


def _read_csv(path: pathlib.Path, upto: int) -> list[dict[str, float]]:
    if not path.is_file():
        return []
    with path.open() as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return [r for r in rows if r["step"] <= upto]


def _write_csv(path: pathlib.Path, rows: list[dict[str, float]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(float(r[k])) for k in CSV_FIELDS})


def _fmt_time(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}"


def pretrain(
    cfg: PretrainConfig,
    dataset: ClipDataset,
    out_dir: str | pathlib.Path,
    resume: bool = True,
    progress: bool = True,
    max_seconds: float | None = None,
) -> PretrainResult:
    """Train the encoder for ``cfg.num_steps`` updates; the final encoder goes to ``out_dir/encoder``.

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
    from tensorboardX import SummaryWriter  # local import: heavy, only needed for training

    out = pathlib.Path(out_dir)
    enc_path, ckpt_dir = out / "encoder", out / "checkpoints"
    cfg_path, csv_path = out / "pretrain_config.json", out / "metrics.csv"
    has_ckpt = ckpt_dir.is_dir() and any(p.name.isdigit() for p in ckpt_dir.iterdir())
    if not resume and (enc_path.exists() or has_ckpt):
        what = "a finished run (encoder/)" if enc_path.exists() else "checkpoints of an earlier run"
        raise FileExistsError(
            f"{out} already holds {what}; pass resume=True to continue it or choose a fresh out_dir"
        )
    _check_dataset(cfg, dataset)
    mesh = make_mesh()
    n_dev = mesh.devices.size
    n_proc, primary = jax.process_count(), jax.process_index() == 0
    if cfg.batch_clips % n_dev:
        where = f"{n_dev} devices of {n_proc} processes" if n_proc > 1 else f"{n_dev} local devices"
        raise ValueError(f"batch_clips={cfg.batch_clips} must be divisible by the {where}")
    out.mkdir(parents=True, exist_ok=True)
    if cfg_path.exists():
        _check_resume_config(cfg_path, cfg)
    barrier(
        "ag2jax_pretrain_config_checked"
    )  # every process has read the old config before it is rewritten
    if primary:
        cfg_path.write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")

    tag = f"[pretrain p{jax.process_index()}/{n_proc}]" if n_proc > 1 else "[pretrain]"
    log = (
        (lambda msg: print(msg.replace("[pretrain]", tag, 1), file=sys.stderr, flush=True))
        if progress
        else (lambda msg: None)
    )
    options = ocp.CheckpointManagerOptions(
        max_to_keep=3, create=True, enable_async_checkpointing=False
    )
    with ocp.CheckpointManager(ckpt_dir.absolute(), options=options) as mngr:
        latest = mngr.latest_step()
        if latest is not None:
            state = mngr.restore(latest, args=ocp.args.StandardRestore(abstract_state(cfg, mesh)))
            log(f"[pretrain] resumed from {ckpt_dir} at step {latest}")
        else:
            state = init_state(cfg, mesh)
        start = int(state.step)
        rows = _read_csv(csv_path, start)
        if max_seconds is not None and not max_seconds > 0:
            raise ValueError(f"max_seconds={max_seconds!r} must be > 0 (or None for no budget)")
        if start >= cfg.num_steps and enc_path.exists():
            variables, _ = load_encoder(enc_path)
            log(
                f"[pretrain] {out} already finished ({start} >= {cfg.num_steps} steps); loaded {enc_path}"
            )
            return PretrainResult(jax.device_get(variables), cfg, rows, enc_path, start)
        barrier(
            "ag2jax_pretrain_csv_read"
        )  # every process has read the CSV before process 0 rewrites it
        if primary:
            _write_csv(csv_path, rows)  # drop rows logged after the checkpoint we resumed from

        train_step = make_train_step(cfg, mesh)
        data_sharding = NamedSharding(mesh, PartitionSpec(DATA_AXIS))
        rows_here = process_rows(data_sharding, cfg.batch_clips)
        writer = (
            SummaryWriter(str(out / "tb"), purge_step=start + 1 if start else None)
            if primary
            else None
        )
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        try:
            pending = (
                pool.submit(make_batch, cfg, dataset, start, rows_here)
                if start < cfg.num_steps
                else None
            )
            t_ref, ref_step = time.perf_counter(), start
            t_start, budget_hit = t_ref, False
            with csv_path.open("a", newline="") if primary else open(os.devnull, "w") as fcsv:
                wcsv = csv.DictWriter(fcsv, fieldnames=CSV_FIELDS)
                for s in range(start, cfg.num_steps):
                    frames = pending.result()
                    pending = (
                        pool.submit(make_batch, cfg, dataset, s + 1, rows_here)
                        if s + 1 < cfg.num_steps
                        else None
                    )
                    batch = global_batch(frames, rows_here, cfg.batch_clips, data_sharding)
                    state, metrics = train_step(state, {"frames": batch})
                    done = s + 1
                    if s == start:  # exclude compilation from the throughput
                        jax.block_until_ready(metrics)
                        log(
                            f"[pretrain] first step (incl. compile) took {time.perf_counter() - t_ref:.1f}s"
                        )
                        t_ref, ref_step = time.perf_counter(), done
                    if (
                        max_seconds is not None
                        and done < cfg.num_steps
                        and (n_proc == 1 or done % cfg.log_every == 0)
                    ):
                        # every process must stop at the same step: decide on process 0's clock
                        budget_hit = _broadcast_flag(time.perf_counter() - t_start >= max_seconds)
                    if done % cfg.log_every == 0 or done == cfg.num_steps or budget_hit:
                        m = {k: float(v) for k, v in jax.device_get(metrics).items()}
                        now = time.perf_counter()
                        rate = (
                            (done - ref_step) * cfg.batch_clips / (now - t_ref)
                            if done > ref_step
                            else float("nan")
                        )
                        row = {
                            "step": float(done),
                            "loss": m["loss"],
                            "l_tcn": m.get("l_tcn", float("nan")),
                            "l_vip": m.get("l_vip", float("nan")),
                            "l_reg": m["l_reg"],
                            "clips_per_s": rate,
                        }
                        rows.append(row)
                        wcsv.writerow({k: repr(float(row[k])) for k in CSV_FIELDS})
                        fcsv.flush()
                        for k, v in m.items() if writer is not None else ():
                            writer.add_scalar(f"pretrain/{k}", v, done)
                        if writer is not None and math.isfinite(rate):
                            writer.add_scalar("pretrain/clips_per_s", rate, done)
                        eta = (
                            (cfg.num_steps - done) * cfg.batch_clips / rate
                            if rate > 0
                            else float("nan")
                        )
                        log(
                            f"[pretrain] step {done}/{cfg.num_steps} loss {m['loss']:.4f} "
                            f"{rate:.1f} clips/s ETA {_fmt_time(eta)}"
                        )
                    if done % cfg.ckpt_every == 0 or done == cfg.num_steps or budget_hit:
                        mngr.save(done, args=ocp.args.StandardSave(state))
                    if budget_hit:
                        log(
                            f"[pretrain] time budget of {max_seconds:.0f}s spent: stopping at step "
                            f"{done}/{cfg.num_steps} (checkpointed; resume continues)"
                        )
                        break
            mngr.wait_until_finished()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            if writer is not None:
                writer.close()

    variables = jax.device_get({"params": state.params, "batch_stats": state.batch_stats})
    barrier(
        "ag2jax_pretrain_trained"
    )  # all processes saw the old encoder (if any) before it is replaced
    if primary:
        if enc_path.exists():
            log(
                f"[pretrain] replacing the encoder of the earlier, shorter run at {enc_path} (resume extended it)"
            )
        save_encoder(enc_path, variables, cfg.encoder, overwrite=enc_path.exists())
        log(f"[pretrain] wrote {enc_path}")
    barrier("ag2jax_pretrain_encoder_written")
    return PretrainResult(variables, cfg, rows, enc_path, int(state.step))
