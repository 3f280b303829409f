"""Ctrl-C that stops a run even where Python would lose it (:class:`CtrlC`)."""

from __future__ import annotations

import os
import signal
import sys
import threading


class CtrlC:
    """Ctrl-C during a run, as Python's own handler: KeyboardInterrupt in the main thread.

    Raised inside a finaliser or a garbage-collector callback (JAX has both), Python does not
    propagate it: it hands it to ``sys.unraisablehook`` ("Exception ignored in ...") and the
    run goes on. Here that hook takes it silently and sends SIGINT again ``RETRY_S`` later,
    and the next log line or checkpoint (:meth:`check`) raises it in any case. Where SIGINT
    is ignored (a test worker) nothing changes.
    """

    RETRY_S = 0.05

    def __init__(self) -> None:
        self.pressed = False
        self.old = self.old_hook = None
        self.timers: list[threading.Timer] = []

    def __enter__(self) -> CtrlC:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self.old = signal.signal(signal.SIGINT, self._handler)
            self.old_hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        return self

    def _handler(self, signum: int, frame) -> None:
        self.pressed = True
        raise KeyboardInterrupt

    def _unraisable(self, u) -> None:
        if self.pressed and issubclass(u.exc_type, KeyboardInterrupt):
            self.timers.append(threading.Timer(self.RETRY_S, os.kill, (os.getpid(), signal.SIGINT)))
            self.timers[-1].start()
            return
        self.old_hook(u)

    def check(self) -> None:
        """KeyboardInterrupt, in the main thread, if Ctrl-C was pressed."""
        if self.pressed and threading.current_thread() is threading.main_thread():
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        for t in self.timers:  # a signal sent again after the run would stop the report
            t.cancel()
        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
            sys.unraisablehook = self.old_hook
