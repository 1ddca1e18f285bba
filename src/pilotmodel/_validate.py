"""Small argument checks shared by every layer (numpy only).

Each check raises :class:`~pilotmodel.errors.ParameterError` or
:class:`~pilotmodel.errors.DataError` with a message that names the
parameter, the rule and the value received.

What a float conversion would silently misread is refused, not converted: booleans
(``np.bool_`` as a gain), complex values with an imaginary part, ``datetime64`` /
``timedelta64`` values, and masked arrays with masked samples (the mask is not honoured;
an array whose mask is all False is taken as its data).  Integers beyond the float range
are refused with their size, not their thousands of digits.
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


def _show(value: object) -> str:
    """A short repr of ``value`` for a message (a huge integer or array is summarized)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # e.g. an integer past Python's digit limit
        return f"a {type(value).__name__}"
    return text if len(text) <= 60 else text[:57] + "..."


def as_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise a ParameterError naming ``name``.

    Booleans (``True``, ``np.bool_``), complex numbers, dates and time deltas are refused
    rather than converted: a flag or a complex value given as a gain is a mistake, not a number.

    Examples
    --------
    >>> as_float("K", 2)
    2.0
    >>> as_float("K", True)
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: K must be a finite real number, got True (a boolean)
    """
    if isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be a finite real number, got {value!r} (a boolean)")
    if isinstance(value, (complex, np.complexfloating)):
        raise ParameterError(f"{name} must be a finite real number, got {_show(value)} (complex)")
    if isinstance(value, (np.datetime64, np.timedelta64)):
        raise ParameterError(f"{name} must be a finite real number, got {_show(value)} "
                             f"({type(value).__name__}; convert it to seconds first)")
    try:
        x = float(value)  # type: ignore[arg-type]
    except OverflowError:
        raise ParameterError(f"{name} must be a finite number, got {_show(value)} "
                             "(beyond the float range, about 1.8e308)") from None
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a finite number, got {_show(value)}") from None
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


def _real_values(name: str, value: ArrayLike) -> ArrayLike:
    """Refuse what a float conversion would silently misread; return the values to convert.

    A masked array with masked samples, complex values with an imaginary part, booleans,
    dates and time deltas are refused (DataError) with the count or the first offending value;
    a masked array without masked samples and complex values with zero imaginary parts are
    taken as their real data.
    """
    if isinstance(value, np.ma.MaskedArray):
        mask = np.ma.getmaskarray(value)
        if mask.any():
            first = int(np.flatnonzero(mask.ravel())[0])
            raise DataError(
                f"{name} has {int(mask.sum())} masked sample(s) (first at index {first}): masks are not "
                "honoured here; fill them (e.g. .filled(np.nan) and a NaN policy) or drop them first"
            )
        value = np.ma.getdata(value)
    if isinstance(value, (bool, np.bool_, np.datetime64, np.timedelta64, complex, np.complexfloating)):
        kind = np.asarray(value).dtype.kind
    elif isinstance(value, np.ndarray):
        kind = value.dtype.kind
    elif isinstance(value, (list, tuple)):
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError):
            return value
        kind, value = arr.dtype.kind, arr
    else:
        return value
    if kind == "b":
        raise DataError(f"{name} must hold numbers, got booleans; convert them with .astype(float) first")
    if kind in "mM":
        raise DataError(f"{name} must hold numbers (seconds), got {np.asarray(value).dtype} values; "
                        "convert them to seconds first, e.g. (t - t[0]) / np.timedelta64(1, 's')")
    if kind == "c":
        arr = np.asarray(value)
        imag = np.abs(arr.imag)
        if imag.size and imag.max() > 0:
            bad = int(np.argmax(imag.ravel() > 0))
            raise DataError(f"{name} must be real, got the complex value {arr.ravel()[bad]!r} at index {bad}")
        return arr.real
    return value


def checked_array(name: str, value: ArrayLike, *, ndim: int | tuple[int, ...] = 1,
                  finite: bool = True) -> NDArray[np.float64]:
    """Return a writeable float64 copy of ``value``, checked for shape and finiteness.

    Masked samples, complex values, booleans and dates are refused (see the module docstring).

    Examples
    --------
    >>> checked_array("u", [1, 2.5]).tolist()
    [1.0, 2.5]
    >>> checked_array("u", np.ma.masked_array([1.0, 2.0], mask=[0, 1]))
    Traceback (most recent call last):
    ...
    pilotmodel.errors.DataError: u has 1 masked sample(s) (first at index 1): masks are not \
honoured here; fill them (e.g. .filled(np.nan) and a NaN policy) or drop them first
    """
    value = _real_values(name, value)
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError, OverflowError):
        raise DataError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    dims = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in dims:
        raise DataError(f"{name} must have {' or '.join(map(str, dims))} dimension(s), got shape {arr.shape}")
    # A sum is non-finite whenever an element is (cheaper than an isfinite scan);
    # the exact scan runs only to name the first bad element.
    if finite and arr.size and not _finite_sum(arr) and not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0])
        raise DataError(f"{name} must be finite, got {arr.ravel()[bad]!r} at index {bad}")
    return arr


def _finite_sum(arr: NDArray[np.float64]) -> bool:
    """True when the sum of ``arr`` is finite (an overflow of large finite values reads False)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return math.isfinite(float(np.add.reduce(arr, axis=None)))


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
