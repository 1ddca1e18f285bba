"""Rational all-pass approximations of the transport delay e^(-s tau).

Padé approximants of any order, cascades of identical 2nd-order Padé sections, and the
split of an approximant into the 1st/2nd-order all-pass factors a circuit builds.  This
module is below :mod:`pilotmodel.simulation` (which folds a Padé approximant into a
transfer function for python-control and scipy); the choice of an approximation by its
simulated error is above it, in :mod:`pilotmodel.delay`.

The diagonal [n/n] Padé approximant has the closed-form denominator
coefficients ``c_k = (2n - k)! n! / ((2n)! k! (n - k)!) tau^k`` (ascending
powers of s) and the numerator ``den(-s)``, so it is all-pass (|P(j w)| = 1).
Its poles are computed in the normalized variable ``p = s tau`` (coefficients
free of tau) and scaled by ``1/tau``, so the sections are accurate for any tau.

Limits
------
* A delay below :data:`TAU_NEGLIGIBLE` (1 ns) is treated as zero: every approximation
  of it is the identity, order 0 (1 ns is six decades below any recording's sampling
  step and below the fastest pole of any pilot model; the approximant's poles at
  ``~1/tau`` would overflow long before ``tau`` reached 1e-40 s).
* A delay above :data:`TAU_MAX` (1e4 s), a non-finite one and an order above
  :data:`MAX_ORDER` (20) are refused with a :class:`~pilotmodel.errors.ParameterError`:
  the roots of a Padé polynomial of higher degree lose their accuracy in floating point,
  and no circuit builds twenty all-pass stages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

__all__ = [
    "KINDS",
    "MAX_ORDER",
    "TAU_MAX",
    "TAU_NEGLIGIBLE",
    "DelayApproximation",
    "DelayKind",
    "allpass_cascade",
    "allpass_sections",
    "approximation",
    "check_delay",
    "check_kind",
    "check_order",
    "identity",
    "pade",
    "pade_approximation",
]

#: Kinds of rational delay approximation.
DelayKind = Literal["pade", "cascade"]
KINDS: tuple[DelayKind, ...] = ("pade", "cascade")

#: Delays below this (s) are treated as zero: their approximation is the identity.
TAU_NEGLIGIBLE = 1e-9
#: Largest delay (s) a rational approximation is built for.
TAU_MAX = 1e4
#: Largest total order of an approximation.
MAX_ORDER = 20


def check_delay(tau: float) -> float:
    """``tau`` as a float, refused (ParameterError) unless finite and in [0, :data:`TAU_MAX`].

    Examples
    --------
    >>> check_delay(0.5)
    0.5
    """
    if isinstance(tau, bool) or not isinstance(tau, int | float | np.integer | np.floating):
        raise ParameterError(f"tau must be a number of seconds, got {tau!r}")
    value = float(tau)
    if not math.isfinite(value) or value < 0.0:
        raise ParameterError(f"tau must be finite and >= 0 s, got {value!r}")
    if value > TAU_MAX:
        raise ParameterError(f"tau must be at most {TAU_MAX:g} s for a rational delay approximation "
                             f"(a pilot's delay is below a few seconds), got {value:g} s")
    return value


def check_order(order: int, what: str = "order") -> int:
    """``order`` as an int, refused (ParameterError) unless an integer in [0, :data:`MAX_ORDER`]."""
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 0:
        raise ParameterError(f"{what} must be an integer >= 0, got {order!r}")
    if order > MAX_ORDER:
        raise ParameterError(f"{what} must be at most {MAX_ORDER} (higher Padé polynomials lose "
                             f"their accuracy in floating point), got {int(order)}")
    return int(order)


def check_kind(kind: str) -> DelayKind:
    """``kind`` refused (ParameterError) unless one of :data:`KINDS`."""
    if kind == "pade":
        return "pade"
    if kind == "cascade":
        return "cascade"
    raise ParameterError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")


def _pade_coefficients(order: int) -> NDArray[np.float64]:
    """Ascending coefficients of the Padé denominator in ``p = s tau`` (tau = 1)."""
    n = order
    return np.array([
        math.factorial(2 * n - k) * math.factorial(n)
        / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k))
        for k in range(n + 1)
    ])


def pade(tau: float, order: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Diagonal Padé approximant of e^(-s tau) of the given order.

    Parameters
    ----------
    tau : float
        Delay in seconds, in [0, :data:`TAU_MAX`]; below :data:`TAU_NEGLIGIBLE` it is
        treated as zero (the identity).
    order : int
        Order n in [0, :data:`MAX_ORDER`] (numerator and denominator degree).

    Returns
    -------
    num, den : ndarray
        Coefficients in descending powers of s, ``den`` monic, ``num(s) = den(-s)``
        (leading coefficient ``(-1)^n``).

    Examples
    --------
    >>> num, den = pade(1.8, 2)
    >>> np.round(den, 5).tolist(), np.round(num, 5).tolist()
    ([1.0, 3.33333, 3.7037], [1.0, -3.33333, 3.7037])
    >>> pade(4.9e-40, 8)                     # a negligible delay: the identity
    (array([1.]), array([1.]))
    """
    tau = check_delay(tau)
    n = check_order(order)
    if n == 0 or tau < TAU_NEGLIGIBLE:
        return np.array([1.0]), np.array([1.0])
    a = _pade_coefficients(n)
    # descending monic: den[j] = a_{n-j} / a_n * tau^(-j)
    j = np.arange(n + 1)
    den_desc = a[::-1] / a[-1] * tau ** (-j.astype(np.float64))
    num_desc = den_desc * (-1.0) ** (n - j)
    return num_desc, den_desc


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayApproximation:
    """A rational all-pass approximation P(s) of e^(-s tau).

    Parameters
    ----------
    kind : {"pade", "cascade"}
        ``"pade"``: the diagonal [n/n] Padé approximant.  ``"cascade"``: n/2
        identical Padé [2/2] sections, each for tau/(n/2) (a cascade of
        2nd-order all-pass sections, as built from op-amp all-pass stages).
    order : int
        Total order n (numerator and denominator degree); 0 means P = 1.
    tau : float
        Delay approximated, s.
    num, den : ndarray
        Descending coefficients, ``den`` monic, ``num(s) = den(-s)``.
    sections : tuple of tuple of float
        The monic denominators of the 1st- and 2nd-order all-pass factors,
        ``P = prod d_i(-s)/d_i(s)``, slowest first.

    Examples
    --------
    >>> p = pade_approximation(0.66667, 2)
    >>> [round(c, 3) for c in p.sections[0]]
    [1.0, 9.0, 27.0]
    >>> round(p.dc_group_delay, 5)
    0.66667
    """

    kind: DelayKind
    order: int
    tau: float
    num: NDArray[np.float64]
    den: NDArray[np.float64]
    sections: tuple[tuple[float, ...], ...]

    def freqresp(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """P(j omega)."""
        s = 1j * np.asarray(omega, dtype=np.float64)
        return np.asarray(np.polyval(self.num, s) / np.polyval(self.den, s), dtype=np.complex128)

    def phase_error_deg(self, omega: ArrayLike) -> NDArray[np.float64]:
        """Phase of P(j omega) minus the exact -omega tau, degrees (positive: P lags less)."""
        w = np.asarray(omega, dtype=np.float64)
        ph = np.unwrap(np.angle(self.freqresp(np.concatenate([[0.0], np.atleast_1d(w)]))))[1:]
        return np.asarray(np.degrees(ph + w * self.tau), dtype=np.float64).reshape(w.shape)

    @property
    def dc_group_delay(self) -> float:
        """Group delay at omega = 0, s: sum of 2 a1/a0 over the sections."""
        return float(sum(2.0 * d[-2] / d[-1] for d in self.sections))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"kind": self.kind, "order": self.order, "tau": self.tau,
                "num": self.num.tolist(), "den": self.den.tolist(),
                "sections": [list(d) for d in self.sections],
                "dc_group_delay": self.dc_group_delay}


