"""Checks of the factor a section is asked to build: its form and its coefficients."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError

__all__ = ["monic", "second_order"]


def monic(
    num: NDArray[np.float64], den: NDArray[np.float64], *, what: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``num/den`` with ``den`` monic and leading zeros of ``num`` removed."""
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=np.float64)), "f")
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=np.float64)), "f")
    if d.size == 0 or not (np.all(np.isfinite(n)) and np.all(np.isfinite(d))):
        raise RealizabilityError(f"{what}: the factor must have finite coefficients and a denominator")
    lead = d[0]
    if lead != 1.0:
        n, d = n / lead, d / lead
    return (n if n.size else np.zeros(1)), d


def second_order(den: NDArray[np.float64], *, what: str) -> tuple[float, float]:
    """``(bw, w2)`` of a stable monic ``s^2 + bw s + w2`` (both finite and > 0)."""
    if den.size != 3:
        raise RealizabilityError(f"{what}: needs a second-order denominator, got degree {den.size - 1}")
    bw, w2 = float(den[1]), float(den[2])
    if not (math.isfinite(bw) and math.isfinite(w2) and bw > 0 and w2 > 0):
        raise RealizabilityError(
            f"{what}: the denominator s^2 + {bw:g} s + {w2:g} must be stable (both coefficients > 0)"
        )
    return bw, w2
