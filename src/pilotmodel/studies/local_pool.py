"""Run independent tasks in a local process pool (or inline), streaming their rows back.

The runner knows nothing about fitting: it takes a sequence of picklable tasks and a picklable
top-level ``worker(task) -> list of rows``, and hands each finished task's rows to ``on_rows`` in
the calling process (which appends them to the results store) as soon as they arrive.

Stopping: while :func:`stop_on_signals` is active, SIGINT (Ctrl-C) and SIGTERM do not raise in the
middle of a write; they set a flag that the runner checks several times a second.  It then cancels
what has not started, terminates the worker processes (their unfinished fits are lost, finished
ones are already written) and returns with ``interrupted=True``.  A second Ctrl-C raises
KeyboardInterrupt at once.  Workers ignore SIGINT themselves, so a Ctrl-C sent to the whole process
group (a terminal) does not print a traceback per worker.

A worker process that dies (segmentation fault, out of memory) breaks the pool: the pool is started
again and each task that was in flight is rerun alone; one that kills its worker even alone is given
up and ``crash_rows(task, reason)`` supplies its rows.  The others carry on.

A worker never outlives the batch that started it: it takes the default SIGTERM action (a forked
worker would otherwise inherit the batch's stop handler and ignore SIGTERM), and it exits by
itself within :data:`ORPHAN_CHECK_S` seconds once its parent is gone (a ``kill -9`` of the batch,
after which the pool's own shutdown never runs).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from types import FrameType
from typing import Any, Generic, TypeVar

from .._blas import blas_limits, limit_blas_threads
from ..errors import ParameterError

__all__ = ["RunOutcome", "StopFlag", "default_workers", "limit_blas_threads", "run_inline", "run_local",
           "stop_on_signals"]

T = TypeVar("T")
Row = dict[str, Any]
Worker = Callable[[T], list[Row]]


class StopFlag:
    """A flag set by a signal handler (or by the caller) to ask the runner to stop.

    Examples
    --------
    >>> flag = StopFlag()
    >>> flag.requested
    False
    >>> flag.set("interrupted (Ctrl-C)")
    >>> flag.requested, flag.reason
    (True, 'interrupted (Ctrl-C)')
    """

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""

    def set(self, reason: str = "stopped") -> None:
        """Ask the runner to stop."""
        self.reason = reason
        self._event.set()

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self._event.is_set()


@contextlib.contextmanager
def stop_on_signals(flag: StopFlag) -> Iterator[StopFlag]:
    """Within the block, SIGINT and SIGTERM set ``flag`` instead of raising (main thread only).

    A second SIGINT raises KeyboardInterrupt.  The previous handlers come back on exit.

    Examples
    --------
    >>> import signal
    >>> before = signal.getsignal(signal.SIGTERM)
    >>> with stop_on_signals(StopFlag()) as flag:
    ...     installed = signal.getsignal(signal.SIGTERM) is not before   # SIGTERM now sets the flag
    >>> installed, signal.getsignal(signal.SIGTERM) is before, flag.requested
    (True, True, False)
    """
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        if flag.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        flag.set("interrupted (Ctrl-C)" if signum == signal.SIGINT else "terminated (SIGTERM)")

    old_int = signal.signal(signal.SIGINT, handler)
    old_term = signal.signal(signal.SIGTERM, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


@dataclass(frozen=True, kw_only=True, slots=True)
class RunOutcome:
    """What a run did.

    Attributes
    ----------
    completed : int
        Tasks whose rows were handed to ``on_rows``.
    interrupted : bool
        Whether the run stopped early because a stop was asked for.
    reason : str
        Why it stopped early ("" when it did not).
    crashed : int
        Tasks given up because their worker process died (even when run alone).
    wall_s : float
        Wall time of the run in seconds.
    workers : int
        Worker processes (or Dask worker threads) used; 1 for an inline run.
    backend : str
        "inline", "process-pool" or "dask".

    Examples
    --------
    >>> rows = []
    >>> out = run_inline([[3, 1], [2]], sorted, on_rows=rows.append, stop=StopFlag())
    >>> isinstance(out, RunOutcome), out.completed, out.interrupted, rows
    (True, 2, False, [[1, 3], [2]])
    """

    completed: int
    interrupted: bool
    reason: str = ""
    crashed: int = 0
    wall_s: float = 0.0
    workers: int = 1
    backend: str = "inline"


def run_inline(tasks: Sequence[T], worker: Callable[[T], list[Row]], *,
               on_rows: Callable[[list[Row]], None], stop: StopFlag) -> RunOutcome:
    """Run the tasks one after the other in this process (``--workers 1``).

    Examples
    --------
    >>> rows, stop = [], StopFlag()
    >>> def worker(task):
    ...     if task == 2:
    ...         stop.set("enough")                     # e.g. Ctrl-C during the second task
    ...     return [{"task": task}]
    >>> out = run_inline([1, 2, 3], worker, on_rows=rows.extend, stop=stop)
    >>> [r["task"] for r in rows], out.completed, out.interrupted, out.reason
    ([1, 2], 2, True, 'enough')
    """
    t0 = time.perf_counter()
    done = 0
    with blas_limits(1):  # the batch owns its fits: one BLAS thread, restored after
        for task in tasks:
            if stop.requested:
                break
            on_rows(worker(task))
            done += 1
    return RunOutcome(completed=done, interrupted=stop.requested and done < len(tasks),
                      reason=stop.reason if done < len(tasks) else "",
                      wall_s=time.perf_counter() - t0, workers=1, backend="inline")


#: How often a pool worker checks that the batch that started it is still alive (seconds).
ORPHAN_CHECK_S = 0.25


def _exit_with_parent(parent: int) -> None:
    # A worker must not outlive its batch: after a kill -9 of the batch the pool's own shutdown
    # never runs, and the workers, re-parented, would wait on their call queue for good.
    while True:
        time.sleep(ORPHAN_CHECK_S)
        if os.getppid() != parent:
            os._exit(3)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    limit_blas_threads(1)
    # the parent is the batch (fork) or the batch's fork server (forkserver), which exits with the
    # batch; either way the worker is re-parented when the batch is gone
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), name="pilotmodel-orphan-check",
                     daemon=True).start()


def _context() -> multiprocessing.context.BaseContext:
    # fork starts workers in milliseconds and needs nothing importable; it is only safe while this
    # process has a single thread, so a multi-threaded caller (a Dask client, a GUI) gets forkserver.
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    if "forkserver" in methods:
        return multiprocessing.get_context("forkserver")
    return multiprocessing.get_context("spawn")  # pragma: no cover - Windows


def _terminate(executor: ProcessPoolExecutor) -> None:
    procs = list(getattr(executor, "_processes", {}).values())  # no public handle before 3.14
    executor.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5)


class _Pool(Generic[T]):
    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.executor = self._start()

    def _start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=_context(),
                                   initializer=_worker_init)

    def restart(self) -> None:
        _terminate(self.executor)
        self.executor = self._start()


def run_local(tasks: Sequence[T], worker: Callable[[T], list[Row]], *, workers: int,
              on_rows: Callable[[list[Row]], None], stop: StopFlag,
              crash_rows: Callable[[T, str], list[Row]], window: int | None = None) -> RunOutcome:
    """Run the tasks in a pool of ``workers`` local processes; rows reach ``on_rows`` as they finish.

    Parameters
    ----------
    tasks : sequence
        Picklable tasks.
    worker : callable
        A picklable top-level function ``worker(task) -> list of rows``; it should not raise (an
        exception it raises is turned into ``crash_rows(task, message)``).
    workers : int
        Number of processes (>= 1).  With 1 the tasks still run in a separate process; use
        :func:`run_inline` to run them in this one.
    on_rows : callable
        Called in this process with each finished task's rows.
    stop : StopFlag
        Checked several times a second; when set, the run stops early.
    crash_rows : callable
        Rows for a task that cannot be run (its worker died even when run alone, or it raised).
    window : int, optional
        Most tasks in flight at once (default ``2 * workers``): bounds memory and what a stop
        cancels.
    """
    if workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {workers}")
    t0 = time.perf_counter()
    limit = window or 2 * workers
    pool: _Pool[T] = _Pool(workers)
    queue = list(range(len(tasks)))[::-1]  # indices still to submit, popped from the end
    suspects: list[int] = []  # tasks in flight when a worker died: each is rerun alone
    inflight: dict[Future[list[Row]], int] = {}
    solo = False  # whether the one task in flight is a suspect running alone
    completed = given_up = 0

    def submit() -> None:
        nonlocal solo
        if stop.requested or solo:
            return
        if suspects:
            if not inflight:
                i = suspects.pop()
                inflight[pool.executor.submit(worker, tasks[i])] = i
                solo = True
            return
        while queue and len(inflight) < limit:
            i = queue.pop()
            inflight[pool.executor.submit(worker, tasks[i])] = i

    try:
        submit()
        while inflight and not stop.requested:
            done, _ = wait(list(inflight), timeout=0.2, return_when=FIRST_COMPLETED)
            rows: list[Row] = []
            broken: list[int] = []
            for fut in done:
                i = inflight.pop(fut)
                try:
                    rows.extend(fut.result())
                    completed += 1
                except BrokenProcessPool:
                    broken.append(i)
                except Exception as exc:  # the worker raised: give the task error rows
                    rows.extend(crash_rows(tasks[i], f"{type(exc).__name__}: {exc}"))
                    completed += 1
            if done and not broken:
                solo = False
            if broken:
                # every task in flight died with the pool: which one killed it is unknown, so each
                # is rerun alone; one that kills its worker when alone is given up
                broken.extend(inflight.values())
                inflight.clear()
                pool.restart()
                if solo:
                    (i,) = set(broken)
                    rows.extend(crash_rows(tasks[i], "the worker process died while running this task "
                                                     "(crash or out of memory)"))
                    given_up += 1
                    completed += 1
                    solo = False
                else:
                    suspects.extend(sorted(set(broken), reverse=True))
            if rows:
                on_rows(rows)
            submit()
    finally:
        if stop.requested or inflight:
            _terminate(pool.executor)
        else:
            pool.executor.shutdown(wait=True)
    return RunOutcome(completed=completed, interrupted=completed < len(tasks),
                      reason=stop.reason if completed < len(tasks) else "", crashed=given_up,
                      wall_s=time.perf_counter() - t0, workers=workers, backend="process-pool")


def default_workers() -> int:
    """The number of CPU cores this process may use (at least 1).

    Examples
    --------
    >>> default_workers() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)
