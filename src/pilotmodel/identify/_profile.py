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
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ._line_calibration import line_lr_calibration

__all__ = ["NO_PROFILE_NOTE", "LineIntervals", "ProfileIntervals", "line_bins", "line_likelihood_intervals",
           "line_remnant", "output_error_line_intervals",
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
              starts: Sequence[NDArray[np.float64]] = (), open_ends: bool = False
              ) -> tuple[float, bool, int, float]:
    """The first point outward from ``x[i]`` in direction ``d`` where the profile rises by ``thr``:
    (the point, whether the bound was reached first, refits, lowest criterion).  ``open_ends``: a
    side whose profile stays below the threshold for all ``max_steps`` steps outward is open (its
    bound, infinite or not, and reached), not the last point inside."""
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
    # an open side is called only after the march has gone far: on a plateau just below the
    # threshold the extrapolation steps are short (x1.2), so open ends add steps that at least
    # double the distance
    floor = 1.2
    for step in range(max_steps + (8 if open_ends else 0)):
        if open_ends and step >= max_steps // 2:
            floor = 2.0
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
        t = xi + span * min(max(grow * 1.05, floor), 4.0)
    else:
        if open_ends:
            return float(bound), True, refits, lowest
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
                      starts: Sequence[NDArray[np.float64]] = (), open_ends: bool = False
                      ) -> ProfileIntervals:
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
    open_ends : bool, optional
        A side whose profile stays below the threshold over all ``max_steps`` steps outward is
        reported open: its bound (infinite for an unbounded parameter) with ``at_lower`` /
        ``at_upper`` set; default False: the last point inside, not flagged.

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
                                       [np.asarray(z, dtype=float) for z in starts], open_ends)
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


def line_remnant(Y: NDArray[np.complex128], bins: NDArray[np.int64], neighbours: int = 4
                 ) -> tuple[NDArray[np.float64], int]:
    """The remnant's variance at each line from the bins next to it, and its degrees of freedom.

    In open loop the input has no power between its lines, so the output's DFT there is the
    remnant alone: the variance at line ``k`` is the mean of ``|Y_j|^2`` over the ``2 x
    neighbours`` nearest bins without a line (the mean and the Nyquist bin left out), an average
    of ``nu = 2 x (bins used)`` real squares, scaled by ``nu/(nu - 2)`` so that its inverse is an
    unbiased weight (as :func:`pilotmodel.identify.frf.measure_frf` does).

    Parameters
    ----------
    Y : ndarray of complex
        The output's DFT (every bin of ``rfft``).
    bins : ndarray of int
        The input's lines.
    neighbours : int
        Bins on each side.

    Returns
    -------
    var : ndarray
        ``E|N_k|^2`` at each line (the DFT's scale).
    nu : int
        The fewest real degrees of freedom of a line's estimate.

    Examples
    --------
    White noise of unit variance has ``E|N_k|^2 = n`` in ``rfft``'s scale:

    >>> y = np.random.default_rng(1).standard_normal(8192)
    >>> var, nu = line_remnant(np.fft.rfft(y), np.array([100, 900, 2000]), neighbours=200)
    >>> nu, bool(np.all(np.abs(var / 8192 - 1) < 0.15))
    (800, True)
    """
    Y = np.asarray(Y, dtype=complex)
    m = Y.size
    excited = np.zeros(m, dtype=bool)
    excited[np.asarray(bins, dtype=int)] = True
    excited[0] = excited[m - 1] = True
    P = np.abs(Y) ** 2
    var = np.empty(len(bins))
    nu_min = 1 << 30
    for i, k in enumerate(bins):
        nb: list[int] = []
        step = 1
        while len(nb) < 2 * neighbours and step < m:
            for j in (int(k) - step, int(k) + step):
                if 0 < j < m and not excited[j]:
                    nb.append(j)
            step += 1
        nu = 2 * len(nb)
        var[i] = float(np.mean(P[nb])) * (nu / (nu - 2.0)) if nu > 2 else math.inf
        nu_min = min(nu_min, nu)
    return var, int(nu_min)


