"""The benchmark harness every script in ``benchmarks/`` uses: timer, CLI options, writer.

* :func:`median_time`: the median wall time of a jitted call, each call ended with
  ``jax.block_until_ready`` (JAX dispatches asynchronously: without the block a call's time
  would be its dispatch only). The median, not the mean, so one slow repeat (a GC pause, a
  neighbour on the host) does not move the figure.
* :func:`add_common_args`: ``--quick`` (tiny sizes, CPU smoke run), ``--out`` and optionally
  ``--trace`` (a ``jax.profiler`` trace; summarise it with ``benchmarks/trace_summary.py``).
* :func:`write_table`: a result table as ``STEM.csv`` + ``STEM.json`` (strict JSON: a failed
  or skipped measurement, NaN, is ``null``) + ``STEM.md``, through `ag2jax.io`.
* :func:`add_workload_args` / :func:`workload_encoder`: the visual-reward training workload
  (task, camera, env counts, image size, encoder) of ``train_throughput.py`` and
  ``step_breakdown.py``.
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import statistics
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any

from ag2jax.io import atomic_write_text, markdown_table, write_csv, write_json

# Relative to the working directory (the repository root in every documented command), so a
# result lands beside the README that records it.
DEFAULT_OUT = "benchmarks/results"


# ----------------------------------------------------------------------------- timing
def median_time(fn: Callable[..., Any], *args: Any, repeats: int, warmup: int = 0) -> float:
    """Median over ``repeats`` of the wall time (s) of ``fn(*args)``, each call blocked until
    its outputs are ready, after ``warmup`` untimed calls (``fn`` should already be compiled,
    or be warmed up here)."""
    import jax

    for _ in range(warmup):
        jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


@contextlib.contextmanager
def profiled(trace_dir: str | pathlib.Path | None) -> Iterator[None]:
    """A ``jax.profiler`` trace (perfetto file included) of the block into ``trace_dir``;
    nothing when ``trace_dir`` is None."""
    if not trace_dir:
        yield
        return
    import jax

    jax.profiler.start_trace(str(trace_dir), create_perfetto_trace=True)
    try:
        yield
    finally:
        jax.profiler.stop_trace()


def compiled_median_time(
    fn: Callable[..., Any],
    *args: Any,
    repeats: int,
    trace_dir: str | pathlib.Path | None = None,
) -> float:
    """One untimed call (compiles ``fn``), then :func:`median_time`, profiled if ``trace_dir``
    (the trace then holds the timed calls only)."""
    import jax

    jax.block_until_ready(fn(*args))
    with profiled(trace_dir):
        return median_time(fn, *args, repeats=repeats)


def reward_caster(env: Any) -> str:
    """The ray caster (``RayRenderer.caster``) of a visual-reward env's reward renderer."""
    return env.reward_fn.renderer.caster


def device_card() -> str:
    """``platform:device kind`` of the first JAX device, e.g. ``gpu:NVIDIA H100 80GB HBM3``."""
    import jax

    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '?')}"


# ----------------------------------------------------------------------------- command line
def add_common_args(
    ap: argparse.ArgumentParser,
    quick_help: str = "tiny sizes for a CPU smoke run (not meaningful numbers)",
    out_default: str | None = DEFAULT_OUT,
    trace_help: str | None = None,
) -> None:
    """``--quick``, ``--out DIR`` (required when ``out_default`` is None) and, if
    ``trace_help`` is given, ``--trace DIR``."""
    ap.add_argument("--quick", action="store_true", help=quick_help)
    ap.add_argument(
        "--out",
        default=out_default,
        required=out_default is None,
        metavar="DIR",
        help="output folder (CSV, JSON, markdown)"
        + (f"; default {out_default}" if out_default else ""),
    )
    if trace_help:
        ap.add_argument("--trace", default=None, metavar="DIR", help=trace_help)


def parser(doc: str | None) -> argparse.ArgumentParser:
    """An argument parser whose ``--help`` shows the script's docstring as written."""
    return argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def csv_ints(text: str) -> list[int]:
    """``"1024,4096"`` -> ``[1024, 4096]``."""
    return [int(x) for x in text.split(",") if x]


