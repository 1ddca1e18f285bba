"""Global search: the numerator eliminated exactly, (T1, T2, tau) searched on a grid.

For fixed lags (T1, T2) and delay, the output is linear in the two lag responses
``z_T1``, ``z_T2`` (see ``_kernel``) and in the nuisance regressors (output offset, the two
free-response modes when the initial state is estimated).  The least-squares cost of every
grid candidate therefore follows from inner products, and all of them come from a few
tables: a delay of ``s`` whole samples only shortens the sums, so

    <z_a(t - s dt), z_b(t - s dt)> = sum_{m < N - s} z_a[m] z_b[m]        (a tail sum)
    <z_a(t - s dt), y>             = sum_m z_a[m] y[m + s]                (a correlation)
    <z_a(t - s dt), e^(-t/T_c)>    = e^(-s dt/T_c) sum_{m < N - s} z_a[m] e^(-m dt/T_c).

The nuisance parameters are profiled out per recording (Schur complement), the shares of
several recordings are summed (shared parameters), and the 2 x 2 problem in the numerator is
solved in closed form for every candidate at once.  The best candidates of the distinct
delay basins seed the local refinement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._kernel import delayed_lag, lag_responses, split_delay
from ._prep import Prepared

__all__ = ["Candidate", "grid_search", "t_grid"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Candidate:
    """A grid point: lags, delay, the numerator it implies, and its profiled cost."""

    T1: float
    T2: float
    tau: float
    K: float
    T3: float
    rss: float


def t_grid(lo: float, hi: float, per_decade: int) -> NDArray[np.float64]:
    """Log-spaced time constants from ``lo`` to ``hi`` (both included)."""
    n = max(2, int(np.ceil(np.log10(hi / lo) * per_decade)) + 1)
    return np.geomspace(lo, hi, n)


def _tail_sums(X: NDArray[np.float64], shifts: NDArray[np.int64]) -> NDArray[np.float64]:
    """``sum_{m < N - s} X[i, m]`` for every row i and every s in ``shifts``: (nX, K)."""
    n = X.shape[-1]
    smax = int(shifts.max())
    total = X.sum(axis=-1)
    tail = np.zeros((X.shape[0], smax + 1))
    if smax:
        tail[:, 1:] = np.cumsum(X[:, n - smax:][:, ::-1], axis=-1)  # tail[:, j] = last j samples
    return total[:, None] - tail[:, shifts]


def _pair_tail_sums(X: NDArray[np.float64], Y: NDArray[np.float64],
                    shifts: NDArray[np.int64]) -> NDArray[np.float64]:
    """``sum_{m < N - s} X[i, m] Y[j, m]`` for every (i, j) and s: (nX, nY, K)."""
    n = X.shape[-1]
    smax = int(shifts.max())
    total = X @ Y.T
    tail = np.zeros((smax + 1, X.shape[0], Y.shape[0]))               # summed axis first: contiguous
    if smax:
        xt = np.ascontiguousarray(X[:, n - smax:][:, ::-1].T)
        yt = np.ascontiguousarray(Y[:, n - smax:][:, ::-1].T)
        np.cumsum(xt[:, :, None] * yt[:, None, :], axis=0, out=tail[1:])
    return np.moveaxis(total[None, :, :] - tail[shifts], 0, -1)


def _shares(p: Prepared, Tg: NDArray[np.float64], ia: NDArray[np.int64], ib: NDArray[np.int64],
            taus: NDArray[np.float64], tau_fixed: bool) -> tuple[tuple[NDArray[np.float64], ...],
                                                                  tuple[NDArray[np.float64], ...],
                                                                  NDArray[np.float64]]:
    """Profiled normal equations of one recording for every (pair, delay) candidate.

    Returns (A11, A12, A22), (g1, g2) as (P, K) arrays and yy (P,), the nuisance parameters
    eliminated.
    """
    n, dt, y = p.n, p.dt, p.y
    if tau_fixed:
        s0, theta = split_delay(float(taus[0]), dt)
        base = 0.0 if theta == 0.0 else dt - theta  # fractional part of the delay
        shifts = np.array([s0 - (1 if theta else 0)], dtype=np.int64)
    else:
        base = 0.0
        shifts = np.rint(taus / dt).astype(np.int64)
    shifts = np.clip(shifts, 0, n - 2)
    Z = lag_responses(Tg, p.v, dt)
    if base > 0.0:
        Z = np.vstack([delayed_lag(Z[i], p.v, float(Tg[i]), dt, base) for i in range(Tg.size)])
    ZZ = _pair_tail_sums(Z, Z, shifts)                                # (nT, nT, K)
    ypad = np.concatenate([y, np.zeros(int(shifts.max()) + 1)])
    if n * shifts.size <= 4_000_000:
        W = np.lib.stride_tricks.sliding_window_view(ypad, n)[shifts]  # (K, N): y[m + s]
        Zy = Z @ W.T                                                   # (nT, K)
    else:  # long records: one product per delay, no (K, N) copy
        Zy = np.column_stack([Z[:, : n - s] @ y[s:] for s in shifts.tolist()])
    # Normal equations of the two lag regressors, one (P, K) array per entry (tiny matrices in
    # batched matmul are slow; elementwise arithmetic on (P, K) arrays is not).
    A11, A12, A22 = ZZ[ia, ia], ZZ[ia, ib], ZZ[ib, ib]
    g1, g2 = Zy[ia], Zy[ib]
    yy = np.full(ia.size, float(y @ y))
    Ba: list[NDArray[np.float64]] = []    # <z_a(t - s dt), nuisance_m>, (P, K) each
    Bb: list[NDArray[np.float64]] = []
    h: list[NDArray[np.float64]] = []     # <y, nuisance_m>, (P,) each
    kinds: list[tuple[str, NDArray[np.int64] | None]] = []
    if p.offsets:
        Z1 = _tail_sums(Z, shifts)                                     # (nT, K)
        Ba.append(Z1[ia])
        Bb.append(Z1[ib])
        h.append(np.full(ia.size, float(y.sum())))
        kinds.append(("one", None))
    E = None
    if p.estimate_initial:
        E = np.exp(-(dt * np.arange(n))[None, :] / Tg[:, None])      # (nT, N)
        ZE = _pair_tail_sums(Z, E, shifts)                             # (nT, nT, K): z_a vs e_c
        decay = np.exp(-(shifts[None, :] * dt) / Tg[:, None])          # (nT, K): e_c[s] / e_c[0]
        Ey = E @ y
        for idx in (ia, ib):
            dec = decay[idx]
            Ba.append(ZE[ia, idx] * dec)                               # <z_a(t - s dt), e_idx>
            Bb.append(ZE[ib, idx] * dec)
            h.append(Ey[idx])
            kinds.append(("e", idx))
    m = len(kinds)
    if m == 0:
        return (A11, A12, A22), (g1, g2), yy
    D = np.empty((ia.size, m, m))
    if E is not None:
        EE = E @ E.T
        E1 = E.sum(axis=1)
    for i, (ki, xi) in enumerate(kinds):
        for j, (kj, xj) in enumerate(kinds):
            if ki == "one" and kj == "one":
                D[:, i, j] = n
            elif ki == "one":
                D[:, i, j] = E1[xj]
            elif kj == "one":
                D[:, i, j] = E1[xi]
            else:
                D[:, i, j] = EE[xi, xj]
    scale = np.sqrt(np.einsum("pii->pi", D))
    Dn = D / scale[:, :, None] / scale[:, None, :] + 1e-10 * np.eye(m)
    Dinv = np.linalg.inv(Dn) / scale[:, :, None] / scale[:, None, :]   # (P, m, m), per pair only
    Wa = [sum(Ba[k] * Dinv[:, k, j][:, None] for k in range(m)) for j in range(m)]
    Wb = [sum(Bb[k] * Dinv[:, k, j][:, None] for k in range(m)) for j in range(m)]
    for j in range(m):
        A11 = A11 - Wa[j] * Ba[j]
        A12 = A12 - Wa[j] * Bb[j]
        A22 = A22 - Wb[j] * Bb[j]
        g1 = g1 - Wa[j] * h[j][:, None]
        g2 = g2 - Wb[j] * h[j][:, None]
    hv = np.stack(h, -1)
    yy = yy - np.einsum("pm,pmn,pn->p", hv, Dinv, hv)
    return (A11, A12, A22), (g1, g2), yy


def grid_search(preps: list[Prepared], *, T1_grid: NDArray[np.float64], T2_grid: NDArray[np.float64],
                taus: NDArray[np.float64], tau_fixed: bool, max_starts: int = 3,
                basin_factor: float = 2.0, lag_basin_factor: float = 5.0,
                t3_bounds: tuple[float, float] | None = None) -> list[Candidate]:
    """Evaluate every (T1 > T2, tau) candidate; return the seeds for refinement, best first.

    With ``t3_bounds``, a candidate whose eliminated lead ``T3`` lies outside them is not a seed
    (when some candidate's lies inside): the numerator's linear least squares knows no bounds,
    and at a large, slow remnant a negative gain with a negative lead and a lag on its bound fits
    the coarse samples best, while the refinement, held to the bounds, cannot follow it there
    (open-loop benchmark pilots at 50 % remnant ended at 1.6 times the cost of the refinement
    from the truth).
    """
    Tg = np.unique(np.concatenate([T1_grid, T2_grid]))
    i1 = np.searchsorted(Tg, T1_grid)
    i2 = np.searchsorted(Tg, T2_grid)
    pa, pb = np.meshgrid(i1, i2, indexing="ij")
    keep = Tg[pa] > Tg[pb] * (1 + 1e-9)
    if not keep.any():  # e.g. both lags fixed, or T1 fixed below every T2 candidate
        keep = Tg[pa] != Tg[pb]
        if not keep.any():
            keep = np.ones_like(pa, dtype=bool)
    ia, ib = pa[keep].astype(np.int64), pb[keep].astype(np.int64)
    (a11, a12, a22), (g1, g2), yy = _shares(preps[0], Tg, ia, ib, taus, tau_fixed)
    for p in preps[1:]:
        (b11, b12, b22), (h1, h2), y2 = _shares(p, Tg, ia, ib, taus, tau_fixed)
        a11, a12, a22, g1, g2, yy = a11 + b11, a12 + b12, a22 + b22, g1 + h1, g2 + h2, yy + y2
    det = a11 * a22 - a12 * a12
    ok = det > 1e-12 * np.maximum(a11 * a22, 1e-300)
    safe = np.where(ok, det, 1.0)
    quad = np.where(ok, (a22 * g1 * g1 - 2 * a12 * g1 * g2 + a11 * g2 * g2) / safe, 0.0)
    rss = yy[:, None] - quad                                           # (P, K)
    c1 = np.where(ok, (a22 * g1 - a12 * g2) / safe, 0.0)
    c2 = np.where(ok, (a11 * g2 - a12 * g1) / safe, 0.0)
    if t3_bounds is not None:
        k_all = c1 + c2
        with np.errstate(divide="ignore", invalid="ignore"):
            t3 = (c1 * Tg[ib][:, None] + c2 * Tg[ia][:, None]) / k_all
        inside = (t3 >= t3_bounds[0]) & (t3 <= t3_bounds[1]) & ok
        if inside.any():
            rss = np.where(inside, rss, np.inf)
    best_p = np.argmin(rss, axis=0)                                    # per delay
    prof = rss[best_p, np.arange(rss.shape[1])]
    kk = np.arange(prof.size)
    left = np.r_[np.inf, prof[:-1]]
    right = np.r_[prof[1:], np.inf]
    minima = kk[(prof <= left) & (prof <= right)]
    minima = minima[np.argsort(prof[minima])]
    top = float(prof[minima[0]])
    floor = max(top, 1e-300)
    def cand(pidx: int, k: int) -> Candidate:
        T1, T2 = float(Tg[ia[pidx]]), float(Tg[ib[pidx]])
        K = float(c1[pidx, k] + c2[pidx, k])
        T3 = float((c1[pidx, k] * T2 + c2[pidx, k] * T1) / K) if K != 0.0 else 1.0
        return Candidate(T1=T1, T2=T2, tau=float(taus[k]), K=K, T3=T3, rss=float(rss[pidx, k]))

    out: list[Candidate] = []
    for k in minima:
        if len(out) >= max_starts or prof[k] > basin_factor * floor:
            break
        out.append(cand(int(best_p[k]), int(k)))
    # Distinct lag basins (e.g. a lead that nearly cancels a lag competes with two nearly equal
    # lags, and a coarse grid may show the true basin only as a slope): local minima of the cost
    # profiled over T2 and over T1 (minimum over the other lag and the delay).
    best_k = np.argmin(rss, axis=1)                                    # per pair
    best_pair_rss = rss[np.arange(ia.size), best_k]
    extra = 0
    taken = {(int(best_p[k]), int(k)) for k in minima[: len(out)]}
    for idx in (ib, ia):
        prof_t = np.full(Tg.size, np.inf)
        arg_t = np.zeros(Tg.size, dtype=np.int64)
        order = np.argsort(best_pair_rss)[::-1]                          # the smallest written last
        prof_t[idx[order]] = best_pair_rss[order]
        arg_t[idx[order]] = order
        left_t = np.r_[np.inf, prof_t[:-1]]
        right_t = np.r_[prof_t[1:], np.inf]
        mins = np.flatnonzero(np.isfinite(prof_t) & (prof_t <= left_t) & (prof_t <= right_t))
        for j in mins[np.argsort(prof_t[mins])]:
            pidx = int(arg_t[j])
            key = (pidx, int(best_k[pidx]))
            if extra >= 3 or prof_t[j] > lag_basin_factor * floor:
                break
            if key in taken:
                continue
            taken.add(key)
            out.append(cand(*key))
            extra += 1
    return out
