"""The loop that fills Table I's store (`ag2jax.eval.cells`) with the missing cells of the
rows of `ag2jax.eval.table1_rows`, one ``ag2jax.train`` run per cell (two rows that measure
the same run share it).

:func:`plan` splits the requested cells into stored ones (each checked to have measured the
requested config) and runs to make; :func:`run_table` makes them in order within a time
budget, storing each run's cells as it finishes (its retargeting to the Panda made by a
child process while the next run trains); :func:`train_run` is the one call of ``ag2jax.train``.
With ``batch > 1``, new runs that differ only in seed and camera
(``ag2jax.api_runs.PER_RUN_FIELDS``) are made up to ``batch`` at a time in one vmapped
program (:func:`train_group`, the one call of ``ag2jax.train_runs``); a killed or finished
pending run is always continued alone. Rows never mix: before a cell is stored, the run's
own ``config.json`` must measure the planned config (same hash) and its summary must be of
the row's method (`ag2jax.eval.tables.method_of`), so a Franka or similarity run cannot land
in "Ours".
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import Any

from ag2jax.eval import compiles
from ag2jax.eval.cells import CellKey, Store, config_hash, config_record
from ag2jax.eval.schedule import Schedule
from ag2jax.eval.table1_rows import Row
from ag2jax.eval.table1_store import RetargetingFailed, store_unit


# ----------------------------------------------------------------------------- planning
@dataclasses.dataclass
class Run:
    """One training run to make: the requested cells it measures, its config and hash."""

    keys: list[CellKey]
    row: Row
    cfg: Any
    record: dict[str, Any]

    @property
    def hash(self) -> str:
        return config_hash(self.record)


def plan(
    store: Store,
    rows: Sequence[Row],
    tasks: Sequence[str],
    cameras: Sequence[str],
    seeds: Sequence[int],
    make_config: Callable[[Row, CellKey], Any],
    log: Callable[[str], None] = print,
) -> tuple[list[dict[str, Any]], list[Run]]:
    """(stored cells, runs to make) of the requested cells, camera-major then seed, task and
    row (so a budget cut short still covers every row on the first camera). A stored cell of
    another config is a ValueError (:func:`ag2jax.eval.cells.check_same_config`), raised
    before anything is trained, saying how many cells differ; stored cells that only lack
    fields added to the code since (at their neutral value) are accepted, saying so."""
    from ag2jax.eval.cells import check_same_config

    done, todo, bad, added = [], {}, [], set()
    for cam in cameras:
        for seed in seeds:
            for task in tasks:
                for row in rows:
                    key = CellKey(row.key, task, cam, seed)
                    cfg = make_config(row, key)
                    record = config_record(cfg, row.encoder)
                    cell = store.read(key)
                    if cell is None:
                        run = todo.setdefault(config_hash(record), Run([], row, cfg, record))
                        run.keys.append(key)
                        continue
                    try:
                        added.update(check_same_config(cell, record, str(store.path(key))))
                        done.append(cell)
                    except ValueError as e:
                        bad.append(str(e))
    if bad:
        more = f" (and {len(bad) - 1} more such cells)" if len(bad) > 1 else ""
        raise ValueError(bad[0] + more)
    if added:
        log(
            f"[table1] note: stored cells measured before the field(s) {', '.join(sorted(added))} "
            "existed (requested at their neutral value) are kept as measuring the same config"
        )
    return done, list(todo.values())


# ----------------------------------------------------------------------------- training
Trainer = Callable[[Any, pathlib.Path | None, Callable[[pathlib.Path], None]], dict]


def train_run(
    cfg: Any, resume: pathlib.Path | None, on_start: Callable[[pathlib.Path], None]
) -> dict[str, Any]:
    """The one call of ``ag2jax.train`` that makes a cell's run (a new run of ``cfg``, or the
    killed run ``resume`` continued); returns its ``summary.json`` contents."""
    from ag2jax.api import train

    if resume is None:
        return train(cfg, on_start=on_start, retarget_now=False).summary
    return train(resume=resume, on_start=on_start, retarget_now=False).summary


GroupTrainer = Callable[[Sequence[Any], Callable[[int, pathlib.Path], None]], list[dict]]


def train_group(
    cfgs: Sequence[Any], on_start: Callable[[int, pathlib.Path], None]
) -> list[dict[str, Any]]:
    """The one call of ``ag2jax.train_runs`` that makes several new cells' runs in one vmapped
    program; returns each run's ``summary.json`` contents."""
    from ag2jax.api_runs import train_runs

    return [r.summary for r in train_runs(cfgs, on_start=on_start, retarget_now=False)]


