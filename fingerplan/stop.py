"""Stop a run early and cleanly: a :class:`StopRequest` passed to the planner as ``stop``.

The command line makes one per run with :func:`stopping_on_sigint`: the first Ctrl-C asks
the current step to finish with what it has, so a family plan can still be written, marked
as the best found so far; a second Ctrl-C stops at once (KeyboardInterrupt). A program
calls :meth:`StopRequest.request` from any thread.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

__all__ = ["StopRequest", "stopping_on_sigint"]


class StopRequest:
    """A request to stop a run, and the solvers to tell about it when it comes."""

    def __init__(self):
        self._event = threading.Event()
        self._solvers = set()
        self._lock = threading.Lock()

    @property
    def requested(self) -> bool:
        """True once a stop was asked for."""
        return self._event.is_set()

    def request(self) -> None:
        """Ask every running step to stop, and every registered solver to stop searching."""
        self._event.set()
        with self._lock:
            for solver in list(self._solvers):
                solver.stop_search()

    def clear(self) -> None:
        """Forget an earlier request (a new run starts)."""
        self._event.clear()

    @contextmanager
    def watching(self, solver):
        """Register a CP-SAT solver for the duration of its solve."""
        with self._lock:
            self._solvers.add(solver)
        try:
            if self.requested:
                solver.stop_search()
            yield solver
        finally:
            with self._lock:
                self._solvers.discard(solver)


@contextmanager
def stopping_on_sigint():
    """Yield a new :class:`StopRequest` that the first Ctrl-C requests; a second interrupts.

    Outside the main thread no signal can be caught: the request is yielded all the same
    (a caller may still request it).
    """
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        if stop.requested:
            raise KeyboardInterrupt
        stop.request()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)
