"""Closed-form step and impulse responses of the pilot model, exact delay included.

For ``F(s) = (A3 s + A4)/((s - p1)(s - p2))`` the impulse response is
``h(t) = r1 e^(p1 t) + r2 e^(p2 t)`` with residues ``r_i = (A3 p_i + A4)/(p_i - p_j)``;
the step response is its integral ``S(t) = sum r_i (e^(p_i t) - 1)/p_i``.  A double
pole ``p`` gives ``h(t) = (A3 + (A3 p + A4) t) e^(p t)``.  Both are shifted by the
delay: ``y(t) = S(t - tau)`` for ``t >= tau``, 0 before.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import frozen_array
from ..signals import TimeResponse
from .forms import DOUBLE_POLE_RTOL, PilotModel

__all__ = ["impulse_response", "step_response"]


def _shifted(model: PilotModel, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    tt = frozen_array("t", t)
    return tt, np.maximum(tt - model.to_coeffs().tau, 0.0)


def _kernel(model: PilotModel, ts: NDArray[np.float64], *, integrate: bool) -> NDArray[np.float64]:
    c = model.to_coeffs()
    p1, p2 = c.poles()
    if abs(p1 - p2) <= DOUBLE_POLE_RTOL * max(abs(p1), abs(p2)):
        p = float(np.real(p1 + p2) / 2.0)
        a = c.A3 * p + c.A4
        e = np.exp(p * ts)
        if not integrate:
            return np.asarray((c.A3 + a * ts) * e)
        em1 = np.expm1(p * ts)
        return np.asarray(c.A3 * em1 / p + a * (ts * e / p - em1 / (p * p)))
    r1 = (c.A3 * p1 + c.A4) / (p1 - p2)
    r2 = (c.A3 * p2 + c.A4) / (p2 - p1)
    if integrate:
        y = r1 * np.expm1(p1 * ts) / p1 + r2 * np.expm1(p2 * ts) / p2
    else:
        y = r1 * np.exp(p1 * ts) + r2 * np.exp(p2 * ts)
    return np.asarray(np.real(y), dtype=np.float64)


def step_response(model: PilotModel, t: ArrayLike) -> TimeResponse:
    """Unit-step response of the model (step at t = 0), exact delay included.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    t : array_like
        Times in seconds (any grid, t >= 0 expected; y = 0 for t < tau).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> r = step_response(PilotParams(K=2.0, T1=1.0, T2=0.5, T3=0.1, tau=0.2), [0.0, 0.1, 100.0])
    >>> [round(float(v), 9) for v in r.y]
    [0.0, 0.0, 2.0]
    """
    tt, ts = _shifted(model, t)
    y = np.where(tt >= model.to_coeffs().tau, _kernel(model, ts, integrate=True), 0.0)
    return TimeResponse(t=tt, u=(tt >= 0).astype(float), y=y, label="step")


def impulse_response(model: PilotModel, t: ArrayLike) -> TimeResponse:
    """Unit-impulse response of the model, exact delay included (h(t) = 0 for t < tau)."""
    tt, ts = _shifted(model, t)
    y = np.where(tt >= model.to_coeffs().tau, _kernel(model, ts, integrate=False), 0.0)
    return TimeResponse(t=tt, u=np.zeros_like(tt), y=y, label="impulse")
