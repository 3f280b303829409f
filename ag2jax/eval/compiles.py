"""How many XLA programs a job built: compiled here, or served by the persistent cache.

JAX reports every program it hands to the backend through ``jax.monitoring``: the event
``/jax/core/compile/backend_compile_duration`` (with its duration) for each program, whether
XLA compiled it or the persistent compilation cache served it, and
``/jax/compilation_cache/cache_hits`` for each one the cache served. So, over a span of work,

    programs = #backend-compile events,   cached = #cache-hit events,
    compiled = programs - cached          (XLA compilations in this process)

and ``seconds`` is the summed duration of the backend-compile events (compilation plus cache
reads). Every jitted function counts (the goal render, the evaluator, the epoch, ...): the
numbers say how much compiling a table did, not how many distinct training programs it has.
"""

from __future__ import annotations

import dataclasses
import threading

import jax

BACKEND_COMPILE = "/jax/core/compile/backend_compile_duration"
CACHE_HIT = "/jax/compilation_cache/cache_hits"


@dataclasses.dataclass(frozen=True)
class Counts:
    """Programs handed to XLA, of them served by the persistent cache, and their seconds."""

    programs: int = 0
    cached: int = 0
    seconds: float = 0.0

    @property
    def compiled(self) -> int:
        return self.programs - self.cached

    def __add__(self, other: Counts) -> Counts:
        return Counts(
            self.programs + other.programs, self.cached + other.cached, self.seconds + other.seconds
        )

    def __sub__(self, other: Counts) -> Counts:
        return Counts(
            self.programs - other.programs, self.cached - other.cached, self.seconds - other.seconds
        )

    def describe(self) -> str:
        return (
            f"{self.compiled} XLA compile(s) + {self.cached} from the persistent cache, "
            f"{self.seconds:.0f} s"
        )


class _Totals:
    """Running counts, process-wide and per thread (JAX reports a compile on the thread that
    asked for it), fed by the two listeners (registered once)."""

    def __init__(self) -> None:
        self.total = Counts()
        self.per_thread: dict[int, Counts] = {}
        self._lock = threading.Lock()
        jax.monitoring.register_event_duration_secs_listener(self._on_duration)
        jax.monitoring.register_event_listener(self._on_event)

    def _add(self, step: Counts) -> None:
        tid = threading.get_ident()
        with self._lock:
            self.total = self.total + step
            self.per_thread[tid] = self.per_thread.get(tid, Counts()) + step

    def _on_duration(self, event: str, duration: float, **kwargs: object) -> None:
        if event == BACKEND_COMPILE:
            self._add(Counts(programs=1, seconds=duration))

    def _on_event(self, event: str, **kwargs: object) -> None:
        if event == CACHE_HIT:
            self._add(Counts(cached=1))

    def now(self, thread: bool) -> Counts:
        return self.per_thread.get(threading.get_ident(), Counts()) if thread else self.total


_TOTALS: _Totals | None = None


def counts(thread: bool = False) -> Counts:
    """The process's counts since the first call of this function (which starts counting);
    ``thread``: only the programs the calling thread asked for (a run's own, without those a
    compile-ahead thread builds beside it)."""
    global _TOTALS
    if _TOTALS is None:
        _TOTALS = _Totals()
    return _TOTALS.now(thread)
