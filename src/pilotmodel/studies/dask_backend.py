"""Run the batch's tasks on an existing Dask distributed cluster (the ``dask`` extra).

The one module that imports :mod:`distributed`.  The same picklable worker function as the local
pool runs on the cluster's workers, so the results are the same; rows still come back to this
process, which alone writes the results table.  The workers must have pilotmodel installed and see
the recording files at the same paths (a shared file system): the tasks carry paths, not data.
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

__all__ = ["check_scheduler_address", "run_dask"]

T = TypeVar("T")
Row = dict[str, Any]

_ADDRESS = re.compile(r"^(tcp|tls|ucx|ws|wss|inproc)://[^\s/]+$")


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
             connect_timeout_s: float = 10.0, prepare: Callable[[T], Any] | None = None) -> RunOutcome:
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
        Most tasks in flight at once (default: 2 per worker thread of the cluster, as the pool).
    connect_timeout_s : float
        How long to wait for the scheduler and for a first worker, in seconds.
    prepare : callable, optional
        Turns a task into what is sent, at the moment it is sent (e.g. with its files' bytes, for a
        cluster without a shared file system), so only the tasks in flight are held in memory.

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
    inflight: dict[Any, int] = {}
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

        def submit() -> None:
            while queue and len(inflight) < limit and not stop.requested:
                i = queue.pop()
                payload = prepare(tasks[i]) if prepare is not None else tasks[i]
                fut = client.submit(worker, payload, pure=False, key=f"pilotmodel-batch-{tag}-{i}")
                inflight[fut] = i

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
                i = inflight.pop(fut)
                if fut.status == "finished":
                    rows.extend(fut.result())
                else:
                    try:
                        err_obj = fut.exception()
                        why = f"{type(err_obj).__name__}: {err_obj}"
                    except Exception as err:  # cancelled futures raise here
                        why = f"task {fut.status} on the cluster ({type(err).__name__})"
                    rows.extend(crash_rows(tasks[i], " ".join(why.split())))
                completed += 1
                fut.release()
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
