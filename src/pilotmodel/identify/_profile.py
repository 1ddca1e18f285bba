"""Profile-likelihood intervals of a least-squares fit.

For a criterion ``c(x) = sum r(x)^2`` whose scale is known (the residuals divided by their
standard deviations), ``-2 ln`` of the likelihood ratio of a parameter held at ``t`` is the rise
of the criterion's profile ``c_p(t) = min c(x)`` over the others with ``x_i = t``, above its
minimum; the 95 % interval is where that rise stays below the chi-square(1) quantile 3.84.  Unlike
the Wald interval it follows the criterion where it is not quadratic: on multisine data the
information comes from a few forcing lines, and the coefficients of a second-order pilot
(``A1``, ``A2``, ``A4``) are skewed, their misses on one side.  A linear-in-parameters problem gives
the Wald interval exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["NO_PROFILE_NOTE", "ProfileIntervals", "line_bins", "output_error_line_intervals",
           "profile_intervals", "profile_threshold"]

Residuals = Callable[[NDArray[np.float64]], NDArray[np.float64]]

#: A recording note that tells the output-error fit not to profile its intervals (the two-stage
#: closed-loop fit's stage-2 input, whose intervals the line fit replaces).
NO_PROFILE_NOTE = "input projected on the forcing lines: intervals from the line fit"


def profile_threshold(level: float = 0.95, dof: int | None = None) -> float:
    """The rise of the criterion that bounds a profile interval.

    Parameters
    ----------
    level : float
        Confidence level, in (0, 1).
    dof : int, optional
        Residual degrees of freedom when the criterion's scale is estimated from the fit (then the
        rise is in units of ``c_min / dof`` and the quantile is F(1, dof)'s); ``None``: the scale is
        known, the chi-square(1) quantile.

    Returns
    -------
    float

    Examples
    --------
    >>> round(profile_threshold(), 3), round(profile_threshold(dof=10), 3)
    (3.841, 4.965)
    """
    from scipy.stats import chi2, f

    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    return float(chi2.ppf(level, 1) if dof is None else f.ppf(level, 1, dof))


@dataclass(frozen=True, kw_only=True, slots=True)
class ProfileIntervals:
    """Profile intervals of every parameter of a fit.

    Attributes
    ----------
    lower, upper : ndarray
        The interval of each parameter (a bound where the profile stays below the threshold up to
        it, then ``at_lower`` / ``at_upper`` is set).
    at_lower, at_upper : ndarray of bool
        The interval reaches the parameter's bound on that side.
    threshold : ndarray
        The criterion's rise that bounds each interval.
    refits : int
        Refinements of the other parameters run (the cost of the profile).
    lowest : float
        The lowest criterion met on the way (below the fit's minimum: the fit was not global).
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    at_lower: NDArray[np.bool_]
    at_upper: NDArray[np.bool_]
    threshold: NDArray[np.float64]
    refits: int
    lowest: float = field(default=math.inf)


def _refit(resid: Residuals, x: NDArray[np.float64], i: int, t: float, start: NDArray[np.float64],
           lo: NDArray[np.float64], hi: NDArray[np.float64], max_nfev: int) -> tuple[float,
                                                                                     NDArray[np.float64]]:
    """The criterion minimized over every parameter but ``i`` (held at ``t``), from ``start``."""
    from scipy.optimize import least_squares

    others = [j for j in range(x.size) if j != i]
    full = np.array(start, dtype=float)
    full[i] = t
    if not others:
        r = resid(full)
        return float(r @ r), full

    def sub(z: NDArray[np.float64]) -> NDArray[np.float64]:
        v = full.copy()
        v[others] = z
        return resid(v)

    z0 = np.clip(full[others], lo[others], hi[others])
    try:
        # the rise need only be known to a small fraction of the threshold (a few units): a
        # relative tolerance of 1e-5 on a criterion of a few tens is ample
        sol = least_squares(sub, z0, bounds=(lo[others], hi[others]), x_scale="jac", method="trf",
                            max_nfev=max_nfev, ftol=1e-5, xtol=1e-6, gtol=1e-6)
    except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError):
        return math.inf, full
    if not np.all(np.isfinite(sol.fun)):
        return math.inf, full
    full[others] = sol.x
    return float(sol.fun @ sol.fun), full


