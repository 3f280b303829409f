"""What a Python-heavy thread beside the pretraining costs it, one update per device call or
``updates_per_call`` of them.

    python benchmarks/pretrain_calls.py --out benchmarks/results/cpu_<date>/pretrain_calls

The cold start pretrains the default encoder while the run's programs compile on a thread
(`ag2jax.pipeline`); tracing is Python that holds the interpreter lock, and the pretraining
loop needs that lock for every device call it makes. This runs `ag2jax.vision.pretrain` on a
tiny encoder (ResNet18, width 8, 32 px, 4 clips per batch: little compute per update, so the
host's share shows, as on a GPU) for ``--steps`` updates, in four conditions interleaved
``--repeats`` times: ``updates_per_call`` 1 or ``--k``, ``alone`` or ``beside`` a thread that
traces pull_drawer's env step in a loop (``jax.make_jaxpr``: tracing only, no XLA compile).
Writes ``pretrain_calls.{md,csv,json}`` to --out: per condition the median seconds per update
(first call and its compile excluded) and the traces finished meanwhile.
"""

from __future__ import annotations

import dataclasses
import pathlib
import statistics
import tempfile

from ag2jax.eval import bench

FIELDS = ("updates_per_call", "condition", "repeats", "ms_per_update", "traces")


def _config(k: int, steps: int):
    from ag2jax.vision.pretrain_config import PretrainConfig
    from ag2jax.vision.resnet import EncoderConfig

    enc = EncoderConfig(depth=18, width=8, embed_dim=32, dtype="float32")
    return PretrainConfig(
        encoder=enc, batch_clips=4, resolution=32, num_steps=steps, log_every=steps,
        ckpt_every=steps, updates_per_call=k,
    )  # fmt: skip


def _run(k: int, steps: int, beside: bool, dataset) -> tuple[float, int]:
    """(ms per update after the first call, traces finished beside it)."""
    from ag2jax.vision.pretrain import pretrain

    with bench.tracing_beside(beside) as traces, tempfile.TemporaryDirectory() as d:
        res = pretrain(_config(k, steps), dataset, pathlib.Path(d) / "p", progress=False)
    clips_per_s = res.metrics[-1]["clips_per_s"]
    return 1e3 * res.cfg.batch_clips / clips_per_s, len(traces)


def main() -> None:
    ap = bench.parser(__doc__)
    ap.add_argument("--steps", type=int, default=201, help="updates per run (one call excluded)")
    ap.add_argument("--k", type=int, default=10, help="updates_per_call of the grouped runs")
    ap.add_argument("--repeats", type=int, default=3)
    bench.add_common_args(ap, quick_help="one repeat of 41 updates")
    a = ap.parse_args()
    steps, repeats = (41, 1) if a.quick else (a.steps, a.repeats)
    from ag2jax.data.clips import InMemoryClips, moving_bar_clips

    dataset = InMemoryClips(moving_bar_clips(num_clips=8, length=12, size=32, seed=0))
    conds = [(k, c) for k in (1, a.k) for c in ("alone", "beside")]
    for k in (1, a.k):  # compile both programs outside the timings
        _run(k, 2 * k + 1, False, dataset)
    times: dict[tuple[int, str], list[tuple[float, int]]] = {c: [] for c in conds}
    out = pathlib.Path(a.out)
    for r in range(repeats):
        for k, c in conds:
            times[k, c].append(_run(k, steps, c == "beside", dataset))
            ms, n = times[k, c][-1]
            print(f"[pretrain_calls] repeat {r + 1} K={k} {c}: {ms:.2f} ms/update ({n} traces)")
        rows = [
            {
                "updates_per_call": k,
                "condition": c,
                "repeats": len(v),
                "ms_per_update": round(statistics.median(t[0] for t in v), 2),
                "traces": sum(t[1] for t in v),
            }
            for (k, c), v in times.items()
            if v
        ]
        meta = {"device": bench.device_card(), "steps": steps, "config": dataclasses.asdict(
            _config(a.k, steps))}  # fmt: skip
        md = bench.write_rows(out / "pretrain_calls", rows, FIELDS, meta=meta)
    print(md)


if __name__ == "__main__":
    main()
