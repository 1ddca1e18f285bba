"""Exact simulation: closed-form oracles, scipy / python-control as oracles, conventions, errors."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from pilotmodel import PilotCoeffs, PilotParams, simulate, simulate_tf, step_response
from pilotmodel.delay import pade
from pilotmodel.errors import DataError, ParameterError
from pilotmodel.simulation import rational_tf
from tests.conftest import PAPER_PARAMS as PAPER


def _residues(model: PilotParams) -> tuple[np.ndarray, np.ndarray]:
    c = model.to_coeffs()
    p = np.roots(c.den)
    r = np.array([(c.A3 * pi + c.A4) / (pi - pj) for pi, pj in ((p[0], p[1]), (p[1], p[0]))])
    return p, r


def closed_form_pl(model: PilotParams, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Exact response to a piecewise-linear input from rest (u = 0 before t[0]).

    Independent of the implementation: superposition of a step of u[0] at t[0]
    and ramps at every change of slope, each response in closed form from the
    residues (distinct poles), delayed by tau.
    """
    p, r = _residues(model)

    def S(x: np.ndarray) -> np.ndarray:  # step response
        x = np.maximum(x, 0.0)
        return np.real(sum(ri * np.expm1(pi * x) / pi for pi, ri in zip(p, r, strict=True)))

    def R(x: np.ndarray) -> np.ndarray:  # ramp response (integral of S)
        x = np.maximum(x, 0.0)
        return np.real(sum(ri * (np.expm1(pi * x) / pi ** 2 - x / pi) for pi, ri in zip(p, r, strict=True)))

    dt = t[1] - t[0]
    slopes = np.diff(u) / dt
    ds = np.diff(np.concatenate([[0.0], slopes, [0.0]]))[:-1]  # slope change at t[k]
    tt = t - t[0] - model.tau
    y = u[0] * S(tt)
    for k in range(t.size - 1):
        if ds[k]:
            y += ds[k] * R(tt - k * dt)
    return y


@pytest.mark.parametrize("tau", [0.0, 0.66667, 0.5, 0.003, 0.0149999])
def test_piecewise_linear_matches_closed_form(tau: float) -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 4.0, 0.01)
    u = np.concatenate([[0.4], 0.4 + np.cumsum(rng.normal(0, 0.1, t.size - 1))])
    m = PAPER.with_(tau=tau)
    y = simulate(m, t, u).y
    ref = closed_form_pl(m, t, u)
    # 1e-9 of the signal's scale is the bound; the method is exact to rounding.
    assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_step_and_ramp_closed_form_fractional_delay() -> None:
    t = np.arange(0.0, 8.0, 0.02)
    m = PAPER  # tau = 0.66667 s = 33.33 samples
    np.testing.assert_allclose(simulate(m, t, np.ones_like(t)).y, step_response(m, t).y, atol=1e-12)
    ramp = t.copy()
    ref = closed_form_pl(m, t, ramp)
    assert np.max(np.abs(simulate(m, t, ramp).y - ref)) < 1e-11


def test_matches_scipy_lsim_without_delay() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 10.0, 0.01)
    u = 0.2 + np.cumsum(rng.normal(0, 0.05, t.size))
    c = PAPER.to_coeffs()
    m0 = PilotCoeffs(A1=c.A1, A2=c.A2, A3=c.A3, A4=c.A4, tau=0.0)
    # lsim starts from x = 0 with u(t0) = u[0], which is our "rest" convention.
    _, y_lin, _ = signal.lsim((c.num, c.den), u, t)
    _, y_zoh, _ = signal.lsim((c.num, c.den), u, t, interp=False)
    np.testing.assert_allclose(simulate(m0, t, u).y, y_lin, atol=1e-11)
    np.testing.assert_allclose(simulate(m0, t, u, hold="zero").y, y_zoh, atol=1e-11)


