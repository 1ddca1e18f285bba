"""Interoperability with python-control and scipy.signal.

python-control has no transport delay (its issue #628 is open), and neither has
``scipy.signal.lti``: the delay is carried either as a Padé approximant of a
chosen order folded into the transfer function, or dropped and returned beside
the system.  python-control is optional (``pip install 'pilotmodel[control]'``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from .._validate import check_nonnegative
from ..allpass import pade
from ..errors import ParameterError, missing_dependency
from ..model import PilotCoeffs, PilotModel

__all__ = ["from_control", "from_scipy", "rational_tf", "to_control", "to_scipy"]


def rational_tf(model: PilotModel, *, pade_order: int | None = None
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """num, den of F(s), times the Padé approximant of the delay when ``pade_order`` is set.

    With ``pade_order=None`` the delay is left out.
    """
    c = model.to_coeffs()
    if pade_order is None:
        return c.num, c.den
    pn, pd = pade(c.tau, pade_order)
    return np.asarray(np.polymul(c.num, pn), float), np.asarray(np.polymul(c.den, pd), float)


def to_control(model: PilotModel, *, pade_order: int | None = None) -> Any:
    """A ``control.TransferFunction`` of the model.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    pade_order : int, optional
        Include the delay as a Padé approximant of this order; ``None`` leaves it out
        (read ``model.tau`` beside the system).
    """
    try:
        import control
    except ImportError:  # pragma: no cover - control is installed with the test extra
        raise missing_dependency("control", "control") from None
    num, den = rational_tf(model, pade_order=pade_order)
    return control.tf(num, den)


def _from_num_den(num: NDArray[np.float64], den: NDArray[np.float64], tau: float,
                  what: str) -> PilotCoeffs:
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size != 3:
        raise ParameterError(f"{what}: the pilot model needs a 2nd-order denominator, "
                             f"got degree {den.size - 1}")
    if num.size > 2:
        raise ParameterError(f"{what}: the pilot model needs a numerator of degree <= 1, "
                             f"got degree {num.size - 1}")
    num = np.concatenate([np.zeros(2 - num.size), num]) / den[0]
    den = den / den[0]
    return PilotCoeffs(A1=den[1], A2=den[2], A3=num[0], A4=num[1], tau=check_nonnegative("tau", tau))


def from_control(sys: Any, *, tau: float = 0.0) -> PilotCoeffs:
    """A PilotCoeffs from a SISO ``control.TransferFunction`` (or StateSpace) of order 2.

    The delay, which python-control cannot carry, is given as ``tau``.
    """
    try:
        import control
    except ImportError:  # pragma: no cover
        raise missing_dependency("control", "control") from None
    tf = control.tf(sys)
    if tf.ninputs != 1 or tf.noutputs != 1:
        raise ParameterError(f"expected a SISO system, got {tf.noutputs}x{tf.ninputs}")
    num = np.asarray(tf.num[0][0], float)
    den = np.asarray(tf.den[0][0], float)
    return _from_num_den(num, den, tau, "control system")


def to_scipy(model: PilotModel, *, pade_order: int | None = None) -> signal.TransferFunction:
    """A ``scipy.signal.lti`` (TransferFunction) of the model; delay as Padé when asked."""
    num, den = rational_tf(model, pade_order=pade_order)
    return signal.TransferFunction(num, den)


def from_scipy(sys: signal.lti, *, tau: float = 0.0) -> PilotCoeffs:
    """A PilotCoeffs from a 2nd-order ``scipy.signal.lti``; the delay given as ``tau``."""
    tf = sys.to_tf() if hasattr(sys, "to_tf") else sys
    return _from_num_den(np.asarray(tf.num, float), np.asarray(tf.den, float), tau, "scipy system")
