"""Where the runs of a sweep execute: local worker processes or a Dask distributed cluster.

Both executors take the same picklable task function and items and yield ``(index, outcome)``
pairs as the tasks complete, ``outcome`` being the task's return value or the exception that
kept it from returning (a crashed worker, a lost connection). Neither schedules anything
itself: the local one is :class:`concurrent.futures.ProcessPoolExecutor`, the Dask one is
:class:`distributed.Client` (to ``scheduler`` or to a :class:`distributed.LocalCluster` it
starts when no address is given).

Every worker runs one BLAS/OpenMP thread: the local pool's initializer sets the environment
variables and calls :func:`threadpoolctl.threadpool_limits`; Dask's nanny already sets the same
variables for its worker processes (``distributed.nanny.pre-spawn-environ``), and
:func:`limit_threads` is called again by the task itself, so both paths end the same.

**Interrupts.** The local workers ignore SIGINT (a Ctrl-C in a terminal reaches the whole
process group): the parent alone decides. When the parent is interrupted (KeyboardInterrupt,
or SIGTERM turned into one by the CLI) while the pool is open, the running workers are
terminated and the queued tasks cancelled, so the interrupt stops the pool at once; what the
parent already received is kept by the caller. A Dask cluster cancels its futures.

This module imports no numerical library at import time, so that the local pool's
initializer can set the thread variables before numpy is loaded in a fresh worker.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import enum
import functools
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_THREAD_VARS = (
    "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS",
)


class ExecutorKind(enum.StrEnum):
    """``local``: worker processes on this machine; ``dask``: a Dask distributed cluster."""

    local = "local"
    dask = "dask"


@functools.cache
def limit_threads() -> None:
    """One BLAS/OpenMP thread in this process (idempotent; the worker initializer)."""
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    import numpy  # noqa: F401  (load the BLAS so that the limit applies to it)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def _init_worker() -> None:
    """Local worker initializer: ignore SIGINT (the parent handles interrupts) and limit
    the threads."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_threads()


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


Outcome = tuple[int, Any]


class Pool(Protocol):
    """An open executor: runs ``fn`` over ``items``, yields ``(index, result or exception)``."""

    def imap_unordered(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome]: ...


class LocalPool:
    def __init__(self, pool: cf.ProcessPoolExecutor) -> None:
        self._pool = pool

    def imap_unordered(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome]:
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        interrupted = False
        try:
            for fut in cf.as_completed(futures):
                exc = fut.exception()
                yield futures[fut], (exc if exc is not None else fut.result())
        except KeyboardInterrupt:
            # the pool's workers are terminated (_open_local); its own clean-up fails the
            # pending futures, which must not be cancelled first (CPython 3.11 then raises
            # InvalidStateError in its manager thread)
            interrupted = True
            raise
        finally:
            if not interrupted:
                for fut in futures:
                    fut.cancel()


class DaskPool:
    def __init__(self, client: Any) -> None:
        self._client = client

    def imap_unordered(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome]:
        from distributed import as_completed

        futures = self._client.map(fn, list(items), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                try:
                    outcome: Any = fut.result()
                except (KeyboardInterrupt, SystemExit):
                    raise
                except BaseException as exc:  # the task raised, was cancelled or its worker died
                    outcome = exc
                yield index[fut.key], outcome
        finally:
            self._client.cancel(futures)


@contextlib.contextmanager
def _open_local(workers: int, scheduler: str | None) -> Iterator[Pool]:
    if scheduler is not None:
        raise ValueError("--scheduler needs --executor dask")
    # spawn: no fork of a parent that runs threads (progress bar, BLAS)
    ctx = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker)
    try:
        yield LocalPool(pool)
    except KeyboardInterrupt:
        # stop now: without this, shutdown would wait for every running task to finish
        _terminate_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _terminate_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Terminate the worker processes of ``pool`` and wait for them (ProcessPoolExecutor has
    no public way before Python 3.14's ``terminate_workers``)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:  # pragma: no cover - Python >= 3.14
        terminate()
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    previous_hook = threading.excepthook

    def hook(args: Any) -> None:
        # CPython < 3.12: the manager thread fails a future cancelled meanwhile (a Ctrl-C
        # while the caller was not waiting in the pool) with InvalidStateError
        if args.thread is manager and args.exc_type is cf.InvalidStateError:
            return
        previous_hook(args)

    threading.excepthook = hook
    try:
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(timeout=10)
        if manager is not None:
            manager.join(timeout=10)
    finally:
        threading.excepthook = previous_hook


@contextlib.contextmanager
def _open_dask(workers: int, scheduler: str | None) -> Iterator[Pool]:
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError(
            "the dask executor needs dask[distributed]: pip install 'rovtrack[dask]'"
        ) from exc
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=None,
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler))
        yield DaskPool(client)


_OPENERS: dict[ExecutorKind, Callable[[int, str | None], contextlib.AbstractContextManager[Pool]]] = {
    ExecutorKind.local: _open_local,
    ExecutorKind.dask: _open_dask,
}


def open_executor(
    kind: ExecutorKind, workers: int | None = None, scheduler: str | None = None
) -> contextlib.AbstractContextManager[Pool]:
    """An executor of ``kind`` with ``workers`` processes (default: the usable CPUs).

    For ``dask``, ``scheduler`` is the address of a running scheduler (``tcp://host:8786``);
    without it a ``LocalCluster`` of ``workers`` single-threaded processes is started on the
    loopback interface and closed afterwards. ``workers`` does not size a remote cluster.
    """
    return _OPENERS[ExecutorKind(kind)](workers or default_workers(), scheduler)
