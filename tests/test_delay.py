"""Delay approximations: Padé/cascade objects, all-pass sections, error tables, order choice.

References (measured): phase errors of Padé orders 1-6 for tau = 0.66667 s, from
python-control's pade, and the step-response max error of F·Padé vs F·e^(-s tau):
0.642, 0.402, 0.278, 0.209, 0.137, 0.102 for orders 1, 2, 3, 4, 6, 8; RMS 0.077 for order 2
over 0-5 s.  Tolerances: phase to the printed digits; step max error 1 % relative (the reference
used a 1 ms grid, the step error peaks at t = tau where the grid matters).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from pilotmodel.delay import (
    allpass_cascade,
    allpass_sections,
    approximation,
    choose_delay,
    delay_error,
    delay_error_table,
    pade,
    pade_approximation,
    simulate_factors,
    step_window,
)
from pilotmodel.errors import ParameterError
from pilotmodel.model import PilotCoeffs, step_response
from pilotmodel.signals import Recording
from tests.conftest import PAPER_COEFFS as PAPER


def test_pade_is_unchanged() -> None:
    num, den = pade(0.66667, 2)
    np.testing.assert_allclose(den, [1.0, 8.999955, 26.99973], rtol=1e-6)
    np.testing.assert_allclose(num, [1.0, -8.999955, 26.99973], rtol=1e-6)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.01, 3.0), st.integers(1, 10))
def test_sections_rebuild_the_pade_and_are_all_pass(tau: float, n: int) -> None:
    p = pade_approximation(tau, n)
    assert p.order == n
    assert sum(len(d) - 1 for d in p.sections) == n
    rebuilt = np.array([1.0])
    for d in p.sections:
        rebuilt = np.polymul(rebuilt, d)
    np.testing.assert_allclose(rebuilt, p.den, rtol=1e-7)
    w = np.logspace(-2, 2, 50) / tau
    np.testing.assert_allclose(np.abs(p.freqresp(w)), 1.0, atol=1e-9)
    assert abs(p.dc_group_delay - tau) < 1e-9 * max(tau, 1)


def test_phase_error_matches_the_reference_table() -> None:
    ref = {1: (1.33, 9.01, 72.9), 2: (0.0102, 0.300, 16.1), 3: (3.3e-5, 4.0e-3, 1.63)}
    for n, vals in ref.items():
        got = pade_approximation(PAPER.tau, n).phase_error_deg([1.0, 2.0, 5.0])
        np.testing.assert_allclose(got, vals, rtol=0.02)


def test_step_errors_match_the_reference_table() -> None:
    ref = {1: 0.642, 2: 0.402, 3: 0.278, 4: 0.209, 6: 0.137, 8: 0.102}
    rows = {r.order: r for r in delay_error_table(PAPER, orders=tuple(ref))}
    for n, v in ref.items():
        assert rows[n].step_max == pytest.approx(v, rel=0.01), n
    # the error falls with the order but stays large in time (it sits at the step edge)
    assert rows[8].step_max_rel > 0.09


def test_default_choice_is_the_lowest_order_meeting_5_percent_rms() -> None:
    ch = choose_delay(PAPER)
    assert ch.approximation.order == 3
    assert ch.row.step_rms_rel <= 0.05
    assert [r.order for r in ch.table] == [1, 2, 3]
    assert all(r.step_rms_rel > 0.05 for r in ch.table[:-1])
    tighter = choose_delay(PAPER, target=0.02)
    assert tighter.approximation.order > 3 and tighter.row.step_rms_rel <= 0.02
    given_ = choose_delay(PAPER, order=2)
    assert given_.approximation.order == 2 and "user" in given_.reason


def test_cascade_of_second_order_sections() -> None:
    c = allpass_cascade(PAPER.tau, 3)
    assert c.order == 6 and len(c.sections) == 3
    assert c.dc_group_delay == pytest.approx(PAPER.tau)
    ch = choose_delay(PAPER, kind="cascade")
    assert ch.approximation.kind == "cascade" and ch.approximation.order % 2 == 0
    with pytest.raises(ParameterError, match="even"):
        approximation(1.0, 3, kind="cascade")


def test_recording_error_is_reported() -> None:
    t = np.arange(0.0, 20.0, 0.02)
    u = np.where(t > 1.0, 1.0, 0.0) * np.minimum(1.0, (t - 1.0).clip(0) / 0.5)
    row = delay_error(PAPER, pade_approximation(PAPER.tau, 2), recording=Recording(t=t, u=u, y=0 * u))
    assert row.recording_rms is not None and 0 < row.recording_rms < row.step_rms * 2
    assert row.recording_range is not None and row.recording_range == pytest.approx(1.0716, rel=0.05)


def test_simulate_factors_matches_scipy_lsim_and_stays_accurate_at_high_order() -> None:
    t = np.linspace(0, 8, 2001)
    u = np.sin(1.3 * t) + (t > 2)
    num, den = [1.0, 2.0], [1.0, 3.0, 2.0]
    _, y_ref, _ = signal.lsim((num, den), u, t, interp=True)
    np.testing.assert_allclose(simulate_factors([(num, den)], t, u), y_ref, atol=1e-9)
    # order 8 Padé: the product polynomial is ill-conditioned, the series realization is not
    p = pade_approximation(PAPER.tau, 8)
    y = simulate_factors(
        [(PAPER.num, PAPER.den)]
        + [(np.asarray(d) * (-1.0) ** np.arange(len(d) - 1, -1, -1), d) for d in p.sections],
        t,
        np.ones_like(t),
    )
    exact = step_response(PAPER, t).y
    assert np.all(np.isfinite(y))
    # long after the step edge the rational and the true delay agree (here to < 1e-4)
    assert np.max(np.abs(y[t > 4] - exact[t > 4])) < 1e-4


def test_step_window_and_bad_input() -> None:
    t = step_window(PAPER)
    assert t[-1] == pytest.approx(PAPER.tau + 5 * 0.7, rel=1e-3)
    with pytest.raises(ParameterError, match="stable"):
        allpass_sections([1.0, -1.0])
    with pytest.raises(ParameterError, match="kind"):
        choose_delay(PAPER, kind="bessel")


# ---------------------------------------------------------------------------
# tau -> 0, absurd tau and orders (a delay at or within rounding of its bound 0 is 0)
# ---------------------------------------------------------------------------

NEGLIGIBLE = (0.0, 5e-324, 1e-300, 4.9e-40, 1e-30, 1e-12, 9.99e-10)


@pytest.mark.parametrize("tau", NEGLIGIBLE)
def test_a_negligible_delay_is_the_identity_everywhere(tau: float) -> None:
    # The fit returned tau = 4.9e-40 s on a real recording: Padé of it overflowed (warnings are errors here).
    num, den = pade(tau, 8)
    assert num.tolist() == [1.0] and den.tolist() == [1.0]
    for approx in (pade_approximation(tau, 8), allpass_cascade(tau, 4), approximation(tau, 6),
                   approximation(tau, 6, kind="cascade")):
        assert approx.order == 0 and approx.sections == ()
        assert approx.tau == tau
    m = PilotCoeffs(A1=PAPER.A1, A2=PAPER.A2, A3=PAPER.A3, A4=PAPER.A4, tau=tau)
    ch = choose_delay(m)
    assert ch.approximation.order == 0 and "no delay" in ch.reason
    # the identity against the exact model with this delay: a shift by tau moves the step response
    # by at most max|y'| tau = A3 tau (7.16 tau), plus the two simulators' rounding (< 1e-9)
    bound = PAPER.A3 * tau + 1e-9
    assert ch.row.step_max < bound and np.isfinite(ch.row.phase_error_deg).all()
    assert all(r.order == 0 and r.step_max < bound for r in delay_error_table(m, (1, 2, 8)))
    assert choose_delay(m, order=4).approximation.order == 0


def test_just_above_the_threshold_the_sections_are_exact() -> None:
    # the poles come from the tau-free polynomial in s*tau: accurate at 2 ns as at 2 s
    for tau in (2e-9, 2.0, 1e4):
        p = pade_approximation(tau, 8)
        assert p.order == 8
        assert p.dc_group_delay == pytest.approx(tau, rel=1e-12)
        w = np.logspace(-2, 2, 30) / tau
        np.testing.assert_allclose(np.abs(p.freqresp(w)), 1.0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(-9.0, 4.0), st.integers(1, 20))
def test_sections_stay_all_pass_over_the_whole_accepted_range(log_tau: float, n: int) -> None:
    tau = 10.0 ** log_tau
    p = pade_approximation(tau, n)
    assert sum(len(d) - 1 for d in p.sections) == n
    assert all(np.isfinite(c) for d in p.sections for c in d)
    # group delay of the sections at DC is the delay (Padé matches it exactly)
    assert p.dc_group_delay == pytest.approx(tau, rel=1e-9)
    # and the denominator of the closed form rebuilds from the sections
    rebuilt = np.array([1.0])
    for d in p.sections:
        rebuilt = np.polymul(rebuilt, d)
    np.testing.assert_allclose(rebuilt, p.den, rtol=1e-7)


@pytest.mark.parametrize(("tau", "order", "match"), [
    (float("nan"), 2, "finite"), (float("inf"), 2, "finite"), (-1e-3, 2, ">= 0"),
    (1e5, 2, "at most 10000 s"), (1e300, 3, "at most"), ("0.5", 2, "number"),
    (0.5, -1, ">= 0"), (0.5, 21, "at most 20"), (0.5, 1000, "at most 20"), (0.5, 2.5, "integer"),
    (0.5, True, "integer"),
])
def test_absurd_delays_and_orders_are_refused_in_one_line(tau: object, order: object, match: str) -> None:
    for fn in (pade, pade_approximation, approximation):
        with pytest.raises(ParameterError, match=match) as info:
            fn(tau, order)  # type: ignore[arg-type]
        assert "\n" not in str(info.value)


def test_choose_delay_refuses_absurd_orders_and_delays() -> None:
    with pytest.raises(ParameterError, match="at most 20"):
        choose_delay(PAPER, order=1000)
    with pytest.raises(ParameterError, match="max_order must be at most 20"):
        choose_delay(PAPER, max_order=50)
    with pytest.raises(ParameterError, match="at most 10000 s"):
        choose_delay(PilotCoeffs(A1=PAPER.A1, A2=PAPER.A2, A3=PAPER.A3, A4=PAPER.A4, tau=1e6))
    with pytest.raises(ParameterError, match="at most 20"):
        allpass_cascade(1.0, 11)


def test_delay_tables_take_any_transfer_model() -> None:
    # a structure outside the paper's form: num/den/tau only (den not monic)
    class Plain:
        num = np.array([2.0 * PAPER.A3, 2.0 * PAPER.A4])
        den = np.array([2.0, 2.0 * PAPER.A1, 2.0 * PAPER.A2])
        tau = PAPER.tau

    row = delay_error_table(Plain(), (2,))[0]
    ref = delay_error_table(PAPER, (2,))[0]
    assert row.step_max == pytest.approx(ref.step_max, rel=1e-9)
    assert choose_delay(Plain()).approximation.order == 3
