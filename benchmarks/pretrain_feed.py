"""The host's work to feed one pretraining device call, alone or beside a thread that traces.

    python benchmarks/pretrain_feed.py --out benchmarks/results/cpu_<date>/pretrain_feed

The cold start pretrains the default encoder while the run's programs compile on a thread; the
pretraining's feeder thread builds the next chunk of ``updates_per_call`` batches meanwhile, and
every Python call it makes waits for the interpreter lock. This times building one chunk of the
gpu profile's shape (10 updates x 64 clips x 3 frames at 128 px) from an in-memory dataset of
``--clips`` clips x 48 frames (random pixels: the work does not depend on them) with three
feeders: ``per_update`` (before the twenty-sixth session: one index call per update and one
``frames`` call per clip), ``per_chunk`` (`ag2jax.vision.pretrain_data.make_chunk`: one index
call and one gather per chunk) and ``blocks`` (`ChunkFeeder`, what the pretraining runs: one
index call per 50 chunks, one gather per chunk), each ``alone`` or ``beside`` a thread tracing
pull_drawer's env step in a loop (``jax.make_jaxpr``), interleaved ``--repeats`` times. Checks
that the feeders build the same bytes. Writes ``pretrain_feed.{md,csv,json}`` to --out: the
median ms per chunk per condition.
"""

from __future__ import annotations

import dataclasses
import pathlib
import statistics
import time

import numpy as np

from ag2jax.eval import bench

FIELDS = ("feeder", "condition", "clips", "chunks", "repeats", "ms_per_chunk")


class ClipByClip:
    """The protocol of an in-memory dataset without its ``array``: read one clip per call."""

    def __init__(self, inner) -> None:
        self.inner, self.num_clips, self.lengths = inner, inner.num_clips, inner.lengths

    def frames(self, clip_index, frame_indices):
        return self.inner.frames(clip_index, frame_indices)


def _chunk(feeder: str, cfg, dataset, first: int, blocks) -> np.ndarray:
    from ag2jax.vision.pretrain_data import make_chunk

    rows, k = (0, cfg.batch_clips), cfg.updates_per_call
    if feeder == "blocks":
        return blocks(first, k)
    if feeder == "per_chunk":
        return make_chunk(cfg, dataset, first, k, rows)
    slow = ClipByClip(dataset)
    return np.concatenate([make_chunk(cfg, slow, first + i, 1, rows, pad=False) for i in range(k)])


def _time(feeder: str, cfg, dataset, chunks: int, beside: bool) -> tuple[float, np.ndarray]:
    """(ms per chunk over ``chunks`` chunks, the last chunk)."""
    from ag2jax.vision.pretrain_data import ChunkFeeder

    blocks = ChunkFeeder(cfg, dataset, (0, cfg.batch_clips))  # fresh: its first block is timed
    with bench.tracing_beside(beside):
        time.sleep(0.5 if beside else 0)  # the tracing thread is running
        t0 = time.perf_counter()
        for c in range(chunks):
            last = _chunk(feeder, cfg, dataset, c * cfg.updates_per_call, blocks)
        return 1e3 * (time.perf_counter() - t0) / chunks, last


def main() -> None:
    ap = bench.parser(__doc__)
    ap.add_argument("--clips", type=int, default=360)
    ap.add_argument("--chunks", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    bench.add_common_args(ap, quick_help="72 clips, 2 chunks, one repeat")
    a = ap.parse_args()
    clips, chunks, repeats = (72, 2, 1) if a.quick else (a.clips, a.chunks, a.repeats)
    from ag2jax.data.clips import InMemoryClips
    from ag2jax.vision.pretrain_config import PretrainConfig

    cfg = dataclasses.replace(PretrainConfig(), updates_per_call=10, batch_clips=64)
    rng = np.random.default_rng(0)
    dataset = InMemoryClips(
        [rng.integers(0, 256, (48, 128, 128, 3), np.uint8) for _ in range(clips)]
    )
    feeders = ("per_update", "per_chunk", "blocks")
    for f in feeders:  # compile each feeder's index program
        _time(f, cfg, dataset, 1, False)
    conds = [(f, c) for f in feeders for c in ("alone", "beside")]
    times: dict[tuple[str, str], list[float]] = {k: [] for k in conds}
    out = pathlib.Path(a.out)
    for r in range(repeats):
        last = {}
        for f, c in conds:
            ms, last[f] = _time(f, cfg, dataset, chunks, c == "beside")
            times[f, c].append(ms)
            print(f"[pretrain_feed] repeat {r + 1} {f} {c}: {ms:.1f} ms per chunk", flush=True)
        if any(not np.array_equal(last["per_update"], last[f]) for f in feeders):
            raise SystemExit("the feeders built different chunks")
        rows = [
            {"feeder": f, "condition": c, "clips": clips, "chunks": chunks, "repeats": len(v),
             "ms_per_chunk": round(statistics.median(v), 1)}
            for (f, c), v in times.items() if v
        ]  # fmt: skip
        meta = {"device": bench.device_card()}
        md = bench.write_rows(out / "pretrain_feed", rows, FIELDS, meta=meta)
    print(md)


if __name__ == "__main__":
    main()
