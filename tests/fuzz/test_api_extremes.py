"""Numeric extremes through the model API: a model exists with finite forms, or it is refused.

Any K, T1, T2, T3, tau (or A1..A4, tau) from the whole float range, including the edges: the
constructor raises the project's error, or every derived value (coefficients, time constants,
poles, zero, decomposition, frequency response) is finite where it is defined.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pilotmodel.errors import PilotModelError, RealizabilityError
from pilotmodel.model import PilotCoeffs, PilotParams

SCALE = float(os.environ.get("PILOTMODEL_FUZZ_SCALE", "1"))
EDGES = [0.0, -0.0, 1.0, -1.0, 1e-300, 5e-324, 2.2250738585072014e-308, 1e300, 1.7976931348623157e308,
         -1e300, 0.7, 0.2, 1.3667, 0.66667, 1e-9, 1e9, float("nan"), float("inf")]
VALUES = st.one_of(st.sampled_from(EDGES), st.floats(), st.floats(min_value=1e-12, max_value=1e12))
SETTINGS = settings(max_examples=max(1, int(300 * SCALE)), deadline=None,
                    suppress_health_check=list(HealthCheck))


def _finite(*xs: object) -> bool:
    return all(np.all(np.isfinite(np.asarray(x, dtype=complex))) for x in xs)


@SETTINGS
@given(K=VALUES, T1=VALUES, T2=VALUES, T3=VALUES, tau=VALUES)
def test_params_exist_finite_or_are_refused(K: float, T1: float, T2: float, T3: float, tau: float) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy warning here is a silent overflow
        try:
            p = PilotParams(K=K, T1=T1, T2=T2, T3=T3, tau=tau)
        except PilotModelError:
            return
        c = p.to_coeffs()
        assert _finite(c.A1, c.A2, c.A3, c.A4, c.tau) and c.A1 > 0 and c.A2 > 0
        assert _finite(p.poles(), p.num, p.den, p.freqresp([0.0, 1.0, 10.0], delay=False))
        d = p.decomposition()
        assert _finite(d.omega0, d.Q, d.bandpass_center_gain, d.lowpass_dc_gain)


@SETTINGS
@given(A1=VALUES, A2=VALUES, A3=VALUES, A4=VALUES, tau=VALUES)
def test_coeffs_exist_finite_or_are_refused(A1: float, A2: float, A3: float, A4: float, tau: float) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            c = PilotCoeffs(A1=A1, A2=A2, A3=A3, A4=A4, tau=tau)
        except PilotModelError:
            return
        poles = c.poles()
        assert _finite(poles) and np.all(poles.real <= 0.0), poles
        try:
            p = c.to_params()
        except RealizabilityError:
            return
        assert _finite(p.K, p.T1, p.T2, p.T3) and p.T1 > 0 and p.T2 > 0 and p.T3 > 0