@dataclass(frozen=True, kw_only=True, slots=True)
class LineIntervals:
    """Likelihood-ratio intervals of the weighted criterion at an input's lines.

    Attributes
    ----------
    lower, upper : dict of str to float
        Each free parameter's interval (its bound where the criterion stays within the threshold
        up to it; infinite for an unbounded parameter).
    at_lower, at_upper : dict of str to bool
        The interval is open on that side (the bound reached).
    threshold : float
        The criterion's rise that bounds the region.
    minima : int
        Local minima of the criterion within the threshold of the lowest (the region's pieces).
    refits : int
        Refinements run.
    factor : dict of str to float
        Each parameter's small-sample factor on ``threshold``
        (:func:`~pilotmodel.identify._line_calibration.line_lr_calibration`; 1 without the
        calibration): its interval is bounded by the rise ``threshold x factor``.
    """

    lower: dict[str, float]
    upper: dict[str, float]
    at_lower: dict[str, bool]
    at_upper: dict[str, bool]
    threshold: float
    minima: int
    refits: int
    factor: dict[str, float] = field(default_factory=dict)


def line_likelihood_intervals(us: Sequence[NDArray[np.float64]], ys: Sequence[NDArray[np.float64]],
                              dts: Sequence[float], structure: str, values: dict[str, float],
                              free: Sequence[str], lo: NDArray[np.float64], hi: NDArray[np.float64],
                              *, level: float = 0.95, order: Sequence[tuple[str, str]] = (),
                              neighbours: int = 4, n_seeds: int = 12, keep: int = 3, calibrate: bool = True
                              ) -> LineIntervals | None:
    """Likelihood-ratio confidence intervals of a pilot fitted to multisine inputs (open loop).

    On records whose inputs are multisines on whole periods only the output's DFT at the input's
    lines depends on the model: ``Y_k = H(j w_k) E_k + N_k``.  Each line is weighted by the
    remnant's variance there, read off the neighbouring bins (:func:`line_remnant`), so the
    criterion ``c = sum_k 2 |Y_k - H E_k|^2 / var_k`` has a known scale and ``c(theta) - min c`` is
    ``-2 ln`` of the likelihood ratio.  The confidence region is where it stays below the
    threshold ``(nu - 2)/nu F(1, nu)`` at ``level`` (``nu`` the variances' degrees of freedom: a
    line's estimated variance makes the ratio heavier-tailed than chi-square(1); 3.93 for
    ``nu = 16``, 3.84 for a known variance).  With ``calibrate`` (the default) each parameter's
    threshold is instead that of its small sample, from a parametric bootstrap at the lines
    (:func:`~pilotmodel.identify._line_calibration.line_lr_calibration`, seeded by the data):
    the linearized ratio's quantile under the lines' estimated weights (which make a parameter
    that many lines share heavier-tailed than F(1, nu) says, up to 4.48), widened by Bartlett's
    factor of the model's nonlinearity (a resonance seen at 3-4 lines).  The region can come in
    pieces: the criterion's local minima are sought from ``values`` (the time-domain estimate)
    and from the best local minima of a grid of denominators x delays (the numerator linear),
    and every minimum within a parameter's threshold of the lowest adds its profile interval
    (the hull).  A side along which the criterion never rises to the threshold is open: the
    parameter's bound, infinite when it has none.  Every interval holds ``values`` too.

    Parameters
    ----------
    us, ys : sequence of ndarray
        Each record's input and output (of unit size: the caller scales them).
    dts : sequence of float
        Their sampling intervals (s).
    structure : str
        The structure fitted.
    values : dict of str to float
        The estimate (every parameter, the data's units).
    free : sequence of str
        The free parameters (the order of ``lo``, ``hi``).
    lo, hi : ndarray
        Their bounds.
    level : float
        Confidence level.
    order : sequence of (str, str)
        Pairs of free parameters ``(a, b)`` with ``a >= b`` by convention (the paper's two lags).
    neighbours : int
        Bins on each side of a line for its remnant variance.
    n_seeds, keep : int
        The grid's local minima tried (a few evaluations each) and how many of the best of them
        are refined to convergence.
    calibrate : bool
        Each parameter's threshold from the small-sample calibration at the lowest minimum;
        False: ``(nu - 2)/nu F(1, nu)`` for every parameter.

    Returns
    -------
    LineIntervals or None
        None when an input is not a line spectrum, a variance cannot be read, or the criterion
        is not finite at ``values``.

    Examples
    --------
    A gain and delay from a three-line input, the others known, the remnant white: the intervals
    hold the truth, the gain's about 1.96 standard errors on each side.

    >>> from pilotmodel.model import get_structure
    >>> n, dt = 4096, 0.01
    >>> w = 2 * np.pi * np.arange(n // 2 + 1) / (n * dt)
    >>> U = np.zeros(w.size, complex); U[[7, 30, 110]] = n / 2
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2)
    >>> u = np.fft.irfft(U, n)
    >>> y = np.fft.irfft(m.freqresp(w) * U, n) + 0.05 * np.random.default_rng(0).standard_normal(n)
    >>> truth = {"K": 2.0, "omega_nm": 12.0, "zeta_nm": 0.3, "tau": 0.2}
    >>> ci = line_likelihood_intervals([u], [y], [dt], "gain-nm", truth, ["K", "tau"],
    ...                                np.array([-10.0, 0.0]), np.array([10.0, 1.0]))
    >>> lo, hi = ci.lower["K"], ci.upper["K"]
    >>> bool(lo < 2.0 < hi), bool(0.001 < hi - lo < 0.02), ci.minima
    (True, True, 1)
    """
    from scipy.optimize import least_squares
    from scipy.stats import f as f_dist

    from ..model import get_structure

    st = get_structure(structure)
    free = list(free)
    if not free:
        return None
    data: list[tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.complex128]]] = []
    nu = 1 << 30
    for u, y, dt in zip(us, ys, dts, strict=True):
        u = np.asarray(u, dtype=float)
        bins = line_bins(u)
        if bins is None:
            return None
        n = u.size
        E = np.fft.rfft(u - np.mean(u))
        Y = np.fft.rfft(np.asarray(y, dtype=float) - np.mean(y))
        var, nu_r = line_remnant(Y, bins, neighbours)
        if not (np.all(np.isfinite(var)) and np.all(var > 0)):
            return None
        nu = min(nu, nu_r)
        wt = np.sqrt(2.0 / var)
        data.append((np.asarray(2.0 * np.pi * bins / (n * dt), dtype=np.float64),
                     np.asarray(E[bins] * wt, dtype=np.complex128),
                     np.asarray(Y[bins] * wt, dtype=np.complex128)))
    x0 = np.array([values[k] for k in free], dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)

    def resid(z: NDArray[np.float64]) -> NDArray[np.float64]:
        v = dict(values, **dict(zip(free, map(float, z), strict=True)))
        parts = []
        for w, E, Y in data:
            r = Y - st.freqresp(v, w) * E
            parts += [r.real, r.imag]
        return np.concatenate(parts)

    def crit(z: NDArray[np.float64]) -> float:
        try:
            r = resid(z)
        except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError):
            return math.inf
        return float(r @ r) if np.all(np.isfinite(r)) else math.inf

    if not math.isfinite(crit(x0)):
        return None
    thr = float(f_dist.ppf(level, 1, nu) * (nu - 2.0) / nu) if nu > 2 else profile_threshold(level)
    refits = 0

    def refine(z0: NDArray[np.float64], nfev: int | None) -> tuple[NDArray[np.float64], float,
                                                                   NDArray[np.float64]] | None:
        nonlocal refits
        z0 = np.clip(np.where(np.isfinite(z0), z0, x0), lo, hi)
        refits += 1
        try:
            sol = least_squares(resid, z0, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=nfev,
                                ftol=1e-8, xtol=1e-8, gtol=1e-8)
        except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError):
            return None
        if not np.all(np.isfinite(sol.fun)):
            return None
        return np.asarray(sol.x, dtype=float), float(sol.fun @ sol.fun), np.asarray(sol.jac, dtype=float)

    found = [refine(x0, 200)]
    if n_seeds > 0:
        bnd = {k: (float(lo[free.index(k)]), float(hi[free.index(k)])) if k in free
               else (values[k], values[k]) for k in st.names}
        fixed = {k: float(values[k]) for k in st.names if k not in free}
        try:
            seeds = _grid_seeds(structure, np.concatenate([d[0] for d in data]),
                                np.concatenate([d[1] for d in data]), np.concatenate([d[2] for d in data]),
                                bnd, fixed, n_seeds)
        except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError, KeyError):
            seeds = []
        short = [refine(np.array([sd[k] for k in free], dtype=float), 8) for sd in seeds]
        best = sorted((s for s in short if s is not None), key=lambda s: s[1])[:keep]
        found += [refine(s[0], 200) for s in best]
    minima = [m for m in found if m is not None and math.isfinite(m[1])]
    if not minima:
        return None
    pairs = [(free.index(a), free.index(b)) for a, b in order if a in free and b in free]
    for xm, _, J in minima:         # a symmetric pair on its side (the same model): one basin, not two
        for a, b in pairs:
            if xm[a] < xm[b]:
                xm[[a, b]] = xm[[b, a]]
                J[:, [a, b]] = J[:, [b, a]]
    minima.sort(key=lambda m: m[1])
    c_star = minima[0][1]
    # each parameter's threshold: the small-sample factor of its ratio at the lowest minimum
    fac = np.ones(x0.size)
    if calibrate:
        w_all = np.concatenate([d[0] for d in data])
        e_all = np.concatenate([d[1] for d in data])
        # seeded by the data, in single precision: the same draws for the same data in any units
        # (a rescaled record differs from the original in the last bits)
        key = zlib.crc32(np.concatenate([d[2] for d in data]).astype(np.complex64).tobytes(),
                         zlib.crc32(e_all.astype(np.complex64).tobytes()))
        vm = dict(values, **dict(zip(free, map(float, minima[0][0]), strict=True)))
        fac = line_lr_calibration(structure, vm, free, w_all, e_all, lo, hi, nu if nu > 2 else None,
                                  level=level, seed=key, order=pairs) / thr
        # a factor outside the guard's range is a failed bootstrap, not a property of the data
        fac = np.where(np.isfinite(fac) & (fac >= _FACTOR_RANGE[0]) & (fac <= _FACTOR_RANGE[1]), fac, 1.0)
    thrs = thr * fac
    lower, upper = x0.copy(), x0.copy()
    at_lo = np.zeros(x0.size, dtype=bool)
    at_hi = np.zeros(x0.size, dtype=bool)
    seen: list[NDArray[np.float64]] = []
    for xm, cm, J in minima:
        if cm - c_star > float(np.max(thrs)) or any(
                np.all(np.abs(xm - z) <= 1e-3 * np.maximum(np.abs(z), 1e-3)) for z in seen):
            continue
        seen.append(xm)
        d = np.sqrt(np.maximum(np.einsum("ij,ij->j", J, J), 1e-300))
        cov = np.linalg.pinv((J / d).T @ (J / d), rcond=1e-13) / np.outer(d, d)
        others = [m[0] for m in minima if m[0] is not xm]
        p = profile_intervals(resid, xm, lo, hi, cov, order=pairs, c_min=c_star, starts=others,
                              ratio=thrs / profile_threshold(level), open_ends=True)
        refits += p.refits
        inside = cm - c_star <= thrs          # this minimum is in the region of parameter j
        lower = np.where(inside, np.minimum(lower, p.lower), lower)
        upper = np.where(inside, np.maximum(upper, p.upper), upper)
        at_lo |= inside & p.at_lower & (p.lower <= lower)
        at_hi |= inside & p.at_upper & (p.upper >= upper)
    return LineIntervals(lower={k: float(lower[j]) for j, k in enumerate(free)},
                         upper={k: float(upper[j]) for j, k in enumerate(free)},
                         at_lower={k: bool(at_lo[j]) for j, k in enumerate(free)},
                         at_upper={k: bool(at_hi[j]) for j, k in enumerate(free)},
                         threshold=thr, minima=len(seen), refits=refits,
                         factor={k: float(fac[j]) for j, k in enumerate(free)})