def batch_key(cfg: Any) -> str:
    """Equal for two configs that one vmapped program can train (their
    ``ag2jax.api_runs.shared_fields`` are equal)."""
    from ag2jax.api_runs import shared_fields

    return repr(sorted(shared_fields(cfg).items()))


def units(store: Store, todo: Sequence[Run], batch: int) -> list[list[Run]]:
    """``todo`` as the units :func:`run_table` makes, in order: a run with a pending run
    directory alone; the others in groups of up to ``batch`` batchable runs (:func:`batch_key`),
    each group at the place of its first run."""
    out: list[list[Run]] = []
    open_: dict[str, list[Run]] = {}
    for run in todo:
        if batch <= 1 or store.pending(run.hash) is not None:
            out.append([run])
            continue
        key = batch_key(run.cfg)
        group = open_.get(key)
        if group is None or len(group) >= batch:
            group = open_[key] = []
            out.append(group)
        group.append(run)
    return out


def _finish_or_resume(store: Store, run: Run) -> tuple[dict | None, pathlib.Path | None]:
    """(summary, None) of the run's pending run directory if it finished (its retargeting
    maybe still pending: `ag2jax.run_end.retarget_later`), (None, run dir) if
    it has a checkpoint to resume from, else (None, None)."""
    from ag2jax.run_status import newest_checkpoint, read_status

    pending = store.pending(run.hash)
    if pending is None:
        return None, None
    d = pathlib.Path(pending["run_dir"])
    status = read_status(d) if d.is_dir() else None
    if status and status["state"] == "complete" and (d / "summary.json").is_file():
        return json.loads((d / "summary.json").read_text()), None
    return None, d if newest_checkpoint(d) is not None else None


def _train_unit(
    store: Store,
    unit: Sequence[Run],
    trainer: Trainer,
    group_trainer: GroupTrainer,
    log: Callable[[str], None],
) -> list[dict[str, Any]]:
    """Trains (or finishes / resumes) the unit's runs; their summaries."""
    if len(unit) > 1:
        return group_trainer(
            [r.cfg for r in unit],
            lambda i, d: store.set_pending(unit[i].hash, d, unit[i].keys),
        )
    (run,) = unit
    summary, resume = _finish_or_resume(store, run)
    if summary is None:
        if resume:
            log(f"[table1] resuming the killed run {resume} of {run.keys[0]}")
        summary = trainer(run.cfg, resume, lambda d: store.set_pending(run.hash, d, run.keys))
    return [summary]