def _sections_from_roots(roots: NDArray[Any]) -> tuple[tuple[float, ...], ...]:
    """Monic 1st-order (real root) and 2nd-order (pair) factors, slowest first."""
    out: list[tuple[float, ...]] = []
    used = np.zeros(roots.size, dtype=bool)
    for i in np.argsort(np.abs(roots)):
        if used[i]:
            continue
        p = roots[i]
        used[i] = True
        if abs(p.imag) <= 1e-9 * abs(p):
            out.append((1.0, float(-p.real)))
            continue
        j = int(np.argmin(np.where(used, np.inf, np.abs(roots - np.conj(p)))))
        used[j] = True
        out.append((1.0, float(-2.0 * p.real), float(abs(p) ** 2)))
    return tuple(out)


def allpass_sections(den: ArrayLike) -> tuple[tuple[float, ...], ...]:
    """Split a stable denominator into monic 1st-order (real root) and 2nd-order (pair) factors.

    Real roots are kept as 1st-order factors (at most one for a Padé
    denominator); complex pairs become ``(1, -2 Re p, |p|^2)``.  Sorted
    slowest (smallest |p|) first.

    Examples
    --------
    >>> allpass_sections([1.0, 3.0, 2.0])
    ((1.0, 1.0), (1.0, 2.0))
    """
    d = np.asarray(den, dtype=np.float64)
    if not np.all(np.isfinite(d)):
        raise ParameterError(f"all-pass denominator must be finite, got {d.tolist()}")
    roots = np.roots(d)
    if np.any(roots.real >= 0):
        raise ParameterError(f"all-pass denominator must be stable, got roots {roots.tolist()}")
    return _sections_from_roots(roots)


