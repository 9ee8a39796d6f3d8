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

Each kind is one small :class:`Backend` adapter (:data:`BACKENDS`); :class:`Executor` adds
the chunking, the retry and the stop that every kind shares.
"""

from __future__ import annotations

import contextlib
import logging
import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures import TimeoutError as FuturesTimeout
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from fingerplan.model import InputError

__all__ = [
    "Outcome",
    "Backend",
    "BACKENDS",
    "Executor",
    "make_executor",
    "open_executor",
    "parse_executor",
]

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


class Backend:
    """Where chunks of work run: one small adapter per executor library.

    A backend opens and closes its pool, submits ``task(fn, items)`` and yields the futures
    that finish; :class:`Executor` does the chunking, the retries and the stop on top.
    To add a backend: subclass this, and name it in :data:`BACKENDS` and
    :func:`parse_executor`.
    """

    inline = False
    """Run in this process, one item after another (no futures)."""

    def __init__(self, argument=None):
        self.argument = argument

    @property
    def workers(self) -> int:
        """Number of parallel workers."""
        return int(self.argument or 1)

    def open(self) -> None:
        """Start the pool (or connect to it)."""

    def close(self) -> None:
        """Stop the pool (or disconnect)."""

    @property
    def is_open(self) -> bool:
        """Whether :meth:`open` has run and :meth:`close` has not."""
        return True

    def share(self, fn):
        """Return ``fn`` as it should travel to the workers (sent once, if the library can)."""
        return fn

    def submit(self, task, fn, items):
        """Start ``task(fn, items)``; return its future."""
        raise NotImplementedError

    def completed(self, futures, timeout: float):
        """Yield the futures that finish; stop yielding after ``timeout`` s without one."""
        raise NotImplementedError


class LocalBackend(Backend):
    """In this process, item after item."""

    inline = True

    @property
    def workers(self) -> int:
        """One."""
        return 1


class ProcessBackend(Backend):
    """Local worker processes (the standard library's process pool), BLAS on one thread."""

    def __init__(self, argument=None):
        super().__init__(argument)
        self._pool = None

    def open(self) -> None:
        """Start the pool."""
        self._pool = _process_pool(self.argument)

    def close(self) -> None:
        """Shut the pool down, cancelling what has not started."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        self._pool = None

    @property
    def is_open(self) -> bool:
        """Whether the pool runs."""
        return self._pool is not None

    def submit(self, task, fn, items):
        """Submit to the pool; a pool broken by a dead worker is replaced first."""
        assert self._pool is not None
        try:
            return self._pool.submit(task, fn, items)
        except BrokenProcessPool:
            # A worker died and took the pool with it: start a fresh one.
            self._pool.shutdown(cancel_futures=True)
            self._pool = _process_pool(self.argument)
            return self._pool.submit(task, fn, items)

    def completed(self, futures, timeout: float):
        """Yield finished futures until ``timeout`` passes without one."""
        try:
            yield from as_completed(futures, timeout=timeout)
        except FuturesTimeout:
            return


class DaskBackend(Backend):
    """A running Dask scheduler at ``tcp://HOST:PORT``."""

    def __init__(self, argument=None):
        super().__init__(argument)
        self._client = None

    @staticmethod
    def _distributed():
        try:
            import dask.distributed
        except ImportError:
            raise InputError(
                "Dask is not installed; install it with: pip install 'fingerplan[dask]'",
                "--executor",
            ) from None
        return dask.distributed

    @property
    def workers(self) -> int:
        """The workers the scheduler knows."""
        if self._client is None:
            return 1
        return max(1, len(self._client.scheduler_info().get("workers", {})))

    def open(self) -> None:
        """Connect to the scheduler."""
        distributed = self._distributed()
        try:
            self._client = distributed.Client(self.argument, timeout="10s")
        except OSError as error:
            raise InputError(f"cannot reach the Dask scheduler ({error})", self.argument) from None

    def close(self) -> None:
        """Disconnect."""
        if self._client is not None:
            self._client.close()
        self._client = None

    @property
    def is_open(self) -> bool:
        """Whether a client is connected."""
        return self._client is not None

    def share(self, fn):
        """Send the function (and the data bound to it) to every worker once."""
        assert self._client is not None
        return self._client.scatter(fn, broadcast=True, hash=False)

    def submit(self, task, fn, items):
        """Submit to the scheduler; it never retries by itself (the executor does, once)."""
        assert self._client is not None
        return self._client.submit(task, fn, items, pure=False, retries=0)

    def completed(self, futures, timeout: float):
        """Yield finished futures until ``timeout`` passes without one."""
        from dask.distributed import wait

        try:
            done, _ = wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except (TimeoutError, FuturesTimeout):
            return
        yield from done


class DaskLocalBackend(DaskBackend):
    """A Dask ``LocalCluster`` of N single-threaded worker processes, started here."""

    def __init__(self, argument=None):
        super().__init__(argument)
        self._cluster = None

    @property
    def workers(self) -> int:
        """N."""
        return int(self.argument or 1)

    def open(self) -> None:
        """Start the cluster and connect to it."""
        distributed = self._distributed()
        import dask

        # Lost workers are retried by the executor (once), not silently by the scheduler.
        dask.config.set({"distributed.scheduler.allowed-failures": 0})
        self._cluster = distributed.LocalCluster(
            n_workers=self.argument,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        self._client = distributed.Client(self._cluster)

    def close(self) -> None:
        """Disconnect and stop the cluster."""
        super().close()
        if self._cluster is not None:
            self._cluster.close()
        self._cluster = None


BACKENDS = {
    "local": LocalBackend,
    "processes": ProcessBackend,
    "dask-local": DaskLocalBackend,
    "dask": DaskBackend,
}
"""Executor kind -> its backend."""


class Executor:
    """Map a function over items somewhere; see :func:`make_executor`."""

    def __init__(self, kind: str, argument=None):
        self.kind = kind
        self.argument = argument
        self.backend = BACKENDS[kind](argument)

    @property
    def workers(self) -> int:
        """Number of parallel workers (1 for local)."""
        return self.backend.workers

    def __enter__(self):
        self.backend.open()
        return self

    def __exit__(self, *exc):
        self.backend.close()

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
        outcomes: list = [None] * len(items)
        backend = self.backend
        if backend.inline:
            for i, item in enumerate(items):
                if stop is not None and stop():
                    outcomes[i] = Outcome(i, False, error="stopped")
                    continue
                outcomes[i] = self._local(fn, i, item)
                if on_done:
                    on_done(outcomes[i])
            return outcomes
        if not backend.is_open:
            with self:
                return self.map(fn, items, on_done, stop)
        fn = backend.share(fn)
        # Items travel in chunks that shrink towards the end (see _chunks). A lost or
        # failed item is retried once, alone.
        pending = {}
        for span in _chunks(len(items), self.workers):
            chunk = list(span)
            pending[backend.submit(_guarded_chunk, fn, [items[i] for i in chunk])] = (chunk, 1)
        while pending:
            if stop is not None and stop():
                for future, (chunk, _) in pending.items():
                    future.cancel()
                    for i in chunk:
                        outcomes[i] = Outcome(i, False, error="stopped")
                break
            for future in backend.completed(list(pending), timeout=0.5):
                chunk, attempt = pending.pop(future)
                results = self._result(future, len(chunk))
                for i, (ok, value) in zip(chunk, results, strict=True):
                    if not ok and attempt <= RETRIES:
                        log.warning("item %d failed (%s); retrying once", i, value.splitlines()[0])
                        retry = backend.submit(_guarded_chunk, fn, [items[i]])
                        pending[retry] = ([i], attempt + 1)
                        continue
                    outcomes[i] = (
                        Outcome(i, True, value, attempts=attempt)
                        if ok
                        else Outcome(i, False, error=value, attempts=attempt)
                    )
                    if on_done:
                        on_done(outcomes[i])
        return outcomes

    @staticmethod
    def _local(fn, i, item) -> Outcome:
        value = ""
        for attempt in range(1, RETRIES + 2):
            ok, value = _guarded(fn, item)
            if ok:
                return Outcome(i, True, value, attempts=attempt)
        return Outcome(i, False, error=value, attempts=RETRIES + 1)

    @staticmethod
    def _result(future, count: int) -> list:
        try:
            return future.result()
        except Exception as error:  # noqa: BLE001 - a lost worker is reported, not fatal
            return [(False, f"worker lost: {type(error).__name__}: {error}")] * count


def make_executor(spec: str = "local") -> Executor:
    """Return an :class:`Executor` for a spec such as ``"dask-local:2"``."""
    return Executor(*parse_executor(spec))


@contextlib.contextmanager
def open_executor(executor="local"):
    """Use an executor for a block of work, opening it only if it is a spec.

    A spec is opened and closed here; an :class:`Executor` the caller has entered is used
    as it is. One executor then serves several maps (the parts' stage and a sweep's
    variants) without starting its workers twice.
    """
    if isinstance(executor, Executor):
        yield executor
        return
    with make_executor(executor) as ex:
        yield ex
