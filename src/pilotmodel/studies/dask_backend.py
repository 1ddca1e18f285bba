"""Run the batch's tasks on an existing Dask distributed cluster (the ``dask`` extra).

The one module that imports :mod:`distributed`.  The same picklable worker function as the local
pool runs on the cluster's workers, so the results are the same; rows still come back to this
process, which alone writes the results table.  The workers must have pilotmodel installed and see
the recording files at the same paths (a shared file system), or the tasks carry the files' bytes
(``prepare``, see :mod:`pilotmodel.studies.shipping`).

Tasks travel in chunks.  Every Dask task costs messages between client, scheduler and worker — about
25 ms of CPU in all, measured per task on 2 cores, against a fit's 50–100 ms — and on a small machine
that CPU is taken from the fits.  So several batch tasks go as one Dask task, in guided sizes (large
while much is left, one at a time at the end, so that no worker waits for another's last chunk).
Rows still arrive chunk by chunk, and a chunk whose worker died is redone task by task, so only the
task that kills workers gets an error row.
"""

from __future__ import annotations

import contextlib
import re
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from ..errors import ExternalToolError, ParameterError, missing_dependency
from .local_pool import RunOutcome, StopFlag

__all__ = ["MAX_CHUNK", "check_scheduler_address", "chunk_size", "run_chunk", "run_dask"]

T = TypeVar("T")
Row = dict[str, Any]

_ADDRESS = re.compile(r"^(tcp|tls|ucx|ws|wss|inproc)://[^\s/]+$")
#: The most batch tasks in one Dask task.
MAX_CHUNK = 8


