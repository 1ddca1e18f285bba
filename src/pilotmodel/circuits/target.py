"""The model a circuit realizes: the second-order form the paper's topologies build, or any
rational ``num/den`` times a delay for the cascade.

:func:`as_coeffs` gives (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s) when the model has that form;
:class:`RationalModel` holds any other model as normalized polynomials (``den`` monic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import RealizabilityError
from ..model import PilotCoeffs, TransferModel

__all__ = ["RationalModel", "as_coeffs", "as_rational", "natural_frequency", "second_order_form"]


@dataclass(frozen=True, kw_only=True, slots=True)
class RationalModel:
    """``num(s)/den(s) e^(-tau s)`` with ``den`` monic (a :class:`~pilotmodel.model.TransferModel`).

    Examples
    --------
    >>> m = RationalModel(num=[2.0, 2.0], den=[2.0, 6.0, 4.0], tau=0.1)
    >>> m.num.tolist(), m.den.tolist(), m.order
    ([1.0, 1.0], [1.0, 3.0, 2.0], 2)
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    tau: float = 0.0

    def __post_init__(self) -> None:
        n = np.trim_zeros(np.atleast_1d(np.asarray(self.num, dtype=np.float64)), "f")
        d = np.trim_zeros(np.atleast_1d(np.asarray(self.den, dtype=np.float64)), "f")
        if d.size == 0 or not (np.all(np.isfinite(n)) and np.all(np.isfinite(d))):
            raise RealizabilityError(f"the model's num and den must be finite with a non-zero denominator, "
                                     f"got num={np.asarray(self.num).tolist()!r:.60}, "
                                     f"den={np.asarray(self.den).tolist()!r:.60}")
        if not (math.isfinite(self.tau) and self.tau >= 0):
            raise RealizabilityError(f"the model's tau must be finite and >= 0, got {self.tau!r}")
        n, d = (n if n.size else np.zeros(1)) / d[0], d / d[0]
        for a in (n, d):
            a.setflags(write=False)
        object.__setattr__(self, "num", n)
        object.__setattr__(self, "den", d)
        object.__setattr__(self, "tau", float(self.tau))

    @property
    def order(self) -> int:
        """Degree of the denominator."""
        return int(self.den.size - 1)

    def poles(self) -> NDArray[np.complex128]:
        """Roots of ``den``."""
        return np.asarray(np.roots(self.den), dtype=np.complex128)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"num": self.num.tolist(), "den": self.den.tolist(), "tau": self.tau}


def as_rational(model: TransferModel) -> RationalModel:
    """Any TransferModel as a :class:`RationalModel` (den monic).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> r = as_rational(PilotParams(K=1.0, T1=0.5, T2=0.25, T3=1.0, tau=0.1))
    >>> r.num.tolist(), r.den.tolist(), r.tau
    ([8.0, 8.0], [1.0, 6.0, 8.0], 0.1)
    """
    num, den = np.asarray(model.num, float), np.asarray(model.den, float)
    return RationalModel(num=num, den=den, tau=float(model.tau))


def second_order_form(model: TransferModel) -> PilotCoeffs | None:
    """``model`` as PilotCoeffs when it is (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s), A1, A2 > 0.

    None when it is not.

    Examples
    --------
    >>> second_order_form(RationalModel(num=[1.0], den=[1.0, 3.0, 2.0, 1.0])) is None
    True
    """
    to_coeffs = getattr(model, "to_coeffs", None)
    if callable(to_coeffs):
        c = to_coeffs()
        if isinstance(c, PilotCoeffs):
            return c
    r = as_rational(model)
    if r.den.size != 3 or r.num.size > 2 or not (r.den[1] > 0 and r.den[2] > 0):
        return None
    a3, a4 = (float(r.num[0]), float(r.num[1])) if r.num.size == 2 else (0.0, float(r.num[0]))
    return PilotCoeffs(A1=float(r.den[1]), A2=float(r.den[2]), A3=a3, A4=a4, tau=r.tau)


def as_coeffs(model: TransferModel) -> PilotCoeffs:
    """``model`` as (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s), the form the paper's topologies build.

    Parameters
    ----------
    model : TransferModel
        Anything with ``num``, ``den`` (descending powers of s, ``den`` not necessarily
        monic) and ``tau``; PilotParams and PilotCoeffs convert directly.

    Returns
    -------
    PilotCoeffs

    Raises
    ------
    RealizabilityError
        A numerator of degree > 1, a denominator of degree other than 2 or not stable, or
        non-finite coefficients (the message points to the ``cascade`` topology).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> c = as_coeffs(PilotParams(K=1.0, T1=1.0, T2=0.5, T3=2.0, tau=0.1))
    >>> c.A1, c.A2, c.A3, c.A4
    (3.0, 2.0, 4.0, 2.0)
    """
    c = second_order_form(model)
    if c is None:
        r = as_rational(model)
        raise RealizabilityError(
            "the paper and state-variable topologies build (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s) with "
            f"A1, A2 > 0; this model has degrees {max(r.num.size - 1, 0)}/{r.den.size - 1}: use the "
            "'cascade' topology"
        )
    return c


def natural_frequency(den: ArrayLike) -> float:
    """Geometric mean of the pole magnitudes, rad/s (sqrt(A2) for s^2 + A1 s + A2).

    Examples
    --------
    >>> natural_frequency([1.0, 3.0, 2.0])  # poles -1, -2
    1.4142135623730951
    """
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=np.float64)), "f")
    if d.size < 2:
        return 1.0
    d = d / d[0]
    return float(abs(d[-1]) ** (1.0 / (d.size - 1)))
