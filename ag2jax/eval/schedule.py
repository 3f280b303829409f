"""Which Table I unit trains next, and which one's programs compile ahead meanwhile.

A task's runs (seeds, cameras, encoders of one architecture) share one program, and compiling
a new task's can take longer than training a run (`benchmarks/results/`), so the next new
task compiles on a thread while the current unit trains, and while it still compiles the GPU
trains runs whose programs this process already has.
"""

from __future__ import annotations

import concurrent.futures
import time
from collections.abc import Callable, Sequence
from typing import Any

from ag2jax.eval import compiles


def compile_ahead(precompile: Callable[[Any], None], run: Any, log: Callable[[str], None]) -> bool:
    """``precompile(run.cfg)``, timed; whether it worked. A failure is logged (the run then
    compiles when it starts), never raised into the table."""
    t0, c0 = time.monotonic(), compiles.counts(thread=True)
    try:
        precompile(run.cfg)
    except Exception as e:  # noqa: BLE001 (the run itself compiles and reports any real error)
        log(
            f"[table1] compiling {run.keys[0]} ahead failed ({type(e).__name__}: {e}); it "
            "compiles when it starts"
        )
        return False
    made = (compiles.counts(thread=True) - c0).describe()
    log(
        f"[table1] {run.keys[0]}'s programs compiled ahead in {time.monotonic() - t0:.0f} s "
        f"({made})"
    )
    return True


class Schedule:
    """Which unit trains next and which compiles ahead. Units train in the plan's order, except
    that while the next one's programs are still compiling ahead, the first later single run
    whose program this process has made (another seed of a task trained already) trains
    first, so the GPU does not wait for the compiler. One compile ahead at a time: of the first
    pending single run of a program neither made nor being made."""

    def __init__(
        self,
        units: Sequence[Sequence[Any]],
        keys: Sequence[str],
        precompile: Callable[[Any], None] | None,
        compiler: concurrent.futures.Executor,
        log: Callable[[str], None],
    ):
        """``units``: lists of runs (``.cfg``, ``.keys``), ``keys[i]``: the program of unit i
        (`ag2jax.eval.table1.batch_key`); ``precompile(cfg)`` runs on ``compiler``."""
        self.units, self.keys, self.pending = units, list(keys), list(range(len(units)))
        self.made: set[str] = set()  # programs of single runs this process has
        self.seen: set[str] = set()  # programs made or being made
        self.ahead: tuple[str, concurrent.futures.Future] | None = None
        self.precompile, self.compiler, self.log = precompile, compiler, log

    def _collect(self) -> None:
        if self.ahead is not None and self.ahead[1].done():
            key, done = self.ahead
            self.ahead = None
            if done.result():
                self.made.add(key)

    def next(self) -> int:
        """The index of the unit to train now (its compile ahead, if any, finished)."""
        self._collect()
        pick = self.pending[0]
        if self.ahead is not None and self.ahead[0] == self.keys[pick]:  # still compiling
            ready = [
                j for j in self.pending if len(self.units[j]) == 1 and self.keys[j] in self.made
            ]
            if ready:
                pick = ready[0]
            else:
                self.ahead[1].result()  # its programs are ready: the run compiles none again
                self._collect()
        self.pending.remove(pick)
        self.seen.add(self.keys[pick])
        if self.precompile is not None and self.ahead is None:
            for j in self.pending:
                if len(self.units[j]) == 1 and self.keys[j] not in self.seen:
                    self.seen.add(self.keys[j])
                    run = self.units[j][0]
                    job = self.compiler.submit(compile_ahead, self.precompile, run, self.log)
                    self.ahead = (self.keys[j], job)
                    break
        return pick

    def trained(self, i: int) -> None:
        """Unit ``i`` trained: a single run's program is now this process's."""
        if len(self.units[i]) == 1:
            self.made.add(self.keys[i])


__all__ = ["Schedule", "compile_ahead"]
