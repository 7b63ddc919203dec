"""Run independent work units in parallel: inline, on a local process pool, or on Dask.

A work unit (one block, one shard) is a picklable task and a top-level function; it owns its
randomness (seeded from the unit's identity) and writes only its own files, so the output is
the same for any number of workers, any scheduler and any completion order. Results come back
in task order; ``on_done`` is called as each unit finishes (progress bars). Where they run is a
:class:`~bearing_data.scheduler.Scheduler` (re-exported here).
"""

from __future__ import annotations

import ctypes
import gc
import importlib
import logging
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    as_completed,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from functools import partial
from multiprocessing import get_context
from typing import Any, Generic, TypeVar

from bearing_data import provenance
from bearing_data.collector import GC_GEN0_THRESHOLD, relax_gc, restore_gc
from bearing_data.errors import (
    BearingDataError,
    MissingDependencyError,
    ParameterError,
    SoftwareMismatchError,
    WorkerError,
)
from bearing_data.hugepages import hold_small_pages, restore_pages
from bearing_data.scheduler import (
    SCHEDULERS,
    Scheduler,
    available_cores,
    default_threads,
    default_workers,
)

__all__ = [
    "SCHEDULERS",
    "Executor",
    "LastOpened",
    "Pending",
    "Scheduler",
    "available_cores",
    "default_threads",
    "default_workers",
    "early_start",
    "executor",
    "thread_safe",
]

T = TypeVar("T")
R = TypeVar("R")

K = TypeVar("K")
V = TypeVar("V")


class LastOpened(Generic[K, V]):
    """What a worker process has open for the units it runs: the value made for the most
    recent key only (one city at a time keeps a worker to one copy of one city). Thread-safe,
    as a Dask worker may run several threads."""

    def __init__(self, make: Callable[[K], V]) -> None:
        self._make = make
        self._lock = threading.Lock()
        self._item: tuple[K, V] | None = None

    def get(self, key: K) -> V:
        with self._lock:
            if self._item is None or self._item[0] != key:
                self._item = None  # let the previous value go before making the next
                self._item = (key, self._make(key))
            return self._item[1]

    def clear(self) -> None:
        """Let the value go (after units ran inline in the main process)."""
        with self._lock:
            self._item = None

    def discard(self, key: K) -> None:
        """Let the value go if it is ``key``'s (units of the next key may hold it already)."""
        with self._lock:
            if self._item is not None and self._item[0] == key:
                self._item = None


def thread_safe(fn: Callable[[T], R]) -> Callable[[T], R]:
    """Mark a unit function as safe to run on several threads of one process at once (it
    shares nothing mutable but thread-safe caches, and writes only its own files)."""
    fn.thread_safe = True  # type: ignore[attr-defined]
    return fn