#: The range of a plausible small-sample factor: outside it the bootstrap failed (its refits,
#: not the criterion, went wrong) and the parameter keeps the threshold of one line, factor 1.
_FACTOR_RANGE = (0.5, 4.0)


def _grid_seeds(structure: str, w: NDArray[np.float64], E: NDArray[np.complex128], Y: NDArray[np.complex128],
                bounds: dict[str, tuple[float, float]], fixed: dict[str, float], n_seeds: int,
                per_decade: int = 12, tau_step: float = 0.01) -> list[dict[str, float]]:
    """Starts for the line criterion ``sum_k |Y_k - H E_k|^2`` (``E``, ``Y`` weighted): a grid of
    denominators (the structure's grid axes; ``paper`` its two lags) x delays, the numerator by
    linear least squares, and the ``n_seeds`` best local minima of that lattice (the closed-loop
    line fit seeds its own criterion with it too).  The paper's lag axes span their bounds within
    [1e-3, 20] s."""
    from ..model import get_structure
    from ._general import _axes, _den, _n_num, _values

    st = get_structure(structure)
    s = 1j * w
    if structure == "paper":
        axes = [(k, np.array([fixed[k]]) if k in fixed else np.geomspace(max(bounds[k][0], 1e-3),
                                                                         min(bounds[k][1], 20.0), 13))
                for k in ("T1", "T2")]
        m = 2
    else:
        axes = _axes(structure, bounds, fixed, per_decade)
        m = _n_num(structure)
    mesh = np.meshgrid(*[a for _, a in axes], indexing="ij")
    grid = [dict(zip([k for k, _ in axes], map(float, row), strict=True))
            for row in np.stack([x.ravel() for x in mesh], axis=-1)]
    dens = ([np.polymul([g["T1"], 1.0], [g["T2"], 1.0]) for g in grid] if structure == "paper"
            else [_den(structure, g) for g in grid])
    tlo, thi = bounds["tau"]
    taus = (np.array([fixed["tau"]]) if "tau" in fixed
            else np.arange(max(tlo, 0.0), min(thi, 1.0) + 1e-9, tau_step))
    D = np.stack([np.polyval(d, s) for d in dens])                                  # (G, K)
    basis = (s[None, :, None] ** np.arange(m)[None, None, :]) / D[:, :, None]      # (G, K, m)
    ph = np.exp(-np.outer(taus, s))                                                # (T, K)
    b = np.concatenate([Y.real, Y.imag])
    cost = np.empty((len(dens), taus.size))
    coef = np.empty((len(dens), taus.size, m))
    step = max(1, int(2e6 // (taus.size * w.size * m)))
    for g0 in range(0, len(dens), step):
        A = basis[g0:g0 + step, None] * (ph * E)[None, :, :, None]                  # (g, T, K, m)
        Ar = np.concatenate([A.real, A.imag], axis=2)
        G = np.einsum("gtki,gtkj->gtij", Ar, Ar)
        rhs = np.einsum("gtki,k->gti", Ar, b)
        dg = np.sqrt(np.maximum(np.einsum("gtii->gti", G), 1e-300))
        Gn = G / dg[..., :, None] / dg[..., None, :] + 1e-12 * np.eye(m)
        c = np.linalg.solve(Gn, (rhs / dg)[..., None])[..., 0] / dg
        coef[g0:g0 + step] = c
        cost[g0:g0 + step] = float(b @ b) - np.einsum("gti,gti->gt", rhs, c)
    lat = cost.reshape(*[a.size for _, a in axes], taus.size)
    loc = np.ones(lat.shape, dtype=bool)
    for ax in range(lat.ndim):
        pad = np.pad(lat, [(1, 1) if i == ax else (0, 0) for i in range(lat.ndim)], constant_values=np.inf)
        sl = [slice(None)] * lat.ndim
        sl[ax] = slice(0, -2)
        loc &= lat <= pad[tuple(sl)]
        sl[ax] = slice(2, None)
        loc &= lat <= pad[tuple(sl)]
    flat = np.flatnonzero(loc.ravel())
    out = []
    for f in flat[np.argsort(lat.ravel()[flat])][:n_seeds]:
        gi, ti = divmod(int(f), taus.size)
        c = coef[gi, ti]
        if structure == "paper":
            v = {"K": float(c[0]), **grid[gi], "T3": float(c[1] / c[0]) if c[0] else 1.0}
        else:
            v = _values(structure, grid[gi], np.asarray(c))
        v["tau"] = float(taus[ti])
        v.update(fixed)
        out.append({k: float(v[k]) for k in st.names})
    return out
