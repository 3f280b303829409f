"""Work on a thread beside a ``with`` body: programs compiled while the data is being made."""

from __future__ import annotations

import concurrent.futures
import contextlib
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def beside(fn: Callable[[], object] | None) -> Iterator[None]:
    """Runs ``fn()`` on a thread during the ``with`` body (nothing for None) and waits for it
    at the end of the body; its error, if any, is raised there."""
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    try:
        done = pool.submit(fn) if fn is not None else None
        yield
        if done is not None:
            done.result()
    finally:
        pool.shutdown(wait=False)
