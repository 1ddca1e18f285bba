"""Rational approximations of the transport delay e^(-s tau).

The diagonal [n/n] Padé approximant has the closed-form denominator
coefficients ``c_k = (2n - k)! n! / ((2n)! k! (n - k)!) tau^k`` (ascending
powers of s) and the numerator ``den(-s)``, so it is all-pass (|P(j w)| = 1).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._validate import check_nonnegative
from .errors import ParameterError

__all__ = ["pade"]


def pade(tau: float, order: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Diagonal Padé approximant of e^(-s tau) of the given order.

    Parameters
    ----------
    tau : float
        Delay in seconds (>= 0).
    order : int
        Order n >= 0 (numerator and denominator degree).

    Returns
    -------
    num, den : ndarray
        Coefficients in descending powers of s, ``den`` monic.

    Examples
    --------
    >>> num, den = pade(1.8, 2)
    >>> np.round(den, 5).tolist(), np.round(num, 5).tolist()
    ([1.0, 3.33333, 3.7037], [1.0, -3.33333, 3.7037])
    """
    tau = check_nonnegative("tau", tau)
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 0:
        raise ParameterError(f"order must be an integer >= 0, got {order!r}")
    n = int(order)
    if n == 0 or tau == 0.0:
        return np.array([1.0]), np.array([1.0])
    asc = np.array([
        math.factorial(2 * n - k) * math.factorial(n)
        / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k)) * tau ** k
        for k in range(n + 1)
    ])
    den_desc = asc[::-1] / asc[-1]
    num_desc = (asc * (-1.0) ** np.arange(n + 1))[::-1] / asc[-1]
    return num_desc, den_desc
