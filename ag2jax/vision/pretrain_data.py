"""Feeding pretraining: the batch of every update, and each process's part of it.

Batch of update ``s``: ``key_s = fold_in(root_key(seed, DATA_STREAM), s)`` picks
``batch_clips`` distinct clips and, per clip, the frame indices (``i<j<k`` for TCN,
``(s, t, t+1, g)`` for VIP); frames are read from the dataset and stacked to uint8
``[B, F, R, R, 3]``.  The batch is a pure function of ``(seed, s)``, so a resumed run sees
exactly the batches of an uninterrupted one.

Multi-process: every process computes the same global index set and reads only the clips of
the rows its own devices hold (:func:`process_rows`); :func:`global_batch` assembles the
sharded global array from those rows.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding

from ag2jax.data.clips import ClipDataset, gather_frames
from ag2jax.vision.losses import sample_frame_indices, sample_vip_indices
from ag2jax.vision.pretrain_config import DATA_STREAM, PretrainConfig, root_key


def _batch_indices(
    key: jax.Array, lengths: jax.Array, batch_clips: int, loss: str
) -> tuple[jax.Array, jax.Array]:
    """``batch_clips`` distinct clips, then the loss's frame indices within each."""
    k_clip, k_frame = jax.random.split(key)
    clip_ids = jax.random.choice(k_clip, lengths.shape[0], (batch_clips,), replace=False)
    sampler = sample_frame_indices if loss == "tcn" else sample_vip_indices
    return clip_ids.astype(jnp.int32), sampler(k_frame, lengths[clip_ids])


@functools.partial(jax.jit, static_argnames=("count", "batch_clips", "loss"))
def _sample_indices(
    root: jax.Array, first: jax.Array, lengths: jax.Array, count: int, batch_clips: int, loss: str
) -> tuple[jax.Array, jax.Array]:
    """:func:`_batch_indices` of updates ``first .. first+count-1`` (key ``fold_in(root, s)``)."""
    keys = jax.vmap(lambda s: jax.random.fold_in(root, s))(first + jnp.arange(count))
    return jax.vmap(lambda k: _batch_indices(k, lengths, batch_clips, loss))(keys)


def _host_device() -> jax.Device:
    """The host CPU device, so index sampling never waits behind the accelerator's queue."""
    try:
        return jax.local_devices(backend="cpu")[0]
    except RuntimeError:  # CPU backend disabled (e.g. JAX_PLATFORMS=cuda): use the default device
        return jax.local_devices()[0]


