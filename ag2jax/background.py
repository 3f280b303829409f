"""Work on a thread beside a ``with`` body: programs compiled while the data is being made."""

from __future__ import annotations

import concurrent.futures
import contextlib
from collections.abc import Callable, Iterator

Job = Callable[[], object] | None


@contextlib.contextmanager
def in_order(*jobs: Job) -> Iterator[tuple[concurrent.futures.Future | None, ...]]:
    """Runs ``jobs`` one after another on one thread during the ``with`` body (a None job is
    skipped), so they never compete with each other; yields their futures (None for a None
    job) and waits for all at the end of the body, raising the first error there."""
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    try:
        futures = tuple(pool.submit(j) if j is not None else None for j in jobs)
        yield futures
        for f in futures:
            if f is not None:
                f.result()
    finally:
        pool.shutdown(wait=False)


@contextlib.contextmanager
def beside(fn: Job) -> Iterator[None]:
    """Runs ``fn()`` on a thread during the ``with`` body (nothing for None) and waits for it
    at the end of the body; its error, if any, is raised there."""
    with in_order(fn):
        yield
