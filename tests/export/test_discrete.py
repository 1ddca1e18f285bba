"""The exact discrete filter every export runs: against the toolkit's simulation and an ODE oracle."""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.errors import ParameterError
from pilotmodel.export import check_rate, discretize
from pilotmodel.simulation import simulate_tf

from .conftest import MODELS, walk


def _rk4_delayed_pl(num: np.ndarray, den: np.ndarray, tau: float, t: np.ndarray, u: np.ndarray,
                    sub: int = 30) -> np.ndarray:
    """Independent oracle: the delayed piecewise-linear input (zero before t0 + tau, a jump there)
    integrated by classical RK4 between its breakpoints, in the controllable canonical form built
    here (no matrix exponential, no pilotmodel code)."""
    den = np.asarray(den, float)
    num = np.asarray(num, float) / den[0]
    a = den / den[0]
    n = a.size - 1
    b = np.concatenate([np.zeros(n + 1 - num.size), num])
    D = b[0]
    c = b[1:] - D * a[1:]
    A = np.zeros((n, n))
    A[0] = -a[1:]
    A[1:, :-1] = np.eye(n - 1)

    def v(s: float) -> float:  # delayed input, s >= t0 + tau
        return float(np.interp(s - tau, t, u))

    def rhs(x: np.ndarray, s: float) -> np.ndarray:
        dx = A @ x
        dx[0] += v(s)
        return dx

    brk = np.unique(np.concatenate([t, t + tau]))
    brk = brk[(brk >= t[0] + tau) & (brk <= t[-1])]
    x = np.zeros(n)
    out = np.zeros(t.size)
    vals = {}
    prev = brk[0]
    vals[prev] = c @ x + D * v(prev)
    for s1 in brk[1:]:
        h = (s1 - prev) / sub
        s = prev + 1e-15 * 0  # the right-hand limit of the input at a jump
        for _ in range(sub):
            k1 = rhs(x, s)
            k2 = rhs(x + h / 2 * k1, s + h / 2)
            k3 = rhs(x + h / 2 * k2, s + h / 2)
            k4 = rhs(x + h * k3, s + h)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            s += h
        vals[s1] = c @ x + D * v(s1)
        prev = s1
    for i, ti in enumerate(t):
        if ti >= t[0] + tau - 1e-12:
            key = min(vals, key=lambda q, ti=ti: abs(q - ti))
            out[i] = vals[key]
    return out


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("hold", ["linear", "zero"])
@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_recursion_equals_simulate(name: str, hold: str, rate: float) -> None:
    """The causal recursion reproduces pilotmodel's exact simulation to rounding (1e-12 of the
    output scale), delay fractional or whole, for both readings of the samples."""
    m = MODELS[name]
    u = walk(1200)
    t = np.arange(u.size) / rate
    f = discretize(m.num, m.den, m.tau, rate_hz=rate, hold=hold)  # type: ignore[arg-type]
    ref = simulate_tf(m.num, m.den, t, u, tau=m.tau, hold=hold).y  # type: ignore[arg-type]
    assert np.max(np.abs(f.run(u) - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_delay_split() -> None:
    """tau = 0.66667 s at 50 Hz is 33 whole samples and a fraction; 0.04 s at 50 Hz exactly 2."""
    p = MODELS["paper"]
    f = discretize(p.num, p.den, p.tau, rate_hz=50.0)
    assert (f.delay_samples, f.lag) == (33, True)
    c = MODELS["complex"]
    g = discretize(c.num, c.den, c.tau, rate_hz=50.0)
    assert (g.delay_samples, g.lag) == (2, False)
    # The output starts exactly tau after the first sample (at rest before it).
    y = g.run(np.ones(10))
    assert y[:2].tolist() == [0.0, 0.0] and y[2] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("name", ["paper", "complex"])
def test_against_rk4_oracle(name: str) -> None:
    """Against an independent ODE integration of the delayed piecewise-linear input
    (RK4 between breakpoints, 30 sub-steps: truncation error below 1e-10 here)."""
    m = MODELS[name]
    u = walk(200, seed=3)
    t = np.arange(u.size) / 50.0
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    ref = _rk4_delayed_pl(m.num, m.den, m.tau, t, u)
    assert np.max(np.abs(f.run(u) - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_schur_delta_form() -> None:
    """The state update is in real Schur coordinates: D = Phi - I is quasi upper triangular and
    its eigenvalues are the exact discrete poles exp(p dt)."""
    m = MODELS["precision"]
    f = discretize(m.num, m.den, m.tau, rate_hz=100.0)
    assert np.all(np.tril(f.D, -2) == 0.0)
    z = np.sort_complex(np.linalg.eigvals(f.Phi))
    want = np.sort_complex(np.exp(np.roots(m.den) / 100.0))
    assert np.max(np.abs(z - want)) < 1e-13


def test_rate_rule() -> None:
    """A rate at or below twice the fastest pole's (or zero's) frequency is refused, naming it."""
    p = MODELS["paper"]  # poles at 1/0.7 and 5 rad/s: 5 rad/s = 0.796 Hz needs > 1.59 Hz
    with pytest.raises(ParameterError, match=r"fastest pole \(5 rad/s.*above 1\.592 Hz"):
        check_rate(p.num, p.den, 1.5)
    check_rate(p.num, p.den, 1.6)
    m = MODELS["precision"]  # complex pair at |p| = 12 rad/s -> 3.82 Hz
    with pytest.raises(ParameterError, match=r"above 3\.82 Hz"):
        check_rate(m.num, m.den, 3.0)
    with pytest.raises(ParameterError, match="positive"):
        check_rate(m.num, m.den, -1.0)
