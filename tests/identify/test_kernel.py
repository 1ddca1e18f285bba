"""The fit's fast kernels against the core's exact simulator (an independent implementation)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pilotmodel as pm
from pilotmodel.identify._kernel import delayed_input, free_basis, lag_response, split_delay
from pilotmodel.identify._prep import prepare
from pilotmodel.identify._refine import predict
from pilotmodel.model import PilotParams
from pilotmodel.signals import Recording


def _model_output(p: PilotParams, t: np.ndarray, u: np.ndarray, *, rest: bool = True) -> np.ndarray:
    rec = Recording(t=t, u=u, y=np.zeros_like(u) + np.arange(u.size))
    prep = prepare(rec, offsets=False, estimate_initial=not rest)
    return predict(prep, p.to_dict(), np.zeros(len(prep.nuisance_names)))


@settings(max_examples=40, deadline=None)
@given(K=st.floats(-3, 3).filter(lambda k: abs(k) > 0.05), T1=st.floats(0.02, 5), T2=st.floats(0.02, 5),
       T3=st.floats(0.02, 5), tau=st.floats(0, 1.4), fs=st.sampled_from([30.0, 50.0, 100.0]),
       seed=st.integers(0, 10))
def test_matches_core_simulator(K: float, T1: float, T2: float, T3: float, tau: float, fs: float,
                                seed: int) -> None:
    """Exact FOH lags + exact fractional delay == pilotmodel.simulate (piecewise-linear, from rest).

    Tolerance 1e-9 of the output scale: both are exact to rounding (closed form vs fine-step RK4: ~1e-12);
    for T1 ~ T2 the partial-fraction form is evaluated at Tm (1 ± 1e-4), an error of order
    (1e-4)^2 relative, so there the tolerance is 1e-7.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0, 12, 1 / fs)
    u = np.cumsum(rng.standard_normal(t.size)) * 0.1
    u[0] = rng.uniform(-1, 1)  # a jump at t0, read the same way by both
    p = PilotParams(K=K, T1=T1, T2=T2, T3=T3, tau=tau)
    ref = pm.simulate(p, t, u).y
    mine = _model_output(p, t, u)
    scale = max(1.0, float(np.max(np.abs(ref))))
    close = abs(T1 - T2) < 2e-4 * max(T1, T2)
    assert np.max(np.abs(mine - ref)) <= (1e-7 if close else 1e-9) * scale


def test_equal_lags_are_fine() -> None:
    t = np.arange(0, 10, 0.02)
    u = np.sin(t)
    for T2 in (0.5, 0.5 * (1 + 1e-9), 0.5 * (1 + 3e-5)):
        p = PilotParams(K=1.2, T1=0.5, T2=T2, T3=0.9, tau=0.3)
        assert np.max(np.abs(_model_output(p, t, u) - pm.simulate(p, t, u).y)) < 1e-7


def test_lag_step_and_delay_pieces() -> None:
    x = lag_response(1.0, np.ones(4), 0.5)
    assert np.allclose(x, 1 - np.exp(-0.5 * np.arange(4)))
    assert split_delay(0.3, 0.1) == (3, 0.0) or split_delay(0.3, 0.1)[1] < 1e-12
    s, theta = split_delay(0.25, 0.1)
    assert s == 3 and theta == pytest.approx(0.05)
    v = np.arange(6.0)
    assert np.allclose(delayed_input(v, 1.0, 1.5), [0, 0, 0.5, 1.5, 2.5, 3.5])
    f = free_basis(np.array([0.0, 1.0]), 1.0, 1.0)
    assert np.allclose(f[:, 1], [np.exp(-1.0), np.exp(-1.0)])  # t e^(-t/T) at T1 = T2


def test_estimate_mode_holds_input_before_t0() -> None:
    """initial='estimate' reads the input as held at u[0] before the record: F[u - u[0]] + K u[0]
    is the steady-state response, i.e. with zero free response the output starts at K u[0] + ..."""
    t = np.arange(0, 20, 0.02)
    u = 2.0 + np.where(t > 1, 1.0, 0.0)
    p = PilotParams(K=0.8, T1=0.6, T2=0.1, T3=0.4, tau=0.2)
    out = _model_output(p, t, u, rest=False)
    assert abs(out[0]) < 1e-12 and out[-1] == pytest.approx(0.8 * 1.0, rel=1e-6)


