"""What a retargeting beside it costs a compile: on a thread of this process or in a child.

    python benchmarks/retarget_apart.py --repeats 3 --out benchmarks/results/cpu_<date>/apart

Table I trains a run while the previous run is retargeted to the Panda and the next task's
programs compile ahead (`ag2jax.eval.table1`). This times the Python-heavy part of such a
compile, tracing and compiling a task's env step (``jax.jit(env.step).lower(...).compile()``
after ``jax.clear_caches()``), in three conditions, interleaved ``--repeats`` times:
``alone``; ``thread``, while a thread of this process retargets a saved trajectory in a loop
(`ag2jax.retarget.hooks.retarget_saved`, what Table I did until 2026-12-24); ``process``,
while a child process does (`ag2jax.retarget.apart.retarget_apart`, what it does now). The
trajectory is the GPU-trained pull_drawer policy of tests/data, retargeted without video.
Writes ``retarget_apart.{md,csv,json}`` to --out: per condition the median trace and
compile seconds and the retargetings finished meanwhile.
"""

from __future__ import annotations

import pathlib
import shutil
import statistics
import tempfile
import threading
import time

from ag2jax.eval import bench

DATA = pathlib.Path(__file__).resolve().parents[1] / "tests/data/pull_drawer_gpu_policy_s1.npz"
CONDITIONS = ("alone", "thread", "process")
FIELDS = ("condition", "repeats", "trace_s", "compile_s", "total_s", "retargetings")


def _compile_once(task: str) -> tuple[float, float]:
    """(trace s, compile s) of a fresh ``jit(env.step)`` of ``task``."""
    import jax
    import jax.numpy as jnp

    from ag2jax import envs

    env = envs.make(task)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    jax.clear_caches()
    t0 = time.perf_counter()
    lowered = jax.jit(env.step).lower(state, jnp.zeros(env.action_size))
    t1 = time.perf_counter()
    lowered.compile()
    return t1 - t0, time.perf_counter() - t1


def _beside(condition: str, run_dir: pathlib.Path, task: str) -> tuple[float, float, int]:
    """One compile with ``condition``'s retargeting loop running beside it."""
    from ag2jax.retarget.apart import retarget_apart
    from ag2jax.retarget.hooks import retarget_saved

    if condition == "alone":
        return (*_compile_once(task), 0)
    fn = retarget_saved if condition == "thread" else retarget_apart
    stop, done = threading.Event(), []

    def loop() -> None:
        while not stop.is_set():
            fn(run_dir, video=False, log=lambda m: None)
            done.append(1)

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    time.sleep(5.0)  # the retargeting past its imports, into its IK loop
    try:
        trace_s, compile_s = _compile_once(task)
    finally:
        stop.set()
        t.join()
    return trace_s, compile_s, len(done)


def main() -> None:
    ap = bench.parser(__doc__)
    ap.add_argument("--task", default="pull_drawer", help="whose env step is compiled")
    ap.add_argument("--repeats", type=int, default=3)
    bench.add_common_args(ap, quick_help="one repeat")
    a = ap.parse_args()
    repeats = 1 if a.quick else a.repeats
    out = pathlib.Path(a.out)
    times: dict[str, list[tuple[float, float, int]]] = {c: [] for c in CONDITIONS}
    with tempfile.TemporaryDirectory() as d:
        run_dir = pathlib.Path(d) / "run"
        run_dir.mkdir()
        shutil.copy(DATA, run_dir / "proxy_trajectory.npz")
        _compile_once(a.task)  # imports and first-use costs out of the timings
        for r in range(repeats):
            for c in CONDITIONS:
                times[c].append(_beside(c, run_dir, a.task))
                print(
                    f"[retarget_apart] repeat {r + 1} {c}: trace {times[c][-1][0]:.2f} s, "
                    f"compile {times[c][-1][1]:.2f} s",
                    flush=True,
                )
            rows = [
                {
                    "condition": c,
                    "repeats": len(v),
                    "trace_s": round(statistics.median(t[0] for t in v), 2),
                    "compile_s": round(statistics.median(t[1] for t in v), 2),
                    "total_s": round(statistics.median(t[0] + t[1] for t in v), 2),
                    "retargetings": sum(t[2] for t in v),
                }
                for c, v in times.items()
                if v
            ]
            meta = {"device": bench.device_card(), "task": a.task}
            md = bench.write_rows(out / "retarget_apart", rows, FIELDS, meta=meta)
    print(md)


if __name__ == "__main__":
    main()
