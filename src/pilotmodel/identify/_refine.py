"""Joint local refinement of every free parameter (output error, exact simulation).

Parameters: the shared ``K, T1, T2, T3, tau`` (those not fixed) followed by each
recording's nuisance parameters (output offset; free-response coefficients when the
initial state is estimated, else the input offset).  The Jacobian is analytic in K, T3,
tau and the nuisance parameters (d/dtau of a delayed lag is ``-(v(t - tau) - z)/T``) and a
central difference in T1, T2.  Solved with ``scipy.optimize.least_squares`` (trust-region
reflective, bounds).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import lfilter

from ._kernel import delayed_input, delayed_lag, delayed_lag_dT, lag_response, lag_response_dT, separated
from ._prep import Prepared

__all__ = ["NAMES", "Layout", "Refined", "evaluate", "refine"]

NAMES = ("K", "T1", "T2", "T3", "tau")


@dataclass(frozen=True, kw_only=True, slots=True)
class Layout:
    """Which shared parameters are free, and where each recording's nuisance sits."""

    free: tuple[str, ...]
    fixed: Mapping[str, float]
    starts: tuple[int, ...]       # index of each recording's first nuisance parameter
    sizes: tuple[int, ...]

    @property
    def n(self) -> int:
        return len(self.free) + sum(self.sizes)

    @classmethod
    def build(cls, preps: Sequence[Prepared], fixed: Mapping[str, float]) -> Layout:
        free = tuple(k for k in NAMES if k not in fixed)
        starts, sizes, at = [], [], len(free)
        for p in preps:
            starts.append(at)
            sizes.append(len(p.nuisance_names))
            at += sizes[-1]
        return cls(free=free, fixed=dict(fixed), starts=tuple(starts), sizes=tuple(sizes))

    def shared(self, x: NDArray[np.float64]) -> dict[str, float]:
        out = dict(self.fixed)
        out.update({k: float(x[i]) for i, k in enumerate(self.free)})
        return out

    def nuisance(self, x: NDArray[np.float64], r: int) -> NDArray[np.float64]:
        return x[self.starts[r]: self.starts[r] + self.sizes[r]]