def test_matches_control_forced_response_whole_sample_delay() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 10.0, 0.01)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(0, 0.05, t.size - 1))])
    m = PAPER.with_(tau=0.5)  # 50 whole samples
    shifted = np.concatenate([np.zeros(50), u[:-50]])
    sys = control.tf(*PAPER.to_coeffs().num[None, :], PAPER.to_coeffs().den)
    ref = control.forced_response(sys, T=t, U=shifted).outputs
    np.testing.assert_allclose(simulate(m, t, u).y, ref, atol=1e-11)


def test_fractional_delay_against_refined_grid() -> None:
    # tau = 66.5 samples: on a grid twice as fine the delay is whole and lsim is exact.
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 10.0, 0.01)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(0, 0.05, t.size - 1))])
    m = PAPER.with_(tau=0.665)
    tf = np.arange(2 * t.size - 1) * 0.005
    uf = np.concatenate([np.zeros(133), np.interp(tf, t, u)[:-133]])
    c = PAPER.to_coeffs()
    ref = signal.lsim((c.num, c.den), uf, tf)[1][::2]
    np.testing.assert_allclose(simulate(m, t, u).y, ref, atol=1e-11)


def test_initial_steady_starts_in_equilibrium() -> None:
    t = np.arange(0.0, 15.0, 0.01)
    u = np.full_like(t, 2.0)
    y = simulate(PAPER, t, u, initial="steady").y
    np.testing.assert_allclose(y, 2.0 * PAPER.K, rtol=1e-12)
    y_rest = simulate(PAPER, t, u, initial="rest").y
    assert y_rest[0] == 0.0 and abs(y_rest[-1] - 2.0 * PAPER.K) < 1e-3


def test_zero_hold_staircase_with_delay() -> None:
    # A held unit step delayed by tau is exactly the delayed step response.
    t = np.arange(0.0, 6.0, 0.01)
    y = simulate(PAPER, t, np.ones_like(t), hold="zero").y
    np.testing.assert_allclose(y, step_response(PAPER, t).y, atol=1e-12)


def test_many_inputs_in_one_call() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 3.0, 0.01)
    U = np.cumsum(rng.normal(0, 0.05, (5, t.size)), axis=1)
    Y = simulate(PAPER, t, U).y
    assert Y.shape == U.shape
    for row, y in zip(U, Y, strict=True):
        np.testing.assert_allclose(simulate(PAPER, t, row).y, y, atol=1e-14)


@settings(max_examples=40, deadline=None)
@given(tau=st.floats(0.0, 1.5), dt=st.sampled_from([0.01, 0.02, 1 / 30, 0.05]),
       shift=st.floats(-1.0, 1.0))
def test_linearity_and_time_grid_offset(tau: float, dt: float, shift: float) -> None:
    m = PAPER.with_(tau=tau)
    t = shift + np.arange(200) * dt
    u = np.sin(np.arange(200) * 0.1)
    a = simulate(m, t, u).y
    b = simulate(m, t, 3.0 * u).y
    np.testing.assert_allclose(b, 3.0 * a, atol=1e-12)
    ref = closed_form_pl(m, t, u)
    assert np.max(np.abs(a - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))


def test_simulate_tf_padé_product_is_proper_and_exact() -> None:
    # F(s) * 1/(0.1 s + 1) against the closed form of a 3rd-order system via lsim.
    c = PAPER.to_coeffs()
    num, den = c.num, np.polymul(c.den, [0.1, 1.0])
    t = np.arange(0.0, 5.0, 0.01)
    u = np.sin(t)
    np.testing.assert_allclose(simulate_tf(num, den, t, u).y, signal.lsim((num, den), u, t)[1],
                               atol=1e-11)
    with pytest.raises(ParameterError, match="proper"):
        simulate_tf([1.0, 0.0, 0.0], [1.0, 1.0], t, u)


