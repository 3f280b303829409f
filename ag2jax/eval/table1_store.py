"""Storing a finished Table I run: its config and row checked, its pending retargeting made,
its cells (the row's measure of the run, and its sibling rows') written to the store.

A retargeting that fails does not stop the table: the run's other cells are stored, its robot
cells wait for ``--resume`` (`store_run`), and the table ends with `RetargetingFailed`.

Rows never mix: before a cell is stored, the run's own ``config.json`` must measure the
planned config (same hash) and its summary must be of the row's method
(`ag2jax.eval.tables.method_of`), so a Franka or similarity run cannot land in "Ours".
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ag2jax.eval.cells import Store, config_hash, config_record, make_cell, run_curve
from ag2jax.eval.table1_rows import Row, siblings

if TYPE_CHECKING:
    from ag2jax.eval.table1 import Run


class RetargetingFailed(RuntimeError):
    """Raised by `ag2jax.eval.table1.run_table` after its last run when some runs' retargeting
    failed (``lines``: one per run, naming it and the error); every other cell is stored."""

    def __init__(self, lines: list[str]):
        self.lines = lines
        super().__init__(f"{len(lines)} run(s) not retargeted; first: {lines[0]}")


def check_run(run: Run, summary: Mapping[str, Any]) -> None:
    """A ValueError unless the finished run measured ``run``'s config and row (module
    docstring: rows never mix)."""
    from ag2jax.eval.tables import method_of
    from ag2jax.runs import read_run_config

    run_dir = pathlib.Path(summary["run_dir"])
    got = config_record(read_run_config(run_dir, log=lambda m: None), run.row.encoder)
    if config_hash(got) != run.hash:
        raise ValueError(f"{run_dir}: its config.json is not the planned config of {run.keys[0]}")
    method = method_of(summary.get("agent", "proxy"), summary["reward"])
    if method != run.row.method:
        raise ValueError(f"{run_dir}: a {method!r} run, not one of row {run.row.key!r}")


def measure(row: Row, summary: Mapping[str, Any]) -> int:
    """The row's success (0/1) of a finished run (module docstring)."""
    if row.measure == "robot":
        rt = summary.get("retarget")
        if not rt or "robot_success" not in rt:
            raise ValueError(f"{summary['run_dir']}: no retargeting result for row {row.key}")
        return int(bool(rt["robot_success"]))
    return int(summary["success"] > 0.5)


def store_run(
    store: Store,
    run: Run,
    summary: Mapping[str, Any],
    log: Callable[[str], None] = print,
    failed: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Stores the cells of every row measured by the finished run (the requested ones and
    their sibling rows not yet stored), its pending retargeting made first; returns them.
    A retargeting that raises (an Exception) stores the run's other cells, not its robot
    ones, keeps the run pending (``--resume`` retargets it again, without training) and
    appends one line naming it and the error to ``failed``; with ``failed`` None it raises."""
    from ag2jax.run_end import retarget_later

    check_run(run, summary)
    error = None
    try:
        summary = retarget_later(dict(summary), log)
    except Exception as e:
        if failed is None:
            raise
        error = f"{run.keys[0]}: retargeting {summary['run_dir']} failed: {type(e).__name__}: {e}"
        log(f"[table1] {error}; its robot cells are not stored (--resume retargets it again)")
        failed.append(error)
    curve = run_curve(pathlib.Path(summary["run_dir"]))
    out = []
    for key in run.keys:
        for row in siblings(run.row):
            k = dataclasses.replace(key, row=row.key)
            if store.read(k) is None and not (error and row.measure == "robot"):
                cell = make_cell(k, measure(row, summary), summary, run.record, curve)
                store.write(k, cell)
                out.append(cell)
    if error is None:
        store.clear_pending(run.hash, run.keys)
    return out


def store_unit(
    store: Store,
    unit: Sequence[Run],
    summaries: Sequence[Mapping[str, Any]],
    line: str,
    log: Callable[[str], None],
    seconds: list[float],
    failed: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Retargets the unit's runs where pending and stores their cells (on the table's
    retargeting thread, beside the next unit's training); logs ``line`` with the cells and
    appends the seconds it took to ``seconds``; ``failed``: as `store_run`."""
    t0 = time.monotonic()
    cells = [c for r, s in zip(unit, summaries) for c in store_run(store, r, s, log, failed)]
    seconds.append(time.monotonic() - t0)
    got = ", ".join(f"{c['row']}={c['success']}" for c in cells)
    log(f"[table1] {line}: {got} (stored after {seconds[-1]:.0f} s of retargeting)")
    return cells
