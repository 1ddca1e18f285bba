"""The online pilot (exact FOH discretization + exact fractional delay) and the remnant generator.

Oracle: ``pilotmodel.simulate``, the project's exact offline response (same reading of the
samples: piecewise-linear input, at rest with zero input before t[0]).  Both are exact, so
they must agree to rounding: tolerance 1e-9 of the output's scale (the recursion accumulates
~1e-15 per step over at most a few thousand steps).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel.errors import DataError, ParameterError
from pilotmodel.flightsim import OnlinePilot, colored_noise
from pilotmodel.model import PilotCoeffs, PilotParams
from pilotmodel.simulation import simulate
from tests.conftest import PAPER_PARAMS as PAPER


def _online(model: PilotParams | PilotCoeffs, dt: float, u: np.ndarray) -> np.ndarray:
    pilot = OnlinePilot(model, dt=dt, n_samples=u.size)
    return np.array([pilot.push(float(x)) for x in u])


@pytest.mark.parametrize("tau", [0.0, 0.004, 0.01, 0.02, 0.0333, 0.55, 0.66667, 1.0])
def test_online_equals_offline_exact(tau: float) -> None:
    rng = np.random.default_rng(7)
    u = np.cumsum(rng.standard_normal(1500)) * 0.05
    t = np.arange(u.size) * 0.01
    model = PAPER.with_(tau=tau)
    y = _online(model, 0.01, u)
    ref = simulate(model, t, u).y
    assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))


@settings(max_examples=40, deadline=None)
@given(K=st.floats(-3, 3).filter(lambda k: abs(k) > 1e-3), T1=st.floats(0.05, 3), T2=st.floats(0.02, 1),
       T3=st.floats(0.05, 3), tau=st.floats(0, 1.5), rate=st.sampled_from([20.0, 30.0, 50.0, 120.0]))
def test_online_equals_offline_property(K: float, T1: float, T2: float, T3: float, tau: float,
                                        rate: float) -> None:
    model = PilotParams(K=K, T1=T1, T2=T2, T3=T3, tau=tau)
    dt = 1.0 / rate
    n = 400
    rng = np.random.default_rng(int(1000 * (T1 + T2 + tau)))
    u = np.concatenate(([0.0], np.cumsum(rng.standard_normal(n - 1)) * 0.1))
    y = _online(model, dt, u)
    ref = simulate(model, np.arange(n) * dt, u).y
    scale = max(np.max(np.abs(ref)), 1e-12)
    assert np.max(np.abs(y - ref)) <= 1e-9 * scale


def test_complex_poles_coefficient_form() -> None:
    model = PilotCoeffs(A1=1.0, A2=4.0, A3=2.0, A4=3.0, tau=0.123)   # A1^2 < 4 A2
    u = np.sin(np.arange(800) * 0.05)
    ref = simulate(model, np.arange(800) * 0.02, u).y
    assert np.max(np.abs(_online(model, 0.02, u) - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_step_settles_at_dc_gain() -> None:
    y = _online(PAPER, 0.02, np.ones(1000))
    assert y[0] == 0.0                        # the delay: nothing before tau
    assert abs(y[-1] - PAPER.K) < 1e-9        # F(0) = K after 20 s (slowest lag 0.7 s)


@pytest.mark.parametrize(("tau", "m"), [(0.66667, 34), (0.5, 25), (0.0, 0), (0.005, 1)])
def test_delay_split(tau: float, m: int) -> None:
    """tau = (M - g) dt with M = ceil(tau/dt) whole samples and 0 <= g < 1 handled exactly."""
    p = OnlinePilot(PAPER.with_(tau=tau), dt=0.02, n_samples=10)
    assert p.delay_samples == m
    assert 0.0 <= p.delay_fraction < 1.0
    assert math.isclose(m - p.delay_fraction, tau / 0.02, rel_tol=1e-12, abs_tol=1e-12)


def test_next_output_is_the_next_push() -> None:
    """When tau > dt the output one step ahead is known before the next input arrives."""
    rng = np.random.default_rng(1)
    u = rng.standard_normal(300)
    pilot = OnlinePilot(PAPER, dt=0.02, n_samples=u.size)
    ahead = None
    for x in u:
        y = pilot.push(float(x))
        if ahead is not None:
            assert y == ahead
        ahead = pilot.next_output()
        assert ahead is not None


def test_next_output_unknown_for_short_delay() -> None:
    pilot = OnlinePilot(PAPER.with_(tau=0.005), dt=0.02, n_samples=50)
    for x in (0.0, 1.0, 1.0):
        pilot.push(x)
    assert pilot.next_output() is None


def test_errors() -> None:
    pilot = OnlinePilot(PAPER, dt=0.02, n_samples=2)
    pilot.push(0.0)
    with pytest.raises(DataError, match="finite"):
        pilot.push(float("nan"))
    pilot.push(1.0)
    with pytest.raises(DataError, match="one too many"):
        pilot.push(1.0)
    with pytest.raises(ParameterError, match="dt"):
        OnlinePilot(PAPER, dt=0.0, n_samples=5)
    with pytest.raises(ParameterError, match="n_samples"):
        OnlinePilot(PAPER, dt=0.01, n_samples=0)


def test_colored_noise_statistics() -> None:
    dt, fc, std = 0.02, 1.0, 0.3
    x = colored_noise(np.random.default_rng(5), 400_000, std=std, dt=dt, cutoff_hz=fc)
    # stationary std; 400k samples with correlation time 0.16 s give ~0.3 % standard error
    assert abs(x.std() / std - 1.0) < 0.02
    a = math.exp(-2 * math.pi * fc * dt)
    lag1 = float(np.corrcoef(x[:-1], x[1:])[0, 1])
    assert abs(lag1 - a) < 0.005                   # AR(1) coefficient of the exact discretization
    assert abs(x[:1000].std() / std - 1.0) < 0.5   # stationary from the first sample (no start-up ramp)


def test_colored_noise_white_zero_and_seeded() -> None:
    w = colored_noise(np.random.default_rng(2), 100_000, std=0.1, dt=0.01, cutoff_hz=None)
    assert abs(float(np.corrcoef(w[:-1], w[1:])[0, 1])) < 0.01
    assert not np.any(colored_noise(np.random.default_rng(2), 10, std=0.0, dt=0.01, cutoff_hz=1.0))
    a = colored_noise(np.random.default_rng(9), 50, std=1.0, dt=0.02, cutoff_hz=2.0)
    b = colored_noise(np.random.default_rng(9), 50, std=1.0, dt=0.02, cutoff_hz=2.0)
    assert np.array_equal(a, b)
