"""The closed-loop maximum likelihood and its closed-loop bootstrap, against oracles and a known loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter, lsim

from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify.closed_loop import fit_closed_loop, loop_model
from pilotmodel.identify.closed_loop_ml import (
    _grid_costs,
    _Problem,
    bootstrap_intervals,
    fit_paper_ml,
    paper_response,
    reflown_loop,
)
from pilotmodel.model import PilotParams
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate
from pilotmodel.simulation.discretize import hold_blocks

PILOT = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
NAMES = ("K", "T1", "T2", "T3", "tau")


#: A discrete "aircraft" from the yoke to the pilot's input, ``w = P[y]`` (strictly proper, stable
#: double pole at 0.98; the loop of the other closed-loop tests).
PB, PA = np.array([0.0, 2e-4, 1.9e-4]), np.array([1.0, -1.96, 0.9608])


def _aircraft(dt: float) -> tuple[np.ndarray, np.ndarray]:
    return PB, PA


def _loop(remnant: float, seed: int, *, n: int, dt: float, corner_hz: float, every_s: float
          ) -> tuple[Recording, np.ndarray]:
    """A linear closed loop flown sample by sample: drops of 100 ft alternating in sign every
    ``every_s`` s, ``u = -event/100 + P[y]``, ``y = F[u] + n`` with first-order coloured remnant."""
    from pilotmodel.flightsim.tracking import LinearPilot
    rng = np.random.default_rng(seed)
    a = math.exp(-2 * math.pi * corner_hz * dt)
    noise = lfilter([math.sqrt(1 - a * a) * remnant], [1, -a], rng.standard_normal(n))
    t = np.arange(n) * dt
    ev = np.zeros(n)
    for i, te in enumerate(np.arange(5.0, n * dt, every_s)):
        ev += np.where(t >= te, -100.0 if i % 2 == 0 else 100.0, 0.0)
    pb, pa = _aircraft(dt)
    pilot = LinearPilot(PILOT, dt=dt, n_samples=n)
    u, y, w = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        acc = 0.0
        for j in range(1, pb.size):
            if k - j >= 0:
                acc += pb[j] * y[k - j]
        for j in range(1, pa.size):
            if k - j >= 0:
                acc -= pa[j] * w[k - j]
        w[k] = acc
        u[k] = -0.01 * ev[k] + w[k]
        y[k] = pilot.push(u[k]) + noise[k]
    return Recording(t=t, u=u, y=y, channels={"event_ft": ev}), noise


def test_lag_blocks_equal_the_augmented_exponential():
    from scipy.linalg import expm

    from pilotmodel.simulation.discretize import lag_blocks

    for T, h in ((0.7, 0.02), (0.05, 0.02), (3.0, 0.0137), (1e3, 0.02), (0.02, 0.5)):
        # the augmented exponential of [[a h, b h, 0], [0, 0, 1], [0, 0, 0]] (independent of the closed form)
        E = expm(np.array([[-h / T, h / T, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]))
        assert lag_blocks(T, h) == pytest.approx((E[0, 0], E[0, 1], E[0, 2]), rel=1e-12, abs=1e-15)
        b = hold_blocks([[-1.0 / T]], [[1.0 / T]], h)
        assert lag_blocks(T, h) == pytest.approx((b.Phi[0, 0], b.G0[0, 0], b.G1[0, 0]), rel=1e-15)


def test_paper_response_equals_lsim_of_the_model():
    dt = 0.02
    t = np.arange(1500) * dt
    u = np.sin(0.9 * t) + np.where(t > 3.0, 1.0, 0.0) * (t - 3.0) * 0.2
    for tau in (0.0, 0.3, 0.66667):
        Z = paper_response(u, dt, 0.7, 0.2, tau)
        y = Z @ [(0.7 - 1.3667) / 0.5, (1.3667 - 0.2) / 0.5]
        # oracle: scipy's lsim (linear interpolation of the input) of the rational part, then the
        # exact delay read by linear interpolation of its smooth output on a fine grid
        tf = lsim(([1.3667, 1.0], [0.14, 0.9, 1.0]), u, t)[1]
        fine = np.arange(0, t[-1] + dt / 20, dt / 20)
        yf = lsim(([1.3667, 1.0], [0.14, 0.9, 1.0]), np.interp(fine, t, u), fine)[1]
        ref = np.interp(t - tau, fine, yf, left=0.0)
        assert np.max(np.abs(y - ref)) < 1e-5 * np.max(np.abs(tf))


def test_grid_costs_equal_the_refined_problem():
    rec, _ = _loop(0.05, 1, n=2000, dt=0.02, corner_hz=1.6, every_s=20.0)
    data = [(rec.u, rec.y)]
    prob = _Problem(data, rec.dt, 1)
    taus = np.array([0.1, 0.4, 0.66, 0.671, 1.2])
    got = _grid_costs(data, rec.dt, 0.7, 0.2, taus, np.array([1.0, -0.8]))
    for tau, g in zip(taus, got, strict=True):
        r = prob.residual(np.r_[math.log(0.7), math.log(0.2), tau, -0.8])
        assert g == pytest.approx(float(r @ r), rel=1e-10)


def test_reflown_loop_equals_the_loop_flown_sample_by_sample():
    dt, n = 0.02, 1500
    rec, noise = _loop(0.1, 2, n=n, dt=dt, corner_hz=1.6, every_s=20.0)
    pb, pa = _aircraft(dt)

    class Loop:
        c, b, a = -0.01, pb, pa

    U, Y = reflown_loop(PILOT.to_dict(), Loop, rec.channels["event_ft"], noise[:, None], dt)
    scale = np.max(np.abs(rec.u))
    assert np.max(np.abs(U[:, 0] - rec.u)) < 1e-8 * scale
    assert np.max(np.abs(Y[:, 0] - rec.y)) < 1e-8 * np.max(np.abs(rec.y))


@pytest.mark.slow
def test_ml_recovers_the_pilot_where_the_direct_fit_is_biased():
    # 600 s, a drop every 200 s and strong low-frequency remnant (0.3 rms, corner 0.3 Hz): most of
    # the input is the loop's answer to the remnant, so the direct output-error fit (fixed white noise
    # model) is pulled far off (T2 more than doubled); the closed-loop ML (AR remnant model) is not.
    # Measured: ML K -1.2 %, tau -0.3 ms, T2 -11 %; direct T2 +136 %, T3 +25 %.
    rec, _ = _loop(0.3, 1, n=12000, dt=0.05, corner_hz=0.3, every_s=200.0)
    ml = fit_paper_ml([(rec.u, rec.y)], rec.dt)
    truth = PILOT.to_dict()
    err_ml = {k: ml.values[k] / truth[k] - 1.0 for k in NAMES}
    assert abs(err_ml["K"]) < 0.03
    assert abs(ml.values["tau"] - truth["tau"]) < 0.003
    assert abs(err_ml["T2"]) < 0.4
    # the AR(1) remnant model finds the remnant's pole
    assert -ml.ar[1] == pytest.approx(math.exp(-2 * math.pi * 0.3 * 0.05), abs=0.02)
    direct = fit(rec)
    assert direct.values["T2"] / truth["T2"] - 1.0 > 1.0
    assert direct.values["T2"] / truth["T2"] - 1.0 > 3 * abs(err_ml["T2"])


def test_fit_closed_loop_default_is_the_ml_with_bootstrap_intervals():
    rec, _ = _loop(0.05, 4, n=3000, dt=0.02, corner_hz=1.6, every_s=30.0)
    res = fit_closed_loop(rec, FitSpec(bootstrap=40))
    assert res.method == "closed-loop ML with a closed-loop bootstrap"
    assert res.bootstrap is not None and res.bootstrap["draws"] + res.bootstrap["failures"] == 40
    truth = PILOT.to_dict()
    for k in NAMES:
        lo, hi = res.ci95[k]
        assert lo <= res.values[k] <= hi
        assert lo <= truth[k] <= hi, k
    assert res.params.K == pytest.approx(PILOT.K, rel=0.03)
    assert res.params.tau == pytest.approx(PILOT.tau, abs=0.01)
    # the model output is the pilot driven by the recorded input
    assert np.allclose(res.recordings[0].y_model, simulate(res.params, rec.t, rec.u).y)


def test_bootstrap_spread_matches_the_spread_over_independent_loops():
    # the re-flown loops' spread of tau against the spread over independent loops with the truth
    dt, n = 0.02, 3000
    taus = []
    for seed in range(10, 22):
        rec, _ = _loop(0.1, seed, n=n, dt=dt, corner_hz=1.6, every_s=30.0)
        taus.append(fit_paper_ml([(rec.u, rec.y)], dt).values["tau"])
    rec, _ = _loop(0.1, 9, n=n, dt=dt, corner_hz=1.6, every_s=30.0)
    est = fit_paper_ml([(rec.u, rec.y)], dt)
    lm = loop_model(rec, "event_ft")
    _ci, D, fails = bootstrap_intervals(est, [(rec.channels["event_ft"], n)], [lm], dt, draws=30, seed=1)
    assert fails == 0 and D.shape == (30, 5)
    ratio = float(np.std(D[:, 4]) / np.std(taus))
    assert 0.4 < ratio < 2.5


def test_auto_falls_back_to_the_direct_pem_when_the_loop_cannot_be_identified():
    # the external signal changes but the input does not jump with it: no loop model, so the
    # default says so and fits by the direct prediction-error method instead
    t = np.arange(1500) * 0.02
    u = np.sin(0.8 * t) + 0.5 * np.sin(2.3 * t)
    e = np.random.default_rng(5).standard_normal(t.size)
    y = simulate(PILOT, t, u).y + lfilter([0.01], [1.0, -0.8], e)
    rec = Recording(t=t, u=u, y=y, channels={"event_ft": np.where(t > 5.0, -100.0, 0.0)})
    res = fit_closed_loop(rec)
    assert res.method.startswith("closed-loop PEM")
    assert any("maximum likelihood was not possible" in w for w in res.warnings)
    assert res.params.tau == pytest.approx(PILOT.tau, abs=0.03)


def test_percentile_ends_hold_their_tail_share_on_average():
    from pilotmodel.identify.closed_loop_ml import percentile_interval

    # Uniform refits, F(x) = x: an end's mean is the share of the law beyond it.  The k-th smallest of
    # B uniform draws has mean k/(B + 1) (order statistics, the oracle), so the Weibull reading of 60
    # draws (orders 1.525 and 59.475) has means 0.025 and 0.975 exactly; numpy's default reading
    # (orders 2.475 and 58.525) would give 2.475/61 = 0.0406 per tail, a 91.9 % interval.
    rng = np.random.default_rng(7)
    X = rng.uniform(size=(1600, 60, 5))          # 8000 sets of 60 refits (each column its own set)

    def mean_ends(B: int) -> np.ndarray:
        ends = [percentile_interval(x[:B]) for x in X]
        return np.array([[e[k] for k in NAMES] for e in ends]).mean(axis=(0, 1))

    assert mean_ends(60) == pytest.approx([1.525 / 61, 59.475 / 61], abs=1e-3)
    assert np.quantile(X, 0.025, axis=1).mean() == pytest.approx(2.475 / 61, abs=1e-3)   # the old reading
    # with fewer refits (failed draws) the same rule holds: 40 draws, orders 1.025 and 39.975
    assert mean_ends(40) == pytest.approx([1.025 / 41, 39.975 / 41], abs=1e-3)


def test_bootstrap_draws_are_keyed_by_the_records():
    import dataclasses

    # one loop without feedback; the same estimate with two data keys re-flies different remnant, and the
    # same key the same remnant (bit for bit), so two recordings never share the bootstrap's Monte Carlo error
    class Open:
        c, b, a = 1.0, np.array([0.0, 0.0]), np.array([1.0, 0.0])

    t = np.arange(1500) * 0.02
    r = np.where(t > 2.0, 1.0, 0.0) - np.where(t > 15.0, 1.0, 0.0)
    e = np.random.default_rng(3).standard_normal(t.size)
    y = simulate(PILOT, t, r).y + lfilter([0.005], [1.0, -0.8], e)
    est = fit_paper_ml([(r, y)], 0.02)
    again = fit_paper_ml([(r.copy(), y.copy())], 0.02)
    other = fit_paper_ml([(r, y + 1e-12)], 0.02)
    assert est.data_key == again.data_key != other.data_key
    run = [(r, 1500)], [Open], 0.02
    _, D1, _ = bootstrap_intervals(est, *run, draws=10, seed=0)
    _, D2, _ = bootstrap_intervals(again, *run, draws=10, seed=0)
    moved = dataclasses.replace(est, data_key=est.data_key + 1)
    _, D3, _ = bootstrap_intervals(moved, *run, draws=10, seed=0)
    assert np.array_equal(D1, D2)
    # independent draws: the refits of K differ by about their own spread, not by rounding
    assert np.min(np.abs(D1[:, 0] - D3[:, 0])) > 1e-6
    assert np.std(D1[:, 0] - D3[:, 0]) > 0.5 * np.std(D1[:, 0])
