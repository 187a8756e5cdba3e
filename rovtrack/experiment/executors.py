"""Where the runs of a sweep execute: local worker processes or a Dask distributed cluster.

Both executors take the same picklable task function and items and yield ``(index, outcome)``
pairs as the tasks complete, ``outcome`` being the task's return value or the exception that
kept it from returning (a crashed worker, a lost connection). Neither schedules anything
itself: the local one is :class:`concurrent.futures.ProcessPoolExecutor`, the Dask one is
:class:`distributed.Client` (to ``scheduler`` or to a :class:`distributed.LocalCluster` it
starts when no address is given).

The local pool is started once per :func:`open_executor` (once per sweep) and its workers
run every task of it. Its processes are forked where that is safe (:func:`start_method`):
a forked worker starts in milliseconds with everything its parent imported, where a spawned
one boots a fresh interpreter and imports numpy, scipy, piqp and pydantic again (most of a
second, per worker, for runs of a few tens of milliseconds). Many items go to the workers
in chunks of several (:func:`chunk_size`), so that short runs do not each pay a round trip.

Every worker runs one BLAS/OpenMP thread: the local pool's initializer calls
:func:`limit_threads` (environment variables, then :func:`threadpoolctl.threadpool_limits`)
before the caller's own initializer; Dask's nanny already sets the same variables for its
worker processes (``distributed.nanny.pre-spawn-environ``), and the sweep's task calls
:func:`limit_threads` again (once per process), so both paths end the same.

This module imports no numerical library at import time, so that a spawned worker sets the
thread variables before numpy is loaded (the caller's initializer is named, not pickled, and
imported after that).

**Interrupts.** The local workers ignore SIGINT (a Ctrl-C in a terminal reaches the whole
process group): the parent alone decides. When the parent is interrupted (KeyboardInterrupt,
or SIGTERM turned into one by the CLI) while the pool is open, the running workers are
terminated and the queued tasks cancelled, so the interrupt stops the pool at once; what the
parent already received is kept by the caller. A Dask cluster cancels its futures.

"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import enum
import multiprocessing
import os
import signal
import sys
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


_limited_pid: int | None = None


def limit_threads() -> None:
    """One BLAS/OpenMP thread in this process, once per process (a forked child does it
    again: the pid is checked, not a flag it inherits)."""
    global _limited_pid
    if _limited_pid == os.getpid():
        return
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    import numpy  # noqa: F401  (load the BLAS so that the limit applies to it)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    _limited_pid = os.getpid()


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


#: the largest number of items in one task of the local pool
MAX_CHUNK = 16


def chunk_size(n_items: int, workers: int) -> int:
    """Items per task: at least 32 tasks per worker, between 1 and :data:`MAX_CHUNK`.

    A task costs about a millisecond of round trip (pickling, the pipes), a run of the
    400-step spiral 80 ms: chunks pay for runs of a few milliseconds. A worker that draws the
    last chunk may work alone for up to one chunk at the end, so chunks stay small against a
    worker's share (at most 1/32 of it)."""
    return max(1, min(MAX_CHUNK, n_items // (32 * max(1, workers))))


def _run_chunk(fn: Callable[[T], R], chunk: list[tuple[int, T]]) -> list[Outcome]:
    """In a worker: ``fn`` over a chunk of ``(index, item)``; an exception is the outcome."""
    out: list[Outcome] = []
    for i, item in chunk:
        try:
            out.append((i, fn(item)))
        except Exception as exc:
            out.append((i, exc))
    return out


class LocalPool:
    def __init__(self, pool: cf.ProcessPoolExecutor, workers: int) -> None:
        self._pool = pool
        self._workers = workers

    def imap_unordered(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Outcome]:
        size = chunk_size(len(items), self._workers)
        indexed = list(enumerate(items))
        chunks = [indexed[k : k + size] for k in range(0, len(indexed), size)]
        futures = {self._pool.submit(_run_chunk, fn, c): c for c in chunks}
        interrupted = False
        try:
            for fut in cf.as_completed(futures):
                exc = fut.exception()  # the worker died or a result would not pickle
                if exc is not None:
                    yield from ((i, exc) for i, _ in futures[fut])
                else:
                    yield from fut.result()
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


def start_method() -> str:
    """``fork`` on Linux when this process runs no other Python thread and has no OpenMP
    runtime loaded (a fork copies only the calling thread, so a lock another thread holds
    would stay locked in the child, and GNU OpenMP does not survive a fork); else ``spawn``.
    The BLAS of numpy and scipy (OpenBLAS, pthreads) resets its thread pool on fork."""
    if sys.platform != "linux" or threading.active_count() > 1:
        return "spawn"
    from threadpoolctl import threadpool_info

    if any(lib.get("user_api") == "openmp" for lib in threadpool_info()):
        return "spawn"
    return "fork"


def _init_worker(initializer: str | None) -> None:
    """Local worker initializer: ignore SIGINT (the parent handles interrupts), take SIGTERM's
    default action (a forked worker inherits the CLI's handler, which would turn the parent's
    terminate into a KeyboardInterrupt that the pool's worker loop survives), limit the
    threads, then run the caller's initializer (``module:function``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    limit_threads()
    if initializer is not None:  # imported only now, after the thread limit
        import importlib

        module, _, name = initializer.partition(":")
        getattr(importlib.import_module(module), name)()


def _noop() -> None:
    return None


@contextlib.contextmanager
def _open_local(
    workers: int, scheduler: str | None, initializer: str | None = None,
    method: str | None = None,
) -> Iterator[Pool]:
    if scheduler is not None:
        raise ValueError("--scheduler needs --executor dask")
    method = method or start_method()
    pool = cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context(method),
        initializer=_init_worker, initargs=(initializer,),
    )
    try:
        if method == "fork":
            # the first task forks every worker: now, before the caller starts any thread
            # (a progress bar), not at its first item
            pool.submit(_noop).result()
        yield LocalPool(pool, workers)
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
def _open_dask(
    workers: int, scheduler: str | None, initializer: str | None = None,
    method: str | None = None,
) -> Iterator[Pool]:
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


_OPENERS: dict[ExecutorKind, Callable[..., contextlib.AbstractContextManager[Pool]]] = {
    ExecutorKind.local: _open_local,
    ExecutorKind.dask: _open_dask,
}


def open_executor(
    kind: ExecutorKind, workers: int | None = None, scheduler: str | None = None,
    initializer: str | None = None, method: str | None = None,
) -> contextlib.AbstractContextManager[Pool]:
    """An executor of ``kind`` with ``workers`` processes (default: the usable CPUs).

    ``local``: a pool of ``workers`` processes, started now and kept until the context ends;
    each runs :func:`limit_threads` and then, once, the function ``initializer`` names as
    ``"module:function"`` (imported in the worker after the thread limit, so that the
    libraries it loads start with one thread; e.g. one importing what the tasks need).
    ``method``: ``fork`` or ``spawn`` (default :func:`start_method`).

    ``dask``: ``scheduler`` is the address of a running scheduler (``tcp://host:8786``);
    without it a ``LocalCluster`` of ``workers`` single-threaded processes is started on the
    loopback interface and closed afterwards. ``workers`` does not size a remote cluster;
    ``initializer`` and ``method`` are not used (the task itself must set up its worker).
    """
    return _OPENERS[ExecutorKind(kind)](workers or default_workers(), scheduler, initializer, method)
