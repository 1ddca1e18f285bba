"""Small argument checks shared by every layer (numpy only).

Each check raises :class:`~pilotmodel.errors.ParameterError` or
:class:`~pilotmodel.errors.DataError` with a message that names the
parameter, the rule and the value received.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import DataError, ParameterError

__all__ = [
    "as_float",
    "check_nonnegative",
    "check_positive",
    "checked_array",
    "frozen_array",
    "uniform_step",
]


def as_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise a ParameterError naming ``name``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be a finite number, got {x!r}")
    return x


def check_positive(name: str, value: object) -> float:
    """Return ``value`` as a float > 0 or raise a ParameterError naming ``name``."""
    x = as_float(name, value)
    if x <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {x!r}")
    return x


def check_nonnegative(name: str, value: object) -> float:
    """Return ``value`` as a float >= 0 or raise a ParameterError naming ``name``."""
    x = as_float(name, value)
    if x < 0.0:
        raise ParameterError(f"{name} must be >= 0, got {x!r}")
    return x


def frozen_array(name: str, value: ArrayLike, *, ndim: int | tuple[int, ...] = 1,
                 finite: bool = True) -> NDArray[np.float64]:
    """Return a read-only float64 copy of ``value`` (see :func:`checked_array`).

    An array that is already a read-only, C-contiguous float64 array (one this
    function made) is returned as it is, without a copy or a second scan.
    """
    if (isinstance(value, np.ndarray) and value.dtype == np.float64 and not value.flags.writeable
            and value.flags.c_contiguous):
        dims0 = (ndim,) if isinstance(ndim, int) else ndim
        if value.ndim in dims0:
            return value
    arr = checked_array(name, value, ndim=ndim, finite=finite)
    arr.setflags(write=False)
    return arr


def checked_array(name: str, value: ArrayLike, *, ndim: int | tuple[int, ...] = 1,
                  finite: bool = True) -> NDArray[np.float64]:
    """Return a writeable float64 copy of ``value``, checked for shape and finiteness."""
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    dims = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in dims:
        raise DataError(f"{name} must have {' or '.join(map(str, dims))} dimension(s), got shape {arr.shape}")
    # A sum is non-finite whenever an element is (cheaper than an isfinite scan);
    # the exact scan runs only to name the first bad element.
    if finite and arr.size and not math.isfinite(float(np.add.reduce(arr, axis=None))) \
            and not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0])
        raise DataError(f"{name} must be finite, got {arr.ravel()[bad]!r} at index {bad}")
    return arr


def uniform_step(t: NDArray[np.float64], *, name: str = "t", rtol: float = 1e-6) -> float:
    """Return the sampling step of a uniform, increasing time vector.

    Raises DataError when ``t`` has fewer than 2 samples, does not increase,
    or deviates from a uniform grid by more than ``rtol`` of the step.
    """
    if t.ndim != 1 or t.size < 2:
        raise DataError(f"{name} must hold at least 2 samples, got {t.size}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if math.isfinite(dt) and dt > 0 and rtol < 0.5:
        # |t_k - (t_0 + k dt)| <= rtol dt for every k, in cache-sized chunks (one pass
        # over t; a NaN fails the comparison).  Below half a step it implies that t
        # increases strictly.
        chunk = 1 << 16
        base = np.arange(min(chunk, t.size), dtype=np.float64) * dt
        buf = np.empty_like(base)
        tol = rtol * dt
        ok = True
        for start in range(0, t.size, chunk):
            seg = t[start:start + chunk]
            b = buf[:seg.size]
            np.add(base[:seg.size], t[0] + start * dt, out=b)
            np.subtract(seg, b, out=b)
            np.abs(b, out=b)
            if not b.max() <= tol:
                ok = False
                break
        if ok:
            return float(dt)
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(f"{name} must be finite, got {t[i]!r} at sample {i}")
    d = np.diff(t)
    if d.min() <= 0:
        i = int(np.flatnonzero(d <= 0)[0])
        raise DataError(
            f"{name} must increase strictly: sample {i + 1} is {t[i + 1]!r} after {t[i]!r}"
        )
    grid = t[0] + dt * np.arange(t.size)
    dev = np.abs(t - grid)
    worst = int(np.argmax(dev))
    raise DataError(
        f"{name} must be uniformly sampled: sample {worst} deviates from the grid "
        f"by {dev[worst]:.3g} s (step {dt:.6g} s, tolerance {rtol * dt:.3g} s)"
    )
