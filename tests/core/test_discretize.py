"""The exact discretization blocks (the one owner of the sampled-data formulas).

Oracles: closed forms for a first-order lag, scipy.signal.cont2discrete (zoh, foh), a plain
Python state recursion, and simulate() itself for the fractional-delay read-out.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from pilotmodel.errors import DataError, ParameterError
from pilotmodel.model import PilotParams
from pilotmodel.simulation import simulate, simulate_tf
from pilotmodel.simulation.discretize import (
    MAX_STEP_NORM,
    delayed_readout,
    discretize,
    hold_blocks,
    initial_state,
    split_delay,
    step_matrices,
    step_states,
    tf2ss,
)
from pilotmodel.simulation.series import series_state_space, simulate_factors
from tests.conftest import PAPER_PARAMS as PAPER


@pytest.mark.parametrize("h", [1e-4, 0.05, 2.0])
def test_blocks_of_a_first_order_lag_are_the_closed_form(h: float) -> None:
    # x' = (u - x)/T: Phi = e^(-h/T), G0 = 1 - Phi, G1 = 1 - T (1 - Phi)/h (ramp 0 -> 1 over h)
    T = 0.7
    b = hold_blocks([[-1.0 / T]], [[1.0 / T]], h)
    phi = np.exp(-h / T)
    assert b.Phi[0, 0] == pytest.approx(phi, rel=1e-14)
    assert b.G0[0, 0] == pytest.approx(1.0 - phi, rel=1e-12)
    assert b.G1[0, 0] == pytest.approx(1.0 - T * (1.0 - phi) / h, rel=1e-9)


@pytest.mark.parametrize("hold", ["zero", "linear"])
def test_discretize_matches_scipy_cont2discrete(hold: str) -> None:
    A, B, C, D = tf2ss(PAPER.num, PAPER.den)
    d = discretize(A, B, C, D, 0.02, hold=hold)  # type: ignore[arg-type]
    ref = signal.cont2discrete((A, B, C, D), 0.02, method="zoh" if hold == "zero" else "foh")
    np.testing.assert_allclose(d.Phi, ref[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(d.G, ref[1], rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(d.C, ref[2], rtol=1e-12)
    np.testing.assert_allclose(d.D, ref[3], rtol=1e-10, atol=1e-15)


def test_step_matrices_zero_hold_has_no_look_ahead() -> None:
    s = step_matrices([[-2.0]], [[1.0]], 0.1, hold="zero")
    assert s.Gb[0, 0] == 0.0 and s.Ga[0, 0] == pytest.approx((1 - np.exp(-0.2)) / 2, rel=1e-13)
    with pytest.raises(ParameterError, match="hold"):
        step_matrices([[-2.0]], [[1.0]], 0.1, hold="cubic")  # type: ignore[arg-type]


def test_split_delay_and_the_fractional_readout_reproduce_simulate() -> None:
    dt = 0.02
    sp = split_delay(PAPER.tau, dt)
    assert (sp.whole, sp.shift, sp.fractional) == (33, 34, True)
    assert sp.whole * dt + sp.eps == pytest.approx(PAPER.tau, abs=1e-15)
    assert not split_delay(3 * dt, dt).fractional
    # y(t_n) = Cw x_{n-34} + g0 u_{n-34} + g1 u_{n-33}, x from the plain recursion
    t = np.arange(0.0, 6.0, dt)
    u = np.sin(1.7 * t) + (t > 1.0)
    A, B, C, D = tf2ss(PAPER.num, PAPER.den)
    st = step_matrices(A, B, dt)
    x = np.zeros(2)
    xs = [x]
    for k in range(t.size - 1):
        x = st.Phi @ x + st.Ga[:, 0] * u[k] + st.Gb[:, 0] * u[k + 1]
        xs.append(x)
    X = np.array(xs)
    ro = delayed_readout(A, B, C, float(D[0, 0]), dt, sp.theta)
    j = np.arange(t.size - sp.shift)
    y = np.zeros(t.size)
    y[sp.shift:] = X[j] @ ro.C[0] + ro.g0 * u[j] + ro.g1 * u[j + 1]
    np.testing.assert_allclose(y, simulate(PAPER, t, u).y, atol=1e-12)


def test_initial_state_steady_is_the_equilibrium() -> None:
    A, B, _, _ = tf2ss(PAPER.num, PAPER.den)
    x = initial_state(A, B, 2.0, initial="steady")
    np.testing.assert_allclose(A @ x + B[:, 0] * 2.0, 0.0, atol=1e-14)
    assert initial_state(A, B, np.ones(3)).shape == (3, 2)
    with pytest.raises(ParameterError, match="pole at s = 0"):
        initial_state([[0.0]], [[1.0]], 1.0, initial="steady")


def test_blocked_state_recursion_equals_the_plain_loop() -> None:
    rng = np.random.default_rng(3)
    for n, N in ((1, 5), (3, 64), (10, 1000), (6, 129)):
        M = rng.normal(size=(n, n))
        Phi = M / (1.05 * np.max(np.abs(np.linalg.eigvals(M))))
        drive = rng.normal(size=(N, n))
        x0 = rng.normal(size=n)
        x = x0.copy()
        ref = [x]
        for k in range(N):
            x = Phi @ x + drive[k]
            ref.append(x)
        np.testing.assert_allclose(step_states(Phi, drive, x0), np.array(ref), atol=1e-12)


def test_simulate_factors_equals_simulate_tf_of_the_product() -> None:
    # two factors, moderate order: the expanded product is well conditioned here
    t = np.arange(0.0, 8.0, 0.01)
    u = np.cos(0.9 * t) + (t > 2.0)
    f = [(PAPER.num, PAPER.den), ([1.0, -3.0], [1.0, 3.0])]
    num, den = np.polymul(f[0][0], f[1][0]), np.polymul(f[0][1], f[1][1])
    np.testing.assert_allclose(simulate_factors(f, t, u), simulate_tf(num, den, t, u).y, atol=1e-10)
    ys = simulate_factors(f, t, np.ones_like(t), initial="steady")
    np.testing.assert_allclose(ys, -PAPER.K, rtol=1e-10)  # (s - 3)/(s + 3) has DC gain -1
    A, _, _, _ = series_state_space(f)
    assert A.shape == (3, 3)


def test_too_long_a_step_is_refused_in_one_line() -> None:
    # a time step of 1e50 s used to end in a LinAlgError inside expm
    for dt in (1e50, 1e60):
        t = np.arange(20) * dt
        with pytest.raises(ParameterError, match="too long") as info:
            simulate(PAPER, t, np.ones_like(t))
        assert "\n" not in str(info.value) and f"{dt:g}" in str(info.value)
    t = np.arange(20) * 1e15  # long but exact: the response has settled to the DC gain
    np.testing.assert_allclose(simulate(PAPER, t, np.ones_like(t)).y[1:], PAPER.K, rtol=1e-12)
    assert MAX_STEP_NORM >= 1e20


def test_an_overflowing_response_is_refused_not_written_as_nan() -> None:
    big = PilotParams(K=1e306, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    t = np.arange(0.0, 10.0, 0.01)
    for u in (np.ones_like(t), 1e3 * np.ones_like(t)):
        with pytest.raises(DataError, match="overflows") as info:
            simulate(big, t, u)
        assert "\n" not in str(info.value)
    with pytest.raises(DataError, match="overflows"):
        simulate_tf([1e308], [1.0], t, 10.0 * np.ones_like(t))  # a pure gain too


@pytest.mark.parametrize("a", [-40.0, -3.0, -0.5, -0.0101, -0.0099, -3e-3, -1e-5, -1e-9, 0.0, 1e-4, 0.7])
@pytest.mark.parametrize("h", [0.01, 0.5])
def test_scalar_blocks_equal_the_augmented_exponential(a: float, h: float) -> None:
    """The closed form of the first-order case (series near a h = 0) against scipy's expm of the
    augmented matrix, to rounding (2e-15 relative seen)."""
    from scipy import linalg

    b = -2.5
    M = np.zeros((3, 3))
    M[0, 0], M[0, 1], M[1, 2] = a * h, b * h, 1.0
    E = linalg.expm(M)
    got = hold_blocks([[a]], [[b]], h)
    np.testing.assert_allclose([got.Phi[0, 0], got.G0[0, 0], got.G1[0, 0]], E[0], rtol=1e-13, atol=0)