def chunk_size(remaining: int, nthreads: int, largest: int = MAX_CHUNK) -> int:
    """Guided chunk size: a quarter of each worker thread's share of what is left, 1 to ``largest``.

    Examples
    --------
    >>> [chunk_size(n, 2) for n in (200, 40, 16, 8, 3)]
    [8, 5, 2, 1, 1]
    """
    return max(1, min(largest, remaining // (4 * max(1, nthreads))))


def run_chunk(worker: Callable[[Any], list[Row]], payloads: Sequence[Any]) -> list[list[Row]]:
    """Run ``worker`` on each payload of a chunk in turn (on a Dask worker); its rows, per payload.

    Examples
    --------
    >>> run_chunk(lambda x: [{"x": x}], [1, 2])
    [[{'x': 1}], [{'x': 2}]]
    """
    return [worker(p) for p in payloads]


def check_scheduler_address(address: str) -> str:
    """Return ``address`` if it looks like a Dask scheduler address (``tcp://HOST:PORT``).

    Examples
    --------
    >>> check_scheduler_address("tcp://127.0.0.1:8786")
    'tcp://127.0.0.1:8786'
    """
    if not _ADDRESS.match(address.strip()):
        raise ParameterError(
            f"--scheduler must be a Dask scheduler address such as tcp://HOST:PORT, got {address!r}"
        )
    return address.strip()


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise missing_dependency("distributed", "dask") from None
    return distributed


def run_dask(tasks: Sequence[T], worker: Callable[[Any], list[Row]], *, scheduler: str,
             on_rows: Callable[[list[Row]], None], stop: StopFlag,
             crash_rows: Callable[[T, str], list[Row]], window: int | None = None,
             connect_timeout_s: float = 10.0, prepare: Callable[[T], Any] | None = None,
             chunk: int | None = None) -> RunOutcome:
    """Run the tasks on the Dask cluster at ``scheduler``; rows reach ``on_rows`` as they finish.

    While the run lasts, every worker of the cluster (also one that joins or restarts during it)
    holds the settings of :class:`pilotmodel.studies.dask_worker.BatchWorkerSettings` — one BLAS
    thread, and glibc's usual allocation thresholds where the worker's nanny had switched them off —
    so that a fit costs what it costs in a local pool worker; they are undone at the end.  A worker
    that dies mid-run loses nothing already handed to ``on_rows``: the scheduler reruns its tasks
    on the other workers (a task that kills workers repeatedly gets ``crash_rows``).

    Parameters
    ----------
    tasks, on_rows, stop, crash_rows
        As for :func:`pilotmodel.studies.local_pool.run_local`.
    worker : callable
        The picklable function run on the workers, on ``prepare(task)`` (or ``task``).
    scheduler : str
        The scheduler's address, e.g. ``tcp://10.0.0.5:8786``.
    window : int, optional
        Most Dask tasks (chunks) in flight at once (default: 2 per worker thread of the cluster, as
        the pool).
    connect_timeout_s : float
        How long to wait for the scheduler and for a first worker, in seconds.
    prepare : callable, optional
        Turns a task into what is sent, at the moment it is sent (e.g. with its files' bytes, for a
        cluster without a shared file system), so only the tasks in flight are held in memory.
    chunk : int, optional
        The most batch tasks in one Dask task (default :data:`MAX_CHUNK`; 1 sends each alone).

    Raises
    ------
    ExternalToolError
        When the scheduler cannot be reached or has no worker within ``connect_timeout_s``.
    """
    distributed = _distributed()
    from .dask_worker import PLUGIN_NAME, BatchWorkerSettings

    address = check_scheduler_address(scheduler)
    t0 = time.perf_counter()
    try:
        client = distributed.Client(address, timeout=connect_timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ExternalToolError(f"--scheduler {address}: cannot connect to the Dask scheduler "
                                f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    completed = 0
    nthreads = 0
    inflight: dict[Any, list[int]] = {}
    registered = False
    try:
        try:
            client.wait_for_workers(1, timeout=connect_timeout_s)
        except (OSError, TimeoutError):
            raise ExternalToolError(f"--scheduler {address}: the cluster has no worker "
                                    f"(waited {connect_timeout_s:g} s)") from None
        nthreads = max(1, sum(client.nthreads().values()))
        client.register_plugin(BatchWorkerSettings(1), name=PLUGIN_NAME)
        registered = True
        limit = window or 2 * nthreads
        tag = uuid.uuid4().hex[:8]
        queue = list(range(len(tasks)))[::-1]
        singles: list[int] = []  # tasks of a failed chunk: each is rerun as a chunk of its own
        serial = 0

        def submit() -> None:
            nonlocal serial
            while (queue or singles) and len(inflight) < limit and not stop.requested:
                if singles:
                    idx = [singles.pop()]
                else:
                    k = chunk_size(len(queue), nthreads, chunk or MAX_CHUNK)
                    idx = [queue.pop() for _ in range(min(k, len(queue)))]
                payloads = [prepare(tasks[i]) if prepare is not None else tasks[i] for i in idx]
                serial += 1
                fut = client.submit(run_chunk, worker, payloads, pure=False,
                                    key=f"pilotmodel-batch-{tag}-{serial}")
                inflight[fut] = idx

        submit()
        while inflight and not stop.requested:
            # wake a few times a second to see a stop request even while nothing finishes
            try:
                with client.as_current():  # wait() asks for "the current client"; ours is not the default
                    batch = distributed.wait(list(inflight), timeout=0.2, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                continue
            rows: list[Row] = []
            for fut in batch:
                idx = inflight.pop(fut)
                if fut.status == "finished":
                    for part in fut.result():
                        rows.extend(part)
                    completed += len(idx)
                elif len(idx) > 1:  # which task of the chunk failed is unknown: each runs alone
                    singles.extend(reversed(idx))
                else:
                    try:
                        err_obj = fut.exception()
                        why = f"{type(err_obj).__name__}: {err_obj}"
                    except Exception as err:  # cancelled futures raise here
                        why = f"task {fut.status} on the cluster ({type(err).__name__})"
                    rows.extend(crash_rows(tasks[idx[0]], " ".join(why.split())))
                    completed += 1
                fut.release()
            if rows:
                on_rows(rows)
            submit()
    finally:
        if inflight:
            client.cancel(list(inflight))
        if registered:
            with contextlib.suppress(Exception):
                client.unregister_worker_plugin(PLUGIN_NAME)
        client.close()
    return RunOutcome(completed=completed, interrupted=completed < len(tasks),
                      reason=stop.reason if completed < len(tasks) else "",
                      wall_s=time.perf_counter() - t0, workers=nthreads, backend="dask")
