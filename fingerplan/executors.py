"""Where independent work runs: in-process, local processes, or a Dask cluster.

``--executor local`` (default) runs tasks in this process; ``processes[:N]`` in N local
worker processes (the standard library's process pool); ``dask-local[:N]`` starts a Dask
``LocalCluster`` with N single-threaded workers; ``dask://HOST:PORT`` connects to a
running Dask scheduler. Tasks are plain functions of picklable arguments (file bytes and
arrays, never live meshes or solver objects). A task that raises, or whose worker dies, is
retried once and then reported as that item's failure; the other items go on.

Every worker runs its numerical libraries (OpenBLAS and the like) on one thread, as Dask's
nanny does for its workers: N workers on N cores, each with a multi-threaded BLAS, would
ask for N x N threads and spend the difference waiting for one another.
"""

from __future__ import annotations

import logging
import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures import TimeoutError as FuturesTimeout
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from fingerplan.model import InputError

__all__ = ["Outcome", "Executor", "make_executor", "parse_executor"]

log = logging.getLogger(__name__)

RETRIES = 1


@dataclass(frozen=True, eq=False, slots=True)
class Outcome:
    """The result of one task: its value, or the error that stopped it after the retry."""

    index: int
    ok: bool
    value: object = None
    error: str = ""
    attempts: int = 1


def parse_executor(spec: str) -> tuple[str, object]:
    """Parse an executor spec into ``(kind, argument)``.

    Raises
    ------
    InputError
        For an unknown kind or a bad worker count.
    """
    spec = (spec or "local").strip()
    if spec == "local":
        return "local", None
    if spec.startswith("dask://"):
        address = spec[len("dask://") :]
        if ":" not in address:
            raise InputError("expected dask://HOST:PORT", f"--executor {spec}")
        return "dask", "tcp://" + address
    kind, _, count = spec.partition(":")
    if kind not in ("processes", "dask-local"):
        raise InputError(
            "expected local, processes[:N], dask-local[:N] or dask://HOST:PORT",
            f"--executor {spec}",
        )
    if count:
        if not count.isdigit() or int(count) < 1:
            raise InputError("the worker count must be a positive integer", f"--executor {spec}")
        return kind, int(count)
    return kind, os.cpu_count() or 1


def _one_thread_per_worker():
    """Process-pool initializer: numerical libraries of this worker on one thread.

    The limit holds until restored, which a worker never does.
    """
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def _process_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, initializer=_one_thread_per_worker)


