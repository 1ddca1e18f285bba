"""Closed-loop maximum likelihood for the paper's pilot, with a closed-loop parametric bootstrap.

The loop of the pilot response test: the pilot's input is the altitude error
``u = c r + P[y]`` (``r`` the instructor's events, ``P`` the aircraft from the yoke to the
scaled altitude error, deterministic: the simulated aircraft has no noise of its own), and its
output ``y = F[u] + n`` (``F`` the pilot, ``n`` the remnant).  Because ``F`` has a delay and
``u`` depends on the past of ``y`` only through ``P``, the likelihood of the record given ``r``
factorizes into the prediction errors of ``y`` given the past, whatever ``P`` is:

* **the estimate** is the direct prediction-error (maximum-likelihood) fit with an AR model of
  the remnant, ``A(q) (y - F[u]) = e`` white: the exact first-order-hold response of ``F`` with
  its fractional delay (:mod:`pilotmodel.identify._kernel`), the numerator eliminated linearly
  (variable projection), the denominator, delay and AR coefficients refined jointly;
  consistent in closed loop because the remnant's spectrum is inside the noise model
  (Forssell & Ljung, Automatica 35(7), 1999), and efficient because it uses the excitation the
  remnant itself puts into the loop (one altitude drop carries little else);
* **the intervals** come from a parametric bootstrap *in closed loop*: the aircraft ``P`` is
  identified from the yoke to the altitude error (an open-loop, noise-free problem), the loop
  ``F_hat``-``P_hat`` is re-flown with the external signal and new remnant drawn from the
  fitted AR model, and every replicate is refitted.  Wald intervals from the curvature assume
  a likelihood quadratic over the interval, which the T2-delay and T1-T3 ridges of one drop
  are not; the re-flown loop reproduces the feedback that correlates input and remnant, so
  the spread of the refits is the estimator's own (Efron & Tibshirani, *An Introduction to the
  Bootstrap*, 1993, ch. 6 and 13).  Percentile intervals of the refits (invariant under the
  parametrization), their ends read at the Weibull plotting positions so that each tail holds
  2.5 % on average with 60 refits (numpy's default reading gives a 92 % interval there); the
  draws are keyed by the records, so two recordings never share their Monte Carlo error.
  Measured on the development trials of BENCHMARKS.md (closed loop) and kept over the two
  corrections the same refits allow: the bootstrap's bias correction
  ``2 theta_hat - median(theta*)`` with the basic interval covered T2 in 36-62 % at remnant
  0.1-0.2 (the refits' spread about the estimate is skewed by the T1 = T2 boundary, so its
  mirror image misses), and moved T1's median the wrong way (the re-flown loops' bias at the
  estimate is not the estimator's bias at the truth along the lag ridges); the bias-corrected
  (BC) percentile interval covered T1 in 87 % at 0.1 and T2 in 75 % at 0.2;
* **the search** is global in both: the fit refines the coarse grid's best points, then checks a
  finer grid at its own AR model for a better basin (:func:`_global_check`); every refit is
  checked against the point that generated its record, whose criterion bounds the refit's
  optimum, and refitted from it when it ended above (:func:`refit_replicate`).  Without them the
  fit stopped in a worse basin on 5 of 80 trials at remnant 0.2, and 1.5 % of the refits there
  (0.5 % at 0.1), in the tails of the delay.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import lfilter

from ..errors import ConvergenceError, DataError
from ..progress import Progress
from ._kernel import delayed_lag_at, lag_response, separated, split_delay

__all__ = ["LoopLike", "PaperML", "bootstrap_intervals", "fit_paper_ml", "generating_cost", "paper_response",
           "percentile_interval", "refit_replicate", "reflown_loop", "wald_covariance"]

NAMES = ("K", "T1", "T2", "T3", "tau")


def _delayed_lag(u: NDArray[np.float64], T: float, dt: float, shift: int, theta: float
                 ) -> NDArray[np.float64]:
    """Response of 1/(T s + 1) to the piecewise-linear ``u`` from rest, read at ``t_n - tau``."""
    return delayed_lag_at(lag_response(T, u, dt), u, T, dt, shift, theta)


def paper_response(u: NDArray[np.float64], dt: float, T1: float, T2: float, tau: float
                   ) -> NDArray[np.float64]:
    """Regressors ``[z1, z2]`` with ``F[u] = p1 z1 + p2 z2`` (exact FOH, fractional delay).

    ``p1 = K (T1 - T3)/(T1 - T2)``, ``p2 = K (T3 - T2)/(T1 - T2)``, so ``K = p1 + p2`` and
    ``K T3 = p1 T2 + p2 T1``.

    Examples
    --------
    >>> import pilotmodel as pm
    >>> t = np.arange(500) * 0.02
    >>> u = np.sin(t)
    >>> Z = paper_response(u, 0.02, 0.7, 0.2, 0.3)
    >>> p = pm.PilotParams(K=1.0, T1=0.7, T2=0.2, T3=1.3, tau=0.3)
    >>> y = pm.simulate(p, t, u).y
    >>> bool(np.allclose(Z @ [(0.7 - 1.3) / 0.5, (1.3 - 0.2) / 0.5], y, atol=1e-10))
    True
    """
    a, b = separated(T1, T2)
    shift, theta = split_delay(tau, dt)
    return np.column_stack([_delayed_lag(u, a, dt, shift, theta), _delayed_lag(u, b, dt, shift, theta)])


@dataclass(frozen=True, slots=True)
class PaperML:
    """The maximum-likelihood estimate on one or several records.

    Attributes
    ----------
    values : dict of str to float
        K, T1, T2, T3, tau (T1 >= T2).
    ar : ndarray
        AR coefficients ``[1, a1, ..., ap]`` of the remnant (one set, shared).
    sigma2 : float
        Innovation variance.
    residuals : list of ndarray
        ``y - F[u]`` per record.
    cost : float
        Sum of squared innovations.
    n_samples : int
    data_key : int
        A checksum of the records (CRC-32 of their samples): :func:`bootstrap_intervals` seeds
        its draws with it, so different records get independent re-flown loops and the same
        records the same ones.
    """

    values: dict[str, float]
    ar: NDArray[np.float64]
    sigma2: float
    residuals: list[NDArray[np.float64]]
    cost: float
    n_samples: int
    data_key: int = 0

    def theta(self) -> NDArray[np.float64]:
        return np.array([self.values[k] for k in NAMES])


def _innov(x: NDArray[np.float64], ar: NDArray[np.float64]) -> NDArray[np.float64]:
    """``A(q) x`` from the (p+1)-th sample on (the conditional likelihood's innovations)."""
    p = ar.size - 1
    n = x.size
    out = x[p:].copy()
    for i in range(1, p + 1):
        out += ar[i] * x[p - i:n - i]
    return out


class _Problem:
    """Variable projection: nonlinear (log T1, log T2, tau, AR), linear numerator (p1, p2)."""

    def __init__(self, data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float,
                 ar_order: int) -> None:
        self.data, self.dt, self.p = data, dt, ar_order

    def split(self, x: NDArray[np.float64]) -> tuple[float, float, float, NDArray[np.float64]]:
        ar = np.empty(x.size - 2)
        ar[0] = 1.0
        ar[1:] = x[3:]
        return math.exp(float(x[0])), math.exp(float(x[1])), float(x[2]), ar

    def solve(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                     list[NDArray[np.float64]]]:
        T1, T2, tau, ar = self.split(x)
        a, b = separated(T1, T2)
        shift, theta = split_delay(tau, self.dt)
        zs, ys, Zraw = [], [], []
        for u, y in self.data:
            z1 = _delayed_lag(u, a, self.dt, shift, theta)
            z2 = _delayed_lag(u, b, self.dt, shift, theta)
            Zraw.append((z1, z2))
            zs.append((_innov(z1, ar), _innov(z2, ar)))
            ys.append(_innov(y, ar))
        if len(zs) == 1:
            w1, w2 = zs[0]
            yy = ys[0]
        else:
            w1 = np.concatenate([z[0] for z in zs])
            w2 = np.concatenate([z[1] for z in zs])
            yy = np.concatenate(ys)
        g11, g12, g22 = float(w1 @ w1), float(w1 @ w2), float(w2 @ w2)
        h1, h2 = float(w1 @ yy), float(w2 @ yy)
        det = g11 * g22 - g12 * g12
        if not det > 1e-14 * (g11 * g22 + 1e-300):
            pcoef = np.zeros(2)
        else:
            pcoef = np.array([(g22 * h1 - g12 * h2) / det, (g11 * h2 - g12 * h1) / det])
        return yy - pcoef[0] * w1 - pcoef[1] * w2, pcoef, [np.column_stack(z) for z in Zraw]

    def residual(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.solve(x)[0]


def _values(T1: float, T2: float, tau: float, pc: NDArray[np.float64]) -> dict[str, float]:
    a, b = separated(T1, T2)
    K = float(pc[0] + pc[1])
    T3 = float((pc[0] * b + pc[1] * a) / K) if K != 0.0 else float("nan")
    if T2 > T1:
        T1, T2 = T2, T1
    return {"K": K, "T1": T1, "T2": T2, "T3": T3, "tau": tau}


def _grid_costs(data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float, T1: float,
                T2: float, taus: NDArray[np.float64], ar: NDArray[np.float64]) -> NDArray[np.float64]:
    """Innovation sums of squares (numerator eliminated) for one lag pair at every delay in ``taus``:
    the lag responses are computed once and read at each delay (as :func:`paper_response`)."""
    a, b = separated(T1, T2)
    G = np.zeros((taus.size, 3, 3))
    for u, y in data:
        n = u.size
        rows = []
        for T in (a, b):
            x = lag_response(T, u, dt)
            Z = np.zeros((taus.size, n))
            for i, tau in enumerate(taus):
                Z[i] = delayed_lag_at(x, u, T, dt, *split_delay(float(tau), dt))
            rows.append(Z)
        p = ar.size - 1
        W = [R[:, p:].copy() for R in rows]
        yy = y[p:].copy()
        for j in range(1, p + 1):
            for R, Wr in zip(rows, W, strict=True):
                Wr += ar[j] * R[:, p - j:n - j]
            yy += ar[j] * y[p - j:n - j]
        w1, w2 = W
        G[:, 0, 0] += np.einsum("ij,ij->i", w1, w1)
        G[:, 0, 1] += np.einsum("ij,ij->i", w1, w2)
        G[:, 1, 1] += np.einsum("ij,ij->i", w2, w2)
        G[:, 0, 2] += w1 @ yy
        G[:, 1, 2] += w2 @ yy
        G[:, 2, 2] += yy @ yy
    g11, g12, g22, h1, h2, yy2 = G[:, 0, 0], G[:, 0, 1], G[:, 1, 1], G[:, 0, 2], G[:, 1, 2], G[:, 2, 2]
    det = g11 * g22 - g12 * g12
    ok = det > 1e-14 * (g11 * g22 + 1e-300)
    safe = np.where(ok, det, 1.0)
    fit_ = np.where(ok, (g22 * h1 * h1 - 2 * g12 * h1 * h2 + g11 * h2 * h2) / safe, 0.0)
    return np.asarray(yy2 - fit_)


def fit_paper_ml(data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float, *,
                 ar_order: int = 1, start: dict[str, float] | None = None,
                 tau_max: float | None = None, quick: bool = False,
                 search: bool = False) -> PaperML:
    """Maximum-likelihood (prediction-error) fit of the paper's pilot with an AR remnant.

    Parameters
    ----------
    data : list of (u, y)
        The records (input, output), sampled every ``dt``, from rest at the first sample.
    dt : float
    ar_order : int
        Order of the remnant's AR model (1: first-order coloured remnant).
    start : dict, optional
        Start values (K, T1, T2, T3, tau); without them a coarse grid over T1, T2, tau with the
        numerator eliminated finds the basin.
    quick : bool
        Looser tolerances (refits of the bootstrap).
    search : bool
        With ``start``: also refine from the two best points of a coarse grid around its delay
        (the other basins of the lag-delay ridge), so that a refit is as global as the fit.
    tau_max : float, optional
        Largest delay searched (default: a fifth of the shortest record, at most 2 s).

    Examples
    --------
    >>> import pilotmodel as pm
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(3000) * 0.02
    >>> u = np.cumsum(rng.standard_normal(3000)) * 0.02
    >>> p = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> y = pm.simulate(p, t, u).y + lfilter([0.01], [1.0, -0.8], rng.standard_normal(3000))
    >>> est = fit_paper_ml([(u, y)], 0.02)
    >>> round(est.values["T3"], 1), round(est.values["tau"], 2), round(float(-est.ar[1]), 1)
    (1.4, 0.67, 0.8)
    """
    n_min = min(u.size for u, _ in data)
    tmax = tau_max if tau_max is not None else min(2.0, 0.2 * n_min * dt)
    prob = _Problem(data, dt, ar_order)
    lo = np.r_[math.log(dt / 4), math.log(dt / 4), 0.0, -np.full(ar_order, 0.999)]
    hi = np.r_[math.log(50.0), math.log(50.0), tmax, np.full(ar_order, 0.999)]
    if ar_order > 1:
        lo[3:], hi[3:] = -3.0, 3.0
    starts: list[NDArray[np.float64]] = []
    if start is not None:
        starts.append(np.r_[math.log(max(start["T1"], dt)), math.log(max(start["T2"], dt / 2)),
                            min(max(start["tau"], 0.0), tmax), np.zeros(ar_order)])
    if start is None or search:
        # coarse grid with a fixed AR(1) coefficient 0.8 (coloured remnant), best ones refined;
        # with a start, a grid around its delay finds the other basins of the ridge
        a0 = np.r_[-0.8, np.zeros(ar_order - 1)]
        pairs = [(T1, T2) for T1 in (0.1, 0.3, 0.7, 1.5, 3.0) for T2 in (0.03, 0.1, 0.2, 0.4) if T2 < T1]
        if start is None:
            taus = np.arange(0.05, tmax, 0.1)
        else:
            taus = np.unique(np.clip(start["tau"] + np.arange(-0.3, 0.31, 0.1), 0.0, tmax))
        grid = []
        for T1, T2 in pairs:
            for tau, c in zip(taus, _grid_costs(data, dt, T1, T2, taus, np.r_[1.0, a0]), strict=True):
                grid.append((float(c), np.r_[math.log(T1), math.log(T2), tau, a0]))
        grid.sort(key=lambda g: g[0])
        starts += [g[1] for g in grid[:2 if quick or start is not None else 3]]
    def refine(x0: NDArray[np.float64]) -> Any:
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        if quick:       # a refit from a nearby start (the bootstrap): MINPACK's LM, no bounds
            sol = least_squares(lambda x: prob.residual(np.minimum(np.maximum(x, lo), hi)), x0, method="lm",
                                x_scale=np.r_[0.5, 0.5, 0.05, np.full(ar_order, 0.1)],
                                diff_step=1e-6, xtol=1e-6, ftol=1e-8, max_nfev=60)
            sol.x = np.clip(sol.x, lo, hi)
            return sol
        return least_squares(prob.residual, x0, bounds=(lo, hi),
                             x_scale=np.r_[0.5, 0.5, 0.05, np.full(ar_order, 0.1)],
                             diff_step=1e-6, xtol=1e-8, ftol=1e-10, max_nfev=200)

    best: Any = None
    for x0 in starts:
        sol = refine(x0)
        if best is None or sol.cost < best.cost:
            best = sol
    if best is not None and start is None and not quick and np.all(np.isfinite(best.x)):
        x1 = _global_check(data, dt, prob.split(best.x)[3], 2.0 * float(best.cost), tmax)
        if x1 is not None:
            sol = refine(x1)
            if sol.cost < best.cost:
                best = sol
    if best is None or not np.all(np.isfinite(best.x)):
        raise ConvergenceError("the closed-loop maximum-likelihood fit did not converge")
    r, pc, Zraw = prob.solve(best.x)
    T1, T2, tau, ar = prob.split(best.x)
    res = [y - Z @ pc for (u, y), Z in zip(data, Zraw, strict=True)]
    n = int(r.size)
    key = 0
    for u, y in data:
        key = zlib.crc32(np.ascontiguousarray(y, dtype=np.float64).tobytes(),
                         zlib.crc32(np.ascontiguousarray(u, dtype=np.float64).tobytes(), key))
    return PaperML(values=_values(T1, T2, tau, pc), ar=ar, sigma2=float(r @ r) / n, residuals=res,
                   cost=float(r @ r), n_samples=n, data_key=key)


#: The global check's grid (the full fit): lag pairs and a delay step of one sample at 50 Hz.
CHECK_T1 = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.2, 3.0, 5.0)
CHECK_T2 = (0.02, 0.05, 0.1, 0.2, 0.3, 0.45)
CHECK_STEP = 0.02


def _global_check(data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float,
                  ar: NDArray[np.float64], cost: float, tmax: float) -> NDArray[np.float64] | None:
    """A start in a better basin than a refined optimum (sum of squares ``cost``, AR model ``ar``),
    or None.

    The criterion on a finer grid (51 lag pairs, the delay every 20 ms), the numerator eliminated and
    the AR model the optimum's own: where a grid point is lower than the optimum, the coarse grid's
    refinements all ended in a worse basin (measured on the benchmark's trials at remnant 0.2: 5 of 80,
    by up to 7 in twice the log-likelihood; none at 0.05 and 0.1 in 40 each), and the fit is refined
    once more from that point.
    """
    taus = np.arange(0.0, tmax, CHECK_STEP)
    lowest, where = cost, None
    for T1 in CHECK_T1:
        for T2 in CHECK_T2:
            if T2 >= T1:
                continue
            c = _grid_costs(data, dt, T1, T2, taus, ar)
            k = int(np.argmin(c))
            if c[k] < lowest * (1.0 - 1e-9):
                lowest, where = float(c[k]), (T1, T2, float(taus[k]))
    if where is None:
        return None
    return np.r_[math.log(where[0]), math.log(where[1]), where[2], ar[1:]]


class LoopLike(Protocol):
    """The loop from the pilot's output back to its input, ``u = c r + P[y]``: ``c`` the input
    per unit of the external signal, ``P = b/a`` in ``z^-1`` with ``b[0] = 0``."""

    c: float
    b: NDArray[np.float64]
    a: NDArray[np.float64]


def _conv(h: NDArray[np.float64], X: NDArray[np.float64]) -> NDArray[np.float64]:
    """Causal convolution of every column of ``X`` with ``h``, truncated to ``len(h)`` rows."""
    n = h.size
    m = 1 << int(2 * n - 1).bit_length()
    H = np.fft.rfft(h, m)
    return np.asarray(np.fft.irfft(H[:, None] * np.fft.rfft(X, m, axis=0), m, axis=0)[:n], dtype=np.float64)


def reflown_loop(values: dict[str, float], loop: LoopLike, r: NDArray[np.float64],
                 noise: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The loop re-flown: ``u = c r + P[y]``, ``y = F[u] + n`` for each column of ``noise``.

    Returns ``(U, Y)``, shape (n, draws).  Exact for the linear loop: ``(I - P F) u = c r + P n``
    with ``(I - P F)^-1`` the causal inverse series of the loop's impulse response.

    Examples
    --------
    A loop with no feedback (``P = 0``) returns ``u = c r`` and ``y = F[c r] + n``:

    >>> class L:
    ...     c, b, a = 2.0, np.array([0.0, 0.0]), np.array([1.0, 0.0])
    >>> r = np.r_[np.zeros(10), np.ones(90)]
    >>> v = {"K": 1.0, "T1": 0.5, "T2": 0.1, "T3": 0.3, "tau": 0.05}
    >>> U, Y = reflown_loop(v, L, r, np.zeros((100, 1)), 0.01)
    >>> bool(np.allclose(U[:, 0], 2 * r))
    True
    """
    n = r.size
    d = np.zeros(n + 1)
    d[1] = 1.0                              # a full hat at the second sample, then shifted back
    Z = paper_response(d, dt, values["T1"], values["T2"], values["tau"])
    T1, T2, T3, K = values["T1"], values["T2"], values["T3"], values["K"]
    a_, b_ = separated(T1, T2)
    pc = np.array([K * (a_ - T3) / (a_ - b_), K * (T3 - b_) / (a_ - b_)])
    g = (Z @ pc)[1:]                         # F's response to a unit hat at sample 0
    ell = lfilter(loop.b, loop.a, g)         # the loop P F (ell[0] = 0: strictly proper)
    den = -ell
    den[0] = 1.0
    imp = np.zeros(n)
    imp[0] = 1.0
    S = lfilter([1.0], den, imp)             # (I - P F)^-1 as a causal series
    rhs = loop.c * r[:, None] + lfilter(loop.b, loop.a, noise, axis=0)
    U = _conv(S, rhs)
    Y = _conv(g, U) + noise
    return U, Y


def bootstrap_intervals(est: PaperML, recs: Sequence[tuple[NDArray[np.float64], int]],
                        loops: Sequence[LoopLike], dt: float, *, draws: int = 100, seed: int = 0,
                        ar_order: int = 1, level: float = 0.95,
                        progress: Progress | None = None
                        ) -> tuple[dict[str, tuple[float, float]], NDArray[np.float64], int]:
    """Percentile intervals from re-flying the loop ``F_hat``-``P_hat`` with new remnant.

    ``recs``: (r, n_samples) per record (the external signal); ``loops``: the identified loop per
    record.  The remnant is drawn from the fitted AR model (Gaussian innovations of the fitted
    variance, stationary start), from a stream keyed by ``seed`` and the records
    (``est.data_key``): reproducible for the same records, independent between recordings.  The
    intervals are :func:`percentile_interval` of the refits.  ``progress(done, draws, message)``
    after each refit.  Returns ``(ci, draws_matrix, failures)``.

    Examples
    --------
    A loop with no feedback (``P = 0``) and an input that is the external signal itself:

    >>> import pilotmodel as pm
    >>> class L:
    ...     c, b, a = 1.0, np.array([0.0, 0.0]), np.array([1.0, 0.0])
    >>> t = np.arange(1500) * 0.02
    >>> r = np.where(t > 2.0, 1.0, 0.0) + np.where(t > 15.0, -1.0, 0.0)
    >>> p = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> e = np.random.default_rng(2).standard_normal(1500)
    >>> y = pm.simulate(p, t, r).y + lfilter([0.005], [1.0, -0.8], e)
    >>> est = fit_paper_ml([(r, y)], 0.02)
    >>> ci, D, fails = bootstrap_intervals(est, [(r, 1500)], [L], 0.02, draws=20)
    >>> D.shape, fails, bool(ci["tau"][0] < 0.66667 < ci["tau"][1])
    ((20, 5), 0, True)
    """
    th = est.values
    # the draws are keyed by the seed and the records: two recordings never share their re-flown
    # loops (with one stream for all, every recording's interval would carry the same Monte Carlo
    # error, and their coverage would fail or hold together)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(est.data_key,)))
    sd = math.sqrt(est.sigma2)
    burn = 500
    sims = []
    for (r, _n), lm in zip(recs, loops, strict=True):
        e = rng.standard_normal((r.size + burn, draws)) * sd
        noise = lfilter([1.0], est.ar, e, axis=0)[burn:]
        sims.append(reflown_loop(th, lm, r, noise, dt))
    out = []
    fails = 0
    for j in range(draws):
        data = [(U[:, j], Y[:, j]) for U, Y in sims]
        try:
            b, _ = refit_replicate(data, dt, th, est.ar, ar_order=ar_order)
        except (ConvergenceError, DataError, np.linalg.LinAlgError, ValueError):
            fails += 1
            continue
        finally:
            if progress is not None:
                progress(j + 1, draws, "re-flown loops refitted")
        out.append(b.theta())
    D = np.array(out)
    if D.shape[0] < max(10, draws // 2):
        raise ConvergenceError(f"the closed-loop bootstrap failed in {fails} of {draws} draws")
    return percentile_interval(D, level), D, fails


def refit_replicate(data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float,
                    values: dict[str, float], ar: NDArray[np.float64], *, ar_order: int = 1
                    ) -> tuple[PaperML, bool]:
    """One refit of the bootstrap: the fit's global search (``quick``), checked against the
    parameters that generated the record.

    The re-flown record was drawn from ``values`` (K, T1, T2, T3, tau) with the AR remnant ``ar``:
    that point's innovation sum of squares bounds the refit's optimum from above.  A refit that
    ends above it stopped in a worse basin (measured: 5 of 540 refits at remnant 0.2, all in the
    delay's upper tail); it is refitted from the generating point and the better of the two
    kept.  Returns ``(refit, restarted)``.

    Examples
    --------
    >>> import pilotmodel as pm
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(3000) * 0.02
    >>> u = np.cumsum(rng.standard_normal(3000)) * 0.02
    >>> v = {"K": 0.7333, "T1": 0.7, "T2": 0.2, "T3": 1.3667, "tau": 0.66667}
    >>> y = pm.simulate(pm.PilotParams(**v), t, u).y + lfilter([0.01], [1.0, -0.8], rng.standard_normal(3000))
    >>> b, restarted = refit_replicate([(u, y)], 0.02, v, np.array([1.0, -0.8]))
    >>> restarted, bool(b.cost <= generating_cost([(u, y)], 0.02, v, np.array([1.0, -0.8])))
    (False, True)
    """
    b = fit_paper_ml(data, dt, ar_order=ar_order, quick=True)
    if ar.size - 1 != ar_order:
        return b, False
    bound = generating_cost(data, dt, values, ar)
    if b.cost <= bound * (1.0 + 1e-9):
        return b, False
    again = fit_paper_ml(data, dt, ar_order=ar_order, start=values, quick=True)
    return (again if again.cost < b.cost else b), True


def generating_cost(data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float,
                    values: dict[str, float], ar: NDArray[np.float64]) -> float:
    """Innovation sum of squares of the records at the parameters ``values`` and AR model ``ar``
    (the criterion :func:`fit_paper_ml` minimizes, evaluated at one point)."""
    r = _full_residual(data, dt, np.r_[[values[k] for k in NAMES], ar[1:]], ar.size - 1)
    return float(r @ r)


def percentile_interval(D: NDArray[np.float64], level: float = 0.95) -> dict[str, tuple[float, float]]:
    """Percentile interval of each parameter from the refits ``D`` (draws x (K, T1, T2, T3, tau)).

    The ends are read at the Weibull plotting positions (Hyndman & Fan 1996, type 6): the
    ``k``-th smallest of ``B`` draws has ``E[F(X_(k))] = k/(B + 1)``, so the end for the tail
    ``q`` is the order statistic ``q (B + 1)`` (interpolated) and each tail holds ``q`` on average.
    The usual default (type 7, numpy's ``linear``) reads the 2.5 % end of 60 draws at order 2.475:
    ``E[F] = 2.475/61 = 4.1 %`` per tail, a 91.9 % interval for a nominal 95 %.

    Examples
    --------
    A new draw from the law of the refits falls inside the interval of 60 draws in 95 % of
    repetitions (type 7: 92 %):

    >>> rng = np.random.default_rng(0)
    >>> X = rng.standard_normal((4000, 61, 5))
    >>> inside = [percentile_interval(x[:60])["K"] for x in X]
    >>> share = np.mean([lo <= x[60, 0] <= hi for (lo, hi), x in zip(inside, X)])
    >>> bool(0.94 < share < 0.97)
    True
    """
    q = (1.0 - level) / 2.0
    lo = np.quantile(D, q, axis=0, method="weibull")
    hi = np.quantile(D, 1.0 - q, axis=0, method="weibull")
    return {k: (float(lo[i]), float(hi[i])) for i, k in enumerate(NAMES)}


def _full_residual(data: list[tuple[NDArray[np.float64], NDArray[np.float64]]], dt: float,
                   th: NDArray[np.float64], ar_order: int) -> NDArray[np.float64]:
    K, T1, T2, T3, tau = (float(v) for v in th[:5])
    ar = np.r_[1.0, th[5:5 + ar_order]]
    a, b = separated(T1, T2)
    pc = np.array([K * (a - T3) / (a - b), K * (T3 - b) / (a - b)])
    out = []
    for u, y in data:
        Z = paper_response(u, dt, T1, T2, max(tau, 0.0))
        out.append(_innov(y - Z @ pc, ar))
    return np.concatenate(out)


def wald_covariance(est: PaperML, data: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
                    dt: float) -> NDArray[np.float64]:
    """Covariance of (K, T1, T2, T3, tau) from the Gauss-Newton information at the estimate
    (central differences of the innovations; the AR coefficients estimated alongside).

    For comparison only: over one altitude drop these Wald intervals cover the delay too rarely
    (see BENCHMARKS.md, closed loop); :func:`bootstrap_intervals` gives the fit's intervals.

    Examples
    --------
    >>> import pilotmodel as pm
    >>> t = np.arange(3000) * 0.02
    >>> u = np.sin(0.5 * t) + np.sin(2.1 * t)
    >>> p = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> y = pm.simulate(p, t, u).y + 0.01 * np.random.default_rng(0).standard_normal(3000)
    >>> est = fit_paper_ml([(u, y)], 0.02)
    >>> sd = np.sqrt(np.diag(wald_covariance(est, [(u, y)], 0.02)))
    >>> bool(abs(est.values["tau"] - 0.66667) < 3 * sd[4] < 0.02)
    True
    """
    p = est.ar.size - 1
    th = np.r_[est.theta(), est.ar[1:]]
    steps = np.r_[1e-5 * np.maximum(np.abs(th[:5]), 1e-3), np.full(p, 1e-5)]
    cols = []
    for i, h in enumerate(steps):
        e = np.zeros_like(th)
        e[i] = h
        cols.append((_full_residual(data, dt, th + e, p) - _full_residual(data, dt, th - e, p)) / (2 * h))
    J = np.column_stack(cols)
    cov = est.sigma2 * np.linalg.pinv(J.T @ J)
    return np.asarray(cov[:5, :5])
