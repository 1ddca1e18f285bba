"""OpenBLAS thread control (stdlib only): small-matrix work runs on one BLAS thread.

pilotmodel's numerics work on tiny matrices (2x2 to 20x20 exponentials, solves,
products) between long vector passes.  A multi-threaded OpenBLAS spends far more
time waking and synchronizing its threads on such matrices than computing: on the
project's 2-core machine under load, one 4x4 ``scipy.linalg.expm`` took 7 ms with
the default threads and 13 µs with one; 20 fits took 14 s against 1.0 s.
:func:`single_threaded_blas` sets every OpenBLAS loaded in the process (numpy's
and scipy's) to one thread for the duration of a call and restores it after; it is
re-entrant and thread-safe (the outermost entry sets, the last exit restores).
Parallelism belongs to processes (``pilotmodel batch --workers``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import threading
from collections.abc import Callable, Iterator
from typing import Any, ParamSpec, TypeVar

__all__ = ["blas_handles", "limit_blas_threads", "one_blas_thread", "single_threaded_blas"]

P = ParamSpec("P")
R = TypeVar("R")

_lock = threading.Lock()
_handles: list[tuple[Any, Any]] | None = None
_depth = 0
_saved: list[int] = []


def blas_handles() -> list[tuple[Any, Any]]:
    """(set, get) thread-count functions of every OpenBLAS loaded now (found once, cached)."""
    global _handles
    if _handles is not None:
        return _handles
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({line.split()[-1] for line in fh
                            if "openblas" in line.lower() and ".so" in line.split()[-1]})
    except OSError:  # pragma: no cover - not Linux: leave the BLAS alone
        paths = []
    out: list[tuple[Any, Any]] = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:  # pragma: no cover
            continue
        found = False
        for prefix in ("", "scipy_"):
            for suffix in ("", "64_", "_64"):
                setter = getattr(lib, f"{prefix}openblas_set_num_threads{suffix}", None)
                getter = getattr(lib, f"{prefix}openblas_get_num_threads{suffix}", None)
                if setter is not None and getter is not None:
                    out.append((setter, getter))
                    found = True
                    break
            if found:
                break
    _handles = out
    return out


def limit_blas_threads(n: int) -> list[int]:
    """Set every loaded OpenBLAS to ``n`` threads for the rest of the process; return the old counts."""
    previous = []
    for setter, getter in blas_handles():
        previous.append(int(getter()))
        setter(int(n))
    return previous


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Within the block every loaded OpenBLAS uses one thread (restored on the last exit)."""
    global _depth, _saved
    with _lock:
        if _depth == 0:
            _saved = [int(g()) for _, g in blas_handles()]
            for setter, _ in blas_handles():
                setter(1)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for (setter, _), n in zip(blas_handles(), _saved, strict=True):
                    setter(n)


def one_blas_thread(func: Callable[P, R]) -> Callable[P, R]:
    """Decorator: run ``func`` inside :func:`single_threaded_blas` (signature unchanged)."""

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with single_threaded_blas():
            return func(*args, **kwargs)

    return wrapper
