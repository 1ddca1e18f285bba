"""Model forms, conversions, decomposition: the paper's golden numbers and property tests."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel import PilotCoeffs, PilotParams, model_from_dict
from pilotmodel.errors import ParameterError, PilotModelError, RealizabilityError

GOLDEN = json.loads((Path(__file__).parents[1] / "golden" / "paper.json").read_text())


def test_paper_coefficients_give_paper_params() -> None:
    c = PilotCoeffs(**GOLDEN["coefficients"])
    p = c.to_params()
    want = GOLDEN["params"]
    # Tolerance: the coefficients are printed to 4 decimals, so the derived
    # values are good to about 1e-4 relative; compare at the paper's printed digits.
    assert p.K == pytest.approx(want["K"], abs=5e-5)
    assert p.T1 == pytest.approx(want["T1"], abs=5e-5)
    assert p.T2 == pytest.approx(want["T2"], abs=5e-5)
    assert p.T3 == pytest.approx(want["T3"], abs=5e-5)
    assert p.tau == want["tau"]
    assert p.T1 >= p.T2


def test_paper_eq8_gains() -> None:
    d = PilotCoeffs(**GOLDEN["coefficients"]).decomposition()
    # eq. (8) prints 1.1135 (A3/A1 = 1.11357, truncated) and 0.7333 (A4/A2 = 0.73333).
    assert d.bandpass_center_gain == pytest.approx(GOLDEN["eq8_gains"]["bandpass_center_gain"], abs=1e-4)
    assert d.lowpass_dc_gain == pytest.approx(GOLDEN["eq8_gains"]["lowpass_dc_gain"], abs=1e-4)
    assert d.omega0 == pytest.approx(math.sqrt(7.1429))
    assert d.Q == pytest.approx(math.sqrt(7.1429) / 6.4286)


def test_paper_params_give_paper_coefficients() -> None:
    c = PilotParams(**GOLDEN["params"]).to_coeffs()
    for k in ("A1", "A2", "A3", "A4"):
        # params printed to 4-5 digits: agreement to the 4th decimal of the coefficients
        assert getattr(c, k) == pytest.approx(GOLDEN["coefficients"][k], abs=1e-3)


lags = st.floats(min_value=0.01, max_value=10.0)
gains = st.floats(min_value=-5.0, max_value=5.0).filter(lambda k: abs(k) > 1e-3)
delays = st.floats(min_value=0.0, max_value=2.0)


@settings(max_examples=200, deadline=None)
@given(K=gains, T1=lags, T2=lags, T3=lags, tau=delays)
def test_params_coeffs_round_trip(K: float, T1: float, T2: float, T3: float, tau: float) -> None:
    p = PilotParams(K=K, T1=T1, T2=T2, T3=T3, tau=tau)
    back = p.to_coeffs().to_params()
    can = p.canonical()
    # relative 1e-7: the quadratic's roots lose digits only when T1 ~ T2 (double pole)
    rel = 1e-7 if abs(T1 - T2) > 1e-3 * max(T1, T2) else 1e-3
    assert back.K == pytest.approx(can.K, rel=1e-9)
    assert back.T1 == pytest.approx(can.T1, rel=rel)
    assert back.T2 == pytest.approx(can.T2, rel=rel)
    assert back.T3 == pytest.approx(can.T3, rel=1e-9)
    assert back.tau == tau


@settings(max_examples=200, deadline=None)
@given(K=gains, T1=lags, T2=lags, T3=lags, tau=delays)
def test_decomposition_sums_back_and_q_at_most_half(K: float, T1: float, T2: float, T3: float,
                                                     tau: float) -> None:
    p = PilotParams(K=K, T1=T1, T2=T2, T3=T3, tau=tau)
    d = p.decomposition()
    assert d.Q <= 0.5 + 1e-12  # real lags => Q = sqrt(T1 T2)/(T1 + T2) <= 1/2
    w = np.logspace(-2, 2, 41)
    np.testing.assert_allclose(d.bandpass(w) + d.lowpass(w), p.freqresp(w, delay=False),
                               rtol=1e-10, atol=1e-12 * abs(K))
    c = d.to_coeffs()
    assert c.A3 == pytest.approx(p.to_coeffs().A3, rel=1e-12)


def test_freqresp_has_exact_delay() -> None:
    p = PilotParams(K=1.0, T1=0.7, T2=0.2, T3=1.3, tau=0.5)
    w = np.array([0.0, 1.0, 3.0])
    h = p.freqresp(w)
    h0 = p.freqresp(w, delay=False)
    np.testing.assert_allclose(np.abs(h), np.abs(h0), rtol=1e-14)
    np.testing.assert_allclose(np.angle(h / h0), np.angle(np.exp(-0.5j * w)), atol=1e-14)
    assert h[0] == pytest.approx(1.0)


def test_poles_zero_dc() -> None:
    p = PilotParams(K=-2.0, T1=0.5, T2=0.25, T3=2.0, tau=0.1)
    np.testing.assert_allclose(sorted(p.poles().real), [-4.0, -2.0])
    assert p.zero() == -0.5
    assert p.dc_gain == -2.0
    assert p.to_coeffs().dc_gain == pytest.approx(-2.0)


def test_complex_poles_have_no_params_view() -> None:
    c = PilotCoeffs(A1=1.0, A2=4.0, A3=1.0, A4=2.0, tau=0.1)
    assert not c.has_real_poles
    assert np.all(np.abs(c.poles().imag) > 0)
    with pytest.raises(RealizabilityError, match="complex poles"):
        c.to_params()
    assert c.decomposition().Q == pytest.approx(2.0)


def test_lag_order_canonical() -> None:
    p = PilotParams(K=1.0, T1=0.1, T2=0.8, T3=1.0)
    assert p.canonical().T1 == 0.8 and p.canonical().T2 == 0.1
    assert p.to_coeffs().to_params().T1 == pytest.approx(0.8)


@pytest.mark.parametrize(("field", "value", "rule"), [
    ("T1", 0.0, "> 0"), ("T2", -1.0, "> 0"), ("T3", 0.0, "> 0"), ("tau", -0.1, ">= 0"),
    ("K", math.nan, "finite"), ("T1", math.inf, "finite"), ("tau", "abc", "finite"),
])
def test_params_validation_names_parameter(field: str, value: object, rule: str) -> None:
    good: dict[str, object] = {"K": 1.0, "T1": 0.7, "T2": 0.2, "T3": 1.3, "tau": 0.5}
    good[field] = value
    with pytest.raises(ParameterError, match=rf"^{field} must be .*{rule}.*") as info:
        PilotParams(**good)  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError) and isinstance(info.value, PilotModelError)
    assert repr(value)[:3] in str(info.value) or str(value) in str(info.value)


@pytest.mark.parametrize(("field", "value"), [("A1", 0.0), ("A2", -1.0), ("A3", math.nan),
                                              ("tau", -1.0)])
def test_coeffs_validation(field: str, value: float) -> None:
    good = {"A1": 6.0, "A2": 7.0, "A3": 7.0, "A4": 5.0, "tau": 0.5}
    good[field] = value
    with pytest.raises(ParameterError, match=field):
        PilotCoeffs(**good)


def test_coeffs_without_time_constant_form() -> None:
    with pytest.raises(RealizabilityError, match="A4 = 0"):
        PilotCoeffs(A1=3.0, A2=2.0, A3=1.0, A4=0.0).to_params()
    with pytest.raises(RealizabilityError, match="T3"):
        PilotCoeffs(A1=3.0, A2=2.0, A3=-1.0, A4=1.0).to_params()


def test_frozen() -> None:
    p = PilotParams(K=1.0, T1=0.7, T2=0.2, T3=1.3)
    with pytest.raises(AttributeError):
        p.K = 2.0  # type: ignore[misc]
    assert p.with_(K=2.0).K == 2.0 and p.K == 1.0


def test_model_from_dict_both_forms_and_errors() -> None:
    p = model_from_dict({"K": 1, "T1": 0.7, "T2": 0.2, "T3": 1.3, "tau": 0.5})
    assert isinstance(p, PilotParams)
    c = model_from_dict({"a1": 6.0, "A2": 7.0, "A3": 7.0, "A4": 5.0})
    assert isinstance(c, PilotCoeffs) and c.tau == 0.0
    with pytest.raises(ParameterError, match="expected the keys"):
        model_from_dict({"K": 1.0})
    with pytest.raises(ParameterError, match="T2 must be > 0"):
        model_from_dict({"K": 1, "T1": 0.7, "T2": 0, "T3": 1.3})
    with pytest.raises(ParameterError, match="JSON object"):
        model_from_dict([1, 2])  # type: ignore[arg-type]


def test_model_from_dict_reads_the_model_commands_json() -> None:
    nested = {"coefficients": {"A1": 6.0, "A2": 7.0, "A3": 7.0, "A4": 5.0, "tau": 0.5},
              "params": {"K": 0.7, "T1": 0.7, "T2": 0.2, "T3": 1.4, "tau": 0.5}}
    assert isinstance(model_from_dict(nested), PilotParams)
    nested["params"] = None  # complex poles: only the coefficients
    assert isinstance(model_from_dict(nested), PilotCoeffs)