def run_table(
    store: Store,
    todo: Sequence[Run],
    trainer: Trainer | None = None,
    budget_s: float | None = None,
    log: Callable[[str], None] = print,
    started: float | None = None,
    batch: int = 1,
    group_trainer: GroupTrainer | None = None,
    encoder_bound: bool = False,
    precompile: Callable[[Any], None] | None = None,
) -> list[dict[str, Any]]:
    """Makes the runs ``todo`` in order (``batch`` > 1: in the :func:`units` of up to that many
    runs per vmapped program), storing each unit's cells as it finishes: the runs' retargeting
    (`ag2jax.run_end.retarget_later`: a child process) while the next unit trains. With
    ``budget_s``, a unit starts only if the time used since ``started`` (``time.monotonic()``,
    default now) plus the longest training and the longest retargeting so far fits in it (a
    clean stop between cells; ``--resume`` continues). ``trainer`` / ``group_trainer``:
    :func:`train_run` / :func:`train_group` unless given. Logs each unit's seconds (and per
    run) and XLA programs (`ag2jax.eval.compiles`: compiled here or served by the persistent
    cache) and the table's total; ``encoder_bound``: then the visual runs' time beside their
    encoder-bound limit (`ag2jax.eval.encoder_bound`). ``precompile(cfg)`` (e.g.
    `ag2jax.run_precompile.precompile_run` with the run's own encoder): the next single run of
    a program not yet made compiles on a thread while the current unit trains (counted apart:
    a unit's count is its own thread's), and while it compiles, runs of programs made already
    train first (`ag2jax.eval.schedule`). Returns the new cells; a run whose retargeting raised
    keeps its robot cells for ``--resume`` and the table goes on, then raises
    `RetargetingFailed` naming those runs."""
    trainer, group_trainer = trainer or train_run, group_trainer or train_group
    t0, longest, new = time.monotonic() if started is None else started, 0.0, []
    table_start = compiles.counts()
    plan_units = units(store, todo, batch)
    visual: list[tuple[Run, float]] = []  # (run, its share of its unit's training seconds)
    stored: list[concurrent.futures.Future] = []
    rt_s: list[float] = []  # each unit's retargeting, made while the next one trains
    failed: list[str] = []  # runs whose retargeting raised: their robot cells wait
    with (
        concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="retarget") as later,
        concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="compile") as compiler,
    ):
        keys = [batch_key(u[0].cfg) for u in plan_units]
        order = Schedule(plan_units, keys, precompile, compiler, log)
        for n in range(1, len(plan_units) + 1):
            used = time.monotonic() - t0
            if budget_s is not None and used + longest + max(rt_s, default=0.0) > budget_s:
                left = sum(len(plan_units[j]) for j in order.pending)
                log(
                    f"[table1] budget: stopping after {used / 60:.1f} min with {left} of "
                    f"{len(todo)} runs left (next {plan_units[order.pending[0]][0].keys[0]}); "
                    "continue with --resume"
                )
                break
            i = order.next()
            unit = plan_units[i]
            start, run_start = time.monotonic(), compiles.counts(thread=True)
            summaries = _train_unit(store, unit, trainer, group_trainer, log)
            order.trained(i)
            took_s = time.monotonic() - start
            longest = max(longest, took_s)
            visual += [
                (r, took_s / len(unit), s.get("run_dir"))
                for r, s in zip(unit, summaries)
                if r.cfg.reward != "oracle"
            ]
            per = f", {took_s / len(unit):.0f} s per run" if len(unit) > 1 else ""
            own = (compiles.counts(thread=True) - run_start).describe()
            took = f"trained in {took_s:.0f} s{per}; {own}"
            what = " + ".join(str(r.keys[0]) for r in unit)
            line = f"{n}/{len(plan_units)} {what} ({took})"
            stored.append(later.submit(store_unit, store, unit, summaries, line, log, rt_s, failed))
            while stored and stored[0].done():  # a failed unit's error before the next unit
                new += stored.pop(0).result()
        for f in stored:  # in order; the first failure raised here
            new += f.result()
    total = (compiles.counts() - table_start).describe()
    log(f"[table1] compiles for {len(new)} new cell(s): {total}")
    if encoder_bound and visual:
        from ag2jax.eval import encoder_bound as eb

        cfg = visual[0][0].cfg
        steps = sum(r.cfg.ppo.total_steps for r, _, _ in visual)
        embedded = sum(r.cfg.ppo.total_steps * eb.embedded_share(d) for r, _, d in visual)
        seconds = sum(t for _, t, _ in visual)
        log(eb.encoder_bound_line(steps, seconds, eb.encoder_images_per_second(cfg), cfg, embedded))
    if failed:
        raise RetargetingFailed(failed)
    return new