def sample_chunk_indices(
    cfg: PretrainConfig, lengths: np.ndarray, first: int, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(clip_ids [count, B], frame_idx [count, B, F])`` of updates ``first ..
    first+count-1``, each a pure function of ``(cfg.seed, step, lengths)``, in one call on the
    host CPU device (so it never waits behind the accelerator's queue).

    Clips are distinct within a batch (so in-batch negatives never come from the same clip).
    """
    if len(lengths) < cfg.batch_clips:
        raise ValueError(
            f"dataset has {len(lengths)} clips but batch_clips={cfg.batch_clips} "
            "distinct clips are needed"
        )
    dev = _host_device()
    root = jax.device_put(root_key(cfg.seed, DATA_STREAM), dev)
    clip_ids, frame_idx = _sample_indices(
        root,
        jax.device_put(np.int32(first), dev),
        jax.device_put(np.asarray(lengths, np.int32), dev),
        count,
        cfg.batch_clips,
        cfg.loss,
    )
    return np.asarray(clip_ids), np.asarray(frame_idx)


def sample_batch_indices(
    cfg: PretrainConfig, lengths: np.ndarray, step: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(clip_ids [B], frame_idx [B, F])`` of update ``step`` (:func:`sample_chunk_indices`)."""
    clip_ids, frame_idx = sample_chunk_indices(cfg, lengths, step, 1)
    return clip_ids[0], frame_idx[0]


def make_batch(
    cfg: PretrainConfig, dataset: ClipDataset, step: int, rows: tuple[int, int] | None = None
) -> np.ndarray:
    """Host batch of update ``step``: uint8 [batch_clips, frames_per_clip, R, R, 3].

    ``rows=(lo, hi)`` returns only rows ``lo:hi`` of the global batch (only those clips are read).
    """
    return make_chunk(cfg, dataset, step, 1, rows or (0, cfg.batch_clips), pad=False)[0]


def process_rows(sharding: NamedSharding, batch_size: int) -> tuple[int, int]:
    """``(lo, hi)``: the rows of a ``batch_size`` global batch held by this process's devices
    under ``sharding``.

    The span covering all of this process's shards (contiguous for a 1-D mesh over
    ``jax.devices()``); the whole batch in a single-process run.
    """
    spans = [
        idx[0].indices(batch_size)[:2] if idx else (0, batch_size)
        for idx in sharding.addressable_devices_indices_map((batch_size,)).values()
    ]
    return min(lo for lo, _ in spans), max(hi for _, hi in spans)


def global_batch(
    local: np.ndarray,
    rows: tuple[int, int],
    batch_size: int,
    sharding: NamedSharding,
    axis: int = 0,
) -> jax.Array:
    """The global ``jax.Array`` from this process's rows ``rows`` (``local``) of a
    ``batch_size`` batch whose clip axis is ``axis`` ([batch_size, ...] for ``axis=0``;
    [K, batch_size, ...] for a chunk of K batches, ``axis=1``)."""
    lo = rows[0]
    shape = (*local.shape[:axis], batch_size, *local.shape[axis + 1 :])

    def shard(idx: tuple[slice, ...]) -> np.ndarray:
        start, stop = idx[axis].indices(batch_size)[:2] if idx else (0, batch_size)
        return local[(slice(None),) * axis + (slice(start - lo, stop - lo),)]

    return jax.make_array_from_callback(shape, sharding, shard)


def make_chunk(
    cfg: PretrainConfig,
    dataset: ClipDataset,
    first: int,
    n: int,
    rows: tuple[int, int],
    pad: bool = True,
    indices: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Host batches of updates ``first .. first+n-1`` (``rows`` of each), stacked, and padded
    with zeros to ``cfg.updates_per_call`` (``pad``): uint8 [K, hi-lo, F, R, R, 3]. One index
    call (none when given the updates' ``indices``) and one gather (`gather_frames`)."""
    count = cfg.updates_per_call if pad else n  # one index program for every chunk
    if indices is None:
        indices = sample_chunk_indices(cfg, np.asarray(dataset.lengths), first, count)
    (clip_ids, frame_idx), (lo, hi) = indices, rows
    frames = gather_frames(dataset, clip_ids[:n, lo:hi], frame_idx[:n, lo:hi], cfg.resolution)
    if n == count:
        return frames
    out = np.zeros((count, *frames.shape[1:]), np.uint8)
    out[:n] = frames
    return out


class ChunkFeeder:
    """``feeder(first, n)`` = ``make_chunk(cfg, dataset, first, n, rows)``, with the indices
    sampled for ``block_calls`` device calls of updates per index call (aligned blocks of
    ``block_calls * updates_per_call`` updates): an index call is a JAX dispatch, which beside a
    thread holding the interpreter lock waits for it several times."""

    def __init__(
        self,
        cfg: PretrainConfig,
        dataset: ClipDataset,
        rows: tuple[int, int],
        block_calls: int = 50,
    ) -> None:
        self.cfg, self.dataset, self.rows = cfg, dataset, rows
        self.size = block_calls * cfg.updates_per_call
        self.lengths = np.asarray(dataset.lengths)
        self.blocks: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _block(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        if b not in self.blocks:
            self.blocks = {k: v for k, v in self.blocks.items() if k == b - 1}  # one kept
            self.blocks[b] = sample_chunk_indices(self.cfg, self.lengths, b * self.size, self.size)
        return self.blocks[b]

    def indices(self, first: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        """(clip_ids [count, B], frame_idx [count, B, F]) of updates ``first ..``."""
        parts, s = [], first
        while s < first + count:
            b = s // self.size
            lo, hi = s - b * self.size, min(self.size, first + count - b * self.size)
            parts.append(tuple(a[lo:hi] for a in self._block(b)))
            s = b * self.size + hi
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def __call__(self, first: int, n: int) -> np.ndarray:
        idx = self.indices(first, self.cfg.updates_per_call)
        return make_chunk(self.cfg, self.dataset, first, n, self.rows, indices=idx)


def check_dataset(cfg: PretrainConfig, dataset: ClipDataset) -> None:
    """Raise unless ``dataset`` is consistent and can fill a batch (enough clips, >= 3 frames)."""
    lengths = np.asarray(dataset.lengths)
    if int(dataset.num_clips) != len(lengths):
        raise ValueError(
            f"dataset.num_clips={dataset.num_clips} but len(dataset.lengths)={len(lengths)}"
        )
    if len(lengths) < cfg.batch_clips:
        raise ValueError(
            f"dataset has {len(lengths)} clips; batch_clips={cfg.batch_clips} "
            "distinct clips are needed"
        )
    if lengths.min() < 3:
        bad = int(np.argmin(lengths))
        raise ValueError(f"clip {bad} has {int(lengths[bad])} frames; every clip needs >= 3")
