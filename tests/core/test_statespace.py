"""State-space realizations (paper section IV) and their verification against the ideal TF."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import signal

from pilotmodel import PilotCoeffs, PilotParams
from pilotmodel.errors import DataError, ParameterError
from pilotmodel.simulation import (
    from_control,
    from_scipy,
    realize,
    simulate_state_space,
    to_control,
    to_scipy,
    verify,
)
from tests.conftest import PAPER_COEFFS as PAPER_C


def recorded_like(t: np.ndarray) -> np.ndarray:
    """Altitude step of -100 ft (scaled to -1) at t = 1 s and a recovery."""
    after = np.clip(t - 1.0, 0.0, None)
    return np.where(t >= 1.0, -np.exp(-after / 3.0) * np.cos(0.8 * after), 0.0)


@pytest.mark.parametrize("form", ["integrator", "controllable", "observable"])
def test_realizations_have_the_model_transfer_function(form: str) -> None:
    num, den = realize(PAPER_C, form).transfer_function()  # type: ignore[arg-type]
    np.testing.assert_allclose(den, PAPER_C.den, rtol=1e-12)
    np.testing.assert_allclose(num, PAPER_C.num, rtol=1e-12)


def test_integrator_form_is_the_papers_fig4() -> None:
    ss = realize(PAPER_C, "integrator")
    # eq. (4): y1' = y2;  y2' = -A1 y2 - A2 y1 + A3 x' + A4 x
    np.testing.assert_array_equal(ss.A, [[0.0, 1.0], [-7.1429, -6.4286]])
    np.testing.assert_array_equal(ss.B, [[0.0, 0.0], [5.2381, 7.1587]])
    np.testing.assert_array_equal(ss.C, [[1.0, 0.0]])
    assert ss.uses_derivative and ss.inputs == ("x", "dx/dt")
    assert dict(ss.gains) == {"A1": 6.4286, "A2": 7.1429, "A3": 7.1587, "A4": 5.2381}


@pytest.mark.parametrize("form", ["integrator", "controllable", "observable"])
@pytest.mark.parametrize("hold", ["linear", "zero"])
@pytest.mark.parametrize("initial", ["rest", "steady"])
@pytest.mark.parametrize("tau", [0.66667, 0.5, 0.0])
def test_verify_below_1e9(form: str, hold: str, initial: str, tau: float) -> None:
    t = np.arange(0.0, 12.0, 0.01)
    u = recorded_like(t) + 0.1  # u[0] != 0: the start is not trivial
    v = verify(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=tau), t, u,
               form=form, hold=hold, initial=initial)  # type: ignore[arg-type]
    # The bound for the paper's model: below 1e-9 (both routes are exact).
    assert v.max_abs_diff < 1e-9
    assert v.ideal.label == "exact" and v.state_space.label.startswith("state-space")


def test_state_stepping_independent_of_lfilter_route() -> None:
    # Against scipy.signal.lsim of the observable form on a whole-sample delay.
    t = np.arange(0.0, 8.0, 0.01)
    u = np.concatenate([[0.0], np.sin(t[1:])])
    ss = realize(PAPER_C, "observable")
    m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.3)
    ref = signal.lsim((ss.A, ss.B, ss.C, ss.D), np.concatenate([np.zeros(30), u[:-30]]), t)[1]
    got = simulate_state_space(realize(m, "observable"), t, u).y
    np.testing.assert_allclose(got, ref, atol=1e-11)


def test_bad_form_and_grid() -> None:
    with pytest.raises(ParameterError, match="form must be one of"):
        realize(PAPER_C, "diagonal")  # type: ignore[arg-type]
    with pytest.raises(DataError, match="uniformly"):
        verify(PAPER_C, [0.0, 0.1, 0.25, 0.3], [0.0, 1.0, 1.0, 1.0])


def test_control_and_scipy_round_trip() -> None:
    sys = to_control(PAPER_C)
    assert isinstance(sys, control.TransferFunction)
    back = from_control(sys, tau=PAPER_C.tau)
    for k in ("A1", "A2", "A3", "A4", "tau"):
        assert getattr(back, k) == pytest.approx(getattr(PAPER_C, k), rel=1e-12)
    lti = to_scipy(PAPER_C)
    back2 = from_scipy(lti, tau=0.66667)
    assert back2.A3 == pytest.approx(7.1587)
    # state-space input also accepted by from_control
    assert from_control(control.ss(sys)).A4 == pytest.approx(5.2381, rel=1e-9)


def test_control_pade_matches_control_pade() -> None:
    sys = to_control(PAPER_C, pade_order=3)
    pn, pd = control.pade(0.66667, 3)
    ref = control.tf(PAPER_C.num, PAPER_C.den) * control.tf(pn, pd)
    w = np.logspace(-1, 1, 20)
    np.testing.assert_allclose(sys(1j * w), ref(1j * w), rtol=1e-10)
    # frequency response of the rational model close to the exact delay at low frequency
    exact = PAPER_C.freqresp(w[:5])
    np.testing.assert_allclose(sys(1j * w[:5]), exact, rtol=1e-4)


def test_from_control_refuses_wrong_order() -> None:
    with pytest.raises(ParameterError, match="2nd-order"):
        from_control(control.tf([1.0], [1.0, 1.0]))
    with pytest.raises(ParameterError, match="numerator"):
        from_control(control.tf([1.0, 1.0, 1.0], [1.0, 2.0, 1.0]))


def test_verify_paper_params_form() -> None:
    p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    t = np.arange(0.0, 30.0, 0.02)
    v = verify(p, t, recorded_like(t))
    assert v.max_abs_diff < 1e-9 and v.to_dict()["form"] == "integrator"


# -- every structure (the rational realization) -------------------------------------------------

STRUCTURE_MODELS = {
    "precision": dict(K=0.42, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.22),
    "gain-nm": dict(K=2.0, omega_nm=10.0, zeta_nm=0.4, tau=0.1),
    "lead-nm": dict(K=1.0, TL=0.3, omega_nm=9.0, zeta_nm=0.2, tau=0.25),
}


@pytest.mark.parametrize("name", sorted(STRUCTURE_MODELS))
@pytest.mark.parametrize("form", ["integrator", "controllable", "observable"])
def test_every_structure_realizes_and_verifies(name: str, form: str) -> None:
    from pilotmodel.model import get_structure

    m = get_structure(name).model(**STRUCTURE_MODELS[name])
    ss = realize(m, form)
    assert ss.A.shape == (m.den.size - 1,) * 2 and ss.tau == m.tau
    # oracle: python-control's transfer function of the matrices, at a few frequencies
    sys = control.ss(ss.A, ss.B[:, :1], ss.C, ss.D[:, :1])
    w = np.array([0.3, 2.0, 9.0, 30.0])
    h = np.array([complex(sys(1j * x)) for x in w])
    if form == "integrator":    # the derivative input adds s times its column's response
        sys_d = control.ss(ss.A, ss.B[:, 1:], ss.C, ss.D[:, 1:])
        h = h + 1j * w * np.array([complex(sys_d(1j * x)) for x in w])
    np.testing.assert_allclose(h, np.polyval(m.num, 1j * w) / np.polyval(m.den, 1j * w), rtol=1e-10)
    t = np.arange(0.0, 15.0, 0.01)
    v = verify(m, t, recorded_like(t) + 0.3 * np.sin(2.1 * t), form=form)  # type: ignore[arg-type]
    assert v.relative_diff < 1e-10


def test_rational_realization_edges() -> None:
    from pilotmodel.simulation import simulate_tf
    from pilotmodel.simulation.statespace import realize_rational

    t = np.arange(0.0, 8.0, 0.01)
    u = recorded_like(t)
    for num, den, form in [([2.0, 1.0], [1.0, 3.0], "integrator"),        # first order with a direct term
                           ([1.0, 2.0, 3.0], [2.0, 3.0, 8.0], "observable"),  # biproper, den not monic
                           ([1.0, 2.0, 3.0], [2.0, 3.0, 8.0], "controllable")]:
        ss = realize_rational(num, den, 0.13, form)  # type: ignore[arg-type]
        got = simulate_state_space(ss, t, u).y
        np.testing.assert_allclose(got, simulate_tf(num, den, t, u, tau=0.13).y, atol=1e-10)
    with pytest.raises(ParameterError, match=r"integrator form takes x and dx/dt only.*degree 2"):
        realize_rational([1.0, 2.0, 3.0], [1.0, 3.0, 8.0], 0.0, "integrator")
    with pytest.raises(ParameterError, match=r"proper model.*degree 2 over 1"):
        realize_rational([1.0, 2.0, 3.0], [1.0, 3.0], 0.0, "controllable")
