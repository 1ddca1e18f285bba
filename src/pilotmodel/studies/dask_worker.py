"""What a batch sets on each Dask worker while it runs there: a Dask worker plugin.

Imported only by :mod:`pilotmodel.studies.dask_backend`, once the ``dask`` extra is known to be
installed (this module imports :mod:`distributed` at its top).

Why a worker needs settings at all, measured on 2 cores with the same 60 s, 30 Hz recordings
(``benchmarks/studies_batch.py``): one fit took 0.054 s of CPU in a process-pool worker and 0.070 s
in a worker started by a Dask nanny (``dask worker`` or ``LocalCluster``), in the very thread that
ran it.  The cause is the environment the nanny gives its worker (``distributed.nanny.
pre-spawn-environ``): ``MALLOC_TRIM_THRESHOLD_=65536``.  Setting glibc's trim threshold switches off
its dynamic mmap threshold (glibc ``mallopt(3)``: "setting M_TRIM_THRESHOLD ... disables dynamic
adjustment"), so every array above the static 128 KiB threshold is mapped and unmapped again at each
allocation, with its page faults, and the fit's grid-search matrices are above it.  The same
variable slows a pool worker from 0.054 s to 0.068 s; restoring the thresholds glibc's dynamic rule
would reach (``M_MMAP_THRESHOLD`` 32 MiB, ``M_TRIM_THRESHOLD`` twice that) brings the Dask worker to
0.055 s.  BLAS threads are held to one for the same reason as in the pool (see
:mod:`pilotmodel._blas`).

Two more costs that a pool worker does not have, measured by the CPU time of every process and
thread of a command-line cluster (``dask scheduler`` + two ``dask worker``) during a batch of 100
fits: the worker's statistical profiler (``distributed.worker.profile``, a walk of the running
task's stack every 10 ms, on the event-loop thread, holding the GIL the fit needs) took about 0.4 s
of CPU per worker and 50 fits, and the first task in each new worker imported the fitting code
(about 1–2 s, counted in that task's fit time and in the batch).  So the plugin pauses the profiler
while the batch runs and imports the fitting code when it is set up, off the event loop, before the
first task arrives.  Everything is undone when the batch ends (the plugin's ``teardown``), so a
shared cluster is left as it was (the imported modules stay).
"""

from __future__ import annotations

import asyncio
import ctypes
import importlib
import os
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["PLUGIN_NAME", "BatchWorkerSettings", "glibc_malloc_thresholds"]

#: The name the plugin is registered under (one per cluster: registering again replaces it).
PLUGIN_NAME = "pilotmodel-batch-settings"

# glibc <malloc.h>
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: glibc's upper limit of the dynamic mmap threshold on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX).
DYNAMIC_MMAP_MAX = 32 * 1024 * 1024
#: glibc's static default mmap threshold (DEFAULT_MMAP_THRESHOLD_MIN).
STATIC_MMAP_DEFAULT = 128 * 1024
#: The worker's periodic callbacks of its statistical profiler (``distributed.worker.Worker``).
PROFILER_CALLBACKS = ("profile", "profile-cycle")
#: What a batch task runs: imported when the plugin is set up, so no task pays for it.
FIT_MODULES = ("pilotmodel.studies.fit_task", "pilotmodel.studies.shipping")


def _preload() -> None:
    for name in FIT_MODULES:
        importlib.import_module(name)


def glibc_malloc_thresholds(mmap_threshold: int, trim_threshold: int) -> bool:
    """Set glibc's mmap and trim thresholds (bytes); return False where there is no glibc ``mallopt``.

    Examples
    --------
    >>> glibc_malloc_thresholds(DYNAMIC_MMAP_MAX, 2 * DYNAMIC_MMAP_MAX) in (True, False)
    True
    """
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # pragma: no cover - not glibc (musl, macOS)
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold)) == 1
    return ok and mallopt(_M_TRIM_THRESHOLD, int(trim_threshold)) == 1


class BatchWorkerSettings(WorkerPlugin):  # type: ignore[misc]  # distributed is untyped here
    """One BLAS thread, glibc's usual allocation thresholds and no profiler on a worker, while a
    batch runs; the fitting code imported before the first task.

    Parameters
    ----------
    blas_threads : int
        BLAS threads in the worker during the batch.

    Examples
    --------
    >>> plugin = BatchWorkerSettings(1)
    >>> plugin.name == PLUGIN_NAME, plugin.blas_threads
    (True, 1)
    """

    name = PLUGIN_NAME
    idempotent = False

    def __init__(self, blas_threads: int = 1) -> None:
        self.blas_threads = int(blas_threads)
        self._limits: Any = None
        self._trim_env: str | None = None
        self._paused: list[str] = []

    async def setup(self, worker: Any) -> None:
        """Apply the settings in the worker process (called by Dask on each worker)."""
        from threadpoolctl import threadpool_limits

        # the import first, in a thread: the event loop keeps answering the scheduler meanwhile,
        # and the BLAS library it loads is then there to be limited
        await asyncio.get_running_loop().run_in_executor(None, _preload)
        self._limits = threadpool_limits(limits=self.blas_threads)
        self._trim_env = os.environ.get("MALLOC_TRIM_THRESHOLD_")
        if self._trim_env:  # only a worker whose environment switched the dynamic threshold off
            glibc_malloc_thresholds(DYNAMIC_MMAP_MAX, 2 * DYNAMIC_MMAP_MAX)
        callbacks = getattr(worker, "periodic_callbacks", {})
        for name in PROFILER_CALLBACKS:
            pc = callbacks.get(name)
            if pc is not None and pc.is_running():
                pc.stop()
                self._paused.append(name)

    def teardown(self, worker: Any) -> None:
        """Undo the settings (called by Dask when the batch unregisters the plugin)."""
        callbacks = getattr(worker, "periodic_callbacks", {})
        for name in self._paused:
            pc = callbacks.get(name)
            if pc is not None and not pc.is_running():
                pc.start()
        self._paused = []
        if self._limits is not None:
            self._limits.restore_original_limits()
            self._limits = None
        if self._trim_env:
            try:
                trim = int(self._trim_env)
            except ValueError:
                return
            glibc_malloc_thresholds(STATIC_MMAP_DEFAULT, trim)
