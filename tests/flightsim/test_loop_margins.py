"""Loop stability with the exact delay (argument principle, margins), against Padé oracles.

Oracle: the closed-loop characteristic polynomial with the delay replaced by a [10/10] Padé
approximant, whose roots are computed by numpy.  The [10/10] approximant's phase error is
below 1e-6 rad up to omega*tau ~ 5, far beyond the crossovers tested here (omega*tau < 2), so
the oracle's roots nearest the imaginary axis are the exact ones to many digits.  The checks
are qualitative on purpose (which side of the axis the rightmost root lies, 2 % either side of
the critical value), so the oracle's own small error cannot decide them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilotmodel.delay import pade
from pilotmodel.flightsim import LinearPlant, analyze_loop, closed_loop_unstable_count
from pilotmodel.model import PilotParams

PILOT = PilotParams(K=1.0, T1=0.5, T2=0.1, T3=0.2, tau=0.3)


def _rightmost(pilot: PilotParams, num_p: list[float], den_p: list[float], *, gain: float = 1.0,
               extra_delay: float = 0.0) -> complex:
    """Rightmost closed-loop root of 1 - gain F(s) P(s) = 0 with a [10/10] Padé delay."""
    c = pilot.to_coeffs()
    pn, pd = pade(c.tau + extra_delay, 10)
    den = np.polymul(np.polymul([1.0, c.A1, c.A2], den_p), pd)
    num = np.polymul(np.polymul([c.A3, c.A4], num_p), pn) * gain
    roots = np.roots(np.polysub(den, np.pad(num, (den.size - num.size, 0))))
    return complex(roots[np.argmax(roots.real)])


def _plant(num_p: list[float], den_p: list[float]) -> LinearPlant:
    """Controllable canonical realization of num_p/den_p (strictly proper)."""
    den = np.asarray(den_p, float) / den_p[0]
    num = np.pad(np.asarray(num_p, float) / den_p[0], (den.size - 1 - len(num_p), 0))
    n = den.size - 1
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[:0:-1]
    b = np.zeros(n)
    b[-1] = 1.0
    return LinearPlant(A=A, b=b, c=num[::-1])


INTEGRATOR = ([-1.0], [1.0, 0.0])                  # u = -(1/s) yoke: pilot on a pure integrator
SHORT_PERIOD = ([-2.0, -1.0], [1.0, 1.2, 4.0, 0.0])   # integrator behind a lightly damped mode
UNSTABLE = ([-1.0], [1.0, -0.4])                  # an open-loop unstable plant: needs a minimum gain


@pytest.mark.parametrize("case", [INTEGRATOR, SHORT_PERIOD])
def test_gain_margin_matches_pade_oracle(case: tuple[list[float], list[float]]) -> None:
    a = analyze_loop(PILOT, _plant(*case))
    assert a.stable and a.unstable_roots == 0
    gm = a.gain_margin
    assert gm is not None and gm > 1.0
    assert _rightmost(PILOT, *case, gain=0.98 * gm).real < 0.0
    r = _rightmost(PILOT, *case, gain=1.02 * gm)
    assert r.real > 0.0
    assert abs(abs(r.imag) - a.phase_crossover_rad_s) < 0.05 * a.phase_crossover_rad_s


@pytest.mark.parametrize("case", [INTEGRATOR, SHORT_PERIOD])
def test_delay_margin_matches_pade_oracle(case: tuple[list[float], list[float]]) -> None:
    a = analyze_loop(PILOT, _plant(*case))
    dm = a.delay_margin_s
    assert dm is not None and dm > 0.0
    assert _rightmost(PILOT, *case, extra_delay=0.98 * dm).real < 0.0
    assert _rightmost(PILOT, *case, extra_delay=1.02 * dm).real > 0.0
    # the delay margin equals PM / omega_c at the (single) gain crossover
    assert dm == pytest.approx(np.radians(a.phase_margin_deg) / a.gain_crossover_rad_s, rel=1e-9)


def test_integrator_closed_form() -> None:
    """Pilot on 1/s: the phase crossover solves atan(T3 w) - atan(T1 w) - atan(T2 w) - tau w = pi/2."""
    a = analyze_loop(PILOT, _plant(*INTEGRATOR))
    w = a.phase_crossover_rad_s
    phase = np.arctan(0.2 * w) - np.arctan(0.5 * w) - np.arctan(0.1 * w) - 0.3 * w - np.pi / 2
    assert phase == pytest.approx(-np.pi, abs=1e-9)
    mag = np.hypot(1, 0.2 * w) / (np.hypot(1, 0.5 * w) * np.hypot(1, 0.1 * w) * w)
    assert a.gain_margin == pytest.approx(1.0 / mag, rel=1e-9)


def test_unstable_plant_has_a_lower_gain_margin() -> None:
    plant = _plant(*UNSTABLE)
    pilot = PILOT.with_(K=2.0, tau=0.2)
    a = analyze_loop(pilot, plant)
    assert a.stable
    assert a.lower_gain_margin is not None and a.gain_margin is not None
    assert 0.0 < a.lower_gain_margin < 1.0 < a.gain_margin
    for k, sign in ((0.98 * a.lower_gain_margin, 1), (1.02 * a.lower_gain_margin, -1),
                    (0.98 * a.gain_margin, -1), (1.02 * a.gain_margin, 1)):
        assert np.sign(_rightmost(pilot, *UNSTABLE, gain=k).real) == sign
    # too little gain: the open-loop instability is not overcome
    assert closed_loop_unstable_count(pilot, plant, gain=0.5 * a.lower_gain_margin) == 1


def test_unstable_nominal_reports_no_margins_but_a_stable_range() -> None:
    a0 = analyze_loop(PILOT, _plant(*INTEGRATOR))
    hot = PILOT.with_(K=2.0 * a0.gain_margin)           # twice the critical gain
    a = analyze_loop(hot, _plant(*INTEGRATOR))
    assert not a.stable and a.unstable_roots == 2
    assert a.gain_margin is None and a.delay_margin_s is None
    assert a.stable_gain_range == pytest.approx((0.0, 0.5), rel=1e-6)


def test_count_matches_oracle_over_gains() -> None:
    plant = _plant(*SHORT_PERIOD)
    for k in (0.1, 0.5, 1.0, 2.0, 5.0, 20.0):
        z = closed_loop_unstable_count(PILOT, plant, gain=k)
        c = PILOT.to_coeffs()
        pn, pd = pade(c.tau, 10)
        den = np.polymul(np.polymul([1.0, c.A1, c.A2], SHORT_PERIOD[1]), pd)
        num = np.polymul(np.polymul([c.A3, c.A4], SHORT_PERIOD[0]), pn) * k
        roots = np.roots(np.polysub(den, np.pad(num, (den.size - num.size, 0))))
        # Padé's extra roots lie far in the LHP for these gains; count the oracle's RHP roots
        assert z == int(np.count_nonzero(roots.real > -1e-6)), k


def test_plant_validation() -> None:
    from pilotmodel.errors import DataError
    with pytest.raises(DataError, match="square"):
        LinearPlant(A=np.zeros((2, 3)), b=[1, 0], c=[0, 1])
    with pytest.raises(DataError, match="entries"):
        LinearPlant(A=np.zeros((2, 2)), b=[1, 0, 0], c=[0, 1])


@pytest.mark.parametrize(("change", "needle"), [
    ({"tau": 1e6}, r"tau = 1e\+06 s: the loop analysis handles delays up to 10 s"),
    ({"K": 0.0}, "K = 0: the pilot closes no loop"),
    ({"K": 1e-12}, r"K = 1e-12: the loop analysis handles pilot gains"),
    ({"T1": 1e300}, r"pole at 1e-300 rad/s \(time constant 1e\+300 s\)"),
    ({"T3": 1e-8}, r"zero at 1e\+08 rad/s"),
])
def test_analysis_refuses_pilots_outside_its_range(change: dict[str, float], needle: str) -> None:
    from pilotmodel.errors import ParameterError
    from pilotmodel.model import PilotParams

    base = {"K": 1.0, "T1": 0.5, "T2": 0.1, "T3": 0.2, "tau": 0.3}
    pilot = PilotParams(**{**base, **change})
    plant = _plant(*INTEGRATOR)
    with pytest.raises(ParameterError, match=needle):
        analyze_loop(pilot, plant)
    with pytest.raises(ParameterError, match=needle):
        closed_loop_unstable_count(pilot, plant)


def test_analysis_at_its_delay_bound_is_answered() -> None:
    from pilotmodel.flightsim.loop_margins import MAX_DELAY_S
    from pilotmodel.model import PilotParams

    # a slow pilot on the integrator at the longest delay analysed: the gain crossover sits near
    # w_c = K = 0.05 rad/s (F ~ K there), so the phase margin is about 90 deg - w_c tau (0.5 rad)
    # and the loop is stable, with a delay margin near PM / w_c
    a = analyze_loop(PilotParams(K=0.05, T1=0.5, T2=0.1, T3=0.2, tau=MAX_DELAY_S), _plant(*INTEGRATOR))
    assert a.stable and a.gain_crossover_rad_s is not None and a.delay_margin_s is not None
    assert a.gain_crossover_rad_s == pytest.approx(0.05, rel=0.01)
    pm = a.phase_margin_deg
    assert pm is not None
    assert pm == pytest.approx(90.0 - math.degrees(0.05 * MAX_DELAY_S), abs=2.0)
    assert a.delay_margin_s == pytest.approx(math.radians(pm) / a.gain_crossover_rad_s, rel=1e-6)