def _die_with_parent() -> None:
    """Pool worker start-up: exit when the parent dies (even by SIGKILL), leave Ctrl-C to the
    parent, keep OpenCV to one thread (the pool is the parallelism) and numpy off huge pages
    (:mod:`.hugepages`)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:  # pragma: no cover - no glibc
            pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import cv2

    cv2.setNumThreads(1)
    hold_small_pages()


def _warm(module: str) -> None:
    """Warm-up task of a pool worker: import ``module``, then tune the collector (the
    worker's whole life is units)."""
    importlib.import_module(module)
    if gc.get_threshold()[0] < GC_GEN0_THRESHOLD:
        relax_gc()


def _discard(fut: Future[Any]) -> None:
    """Done-callback of a warm-up task: only an exception would matter, and it is dropped."""
    fut.exception()


def _worker_died() -> WorkerError:
    return WorkerError(
        "a worker process died (killed, or out of memory)",
        "run the same command again to resume, with fewer --workers if memory is short",
    )


def _cluster_failed(exc: BaseException) -> WorkerError:
    return WorkerError(
        f"the Dask cluster failed while running work units ({exc})",
        "run the same command again to resume",
    )


def _distributed() -> Any:
    """``dask.distributed``, imported on first use (the optional ``[dask]`` extra)."""
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError("distributed", "dask") from None
    return distributed


class Executor:
    """Submit units, then collect their results in task order."""

    def __init__(self, scheduler: Scheduler) -> None:
        self.scheduler = scheduler
        self._pool: ProcessPoolExecutor | None = None
        self._lanes: ThreadPoolExecutor | None = None
        self._cv2_threads: int | None = None  # OpenCV's own, while held to one
        self._gc_state: tuple[tuple[int, int, int], bool] | None = None
        self._client: Any = None
        self._cluster: Any = None
        self._warmed: set[str] = set()

    # ------------------------------------------------------------------ lifecycle
    def _start(self) -> None:
        n = self.scheduler.n_workers
        if self.scheduler.kind == "dask":
            self._start_dask(n)
        elif n > 1 and self._pool is None:
            # spawn, not fork: progress-bar and writer threads may be running in the parent.
            self._pool = ProcessPoolExecutor(
                n, mp_context=get_context("spawn"), initializer=_die_with_parent
            )

    def _start_dask(self, n: int) -> None:
        if self._client is not None:
            return
        dist = _distributed()
        address = self.scheduler.address
        try:
            if address:
                self._client = dist.Client(address, timeout="10s")
            else:
                self._cluster = dist.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self._client = dist.Client(self._cluster)
        except (OSError, TimeoutError) as exc:
            raise ParameterError(
                f"cannot reach the Dask scheduler at '{address}' ({exc})",
                "start one with 'dask scheduler' or leave out --scheduler-address",
            ) from None
        self._check_software()

    def _check_software(self) -> None:
        """Refuse a cluster whose workers run other versions of the libraries that make the
        bytes than this process (``provenance``: the manifest records this process's)."""
        here = provenance.software_versions()
        for addr, theirs in sorted(self._client.run(provenance.software_versions).items()):
            name = provenance.first_difference(here, theirs)
            if name is not None:
                self.close(wait=False)
                raise SoftwareMismatchError(
                    f"Dask worker {addr} runs {name} {theirs.get(name, '(none)')}, this "
                    f"process {here.get(name, '(none)')}: its units would write other bytes",
                    "install the same versions on every worker, then run the command again",
                )

    def _hold_opencv(self) -> None:
        """OpenCV on one thread until :meth:`close`: the lanes are the parallelism (its own
        threads inside each call would only contend with them, as in a pool worker, see
        _die_with_parent), or the caller asked for one thread."""
        if self._cv2_threads is None:
            import cv2

            self._cv2_threads = cv2.getNumThreads()
            cv2.setNumThreads(1)

    def _release_opencv(self) -> None:
        if self._cv2_threads is not None:
            import cv2

            cv2.setNumThreads(self._cv2_threads)
            self._cv2_threads = None

    def _lane_pool(self) -> ThreadPoolExecutor:
        if self._lanes is None:
            self._hold_opencv()
            self._gc_state = relax_gc()
            self._lanes = ThreadPoolExecutor(
                self.scheduler.lanes, thread_name_prefix="bearing-unit"
            )
        return self._lanes

    def _stop_lanes(self, *, wait: bool) -> None:
        if self._lanes is not None:
            self._lanes.shutdown(wait=wait, cancel_futures=True)
            self._lanes = None
            if self._gc_state is not None:
                restore_gc(self._gc_state)
                self._gc_state = None

    def close(self, *, wait: bool = True) -> None:
        """Stop the workers; ``wait=False`` lets the pool's processes exit in the background
        (every unit having ended), so the caller goes on meanwhile."""
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None
        self._stop_lanes(wait=True)
        self._release_opencv()
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def discard(self) -> None:
        """Stop workers that were never handed a unit (only warm-ups) at once: terminated,
        not waited for, so a command that fails before its first unit (a user error found
        while the workers still import) exits without waiting for their imports."""
        pool, self._pool = self._pool, None
        if pool is not None:
            kill = getattr(pool, "terminate_workers", None)  # Python >= 3.14; shuts down too
            if kill is not None:
                kill()
            else:
                procs = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for proc in procs:
                    proc.terminate()
        self.close()

    def abort(self) -> None:
        """Stop at once (Ctrl-C): queued units are dropped, running ones are left to die."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
        self._stop_lanes(wait=False)
        self.close()

    # ------------------------------------------------------------------ work
    def warm_up(self, module: str) -> None:
        """Start the workers now and have each import ``module``, so process start-up and
        imports overlap the caller's own preparation instead of delaying the first units."""
        if self.scheduler.kind == "local" and self.scheduler.n_workers > 1:
            if module in self._warmed:
                return
            self._warmed.add(module)
            self._start()
            assert self._pool is not None
            for _ in range(self.scheduler.n_workers):
                self._pool.submit(_warm, module).add_done_callback(_discard)

    def submit(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Pending[R]:
        """Hand every unit to the workers now and return at once, so the caller can prepare
        the next batch while these run (inline units run when their results are asked for,
        except :func:`thread_safe` ones, which start now on this process's lanes)."""
        if tasks:
            self._start()
        return Pending(self, fn, tasks)

    @property
    def slots(self) -> int:
        """Units that run at once: the pool's processes, the Dask cluster's threads, else 1."""
        if self.scheduler.kind == "dask":
            self._start()
            return max(1, int(sum(self._client.nthreads().values())))
        return self.scheduler.n_workers

    def stream(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
        """``(index, fn(task))`` as units end, with at most :attr:`slots` handed to the
        workers at a time (each to a worker, even a lone one). The next unit is handed over
        only when the caller asks for the next result, so the units it submits meanwhile (the
        ones that depend on this result) queue before it. With one local worker they run here,
        in order."""
        if self.scheduler.kind == "local" and self.scheduler.n_workers == 1:
            yield from ((i, fn(t)) for i, t in enumerate(tasks))
            return
        dask, slots, queue = self.scheduler.kind == "dask", self.slots, list(enumerate(tasks))
        self._start()
        put = partial(self._client.submit, pure=False) if dask else self._pool.submit  # type: ignore[union-attr]
        waiter = _distributed().wait if dask else wait
        running: dict[Any, int] = {}
        try:
            while queue or running:
                n = max(0, slots - len(running))
                running.update((put(fn, t), i) for i, t in queue[:n])
                del queue[:n]
                done = waiter(list(running), return_when=FIRST_COMPLETED).done
                for fut in sorted(done, key=running.__getitem__):
                    yield running.pop(fut), fut.result()
        except BrokenProcessPool:
            raise _worker_died() from None
        except (OSError, TimeoutError) as exc:
            if not dask:
                raise
            raise _cluster_failed(exc) from None
        finally:
            if dask and running:
                self._client.cancel(list(running))

    def map(
        self,
        fn: Callable[[T], R],
        tasks: Sequence[T],
        on_done: Callable[[int, R], None] | None = None,
        *,
        collect: bool = True,
    ) -> list[R]:
        """``[fn(t) for t in tasks]``, run by the scheduler; ``on_done(i, result)`` as units end.

        With ``collect=False`` each result is dropped after ``on_done`` and ``[]`` is returned,
        so units whose results are large (encoded images) never pile up in memory.
        """
        return self.submit(fn, tasks).results(on_done, collect=collect)


class Pending(Generic[R]):
    """Units handed to the workers by :meth:`Executor.submit`, collected by :meth:`results`."""

    def __init__(self, ex: Executor, fn: Callable[[T], R], tasks: Sequence[T]) -> None:
        self._ex, self._fn, self._tasks = ex, fn, list(tasks)
        self._futures: dict[Any, int] = {}  # future -> task index, until its result is taken
        if ex.scheduler.kind == "dask":
            futures = ex._client.map(fn, self._tasks, pure=False)
            self._futures = {f: i for i, f in enumerate(futures)}
        elif ex._pool is not None and len(self._tasks) > 1:
            self._futures = {ex._pool.submit(fn, t): i for i, t in enumerate(self._tasks)}
        elif ex.scheduler.lanes > 1 and getattr(fn, "thread_safe", False) and self._tasks:
            lanes = ex._lane_pool()
            self._futures = {lanes.submit(fn, t): i for i, t in enumerate(self._tasks)}

    def ready(self) -> bool:
        """Whether :meth:`results` would return without waiting: every unit handed to the
        workers has ended (units run inline, in this process, are never ready before
        :meth:`results` runs them)."""
        if not self._futures:
            return not self._tasks
        return all(f.done() for f in self._futures)

    def results(
        self, on_done: Callable[[int, R], None] | None = None, *, collect: bool = True
    ) -> list[R]:
        """Wait for every unit (inline units run now); results in task order (``[]`` with
        ``collect=False``: each result is dropped after ``on_done``)."""
        out: dict[int, R] = {}
        for i, r in self._finished():
            if on_done:
                on_done(i, r)
            if collect:
                out[i] = r
        return [out[i] for i in range(len(self._tasks))] if collect else []

    def _finished(self) -> Iterator[tuple[int, R]]:
        """(task index, result) as units end; a future is let go once its result is taken."""
        if not self._futures:
            for i, t in enumerate(self._tasks):
                yield i, self._fn(t)
        elif self._ex.scheduler.kind == "dask":
            yield from self._finished_dask()
        else:
            # as_completed waits on each future once; a loop of wait(FIRST_COMPLETED) takes
            # every pending future's lock on every call: quadratic in a batch's units
            for fut in as_completed(list(self._futures)):
                try:
                    r = fut.result()
                except BrokenProcessPool:
                    raise _worker_died() from None
                yield self._futures.pop(fut), r

    def _finished_dask(self) -> Iterator[tuple[int, R]]:
        futures = list(self._futures)
        try:
            for fut in _distributed().as_completed(futures):
                r = fut.result()
                fut.release()
                yield self._futures.pop(fut), r
        except BearingDataError:
            self._ex._client.cancel(futures)
            raise
        except (OSError, TimeoutError) as exc:
            self._ex._client.cancel(futures)
            raise _cluster_failed(exc) from None


#: Executors started by :func:`early_start`, waiting for the :func:`executor` of their scheduler.
_EARLY: dict[int, Executor] = {}


@contextmanager
def early_start(scheduler: Scheduler, module: str) -> Iterator[None]:
    """Start ``scheduler``'s local workers now, each importing ``module``, for the first
    :func:`executor` of this same scheduler inside the block to use: the workers' start-up
    and imports then overlap the caller's own (a command that imports its library after
    parsing its options). Workers no executor took are terminated when the block ends."""
    ex = Executor(scheduler)
    ex.warm_up(module)
    if ex._pool is None:  # one worker or Dask: nothing to start early
        yield
        return
    _EARLY[id(scheduler)] = ex
    try:
        yield
    finally:
        left = _EARLY.pop(id(scheduler), None)
        if left is not None:  # no executor took them: they ran warm-ups only
            left.discard()


@contextmanager
def executor(scheduler: Scheduler | None = None) -> Iterator[Executor]:
    """An :class:`Executor` for the duration of a command; workers stop when it ends. The
    collector is relaxed meanwhile (:func:`relax_gc`) in this process too: it runs the units
    inline on one worker, and with more it holds every unit's returned rows and file records
    (a full collection walks them all; 0.23 s of a one-city build on one thread). numpy is
    kept off huge pages here as in the workers (:mod:`.hugepages`): inline units allocate
    their cities here."""
    early = _EARLY.pop(id(scheduler), None) if scheduler is not None else None
    ex = early or Executor(scheduler or Scheduler(workers=1))
    if ex.scheduler.one_thread:  # the units run inline, and OpenCV would add its own threads
        ex._hold_opencv()
    gc_state, pages = relax_gc(), hold_small_pages()
    try:
        yield ex
    except KeyboardInterrupt:
        ex.abort()
        raise
    except BaseException:
        # queued units are dropped; running ones end first, so none writes into an output
        # the caller is about to remove (a failed build's stage)
        ex.close()
        raise
    else:
        ex.close()
    finally:
        restore_gc(gc_state)
        restore_pages(pages)
