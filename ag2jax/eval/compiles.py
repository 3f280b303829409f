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
    """Process-wide running counts, fed by the two listeners (registered once)."""

    def __init__(self) -> None:
        self.programs, self.cached, self.seconds = 0, 0, 0.0
        jax.monitoring.register_event_duration_secs_listener(self._on_duration)
        jax.monitoring.register_event_listener(self._on_event)

    def _on_duration(self, event: str, duration: float, **kwargs: object) -> None:
        if event == BACKEND_COMPILE:
            self.programs += 1
            self.seconds += duration

    def _on_event(self, event: str, **kwargs: object) -> None:
        if event == CACHE_HIT:
            self.cached += 1

    def now(self) -> Counts:
        return Counts(self.programs, self.cached, self.seconds)


_TOTALS: _Totals | None = None


def counts() -> Counts:
    """The process's counts since the first call of this function (which starts counting)."""
    global _TOTALS
    if _TOTALS is None:
        _TOTALS = _Totals()
    return _TOTALS.now()
