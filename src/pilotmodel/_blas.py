"""BLAS threads at the edges of a process (the CLI, batch workers, benchmarks), through threadpoolctl.

pilotmodel's numerics work on tiny matrices (2x2 to 20x20 exponentials, solves, products) between
long vector passes.  A multi-threaded OpenBLAS spends far more time waking and synchronizing its
threads on such matrices than computing: on a 2-core machine under load one 4x4
``scipy.linalg.expm`` took 7 ms with the default threads and 13 µs with one, and 20 fits took 14 s
against 1.0 s.  Parallelism belongs to processes (``pilotmodel batch --workers``).

The library itself never changes the BLAS: that is process-wide state and belongs to whoever owns
the process.  The edges that do own it call these helpers: the command line's ``main`` (one
thread, or ``PILOTMODEL_BLAS_THREADS``), the batch workers at start-up and the benchmark scripts.
A program that calls the library and wants the same can use :func:`blas_limits` or
``threadpoolctl.threadpool_limits`` itself.

Both helpers act on the BLAS libraries already loaded (through :mod:`threadpoolctl`) and set the
``OPENBLAS_NUM_THREADS`` / ``MKL_NUM_THREADS`` / ``OMP_NUM_THREADS`` defaults (where the user has
not set them) for the ones loaded later: a command line imports numpy and scipy only inside the
command, after these calls, so there the variables do it all and threadpoolctl is not even
imported (:func:`blas_limits` imports it only when numpy is already loaded).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

from .errors import ParameterError

__all__ = ["ENV_VARS", "blas_limits", "limit_blas_threads"]

#: The variables OpenBLAS, MKL and OpenMP read when they load (only unset ones are given a value).
ENV_VARS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def limit_blas_threads(n: int = 1) -> None:
    """Use ``n`` BLAS threads for the rest of the process (a worker's or a script's start-up).

    Examples
    --------
    >>> import os, numpy as np
    >>> from threadpoolctl import threadpool_info, threadpool_limits
    >>> saved = dict(os.environ)
    >>> with threadpool_limits():                       # restore this doctest process afterwards
    ...     limit_blas_threads(1)
    ...     all(p["num_threads"] == 1 for p in threadpool_info() if p["user_api"] == "blas")
    True
    >>> os.environ["OPENBLAS_NUM_THREADS"] == saved.get("OPENBLAS_NUM_THREADS", "1")
    True
    >>> os.environ.clear(); os.environ.update(saved)
    """
    n = _checked(n)
    for name in ENV_VARS:
        os.environ.setdefault(name, str(n))
    from threadpoolctl import threadpool_limits  # here, not at the top: the CLI imports this module light

    threadpool_limits(limits=n, user_api="blas")


@contextlib.contextmanager
def blas_limits(n: int = 1) -> Iterator[None]:
    """Within the block, BLAS libraries use ``n`` threads; the loaded ones are restored on exit.

    Environment defaults set here are removed again on exit; a library first loaded inside the
    block keeps ``n`` threads (its thread count is fixed when it loads).

    Examples
    --------
    >>> import numpy as np
    >>> from threadpoolctl import threadpool_info
    >>> before = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    >>> with blas_limits(1):
    ...     all(p["num_threads"] == 1 for p in threadpool_info() if p["user_api"] == "blas")
    True
    >>> [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"] == before
    True
    """
    n = _checked(n)
    added = [name for name in ENV_VARS if name not in os.environ]
    for name in added:
        os.environ[name] = str(n)
    try:
        if "numpy" not in sys.modules:  # no BLAS loaded yet (a CLI command): the variables suffice
            yield
            return
        from threadpoolctl import threadpool_limits  # here, not at the top: the CLI imports this module light

        with threadpool_limits(limits=n, user_api="blas"):
            yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def _checked(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"BLAS threads must be an integer >= 1, got {n!r}")
    return n
