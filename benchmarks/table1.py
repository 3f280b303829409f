"""Paper Table I in one command, cell by cell, into a store that only grows.

    python benchmarks/table1.py --profile gpu --budget-minutes 50             # as much as fits
    python benchmarks/table1.py --profile gpu --resume --rows ours,ours_proxy  # continue it
    python benchmarks/table1.py --rows oracle,vip --tasks pull_drawer --cameras front --resume
    python benchmarks/table1.py --report                   # tabulate the store, train nothing
    python benchmarks/table1.py --merge gpu_box/store      # another machine's cells, then --report
    python benchmarks/table1.py --quick --tasks pull_drawer --cameras front --seeds 0  # smoke

Rows (`ag2jax.eval.table1_rows.ROWS`, ``--list-rows``): Ours (the proxy's run retargeted to
the Panda), Ours (Proxy), w/o Act.Repr. (native Franka), w/o Rew.Shp. (similarity reward),
in-domain demo encoder, agent-aware TCN (R3M analog), VIP-loss encoder, random-init ResNet,
state-oracle reward (upper bound, in place of Eureka). A cell is one (row, task, camera,
seed) run of ``ag2jax.train``; "Ours" and "Ours (Proxy)" are two cells of one run. Every
finished cell is stored as ``STORE/<row>/<task>/<camera>-s<seed>.json`` (default STORE:
benchmarks/results/table1; `ag2jax.eval.cells`) and never recomputed or overwritten: a store
that already holds requested cells needs ``--resume``, and a stored cell measured with another
config (steps, PPO sizes, encoder recipe, task definition, ...) is refused in one line.
``--budget-minutes`` (the whole command's, encoder building included) starts a run only if
it fits (by the longest run so far) and stops between cells. ``--batch-runs K`` trains up to
K new runs of one row and task (seeds, cameras) in one vmapped program
(``ag2jax.train_runs``). A killed table continues with ``--resume``: stored cells are kept, a
killed run continues from its newest checkpoint. The
table (``table1.md``, ``table1.csv``, ``table1_summary.csv``, ``table1_<suite>.png``,
``curves/<task>.png``) is written to --out (default STORE) from the stored cells of the
selection, each entry with its denominator and the paper's number beside it. Run
directories (checkpoints, videos) go to --runs, outside the store. After its runs it prints
their seconds and compiles, and the visual runs' minutes beside their encoder-bound limit
(env steps / the reward encoder's img/s measured then: `ag2jax.eval.encoder_bound`; not
with --quick or --no-encoder-bound). While a run trains, the next task's run compiles on a
thread (``--no-compile-ahead``: not), and each run's retargeting runs in a child process
(`ag2jax.retarget.apart`).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

from ag2jax.eval import bench

STORE = "benchmarks/results/table1"
QUICK_STORE = "runs/table1_quick/store"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = bench.parser(__doc__)
    ap.add_argument("--rows", default=None, help="comma-separated row keys (default: all)")
    ap.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    ap.add_argument("--cameras", default="front,left,right")
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    ap.add_argument("--profile", default=None, choices=("cpu", "gpu"), help="default: gpu on a GPU")
    ap.add_argument("--steps", type=int, default=None, help="env steps per run (profile default)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a TrainConfig / PPO field of every run (not a row's fields)",
    )
    ap.add_argument(
        "--encoder",
        action="append",
        default=[],
        metavar="ROW=PATH",
        help="that row's encoder directory instead of its source's; '{family}' is "
        "filled with each task's family (leave-family-out encoders)",
    )
    ap.add_argument(
        "--build-encoders",
        action="store_true",
        help="pretrain a row's missing default-location encoder (else refused)",
    )
    ap.add_argument("--store", default=None, help=f"cell store (default {STORE})")
    ap.add_argument("--runs", default="runs/table1", help="parent of the run directories")
    ap.add_argument("--resume", action="store_true", help="continue the table in --store")
    ap.add_argument("--budget-minutes", type=float, default=None)
    ap.add_argument(
        "--batch-runs",
        type=int,
        default=1,
        metavar="K",
        help="train up to K new runs that differ only in seed / camera in one vmapped program",
    )
    ap.add_argument(
        "--no-encoder-bound",
        action="store_true",
        help="skip measuring the reward encoder after the runs (the encoder-bound limit line)",
    )
    ap.add_argument(
        "--merge",
        default=None,
        metavar="SRC",
        help="copy the cells of store SRC (e.g. a GPU machine's) into --store, then tabulate; "
        "a cell stored with other content is named and kept, never overwritten",
    )
    ap.add_argument(
        "--no-compile-ahead",
        action="store_true",
        help="do not compile the next task's run on a thread while the current run trains",
    )
    ap.add_argument("--report", action="store_true", help="train nothing: tabulate the store")
    ap.add_argument("--list-rows", action="store_true", help="print the rows and exit")
    bench.add_common_args(
        ap, quick_help="tiny CPU smoke runs, random encoders (not a result)", out_default=""
    )
    a = ap.parse_args(argv)
    a.store = a.store or (QUICK_STORE if a.quick else STORE)
    a.out = a.out or a.store
    if a.budget_minutes is not None and a.budget_minutes <= 0:
        ap.error("--budget-minutes must be > 0")
    if a.batch_runs < 1:
        ap.error("--batch-runs must be >= 1")
    return a


def selection(a: argparse.Namespace) -> tuple[list, list[str], list[str], list[int]]:
    """(rows, tasks, cameras, seeds) of the arguments; SystemExit naming the valid choices."""
    from ag2jax import tasks as tasks_lib
    from ag2jax.eval.table1_rows import select_rows
    from ag2jax.tasks.config import CAMERA_NAMES

    tasks = a.tasks.split(",") if a.tasks else list(tasks_lib.names())
    cams = [c for c in a.cameras.split(",") if c]
    try:
        rows = select_rows(a.rows)
        seeds = [int(s) for s in a.seeds.split(",") if s]
        for t in tasks:
            tasks_lib.get(t)
    except (ValueError, KeyError) as e:
        raise SystemExit(f"table1: {e}") from None
    bad = [c for c in cams if c not in CAMERA_NAMES]
    if bad or not cams:
        raise SystemExit(f"table1: unknown camera(s) {bad}; valid: {', '.join(CAMERA_NAMES)}")
    if not seeds or min(seeds) < 0:
        raise SystemExit(f"table1: --seeds must be seeds >= 0, got {a.seeds!r}")
    return rows, tasks, cams, seeds


def report(a: argparse.Namespace, store, sel: tuple, required: bool = True) -> int:
    """Writes and prints the table of the stored cells of the selection (with none stored:
    SystemExit if ``required``, else says so)."""
    from ag2jax.eval.table1_report import write_report

    rows, tasks, cams, seeds = sel
    want = {r.key for r in rows}
    keys = [k for k in store.keys() if k.row in want and k.task in tasks]
    cells = [store.read(k) for k in keys if k.camera in cams and k.seed in seeds]
    if not cells and not required:
        print(f"[table1] no cell of the selection stored in {store.root} yet: no table")
        return 0
    try:
        md, paths = write_report(
            cells, rows, pathlib.Path(a.out), "quick: not a result" if a.quick else ""
        )
    except ValueError as e:
        raise SystemExit(f"table1: {e} (store {store.root})") from None
    print(md)
    print(f"wrote {', '.join(str(p) for p in paths[:3])} and {len(paths) - 3} plot(s)")
    return 0


def encoder_templates(items: list[str]) -> dict[str, str]:
    """``['vip=DIR', ...]`` -> ``{'vip': 'DIR'}``; a ValueError naming the row keys."""
    from ag2jax.eval.table1_rows import ROW_KEYS

    out = {}
    for item in items:
        row, sep, path = item.partition("=")
        if not sep or row not in ROW_KEYS or not path:
            raise ValueError(
                f"--encoder expects ROW=PATH with ROW one of {', '.join(ROW_KEYS)}, got {item!r}"
            )
        out[row] = path
    return out


def main(argv: list[str] | None = None) -> int:
    from ag2jax.eval.cells import Store
    from ag2jax.eval.table1_rows import ROWS

    started = time.monotonic()
    a = parse_args(argv)
    if a.list_rows:
        for r in ROWS:
            print(
                f"{r.key:12s} {r.label}: {dict(r.overrides)}, encoder {r.encoder}, "
                f"measure {r.measure}"
            )
        return 0
    sel = selection(a)
    store = Store(a.store)
    if a.merge:
        return merge(a, store, sel)
    if a.report:
        return report(a, store, sel)
    done, todo = plan_table(a, store, sel)
    n_cells = len(done) + sum(len(r.keys) for r in todo)
    print(
        f"[table1] {len(done)} of {n_cells} requested cells stored in {store.root}; "
        f"{len(todo)} run(s) to make"
    )
    from ag2jax.eval.table1 import run_table
    from ag2jax.eval.table1_store import RetargetingFailed

    try:
        budget_s = a.budget_minutes and 60 * a.budget_minutes
        run_table(
            store,
            todo,
            budget_s=budget_s,
            started=started,
            batch=a.batch_runs,
            encoder_bound=not (a.quick or a.no_encoder_bound),
            precompile=None if a.no_compile_ahead else compile_ahead,
        )
    except KeyboardInterrupt:
        print("[table1] interrupted: finished cells are stored; continue with --resume")
        report(a, store, sel, required=False)
        return 130
    except RetargetingFailed as e:
        for line in e.lines:
            print(f"[table1] not retargeted: {line}")
        print("[table1] every other cell is stored; fix the error and continue with --resume")
        report(a, store, sel, required=False)
        return 1
    return report(a, store, sel, required=False)


def compile_ahead(cfg) -> None:
    """The programs of the run of ``cfg`` (with its own encoder), compiled before it starts."""
    from ag2jax.run_precompile import precompile_run

    precompile_run(cfg, own_encoder=True)


def merge(a: argparse.Namespace, store, sel: tuple) -> int:
    """``--merge SRC``: SRC's cells into the store, then the table of the selection; 1 if a
    cell conflicted (named, kept as stored)."""
    from ag2jax.eval.cells import Store

    src = Store(a.merge)
    if not src.root.is_dir():
        raise SystemExit(f"table1: --merge {src.root}: no such store")
    added, same, conflicts = store.merge(src)
    print(
        f"[table1] merged {src.root} into {store.root}: {len(added)} cell(s) added, "
        f"{len(same)} already stored, {len(conflicts)} conflict(s)"
    )
    for line in conflicts:
        print(f"[table1] conflict: {line}")
    report(a, store, sel, required=False)
    return 1 if conflicts else 0


def plan_table(a: argparse.Namespace, store, sel: tuple) -> tuple[list, list]:
    """The stored cells and the runs to make of the selection; SystemExit (one line) on a
    refused cell, a missing encoder, or a partial table without --resume."""
    from ag2jax.cli.train import auto_profile, parse_sets
    from ag2jax.config import smoke_overrides
    from ag2jax.eval.table1 import plan
    from ag2jax.eval.table1_rows import check_sets, config_maker, encoder_resolver

    rows, tasks, cams, seeds = sel
    profile = "cpu" if a.quick else a.profile or auto_profile()[0]
    try:
        sets = parse_sets(a.set)
        check_sets(sets)
        templates = encoder_templates(a.encoder)
        base = {**(smoke_overrides() if a.quick else {}), **sets}
        if a.steps:
            base["num_timesteps"] = a.steps
        quick_dir = pathlib.Path(a.store).parent if a.quick else None
        enc = encoder_resolver(profile, templates, a.build_encoders, quick_dir)
        make = config_maker(profile, base, pathlib.Path(a.runs).resolve(), enc)
        done, todo = plan(store, rows, tasks, cams, seeds, make)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"table1: {e}") from None
    pending = [r for r in todo if store.pending(r.hash)]
    if not a.resume and (done or pending):
        raise SystemExit(
            f"table1: {store.root} already holds {len(done)} of the requested cells and "
            f"{len(pending)} unfinished run(s): pass --resume to continue that table (stored "
            "cells are kept, never recomputed), or choose another --store"
        )
    return done, todo


if __name__ == "__main__":
    sys.exit(main())