def _one_side(resid: Residuals, x: NDArray[np.float64], c0: float, cov: NDArray[np.float64], i: int,
              d: int, thr: float, lo: NDArray[np.float64], hi: NDArray[np.float64],
              order: Sequence[tuple[int, int]], max_nfev: int, tol: float, max_steps: int,
              starts: Sequence[NDArray[np.float64]] = ()) -> tuple[float, bool, int, float]:
    """The first point outward from ``x[i]`` in direction ``d`` where the profile rises by ``thr``:
    (the point, whether the bound was reached first, refits, lowest criterion)."""
    se = math.sqrt(max(cov[i, i], 0.0))
    bound = hi[i] if d > 0 else lo[i]
    xi = float(x[i])
    slope = cov[:, i] / cov[i, i] if cov[i, i] > 0 else np.zeros(x.size)
    scale = se if se > 0 and math.isfinite(se) else max(abs(xi), 1e-3)
    lowest = math.inf
    refits = 0
    q = math.sqrt(thr)

    def bounds_at(t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        lo2, hi2 = lo.copy(), hi.copy()
        for a, b in order:            # x[a] >= x[b]
            if a == i:
                hi2[b] = min(hi2[b], t)
            elif b == i:
                lo2[a] = max(lo2[a], t)
        return lo2, hi2

    def crit(v: NDArray[np.float64]) -> float:
        try:
            r = resid(v)
        except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError):
            return math.inf
        return float(r @ r) if np.all(np.isfinite(r)) else math.inf

    def _point(t: float) -> tuple[float, NDArray[np.float64]]:
        # the others from the best of four starts (by their criterion, one evaluation each): the
        # nearest point's solution and the fit, each as is and moved along the covariance's
        # regression line (the covariance can be far off where the criterion is not quadratic)
        lo2, hi2 = bounds_at(t)
        cands = [near_x, near_x + slope * (t - near_t), x, x + slope * (t - xi), *starts]
        best, best_c = cands[0], math.inf
        for z in cands:
            z = np.clip(np.where(np.isfinite(z), z, x), lo2, hi2)
            z[i] = t
            cz = crit(z)
            if cz < best_c:
                best, best_c = z, cz
        return _refit(resid, x, i, t, best, lo2, hi2, max_nfev)

    # known points: (t, signed root of the rise, nuisance solution); the fit itself first
    near_t, near_x = xi, np.array(x, dtype=float)
    a_t, a_r = xi, 0.0                # inside (rise below thr)
    b_t: float | None = None          # outside
    b_r = 0.0
    t = xi + d * 1.96 * scale * math.sqrt(thr / 3.841458820694124)
    for _ in range(max_steps):
        if d * (t - bound) >= 0:
            t = float(bound)
        c, sol = _point(t)
        refits += 1
        lowest = min(lowest, c)
        rise = max(c - c0, 0.0)
        r = math.sqrt(rise) if math.isfinite(rise) else math.inf
        if math.isfinite(c):
            near_t, near_x = t, sol
        if abs(r - q) <= 0.02 * q:    # close enough: the signed root's line through it and the fit
            return float(xi + (t - xi) * q / r), False, refits, lowest
        if r >= q:
            b_t, b_r = t, r
            break
        a_t, a_r = t, r
        if t == bound:
            return float(bound), True, refits, lowest
        # the signed root is nearly linear in t: extrapolate to the threshold, at most 4x the step
        span = t - xi
        grow = (q / r) if r > 1e-12 else 4.0
        t = xi + span * min(max(grow * 1.05, 1.2), 4.0)
    else:
        return float(a_t), False, refits, lowest
    # refine the crossing between a (inside) and b (outside): regula falsi on the signed root
    assert b_t is not None
    for _ in range(max_steps):
        if abs(b_t - a_t) <= tol * scale:
            break
        f = (q - a_r) / (b_r - a_r) if math.isfinite(b_r) and b_r > a_r else 0.5
        t = a_t + (b_t - a_t) * min(max(f, 0.1), 0.9)
        c, sol = _point(t)
        refits += 1
        lowest = min(lowest, c)
        r = math.sqrt(max(c - c0, 0.0)) if math.isfinite(c) else math.inf
        if math.isfinite(c):
            near_t, near_x = t, sol
        if abs(r - q) <= 0.02 * q:
            return float(xi + (t - xi) * q / r), False, refits, lowest
        if r < q:
            a_t, a_r = t, r
        else:
            b_t, b_r = t, r
    return float(a_t + (b_t - a_t) * 0.5), False, refits, lowest


