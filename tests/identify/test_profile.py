"""Profile-likelihood intervals (identify._profile) against closed forms and a brute-force scan."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm
from scipy.stats import t as student_t

from pilotmodel.identify._profile import profile_intervals, profile_threshold

INF = np.full(3, np.inf)


def _line_problem(seed: int = 0, sigma: float = 0.2):
    """y = 1 + 2 x - 0.5 x^2 + noise, residuals divided by sigma: linear in the parameters."""
    rng = np.random.default_rng(seed)
    x = np.linspace(-1.0, 2.0, 25)
    X = np.column_stack([np.ones_like(x), x, x * x])
    y = X @ np.array([1.0, 2.0, -0.5]) + sigma * rng.standard_normal(x.size)
    A, b = X / sigma, y / sigma
    beta = np.linalg.lstsq(A, b, rcond=None)[0]
    return A, b, beta, np.linalg.inv(A.T @ A)


def test_threshold_is_the_chi2_and_f_quantile():
    # chi-square(1) 95 % = 1.959964^2; F(1, nu) = t(nu)^2
    assert profile_threshold() == pytest.approx(norm.ppf(0.975) ** 2, rel=1e-12)
    assert profile_threshold(0.9, dof=7) == pytest.approx(student_t.ppf(0.95, 7) ** 2, rel=1e-10)
    with pytest.raises(ValueError, match="level"):
        profile_threshold(1.0)


def test_linear_known_scale_equals_wald():
    A, b, beta, cov = _line_problem()
    p = profile_intervals(lambda v: A @ v - b, beta, -INF, INF, cov)
    half = norm.ppf(0.975) * np.sqrt(np.diag(cov))
    # exact for a quadratic criterion: only the refits' tolerance (1e-6 relative) enters
    np.testing.assert_allclose(p.lower, beta - half, rtol=0, atol=1e-5 * half.max())
    np.testing.assert_allclose(p.upper, beta + half, rtol=0, atol=1e-5 * half.max())
    assert not p.at_lower.any() and not p.at_upper.any()


def test_linear_estimated_scale_equals_t_interval():
    A, b, beta, _ = _line_problem(seed=3)
    A2, b2 = A * 0.2, b * 0.2          # residuals in data units: the scale is estimated
    dof = b2.size - 3
    r = A2 @ beta - b2
    s2 = float(r @ r) / dof
    se = np.sqrt(s2 * np.diag(np.linalg.inv(A2.T @ A2)))
    p = profile_intervals(lambda v: A2 @ v - b2, beta, -INF, INF, s2 * np.linalg.inv(A2.T @ A2), dof=dof)
    half = student_t.ppf(0.975, dof) * se
    np.testing.assert_allclose(p.upper - beta, half, rtol=1e-4)
    np.testing.assert_allclose(beta - p.lower, half, rtol=1e-4)


def test_ratio_scales_the_interval_by_its_square_root():
    A, b, beta, cov = _line_problem(seed=5)
    ratio = np.array([1.0, 2.0, 0.5])
    p = profile_intervals(lambda v: A @ v - b, beta, -INF, INF, cov, ratio=ratio)
    half = norm.ppf(0.975) * np.sqrt(ratio * np.diag(cov))
    np.testing.assert_allclose(p.upper - beta, half, rtol=1e-4)
    np.testing.assert_allclose(beta - p.lower, half, rtol=1e-4)


def _decay():
    """y = a exp(-k t) + noise (sigma 0.05), few points: skewed in k."""
    rng = np.random.default_rng(11)
    t = np.array([0.1, 0.3, 0.6, 1.0, 1.6, 2.5])
    sigma = 0.05
    y = 1.5 * np.exp(-1.2 * t) + sigma * rng.standard_normal(t.size)

    def resid(v):
        return (v[0] * np.exp(-v[1] * t) - y) / sigma

    return t, y, sigma, resid


def test_nonlinear_decay_against_a_brute_force_scan():
    from scipy.optimize import least_squares

    t, y, sigma, resid = _decay()
    sol = least_squares(resid, [1.0, 1.0], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x = sol.x
    J = sol.jac
    cov = np.linalg.inv(J.T @ J)
    c0 = float(sol.fun @ sol.fun)
    p = profile_intervals(resid, x, np.array([-np.inf, 0.0]), np.array([np.inf, 50.0]), cov)
    # brute force: the profile in k on a fine grid, the gain a by its closed-form least squares
    ks = np.linspace(x[1] - 1.5, x[1] + 2.5, 40001)
    E = np.exp(-np.outer(ks, t))
    a = (E @ y) / np.einsum("ij,ij->i", E, E)
    rise = np.sum(((a[:, None] * E - y) / sigma) ** 2, axis=1) - c0
    inside = ks[rise <= profile_threshold()]
    grid = ks[1] - ks[0]
    assert p.lower[1] == pytest.approx(inside.min(), abs=3 * grid + 2e-3 * np.sqrt(cov[1, 1]))
    assert p.upper[1] == pytest.approx(inside.max(), abs=3 * grid + 2e-3 * np.sqrt(cov[1, 1]))
    # and the profile is visibly not the Wald interval (the skew this construction is for)
    wald_hi = x[1] + norm.ppf(0.975) * np.sqrt(cov[1, 1])
    assert abs(p.upper[1] - wald_hi) > 0.02 * np.sqrt(cov[1, 1])


def test_bound_inside_the_interval_is_reported():
    A, b, beta, cov = _line_problem()
    hi = np.array([np.inf, beta[1] + 0.5 * np.sqrt(cov[1, 1]), np.inf])
    p = profile_intervals(lambda v: A @ v - b, beta, -INF, hi, cov)
    assert p.at_upper.tolist() == [False, True, False]
    assert p.upper[1] == hi[1]


def test_order_keeps_a_symmetric_pair_on_its_side():
    # y = exp(-a t) + exp(-b t): symmetric in (a, b); with a >= b the profile of a stops at the fold
    t = np.linspace(0.05, 3.0, 30)
    y = np.exp(-2.0 * t) + np.exp(-1.6 * t)
    sigma = 0.2

    def resid(v):
        return (np.exp(-v[0] * t) + np.exp(-v[1] * t) - y) / sigma

    x = np.array([2.0, 1.6])
    lo, hi = np.array([0.0, 0.0]), np.array([20.0, 20.0])
    J = np.column_stack([-t * np.exp(-x[0] * t), -t * np.exp(-x[1] * t)]) / sigma
    cov = np.linalg.inv(J.T @ J)
    p = profile_intervals(resid, x, lo, hi, cov, order=[(0, 1)])
    assert p.lower[0] >= p.lower[1] - 1e-9       # a's lower end never below b's
    assert p.upper[1] <= p.upper[0] + 1e-9


def test_output_error_lines_gain_interval_is_the_sandwich_wald():
    # H = K e^(-j w tau): the lines' criterion is exactly quadratic in K (tau's optimum does not
    # depend on K), so K's adjusted profile interval is K_hat -+ 1.96 sqrt(cov_KK) for any cov
    from pilotmodel.identify._profile import output_error_line_intervals

    t = np.arange(4000) * 0.01
    u = sum(np.sin(2 * np.pi * k * t / 40.0 + k) for k in (3, 7, 19, 41))
    rng = np.random.default_rng(4)
    y = 1.5 * sum(np.sin(2 * np.pi * k * (t - 0.2) / 40.0 + k) for k in (3, 7, 19, 41))
    y = y + 0.2 * rng.standard_normal(t.size)

    def fr(v, w):
        return v["K"] * np.exp(-1j * w * v["tau"])

    # the estimate: the lines' least squares (K by its closed form at the best tau of a fine scan)
    n = t.size
    bins = np.array([3, 7, 19, 41])
    E, Y = np.fft.rfft(u)[bins], np.fft.rfft(y)[bins]
    w = 2 * np.pi * bins / (n * 0.01)
    taus = np.linspace(0.15, 0.25, 20001)
    P = np.exp(-1j * np.outer(taus, w)) * E
    K = np.real(np.einsum("tk,k->t", P.conj(), Y)) / np.einsum("tk,tk->t", P.conj(), P).real
    j = int(np.argmin(np.sum(np.abs(Y - K[:, None] * P) ** 2, axis=1)))
    cov = np.array([[4e-4, 1e-6], [1e-6, 2e-6]])
    ci = output_error_line_intervals([u], [y], [0.01], fr, {"K": float(K[j]), "tau": float(taus[j])},
                                     ["K", "tau"], cov, np.array([-10.0, 0.0]), np.array([10.0, 1.0]))
    assert ci is not None
    assert (ci["K"][1] - ci["K"][0]) / 2 == pytest.approx(norm.ppf(0.975) * 0.02, rel=2e-3)
    # a record that is not a line spectrum: no profile
    assert output_error_line_intervals([rng.standard_normal(n)], [y], [0.01], fr, {"K": 1.5, "tau": 0.2},
                                       ["K", "tau"], cov, np.array([-10.0, 0.0]),
                                       np.array([10.0, 1.0])) is None


@pytest.mark.parametrize(("cu", "cy"), [(1e155, 1.0), (1.0, 1e150), (1e-300, 1e-300)])
def test_open_loop_multisine_intervals_do_not_depend_on_the_units(cu: float, cy: float) -> None:
    """The open-loop profile widening runs on data of unit size: an input scaled by 1e155 once
    overflowed in the line detection and in the gains' covariance (inf variances, intervals 300x
    too wide); every interval is the unscaled one's, the gains' scaled by cy/cu."""
    from pilotmodel.identify import FitSpec, fit
    from pilotmodel.model import get_structure

    from .tracking import tracking_recording

    m = get_structure("coeffs").model(A1=9.0, A2=31.6, A3=5.0, A4=33.0, tau=0.24)
    rec, _ = tracking_recording(m, remnant=0.2, seed=3, open_loop=True)
    base = fit(rec, FitSpec(structure="coeffs"))
    res = fit(rec.replace(u=rec.u * cu, y=rec.y * cy), FitSpec(structure="coeffs"))
    for k in base.names:
        g = cy / cu if k in ("A3", "A4") else 1.0
        assert np.array(res.ci95[k]) / g == pytest.approx(np.array(base.ci95[k]), rel=1e-4, abs=1e-6), k