def _from_sections(kind: DelayKind, tau: float, sections: tuple[tuple[float, ...], ...]
                   ) -> DelayApproximation:
    den = np.array([1.0])
    num = np.array([1.0])
    for d in sections:
        dd = np.asarray(d)
        den = np.polymul(den, dd)
        num = np.polymul(num, dd * (-1.0) ** np.arange(dd.size - 1, -1, -1))
    return DelayApproximation(kind=kind, order=int(den.size - 1), tau=tau, num=num, den=den,
                              sections=sections)


def identity(tau: float = 0.0, *, kind: DelayKind = "pade") -> DelayApproximation:
    """The order-0 approximation P = 1 (for tau = 0, or a delay below :data:`TAU_NEGLIGIBLE`).

    Examples
    --------
    >>> identity(1e-30).order
    0
    """
    return DelayApproximation(kind=kind, order=0, tau=float(tau), num=np.array([1.0]),
                              den=np.array([1.0]), sections=())


def pade_approximation(tau: float, order: int) -> DelayApproximation:
    """The [n/n] Padé approximant of e^(-s tau) as a :class:`DelayApproximation`.

    A delay below :data:`TAU_NEGLIGIBLE` gives the identity (order 0).

    Examples
    --------
    >>> p = pade_approximation(0.5, 3)
    >>> p.order, len(p.sections), round(p.dc_group_delay, 12)
    (3, 2, 0.5)
    """
    num, den = pade(tau, order)
    tau = float(tau)
    if den.size == 1:
        return identity(tau)
    # poles from the tau-free polynomial in p = s tau, scaled by 1/tau
    roots = np.roots(_pade_coefficients(den.size - 1)[::-1]) / tau
    secs = _sections_from_roots(roots)
    approx = _from_sections("pade", tau, secs)
    return DelayApproximation(kind="pade", order=approx.order, tau=tau, num=num, den=den,
                              sections=secs)


def allpass_cascade(tau: float, n_sections: int) -> DelayApproximation:
    """``n_sections`` identical 2nd-order Padé [2/2] all-pass sections, each for tau/n.

    A delay below :data:`TAU_NEGLIGIBLE` gives the identity (order 0).

    Examples
    --------
    >>> c = allpass_cascade(1.0, 3)
    >>> c.order, round(c.dc_group_delay, 12)
    (6, 1.0)
    """
    tau = check_delay(tau)
    if isinstance(n_sections, bool) or not isinstance(n_sections, int | np.integer) or n_sections < 0:
        raise ParameterError(f"n_sections must be an integer >= 0, got {n_sections!r}")
    check_order(2 * int(n_sections), "order (2 x n_sections)")
    if n_sections == 0 or tau < TAU_NEGLIGIBLE:
        return identity(tau, kind="cascade")
    h = tau / int(n_sections)
    sec = (1.0, 6.0 / h, 12.0 / h ** 2)
    return _from_sections("cascade", tau, (sec,) * int(n_sections))


def approximation(tau: float, order: int, *, kind: DelayKind = "pade") -> DelayApproximation:
    """A delay approximation of total ``order`` (``"cascade"`` needs an even order).

    Examples
    --------
    >>> approximation(0.5, 4, kind="cascade").sections[0][1]
    24.0
    """
    kind = check_kind(kind)
    if kind == "pade":
        return pade_approximation(tau, order)
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order % 2:
        raise ParameterError(f"order of a cascade of 2nd-order sections must be even, got {order!r}")
    return allpass_cascade(tau, int(order) // 2)