class _Memo:
    """Lag responses and exponentials of one evaluation, reused across the finite differences."""

    def __init__(self, p: Prepared, tau: float) -> None:
        self.p, self.tau = p, tau
        self.z: dict[tuple[float, bool], NDArray[np.float64]] = {}
        self.x: dict[float, NDArray[np.float64]] = {}      # the undelayed lag states of the input
        self.e: dict[float, NDArray[np.float64]] = {}
        self._ones: NDArray[np.float64] | None = None

    def lag(self, T: float, ones: bool = False) -> NDArray[np.float64]:
        key = (T, ones)
        if key not in self.z:
            if ones:
                if self._ones is None:
                    self._ones = np.ones(self.p.n)
                v = self._ones
            else:
                v = self.p.v
            x = lag_response(T, v, self.p.dt)
            if not ones:
                self.x[T] = x
            self.z[key] = delayed_lag(x, v, T, self.p.dt, self.tau)
        return self.z[key]

    def dlag(self, T: float) -> NDArray[np.float64]:
        """d/dT of :meth:`lag` (the input's), in closed form (:func:`._kernel.lag_response_dT`)."""
        self.lag(T)
        p = self.p
        x = self.x[T]
        return delayed_lag_dT(x, lag_response_dT(T, p.v, p.dt, x), p.v, T, p.dt, self.tau)

    def dfree(self, T1: float, T2: float, which: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """d/dT1 (``which`` "T1") or d/dT2 of :meth:`free` (away from its series branch)."""
        t = self.p.t_rel
        e1, e2 = self.exp(T1), self.exp(T2)
        d = 1.0 / T2 - 1.0 / T1
        f2 = (e1 - e2) / d
        if which == "T1":
            de1 = e1 * t / (T1 * T1)
            return de1, (de1 - f2 / (T1 * T1)) / d
        return np.zeros(t.size), (f2 / (T2 * T2) - e2 * t / (T2 * T2)) / d

    def exp(self, T: float) -> NDArray[np.float64]:
        if T not in self.e:
            self.e[T] = np.exp(-self.p.t_rel / T)
        return self.e[T]

    def free(self, T1: float, T2: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The free-response basis of :func:`._kernel.free_basis`, from cached exponentials."""
        e1 = self.exp(T1)
        d = 1.0 / T2 - 1.0 / T1
        if abs(d) * self.p.t_rel[-1] < 1e-3:  # series of (1 - e^-x)/x: error < 1e-13 relative
            x = d * self.p.t_rel
            return e1, self.p.t_rel * e1 * (1.0 - x / 2.0 + x * x / 6.0 - x ** 3 / 24.0)
        return e1, (e1 - self.exp(T2)) / d


def _m(memo: _Memo, T1: float, T2: float, T3: float, ones: bool = False
       ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float, float]:
    """(m, z1, z2, T1s, T2s): unit-gain model output for the input (or a unit step)."""
    T1s, T2s = separated(T1, T2)
    z1, z2 = memo.lag(T1s, ones), memo.lag(T2s, ones)
    return ((T1s - T3) * z1 + (T3 - T2s) * z2) / (T1s - T2s), z1, z2, T1s, T2s


def _predict(memo: _Memo, th: Mapping[str, float], nu: NDArray[np.float64]) -> NDArray[np.float64]:
    p = memo.p
    K, T1, T2, T3 = th["K"], th["T1"], th["T2"], th["T3"]
    y = K * _m(memo, T1, T2, T3)[0]
    i = 0
    if p.offsets:
        y = y + nu[0]
        i = 1
    if p.estimate_initial:
        f1, f2 = memo.free(T1, T2)
        y = y + nu[i] * f1 + nu[i + 1] * f2
    elif p.offsets:
        y = y - K * nu[i] * _m(memo, T1, T2, T3, ones=True)[0]
    return np.asarray(y)


def predict(p: Prepared, th: Mapping[str, float], nu: NDArray[np.float64]) -> NDArray[np.float64]:
    """Model output on recording ``p`` for shared parameters ``th`` and nuisance ``nu``."""
    return _predict(_Memo(p, th["tau"]), th, nu)


def _jac_block(p: Prepared, th: Mapping[str, float], nu: NDArray[np.float64], free: tuple[str, ...]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(prediction, d/d shared-free (N, nf), d/d nuisance (N, nn)) for one recording."""
    K, T1, T2, T3, tau = (th[k] for k in NAMES)
    memo = _Memo(p, tau)
    m, z1, z2, T1s, T2s = _m(memo, T1, T2, T3)
    den = T1s - T2s
    yhat = _predict(memo, th, nu)
    cols: dict[str, NDArray[np.float64]] = {}
    u_off = None
    if not p.estimate_initial and p.offsets:
        u_off = float(nu[-1])
        m1, w1, w2, _, _ = _m(memo, T1, T2, T3, ones=True)
    if "K" in free:
        cols["K"] = m if u_off is None else m - u_off * m1
    if "T3" in free:
        d3 = (z2 - z1) / den
        if u_off is not None:
            d3 = d3 - u_off * (w2 - w1) / den
        cols["T3"] = K * d3
    if "tau" in free:
        vd = delayed_input(p.v, p.dt, tau)
        dt_ = -((T1s - T3) * (vd - z1) / T1s + (T3 - T2s) * (vd - z2) / T2s) / den
        if u_off is not None:
            vd1 = delayed_input(np.ones(p.n), p.dt, tau)
            dt_ = dt_ + u_off * ((T1s - T3) * (vd1 - w1) / T1s + (T3 - T2s) * (vd1 - w2) / T2s) / den
        cols["tau"] = K * dt_
    # the lags' columns in closed form (the lag responses' derivatives, the free modes'), except
    # near the fold T1 = T2 and with an input offset, where central differences take them
    closed = (u_off is None and T1s == T1 and T2s == T2
              and not (p.estimate_initial and abs(1.0 / T2 - 1.0 / T1) * p.t_rel[-1] < 1e-3))
    k0 = 1 if p.offsets else 0
    for name in ("T1", "T2"):
        if name in free and closed:
            if name == "T1":
                col = K * (z1 + (T1 - T3) * memo.dlag(T1) - m) / den
            else:
                col = K * (m - z2 + (T3 - T2) * memo.dlag(T2)) / den
            if p.estimate_initial:
                f1, f2 = memo.dfree(T1, T2, name)
                col = col + nu[k0] * f1 + nu[k0 + 1] * f2
            cols[name] = col
        elif name in free:
            h = 1e-5 * th[name]
            up, dn = dict(th), dict(th)
            up[name] += h
            dn[name] -= h
            cols[name] = (_predict(memo, up, nu) - _predict(memo, dn, nu)) / (2 * h)
    shared = np.column_stack([cols[k] for k in free]) if free else np.zeros((p.n, 0))
    nus: list[NDArray[np.float64]] = []
    if p.offsets:
        nus.append(np.ones(p.n))
    if p.estimate_initial:
        nus += list(memo.free(T1, T2))
    elif p.offsets:
        nus.append(-K * m1)
    nuis = np.column_stack(nus) if nus else np.zeros((p.n, 0))
    return yhat, shared, nuis


def evaluate(preps: Sequence[Prepared], lay: Layout, x: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(stacked residuals y - yhat, Jacobian of the residuals)."""
    th = lay.shared(x)
    nf = len(lay.free)
    N = sum(p.n for p in preps)
    J = np.zeros((N, lay.n))
    r = np.empty(N)
    at = 0
    for i, p in enumerate(preps):
        yhat, js, jn = _jac_block(p, th, lay.nuisance(x, i), lay.free)
        sl = slice(at, at + p.n)
        r[sl] = p.y - yhat
        J[sl, :nf] = -js
        J[sl, lay.starts[i]: lay.starts[i] + lay.sizes[i]] = -jn
        at += p.n
    return r, J


@dataclass(frozen=True, kw_only=True, slots=True)
class Refined:
    """A refinement's end point.

    ``residuals``: y - yhat stacked over the recordings; ``wres``/``wjac``: the objective's
    residuals and Jacobian (prediction errors through each recording's whitening filter
    ``A(q)`` when one was given, else the residuals themselves); ``blocks``: the objective's
    rows per recording; ``cost = wres @ wres``.
    """

    x: NDArray[np.float64]
    cost: float
    residuals: NDArray[np.float64]
    wres: NDArray[np.float64]
    wjac: NDArray[np.float64]
    blocks: tuple[int, ...]
    whiten: tuple[NDArray[np.float64], ...] | None
    converged: bool
    nfev: int
    message: str


def _whitened(preps: Sequence[Prepared], r: NDArray[np.float64], J: NDArray[np.float64],
              whiten: Sequence[NDArray[np.float64]]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Prediction errors e = A(q) r of each recording (first p samples dropped) and their Jacobian."""
    rs, js, at = [], [], 0
    for p, a in zip(preps, whiten, strict=True):
        sl = slice(at, at + p.n)
        at += p.n
        if a.size == 0:
            rs.append(r[sl])
            js.append(J[sl])
            continue
        filt = np.concatenate([[1.0], -a])
        rs.append(lfilter(filt, [1.0], r[sl])[a.size:])
        js.append(lfilter(filt, [1.0], J[sl], axis=0)[a.size:])
    return np.concatenate(rs), np.vstack(js)


def initial_nuisance(preps: Sequence[Prepared], lay: Layout, th: Mapping[str, float]
                     ) -> NDArray[np.float64]:
    """Least-squares nuisance values for fixed shared parameters (u_off starts at 0)."""
    x = np.zeros(lay.n)
    for i, k in enumerate(lay.free):
        x[i] = th[k]
    for i, p in enumerate(preps):
        if not lay.sizes[i]:
            continue
        base = predict(p, th, np.zeros(lay.sizes[i]))
        _, _, jn = _jac_block(p, th, np.zeros(lay.sizes[i]), ())  # linear in them given K
        G = jn.T @ jn
        G += 1e-12 * np.trace(G) * np.eye(G.shape[0])
        coef = np.linalg.solve(G, jn.T @ (p.y - base))
        x[lay.starts[i]: lay.starts[i] + coef.size] = coef
    return x


def refine(preps: Sequence[Prepared], lay: Layout, x0: NDArray[np.float64],
           bounds: Mapping[str, tuple[float, float]], *, max_nfev: int = 100,
           whiten: Sequence[NDArray[np.float64]] | None = None, tol: float = 1e-10) -> Refined:
    """Minimise the sum of squared residuals (or, with ``whiten``, of the prediction errors of
    an AR noise model ``A(q) r = e``: the Gaussian likelihood) from ``x0`` within ``bounds``."""
    lo = np.full(lay.n, -np.inf)
    hi = np.full(lay.n, np.inf)
    for i, k in enumerate(lay.free):
        lo[i], hi[i] = bounds[k]
    fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
    inner_lo, inner_hi = lo.copy(), hi.copy()
    inner_lo[fin_lo] += 1e-12 * np.abs(lo[fin_lo]) + 1e-15   # least_squares wants x0 strictly inside
    inner_hi[fin_hi] -= 1e-12 * np.abs(hi[fin_hi]) + 1e-15
    x0 = np.clip(x0, inner_lo, inner_hi)
    cache: dict[bytes, tuple[NDArray[np.float64], ...]] = {}
    wl = None if whiten is None else [np.asarray(a, dtype=float) for a in whiten]

    def both(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            r, J = evaluate(preps, lay, x)
            wr, wJ = (r, J) if wl is None else _whitened(preps, r, J, wl)
            cache[key] = (r, wr, wJ)
        return cache[key]

    sol = least_squares(lambda x: both(x)[1], x0, jac=lambda x: both(x)[2], bounds=(lo, hi),
                        method="trf", x_scale="jac", ftol=tol, xtol=tol, gtol=tol,
                        max_nfev=max_nfev)
    r, wr, wJ = both(sol.x)
    blocks = tuple(p.n - (0 if wl is None else wl[i].size) for i, p in enumerate(preps))
    return Refined(x=sol.x, cost=float(wr @ wr), residuals=r, wres=wr, wjac=wJ, blocks=blocks,
                   whiten=None if wl is None else tuple(wl), converged=bool(sol.status > 0),
                   nfev=int(sol.nfev), message=str(sol.message))