# ----------------------------------------------------------------------------- writing
def write_table(
    stem: str | pathlib.Path,
    rows: Sequence[Mapping[str, Any]],
    *,
    fields: Iterable[str] | None = None,
    markdown: str | None = None,
    meta: Mapping[str, Any] | None = None,
    indent: int = 2,
) -> list[pathlib.Path]:
    """Writes ``STEM.csv`` (``fields``, default the first row's keys), ``STEM.json`` and, if
    given, ``STEM.md``; returns the paths written.

    The JSON is the list of rows, or ``{**meta, "rows": rows}`` when ``meta`` is given (device,
    arguments, ... that belong to the whole table rather than to a row). Each file is replaced
    atomically, so calling this after every measurement keeps what a run cut short measured.
    """
    stem = pathlib.Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [
        write_csv(f"{stem}.csv", rows, fields),
        write_json(f"{stem}.json", list(rows) if meta is None else {**meta, "rows": rows}, indent),
    ]
    if markdown is not None:
        paths.append(atomic_write_text(f"{stem}.md", markdown.rstrip("\n") + "\n"))
    return paths


def write_rows(
    stem: str | pathlib.Path,
    rows: Sequence[Mapping[str, Any]],
    fields: Sequence[str],
    *,
    note: str = "",
    meta: Mapping[str, Any] | None = None,
) -> str:
    """`write_table` of ``rows`` with the markdown table of their ``fields`` (``note`` as a
    paragraph under it); returns that markdown."""
    md = markdown_table(fields, [[r[f] for f in fields] for r in rows])
    md += f"\n\n{note}" if note else ""
    write_table(stem, rows, fields=fields, markdown=md, meta=meta)
    return md


# ----------------------------------------------------------------------------- workload
def add_workload_args(ap: argparse.ArgumentParser) -> None:
    """Task, camera, env counts, image size and encoder of the visual-reward workload."""
    ap.add_argument("--task", default="pull_drawer")
    ap.add_argument("--camera", default="front")
    ap.add_argument("--envs", default="2048,4096", help="comma-separated env counts")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument(
        "--depth",
        type=int,
        default=50,
        help="random-init ResNet depth (the weights do not change the cost)",
    )
    ap.add_argument("--encoder", default=None, help="use this encoder instead of a random-init one")
    ap.add_argument(
        "--still-frame-chunks",
        type=int,
        default=0,
        help="the visual reward's still_frame_chunks (default 0: every frame embedded, the "
        "encoder-bound cost, as training does by default; K >= 1 skips still frames: "
        "benchmarks/still_frames.py)",
    )


def workload_encoder(a: argparse.Namespace) -> tuple[Any, Any]:
    """(variables, EncoderConfig): ``--encoder`` loaded, else a random-init ResNet of
    ``--depth`` (embedding 1024 for ResNet50, as the pretrained one, else 512)."""
    import jax

    from ag2jax.vision.encoder_artifact import load_encoder
    from ag2jax.vision.resnet import EncoderConfig, init_encoder

    if a.encoder:
        return load_encoder(a.encoder)
    ecfg = EncoderConfig(depth=a.depth, embed_dim=1024 if a.depth == 50 else 512)
    return init_encoder(ecfg, jax.random.PRNGKey(0), a.image_size), ecfg


# ----------------------------------------------------------------------------- load beside


@contextlib.contextmanager
def tracing_beside(enabled: bool = True, task: str = "pull_drawer") -> Iterator[list[int]]:
    """During the ``with`` body (if ``enabled``), a thread traces ``task``'s env step in a loop
    (``jax.make_jaxpr``: Python that holds the interpreter lock, as the tracing of a compile
    beside a job does). Yields a list that holds one entry per finished trace."""
    import threading

    import jax
    import jax.numpy as jnp

    from ag2jax import envs

    env = envs.make(task)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    stop, done = threading.Event(), []

    def loop() -> None:
        while not stop.is_set():
            jax.make_jaxpr(env.step)(state, jnp.zeros(env.action_size))
            done.append(1)

    thread = threading.Thread(target=loop, daemon=True)
    if enabled:
        thread.start()
    try:
        yield done
    finally:
        stop.set()
        if enabled:
            thread.join()