def profile_intervals(resid: Residuals, x: NDArray[np.float64], lo: NDArray[np.float64],
                      hi: NDArray[np.float64], cov: NDArray[np.float64], *, level: float = 0.95,
                      dof: int | None = None, ratio: NDArray[np.float64] | None = None,
                      order: Sequence[tuple[int, int]] = (), max_nfev: int = 60, tol: float = 0.02,
                      max_steps: int = 10, c_min: float | None = None,
                      starts: Sequence[NDArray[np.float64]] = ()) -> ProfileIntervals:
    """Profile-likelihood intervals of the parameters of ``sum resid(x)^2`` at its minimum ``x``.

    Parameters
    ----------
    resid : callable
        ``resid(x)`` -> residual vector; with a known scale (``dof=None``) the residuals are
        divided by their standard deviations.
    x : ndarray
        The minimum (the fit).
    lo, hi : ndarray
        Bounds of each parameter (may be infinite).
    cov : ndarray
        The fit's covariance of ``x``: the first step's size and the predicted path of the others.
    level : float
        Confidence level.
    dof : int, optional
        Residual degrees of freedom when the scale is estimated: the threshold is F(1, dof) times
        ``c_min / dof``.
    ratio : ndarray, optional
        Per-parameter factor on the threshold: the variance the intervals should have over the one
        the criterion's curvature gives (the sandwich over the Hessian's), for a criterion whose
        weights are approximate; default 1.
    order : sequence of (int, int)
        Pairs ``(a, b)`` with ``x[a] >= x[b]`` by convention (two symmetric lags): the profile of
        one stays on its side of the other.
    max_nfev, tol, max_steps : optional
        Evaluations of each refit, the crossing's tolerance (in standard errors), and the most
        steps outward and refinements of the crossing per side.
    c_min : float, optional
        The criterion's global minimum when ``x`` is another local minimum (the profile of that
        basin, for a confidence region in several pieces); default the criterion at ``x``.
    starts : sequence of ndarray, optional
        Further starts for the refits of the others (other local minima): each refit starts from
        the lowest of them and of the nearest point's solution and the fit (one evaluation each).

    Returns
    -------
    ProfileIntervals

    Notes
    -----
    Outward from the estimate, the signed root ``sqrt(c_p(t) - c_min)`` is extrapolated linearly to
    the threshold's root (the first step is the Wald half-width), then the crossing is refined by
    regula falsi on it; the other parameters of each step start from the nearest point's solution
    moved along the covariance's regression line.  The first crossing outward is the bound: a
    profile that comes back down further out (another basin) does not widen the interval.

    Examples
    --------
    A straight line, linear in its parameters: the profile interval is the Wald interval.

    >>> t = np.linspace(0.0, 1.0, 20)
    >>> y = 1.0 + 2.0 * t + 0.1 * np.sin(7 * t)
    >>> X = np.column_stack([np.ones_like(t), t]) / 0.1
    >>> x = np.linalg.lstsq(X, y / 0.1, rcond=None)[0]
    >>> cov = np.linalg.inv(X.T @ X)
    >>> p = profile_intervals(lambda b: X @ b - y / 0.1, x, np.full(2, -np.inf), np.full(2, np.inf), cov)
    >>> wald = x + 1.959964 * np.sqrt(np.diag(cov))
    >>> bool(np.allclose(p.upper, wald, rtol=0, atol=1e-6))
    True
    """
    x = np.asarray(x, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    cov = np.asarray(cov, dtype=float)
    r0 = resid(x)
    c0 = float(r0 @ r0) if c_min is None else float(c_min)
    thr = profile_threshold(level, dof)
    if dof is not None:
        thr *= c0 / dof
    rat = np.ones(x.size) if ratio is None else np.asarray(ratio, dtype=float)
    lower, upper = np.empty(x.size), np.empty(x.size)
    at_lo, at_hi = np.zeros(x.size, dtype=bool), np.zeros(x.size, dtype=bool)
    thrs = np.empty(x.size)
    refits = 0
    lowest = c0
    for i in range(x.size):
        ti = thr * float(rat[i]) if math.isfinite(rat[i]) and rat[i] > 0 else thr
        thrs[i] = ti
        for d in (-1, 1):
            t, hit, n, low = _one_side(resid, x, c0, cov, i, d, ti, lo, hi, order, max_nfev, tol, max_steps,
                                       [np.asarray(z, dtype=float) for z in starts])
            refits += n
            lowest = min(lowest, low)
            if d < 0:
                lower[i], at_lo[i] = t, hit
            else:
                upper[i], at_hi[i] = t, hit
    return ProfileIntervals(lower=lower, upper=upper, at_lower=at_lo, at_upper=at_hi, threshold=thrs,
                            refits=refits, lowest=lowest)


def line_bins(x: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """The DFT bins of a line spectrum (whole periods of the record), or None if ``x`` is not one.

    Examples
    --------
    >>> t = np.arange(1000) * 0.01
    >>> line_bins(np.sin(2 * np.pi * 3 * t / 10.0) + np.cos(2 * np.pi * 17 * t / 10.0)).tolist()
    [3, 17]
    >>> line_bins(np.random.default_rng(0).standard_normal(1000)) is None
    True
    """
    x = np.asarray(x, dtype=float) - float(np.mean(x))
    scale = float(np.max(np.abs(x))) if x.size else 0.0
    if not 0.0 < scale < math.inf:
        return None
    X = np.abs(np.fft.rfft(x / scale)) ** 2      # normalized: no overflow at any input scale
    X[0] = 0.0
    top = float(X.max())
    if top <= 0.0:
        return None
    keep = X > 1e-10 * top
    if keep.sum() > max(64, X.size // 20) or X[~keep].sum() > 1e-8 * X.sum():
        return None
    return np.flatnonzero(keep).astype(np.int64)



def output_error_line_intervals(us: Sequence[NDArray[np.float64]], ys: Sequence[NDArray[np.float64]],
                                dts: Sequence[float],
                                freqresp: Callable[[dict[str, float], NDArray[np.float64]],
                                                   NDArray[np.complex128]],
                                values: dict[str, float], free: Sequence[str],
                                cov: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64],
                                *, level: float = 0.95, order: Sequence[tuple[str, str]] = ()
                                ) -> dict[str, tuple[float, float]] | None:
    """Profile intervals of an output-error fit whose inputs are multisines on whole periods.

    On such records the output-error criterion is, up to the transient, the sum over the input's
    lines of ``|Y_k - H(j w_k) U_k|^2`` (no other bin depends on the model): a criterion on a few
    complex points, cheap to profile.  Its weights are uniform while the remnant is coloured, so
    its curvature does not give the variance: each parameter's threshold is scaled by the ratio
    of its sandwich variance ``cov`` to the criterion's own ``(J'J)^-1`` (the adjusted profile
    likelihood; for a quadratic criterion the interval is the sandwich's Wald interval).  The
    profile starts from ``values``, the output-error estimate.

    Parameters
    ----------
    us, ys : sequence of ndarray
        Each record's input and output.
    dts : sequence of float
        Their sampling intervals (s).
    freqresp : callable
        ``freqresp(values, omega)``: the model's frequency response (delay included).
    values : dict of str to float
        The estimate (every parameter).
    free : sequence of str
        The free parameters (the order of ``cov``, ``lo``, ``hi``).
    cov : ndarray
        The sandwich covariance of the free parameters.
    lo, hi : ndarray
        Their bounds.
    level : float
        Confidence level.
    order : sequence of (str, str)
        Pairs of free parameters ``(a, b)`` with ``a >= b`` by convention (the paper's two lags).

    Returns
    -------
    dict of str to (float, float) or None
        The free parameters' intervals; None when an input is not a line spectrum or the
        criterion's curvature is singular.

    Examples
    --------
    A gain and delay from a two-line input: the model is linear in the gain, so its interval is
    the Wald interval of the covariance given (half-width 1.96 x 0.01).

    >>> t = np.arange(2000) * 0.01
    >>> u = np.sin(2 * np.pi * 3 * t / 20.0) + np.sin(2 * np.pi * 11 * t / 20.0)
    >>> y = 2 * np.sin(2 * np.pi * 3 * (t - 0.1) / 20.0) + 2 * np.sin(2 * np.pi * 11 * (t - 0.1) / 20.0)
    >>> fr = lambda v, w: v["K"] * np.exp(-1j * w * v["tau"])
    >>> ci = output_error_line_intervals([u], [y], [0.01], fr, {"K": 2.0, "tau": 0.1}, ["K", "tau"],
    ...                                  np.diag([1e-4, 1e-6]), np.array([-10.0, 0.0]), np.array([10.0, 1.0]))
    >>> round((ci["K"][1] - ci["K"][0]) / 2, 4)
    0.0196
    """
    data: list[tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.complex128]]] = []
    for u, y, dt in zip(us, ys, dts, strict=True):
        u = np.asarray(u, dtype=float)
        bins = line_bins(u)
        if bins is None:
            return None
        n = u.size
        E = np.fft.rfft(u - np.mean(u))[bins]
        Y = np.fft.rfft(np.asarray(y, dtype=float) - np.mean(y))[bins]
        w = np.asarray(2.0 * np.pi * bins / (n * dt), dtype=np.float64)
        data.append((w, np.asarray(E * math.sqrt(2.0 / n), dtype=np.complex128),
                     np.asarray(Y * math.sqrt(2.0 / n), dtype=np.complex128)))
    free = list(free)
    x = np.array([values[k] for k in free], dtype=float)

    def resid(z: NDArray[np.float64]) -> NDArray[np.float64]:
        v = dict(values, **dict(zip(free, map(float, z), strict=True)))
        parts = []
        for w, E, Y in data:
            r = Y - freqresp(v, w) * E
            parts += [r.real, r.imag]
        return np.concatenate(parts)

    r0 = resid(x)
    J = np.empty((r0.size, x.size))
    for j in range(x.size):
        h = 1e-6 * max(abs(x[j]), 1e-3)
        up, dn = x.copy(), x.copy()
        up[j] += h
        dn[j] -= h
        J[:, j] = (resid(up) - resid(dn)) / (2 * h)
    d = np.sqrt(np.maximum(np.einsum("ij,ij->j", J, J), 1e-300))
    try:
        H = np.linalg.inv((J / d).T @ (J / d)) / np.outer(d, d)
    except np.linalg.LinAlgError:
        return None
    h_ii = np.diag(H)
    v_s = np.diag(np.asarray(cov, dtype=float))
    if not (np.all(h_ii > 0) and np.all(np.isfinite(h_ii)) and np.all(v_s > 0)):
        return None
    pairs = [(free.index(a), free.index(b)) for a, b in order if a in free and b in free]
    p = profile_intervals(resid, x, lo, hi, H, level=level, ratio=v_s / h_ii, order=pairs)
    return {k: (float(p.lower[j]), float(p.upper[j])) for j, k in enumerate(free)}