@pytest.mark.parametrize("estimate_initial", [True, False])
def test_jacobian_matches_finite_differences(estimate_initial: bool) -> None:
    """The refinement's Jacobian (analytic in K, T3, tau, nuisance; central differences in T1, T2)
    against central differences of the model output with step 1e-6: agreement to 1e-7 relative
    (the differences' own truncation and rounding error is about 1e-9)."""
    from pilotmodel.identify._refine import _jac_block, predict

    t = np.arange(0, 20, 1 / 50)
    u = np.sin(0.5 * t) * (t > 1) - (t > 3)
    p = prepare(Recording(t=t, u=u, y=np.cos(t)), offsets=True, estimate_initial=estimate_initial)
    th = {"K": -1.3, "T1": 0.9, "T2": 0.15, "T3": 1.7, "tau": 0.437}
    nu = np.array([0.1, 0.05, -0.02]) if estimate_initial else np.array([0.1, 0.3])
    _, J, Jn = _jac_block(p, th, nu, ("K", "T1", "T2", "T3", "tau"))
    for i, k in enumerate(("K", "T1", "T2", "T3", "tau")):
        h = 1e-6 * max(1.0, abs(th[k]))
        up, dn = dict(th), dict(th)
        up[k] += h
        dn[k] -= h
        fd = (predict(p, up, nu) - predict(p, dn, nu)) / (2 * h)
        assert np.max(np.abs(fd - J[:, i])) <= 1e-7 * np.max(np.abs(fd)), k
    for j in range(nu.size):
        up, dn = nu.copy(), nu.copy()
        up[j] += 1e-6
        dn[j] -= 1e-6
        fd = (predict(p, th, up) - predict(p, th, dn)) / 2e-6
        assert np.max(np.abs(fd - Jn[:, j])) <= 1e-7 * max(1.0, np.max(np.abs(fd)))


def test_ar_model_recovers_strong_colour() -> None:
    """Least-squares AR fit: an AR(1) remnant with coefficient 0.98 is found with order 1 and a
    coefficient within 0.01 (8000 samples: the estimate's sd is about 0.002)."""
    from scipy.signal import lfilter

    from pilotmodel.identify._noise import fit_ar

    e = lfilter([1.0], [1.0, -0.98], np.random.default_rng(5).standard_normal(8000))
    ar = fit_ar(e)
    assert ar.order == 1 and abs(ar.a[0] - 0.98) < 0.01
    assert fit_ar(np.random.default_rng(6).standard_normal(4000)).order == 0


def test_ar_model_is_the_least_squares_fit_of_its_order() -> None:
    """The AR coefficients (from one triangular factor of the lags and the target) equal
    ``numpy.linalg.lstsq`` on the same lagged rows, and the innovation variance its residual's;
    the order is the BIC minimum over 0..pmax of the same least-squares fits."""
    from scipy.signal import lfilter

    from pilotmodel.identify._noise import fit_ar

    x = lfilter([1.0], [1.0, -1.2, 0.5], np.random.default_rng(8).standard_normal(3000))
    pmax = 12
    ar = fit_ar(x, pmax=pmax)
    xc = x - x.mean()
    X = np.lib.stride_tricks.sliding_window_view(xc, pmax + 1)[:, ::-1]
    bic = []
    for p in range(pmax + 1):
        rss = float(X[:, 0] @ X[:, 0]) if p == 0 else float(
            np.linalg.lstsq(X[:, 1:p + 1], X[:, 0], rcond=None)[1][0])
        bic.append(X.shape[0] * np.log(rss / X.shape[0]) + p * np.log(X.shape[0]))
    p = int(np.argmin(bic))
    assert ar.order == p == 2
    a = np.linalg.lstsq(X[:, 1:p + 1], X[:, 0], rcond=None)[0]
    assert ar.a == pytest.approx(a, rel=1e-10, abs=1e-12)
    res = X[:, 0] - X[:, 1:p + 1] @ a
    assert ar.sigma2 == pytest.approx(float(res @ res) / X.shape[0], rel=1e-9)
