"""Ctrl-C and SIGTERM as requests that long loops honour at a safe point.

Python raises KeyboardInterrupt wherever the main thread happens to be; inside a CasADi
call (or a callback of another C extension) the exception is lost or comes back as a
SystemError, so a simulation would run on after Ctrl-C.  :func:`stop_requests` turns
SIGINT and SIGTERM into a flag for the duration of a loop; the loop calls
:meth:`StopRequests.check` once per step, which raises KeyboardInterrupt (Ctrl-C) or
:class:`Terminated` (SIGTERM) from plain Python code, where it unwinds and the loop keeps
what it computed.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["StopRequests", "Terminated", "stop_requests"]


class Terminated(KeyboardInterrupt):
    """SIGTERM: stop as on Ctrl-C (keeping what was written); ``mbd`` exits with 143."""


class StopRequests:
    """The signal received while a loop runs, if any; :meth:`check` acts on it."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def check(self) -> None:
        """Raise KeyboardInterrupt after SIGINT, :class:`Terminated` after SIGTERM."""
        if self.signal is None:
            return
        sig, self.signal = self.signal, None
        raise Terminated if sig == signal.SIGTERM else KeyboardInterrupt


@contextlib.contextmanager
def stop_requests() -> Iterator[StopRequests]:
    """SIGINT and SIGTERM recorded in the yielded :class:`StopRequests` (main thread only;
    a SIGINT that the shell ignores, as for a background job, stays ignored)."""
    stop = StopRequests()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def record(signum, frame):
        stop.signal = signum

    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not signal.SIG_IGN:
            old[sig] = signal.signal(sig, record)
    try:
        yield stop
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
