"""The Padé delay error table against python-control (an independent Padé and simulator)."""

from __future__ import annotations

import itertools

import control
import numpy as np
import pytest

from pilotmodel.errors import ParameterError
from pilotmodel.report.facts import DelayTable
from pilotmodel.signals import Recording
from tests.conftest import PAPER_PARAMS as PAPER


def test_table_matches_python_control() -> None:
    t = np.arange(0.0, 30.0, 0.02)
    u = np.where(t > 1.0, 1.0, 0.0) * np.exp(-np.clip(t - 1.0, 0.0, None) / 5.0)
    tab = DelayTable.of(PAPER, orders=(2, 4), recording=Recording(t=t, u=u, y=0 * u)).to_dict()
    c = PAPER.to_coeffs()
    model = control.tf(c.num, c.den)
    w0 = np.sqrt(c.A2)
    assert tab["omega0"] == pytest.approx(w0, rel=1e-12)
    for row in tab["rows"]:
        num, den = control.pade(PAPER.tau, row["order"])
        p = control.tf(num, den)
        # phase error of the approximant against e^(-j w tau), wrapped to (-180, 180]
        for key, w in (("phase_error_deg_at_omega0", w0), ("phase_error_deg_at_2omega0", 2 * w0)):
            ref = np.degrees(np.angle(p(1j * w) * np.exp(1j * w * PAPER.tau)))
            assert row[key] == pytest.approx(ref, abs=1e-9)
        # response to the recording: python-control's forced response of F * Padé against the exact
        # delayed response (a shift of F's response by the delay). Tolerance 2 % of the value: lsim's
        # discretization of the input differs slightly from the exact piecewise-linear reading.
        y_pade = control.forced_response(model * p, T=t, U=u).outputs
        y_f = control.forced_response(model, T=t, U=u).outputs
        y_exact = np.interp(t - PAPER.tau, t, y_f, left=0.0)
        ref = 100 * np.sqrt(np.mean((y_pade - y_exact) ** 2)) / np.ptp(y_exact)
        assert row["recording_rms_error_percent"] == pytest.approx(ref, rel=0.02)


def test_error_falls_with_order_and_the_target_picks_an_order() -> None:
    tab = DelayTable.of(PAPER, orders=(1, 2, 3, 4, 5, 6), target_percent=3.0).to_dict()
    rms = [r["step_rms_error_percent"] for r in tab["rows"]]
    assert all(a > b for a, b in itertools.pairwise(rms))
    chosen = tab["chosen_order"]
    assert chosen is not None and rms[chosen - 1] <= 3.0 and (chosen == 1 or rms[chosen - 2] > 3.0)
    assert tab["rows"][0]["recording_rms_error_percent"] is None


def test_bad_orders_are_refused() -> None:
    with pytest.raises(ParameterError, match="orders"):
        DelayTable.of(PAPER, orders=(0,))