def test_non_uniform_time_refused_or_resampled() -> None:
    t = np.array([0.0, 0.01, 0.02, 0.035, 0.04, 0.05])
    with pytest.raises(DataError, match="uniformly sampled"):
        simulate(PAPER, t, np.zeros(6))
    r = simulate(PAPER, t, np.ones(6), resample=True)
    assert r.notes and "largest deviation" in r.notes[0] and "0.005" in r.notes[0]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"hold": "cubic"}, "hold must be"), ({"initial": "warm"}, "initial must be"),
])
def test_bad_options(kwargs: dict[str, str], match: str) -> None:
    t = np.arange(10) * 0.1
    with pytest.raises(ParameterError, match=match):
        simulate(PAPER, t, np.zeros(10), **kwargs)  # type: ignore[arg-type]


def test_bad_arrays() -> None:
    t = np.arange(10) * 0.1
    with pytest.raises(DataError, match="u has 9 samples"):
        simulate(PAPER, t, np.zeros(9))
    with pytest.raises(DataError, match="finite"):
        simulate(PAPER, t, np.r_[np.zeros(9), np.nan])
    with pytest.raises(DataError, match="increase strictly"):
        simulate(PAPER, np.r_[t[:5], t[4], t[6:]], np.zeros(10))
    with pytest.raises(DataError, match="at least 2"):
        simulate(PAPER, [0.0], [1.0])


@pytest.mark.parametrize("where", [0, 500, 2999, 2950])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_anywhere_is_refused(where: int, bad: float) -> None:
    t = np.arange(3000) * 0.01
    u = np.sin(t)
    u[where] = bad
    with pytest.raises(DataError, match=rf"u must be finite, got .* at index {where}"):
        simulate(PAPER, t, u)
    with pytest.raises(DataError, match="finite"):
        simulate(PAPER, t, np.vstack([np.sin(t), u]))


def test_result_is_read_only_and_independent_of_input() -> None:
    t = np.arange(100) * 0.01
    u = np.ones(100)
    r = simulate(PAPER, t, u)
    u[:] = 5.0
    assert r.u[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        r.y[0] = 1.0


def _series_ss(sections: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """A well-conditioned state space: low-order sections in series (the test's oracle)."""
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.array([[1.0]])
    for b, a in sections:
        As, Bs, Cs, Ds = signal.tf2ss(b, a)
        n1, n2 = A.shape[0], As.shape[0]
        An = np.zeros((n1 + n2, n1 + n2))
        An[:n1, :n1], An[n1:, n1:], An[n1:, :n1] = A, As, Bs @ C
        A, B, C, D = An, np.vstack([B, Bs @ D]), np.hstack([Ds @ C, Cs]), Ds @ D
    return A, B, C, D


@pytest.mark.parametrize("order", [3, 6, 8])
def test_simulate_tf_high_order_pade_product_stays_exact(order: int) -> None:
    _, pd = pade(PAPER.tau, order)
    poles = np.roots(pd)
    sections: list[tuple[np.ndarray, np.ndarray]] = [(PAPER.to_coeffs().num, PAPER.to_coeffs().den)]
    for p in poles:
        if p.imag > 0:
            a = np.real(np.poly([p, np.conj(p)]))
            sections.append((a * np.array([1.0, -1.0, 1.0]), a))
        elif p.imag == 0:
            sections.append((np.array([-1.0, -p.real]), np.array([1.0, -p.real])))
    ref_sys = _series_ss(sections)
    t = np.arange(0.0, 12.0, 0.01)
    rng = np.random.default_rng(5)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(0, 0.02, t.size - 1))])
    ref = signal.lsim(ref_sys, u, t)[1]
    num, den = rational_tf(PAPER, pade_order=order)
    # One expanded polynomial in lfilter would be off by 1e-4..1e5 here; the modal route
    # stays near rounding (1e-9 covers order 8, whose companion form is badly scaled).
    assert np.max(np.abs(simulate_tf(num, den, t, u).y - ref)) < 1e-9