def _chunks(count: int, workers: int) -> list[range]:
    """Split ``range(count)`` into chunks that shrink towards the end (guided scheduling).

    A task per item costs more to schedule than a light item takes; one large chunk at the
    end leaves the other workers idle. Each chunk takes a share of what remains, at most 8
    items, so the last items go one at a time.
    """
    chunks, first = [], 0
    while first < count:
        size = max(1, min(8, (count - first) // (4 * workers)))
        chunks.append(range(first, first + size))
        first += size
    return chunks


def _guarded(fn, item):
    """Run a task and turn any exception into a picklable error text."""
    try:
        return True, fn(item)
    except Exception as error:  # noqa: BLE001 - a task's failure is data, reported per item
        detail = getattr(error, "message", None) or str(error) or type(error).__name__
        return False, f"{type(error).__name__}: {detail}\n{traceback.format_exc(limit=4)}"


def _guarded_chunk(fn, items) -> list:
    """Run a task on each item of a chunk; one item's failure does not stop the others."""
    return [_guarded(fn, item) for item in items]


class Executor:
    """Map a function over items somewhere; see :func:`make_executor`."""

    def __init__(self, kind: str, argument=None):
        self.kind = kind
        self.argument = argument
        self._pool = None
        self._client = None
        self._cluster = None

    @property
    def workers(self) -> int:
        """Number of parallel workers (1 for local)."""
        if self.kind == "local":
            return 1
        if self.kind == "dask" and self._client is not None:
            return max(1, len(self._client.scheduler_info().get("workers", {})))
        return int(self.argument or 1)

    def __enter__(self):
        if self.kind == "processes":
            self._pool = _process_pool(self.argument)
        elif self.kind in ("dask", "dask-local"):
            try:
                from dask.distributed import Client, LocalCluster
            except ImportError:
                raise InputError(
                    "Dask is not installed; install it with: pip install 'fingerplan[dask]'",
                    f"--executor {self.kind}",
                ) from None
            if self.kind == "dask-local":
                import dask

                # Lost workers are retried by us (once), not silently by the scheduler.
                dask.config.set({"distributed.scheduler.allowed-failures": 0})
                self._cluster = LocalCluster(
                    n_workers=self.argument,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self._client = Client(self._cluster)
            else:
                try:
                    self._client = Client(self.argument, timeout="10s")
                except OSError as error:
                    raise InputError(
                        f"cannot reach the Dask scheduler ({error})", self.argument
                    ) from None
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._pool = self._client = self._cluster = None

    def map(self, fn, items, on_done=None, stop=None) -> list:
        """Run ``fn(item)`` for every item; return one :class:`Outcome` per item, in order.

        Parameters
        ----------
        fn : callable
            A module-level function (it must pickle for process and Dask executors).
        items : sequence
        on_done : callable, optional
            ``on_done(outcome)`` as each item finishes (for progress).
        stop : callable, optional
            ``stop() -> bool``; once true, items not yet finished are given up and reported
            as failed with the error ``"stopped"``.
        """
        items = list(items)
        outcomes = [None] * len(items)
        if self.kind == "local":
            for i, item in enumerate(items):
                if stop is not None and stop():
                    outcomes[i] = Outcome(i, False, error="stopped")
                    continue
                outcomes[i] = self._local(fn, i, item)
                if on_done:
                    on_done(outcomes[i])
            return outcomes
        if self._pool is None and self._client is None:
            with self:
                return self.map(fn, items, on_done, stop)
        if self._client is not None:
            # Send the function (and the data bound to it) to every worker once, not with
            # every task.
            fn = self._client.scatter(fn, broadcast=True, hash=False)
        # Items travel in chunks that shrink towards the end (see _chunks). A lost or
        # failed item is retried once, alone.
        pending = {}
        for chunk in _chunks(len(items), self.workers):
            chunk = list(chunk)
            pending[self._submit(_guarded_chunk, fn, [items[i] for i in chunk])] = (chunk, 1)
        while pending:
            if stop is not None and stop():
                for future, (chunk, _) in pending.items():
                    future.cancel()
                    for i in chunk:
                        outcomes[i] = Outcome(i, False, error="stopped")
                break
            for future in self._as_completed(list(pending), timeout=0.5):
                chunk, attempt = pending.pop(future)
                results = self._result(future, len(chunk))
                for i, (ok, value) in zip(chunk, results, strict=True):
                    if not ok and attempt <= RETRIES:
                        log.warning("item %d failed (%s); retrying once", i, value.splitlines()[0])
                        pending[self._submit(_guarded_chunk, fn, [items[i]])] = ([i], attempt + 1)
                        continue
                    outcomes[i] = (
                        Outcome(i, True, value, attempts=attempt)
                        if ok
                        else Outcome(i, False, error=value, attempts=attempt)
                    )
                    if on_done:
                        on_done(outcomes[i])
        return outcomes

    def _local(self, fn, i, item) -> Outcome:
        for attempt in range(1, RETRIES + 2):
            ok, value = _guarded(fn, item)
            if ok:
                return Outcome(i, True, value, attempts=attempt)
        return Outcome(i, False, error=value, attempts=attempt)

    def _submit(self, task, fn, items):
        if self._pool is not None:
            try:
                return self._pool.submit(task, fn, items)
            except BrokenProcessPool:
                # A worker died and took the pool with it: start a fresh one.
                self._pool.shutdown(cancel_futures=True)
                self._pool = _process_pool(self.argument)
                return self._pool.submit(task, fn, items)
        return self._client.submit(task, fn, items, pure=False, retries=0)

    def _as_completed(self, futures, timeout=None):
        """Yield futures as they finish; stop yielding after ``timeout`` s without one."""
        if self._pool is not None:
            try:
                yield from as_completed(futures, timeout=timeout)
            except FuturesTimeout:
                return
            return
        from dask.distributed import wait

        try:
            done, _ = wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except (TimeoutError, FuturesTimeout):
            return
        yield from done

    @staticmethod
    def _result(future, count: int) -> list:
        try:
            return future.result()
        except Exception as error:  # noqa: BLE001 - a lost worker is reported, not fatal
            return [(False, f"worker lost: {type(error).__name__}: {error}")] * count


def make_executor(spec: str = "local") -> Executor:
    """Return an :class:`Executor` for a spec such as ``"dask-local:2"``."""
    return Executor(*parse_executor(spec))
