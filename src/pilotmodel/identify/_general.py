"""Fit any model structure: a global grid with the numerator eliminated, then variable projection.

Step 1 (global, no start values): the denominator's parameters (omega_nm, zeta_nm, TI; for
``coeffs`` omega0 and zeta, real and complex poles alike) run over a log grid and the delay
over a one-sample grid.  For each denominator the numerator coefficients and the nuisance
terms (output offset, the free modes of the state at t0) enter linearly; the least-squares
cost of every (denominator, whole-sample delay) pair follows from inner products of the
exact regressors (:mod:`._basis`) shifted by the delay: tail sums for the regressors
themselves, FFT correlations with the output and the modes.  The delay makes the cost
multimodal in tau; the grid sees every basin.  The denominators are evaluated as a stack
(:func:`_grid_cost_batch`), on every q-th sample where the recording is finely sampled
(:data:`GRID_STEP`). Step 2: the best grid points of the distinct delay and frequency basins,
the best few local minima of the whole grid (:data:`EXTRA_SEEDS`), where the cost is flat
along the resonance frequency, the best point of a few other frequencies (:data:`FLAT_SEEDS`),
for ``precision`` the best point of each other TI value within a few noise variances
(:data:`TI_SEEDS`) and the local minima of a second grid of the resonance around the best coarse
optimum (:data:`ZOOM_SEEDS`), seed a bounded refinement of the structure's parameters with the
nuisance terms projected out at every evaluation (variable projection), the model output
``sum_i c_i s^i/D e^(-tau s) [v]`` from the exact delayed regressors of the denominator
(:mod:`._basis`: the project's discretization, the fractional delay read by a partial step, as
:func:`pilotmodel.simulation.simulate_tf` does); the numerator's columns of the Jacobian are
closed-form, the denominator's and the delay's differences (Kaufman's projected form during the
steps). The seeds are refined first on the coarse samples, then the best basins (each once,
:data:`POLISH_SAME`) on every sample; the best is refined again on central differences when a
bounded Gauss-Newton step on them still predicts a gain (a flat valley along a bound,
:data:`FINAL_GAIN`). Step 3: covariance from the projected Jacobian (central
differences), sandwich form under an AR model of the residuals.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from scipy.ndimage import minimum_filter
from scipy.optimize import least_squares, lsq_linear
from scipy.signal import lfilter

from ..errors import ConvergenceError
from ..model import PARAMETERS, Structure, get_structure
from ..simulation import simulate_tf
from ..simulation.discretize import discretize, tf2ss
from ._basis import (
    basis_responses,
    delayed_from_states,
    discrete_system,
    discrete_systems,
    free_modes,
    free_modes_fast,
    modes_with_recursion,
    stack_states,
    state_filters,
    state_responses,
)
from ._noise import ARModel, fit_ar, sandwich
from ._prep import Prepared

__all__ = ["GeneralFit", "fit_structure"]

#: Normal quantile (0.975).
Z_95 = 1.959963984540054


# -- how each structure is gridded --------------------------------------------------------

def _geom(lo: float, hi: float, per_decade: float, *, floor: float = 0.0, ceil: float = math.inf
          ) -> NDArray[np.float64]:
    lo, hi = max(lo, floor), min(hi, ceil)
    if not lo < hi:
        return np.array([lo])
    n = max(2, math.ceil(math.log10(hi / lo) * per_decade) + 1)
    return np.geomspace(lo, hi, n)


def _axes(name: str, bounds: Mapping[str, tuple[float, float]], fixed: Mapping[str, float],
          dens: int, fine: float = 1.0) -> list[tuple[str, NDArray[np.float64]]]:
    """The grid axes of the denominator (``dens``: grid density; ``fine`` multiplies every axis's
    points per decade)."""
    def ax(k: str, per: float, floor: float = 0.0, ceil: float = math.inf
           ) -> tuple[str, NDArray[np.float64]]:
        if k in fixed:
            return k, np.array([fixed[k]])
        return k, _geom(*bounds[k], per * fine, floor=floor, ceil=ceil)

    # the grid only seeds the refinement (which spans the full bounds): it covers the usual
    # ranges (omega_nm 2-40 rad/s, zeta_nm 0.05-1.5, TI 0.05-10 s) unless the bounds are narrower
    if name in ("gain-nm", "lead-nm"):
        return [ax("omega_nm", dens / 2, floor=2.0, ceil=40.0), ax("zeta_nm", 4.0, floor=0.05, ceil=1.5)]
    if name == "precision":
        return [ax("TI", 3.0, floor=0.05, ceil=10.0), ax("omega_nm", dens / 2, floor=2.0, ceil=40.0),
                ax("zeta_nm", 3.0, floor=0.05, ceil=1.5)]
    if name == "paper":      # the general path takes it for windows (Prepared.skip); T1, T2 symmetric
        return [ax("T1", dens / 2), ax("T2", dens / 2)]
    if name == "coeffs":
        a2 = bounds["A2"]
        w = _geom(math.sqrt(a2[0]), math.sqrt(a2[1]), dens / 3 * fine, floor=0.1, ceil=60.0)
        return [("omega0", w), ("zeta", _geom(0.04, 6.0, 3.0 * fine))]
    raise ValueError(f"no grid for structure {name!r}")  # pragma: no cover


def _den(name: str, g: Mapping[str, float]) -> NDArray[np.float64]:
    if name == "paper":
        return np.array([g["T1"] * g["T2"], g["T1"] + g["T2"], 1.0])
    if name == "coeffs":
        w, z = g["omega0"], g["zeta"]
        return np.array([1.0, 2.0 * z * w, w * w])
    w, z = g["omega_nm"], g["zeta_nm"]
    nm = np.array([1.0, 2.0 * z * w, w * w])
    if name == "precision":
        return np.asarray(np.polymul([g["TI"], 1.0], nm), dtype=float)
    return nm


def _dens(name: str, names: Sequence[str], pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`_den` of every grid point (rows of ``pts``, columns named ``names``): (P, n + 1)."""
    col = {k: pts[:, i] for i, k in enumerate(names)}
    if name == "paper":
        t1, t2 = col["T1"], col["T2"]
        return np.stack([t1 * t2, t1 + t2, np.ones_like(t1)], axis=1)
    w, z = (col["omega0"], col["zeta"]) if name == "coeffs" else (col["omega_nm"], col["zeta_nm"])
    b, c = 2.0 * z * w, w * w
    one = np.ones_like(w)
    if name == "precision":
        ti = col["TI"]
        return np.stack([ti * one, ti * b + one, ti * c + b, c], axis=1)   # (TI s + 1)(s^2 + b s + c)
    return np.stack([one, b, c], axis=1)


def _n_num(name: str) -> int:
    return 1 if name == "gain-nm" else 2


def _values(name: str, g: Mapping[str, float], c: NDArray[np.float64]) -> dict[str, float]:
    """Named parameters from grid values and numerator coefficients (ascending powers of s)."""
    if name == "coeffs":
        w, z = g["omega0"], g["zeta"]
        return {"A1": 2 * z * w, "A2": w * w, "A3": float(c[1]), "A4": float(c[0])}
    if name == "paper":     # (c0 + c1 s) / ((T1 s + 1)(T2 s + 1)): K = c0, T3 = c1 / c0
        return {"K": float(c[0]), "T1": g["T1"], "T2": g["T2"],
                "T3": float(c[1] / c[0]) if c[0] != 0 else 1.0}
    w2 = g["omega_nm"] ** 2
    K = float(c[0]) / w2
    out = {"K": K, "omega_nm": g["omega_nm"], "zeta_nm": g["zeta_nm"]}
    if name != "gain-nm":
        out["TL"] = float(c[1] / c[0]) if c[0] != 0 else 1.0
    if name == "precision":
        out["TI"] = g["TI"]
    return out


# -- the grid -------------------------------------------------------------------------------

def _tail(X: NDArray[np.float64], shifts: NDArray[np.int64]) -> NDArray[np.float64]:
    """``sum_{m < N - s} X[..., m]`` for s in ``shifts`` (last axis becomes the shifts)."""
    n = X.shape[-1]
    C = np.cumsum(X, axis=-1)
    return np.asarray(C[..., n - 1 - shifts])


@dataclass(frozen=True, kw_only=True, slots=True)
class _Rec:
    """One recording's pieces of the grid that do not depend on the denominator."""

    p: Prepared
    shifts: NDArray[np.int64]
    Wy: NDArray[np.float64] | None      # (S, N): y[m + s], or None for long records
    yy: float
    ysum_tail: NDArray[np.float64]      # not used by the cost; kept for symmetry


def _rec(p: Prepared, shifts: NDArray[np.int64]) -> _Rec:
    y = _masked_y(p)
    Wy = None
    if p.n * shifts.size <= 8_000_000:
        ypad = np.concatenate([y, np.zeros(int(shifts.max()) + 1)])
        Wy = np.ascontiguousarray(np.lib.stride_tricks.sliding_window_view(ypad, p.n)[shifts])
    return _Rec(p=p, shifts=shifts, Wy=Wy, yy=float(y @ y), ysum_tail=np.zeros(0))


def _late(R: NDArray[np.float64], skip: int) -> NDArray[np.float64]:
    """Free-mode rows of the state at sample ``skip`` (computed on the samples from there on),
    zero before it: a window's modes start where its criterion does (Prepared.skip).  The state
    at t0 spans the same responses there, but after a long skip every ``e' Phi^k e_j`` is the
    slowest mode's to rounding, and a fast mode would need a coefficient of e^150."""
    if not skip:
        return R
    return np.concatenate([np.zeros((*R.shape[:-1], skip)), R], axis=-1)


def _masked_y(p: Prepared) -> NDArray[np.float64]:
    """The output with its first ``p.skip`` samples (not in the criterion) set to 0."""
    if not p.skip:
        return p.y
    y = p.y.copy()
    y[: p.skip] = 0.0
    return y


def _window_tails(P: NDArray[np.float64], shifts: NDArray[np.int64], skip: int) -> NDArray[np.float64]:
    """``sum_{skip - s <= m < N - s} P[..., m]`` for s in ``shifts`` (last axis): the terms whose
    output sample ``m + s`` is in the criterion (from ``skip`` on; :class:`Prepared`).

    Summed from the end of the record, so that a product with a fast free mode (1e-26 of its
    start by the window's end) keeps its relative accuracy: the whole sum less the window's head
    would leave only the rounding of the head (found on the paper's grid, lags of 0.01 s at 50 Hz).
    """
    n = P.shape[-1]
    R = np.zeros((*P.shape[:-1], n + 1))
    R[..., :n] = np.cumsum(P[..., ::-1], axis=-1)[..., ::-1]          # R[..., L] = sum_{m >= L}
    return np.asarray(R[..., np.maximum(skip - shifts, 0)] - R[..., n - shifts])


def _grid_cost(recs: Sequence[_Rec], den: NDArray[np.float64], m: int
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(rss (S,), numerator coefficients (S, m)) of one denominator at every whole-sample delay.

    The free modes obey the state recursion: with ``M[k] = e' Phi^k`` (one row per sample),
    ``M[m + s] = M[m] Phi^s``, so ``sum_m Z_a[m] M[m + s] = (sum_{m < N - s} Z_a[m] M[m]) Phi^s``:
    tail sums and powers of Phi, no correlation over the record.
    """
    shifts = recs[0].shifts
    S = shifts.size
    A = np.zeros((S, m, m))
    g = np.zeros((S, m))
    yy = np.zeros(S)
    systems: dict[float, tuple[NDArray[np.float64], ...]] = {}
    for rc in recs:
        p = rc.p
        if p.dt not in systems:
            systems[p.dt] = discrete_system(den, p.dt)              # one exponential per step length
        sysd = systems[p.dt]
        Z = basis_responses(den, p.v, p.dt, m, sysd)                    # (m, N)
        k0 = p.skip
        tail = _tail if not k0 else partial(_window_tails, skip=k0)
        ZZ = np.moveaxis(tail(Z[:, None, :] * Z[None, :, :], shifts), -1, 0)   # (S, m, m)
        ym = _masked_y(p)
        if rc.Wy is not None:
            Zy = rc.Wy @ Z.T                                            # (S, m)
        else:
            Zy = np.stack([Z[:, : p.n - s] @ ym[s:] for s in shifts.tolist()])
        blocks_zf: list[NDArray[np.float64]] = []                       # (S, m, q_i)
        nus: list[NDArray[np.float64]] = []
        if p.offsets:
            blocks_zf.append(np.moveaxis(tail(Z, shifts), -1, 0)[:, :, None])
            nus.append(np.ones(p.n))
        if p.estimate_initial and k0:
            # a window: the modes of the state at k0 (_late), their products by shift directly
            M = _late(modes_with_recursion(den, p.n - k0, p.dt, sysd)[1], k0)
            blocks_zf.append(np.stack([Z[:, : p.n - s] @ M[:, s:].T for s in shifts.tolist()]))
            nus += list(M)
        elif p.estimate_initial:
            Phi, M = modes_with_recursion(den, p.n, p.dt, sysd)        # M: (n, N) rows e' Phi^k e_j
            T = _tail(Z[:, None, :] * M[None, :, :], shifts)            # (m, n, S)
            P = np.empty((S, Phi.shape[0], Phi.shape[0]))
            smax = int(shifts.max())
            pw = np.eye(Phi.shape[0])
            want = {int(x): i for i, x in enumerate(shifts.tolist())}
            for k in range(smax + 1):
                if k in want:
                    P[want[k]] = pw
                pw = pw @ Phi
            blocks_zf.append(np.einsum("ajs,sjc->sac", T, P))
            nus += list(M)
        Ai, gi, yyi = ZZ, Zy, np.full(S, rc.yy)
        if nus:
            F = np.vstack(nus)
            ZF = np.concatenate(blocks_zf, axis=-1)                      # (S, m, q)
            FF = F[:, k0:] @ F[:, k0:].T
            Fy = F @ ym
            fs = np.sqrt(np.maximum(np.diag(FF), 1e-300))
            FFn = FF / np.outer(fs, fs) + 1e-12 * np.eye(FF.shape[0])
            FFi = np.linalg.pinv(FFn, rcond=1e-12) / np.outer(fs, fs)
            W = ZF @ FFi                                                   # (S, m, q)
            Ai = ZZ - W @ np.swapaxes(ZF, 1, 2)
            gi = Zy - W @ Fy
            yyi = yyi - float(Fy @ FFi @ Fy)
        A += Ai
        g += gi
        yy += yyi
    d = np.sqrt(np.maximum(np.einsum("sii->si", A), 1e-300))
    An = A / d[:, :, None] / d[:, None, :] + 1e-12 * np.eye(m)[None]
    c = np.linalg.solve(An, (g / d)[..., None])[..., 0] / d
    rss = yy - np.einsum("si,si->s", g, c)
    return rss, c


def _charpoly(Phi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Characteristic polynomials of a stack of matrices (D, n, n) -> (D, n + 1)."""
    lam = np.linalg.eigvals(Phi)
    D, n = lam.shape
    a = np.zeros((D, n + 1), dtype=np.complex128)
    a[:, 0] = 1.0
    for i in range(n):
        a[:, 1:] = a[:, 1:] - lam[:, i:i + 1] * a[:, :-1]
    return np.ascontiguousarray(a.real)


def _tails(X: NDArray[np.float64], Y: NDArray[np.float64] | None, shifts: NDArray[np.int64]
           ) -> NDArray[np.float64]:
    """``sum_{k < N - s} X[..., k] Y[..., k]`` (broadcast; ``Y`` None: ones) for s in ``shifts``
    (last axis): the whole sum less the last s terms (only those are summed one by one)."""
    L = int(shifts.max())
    if Y is None:
        total = X.sum(axis=-1)
        last = X[..., X.shape[-1] - L:] if L else X[..., :0]
    else:
        total = _dot_last(X, Y)
        last = (X[..., X.shape[-1] - L:] * Y[..., Y.shape[-1] - L:]) if L else (X * Y)[..., :0]
    rc = np.zeros((*total.shape, L + 1))
    if L:
        rc[..., 1:] = np.cumsum(last[..., ::-1], axis=-1)     # rc[..., s]: the last s terms
    return np.asarray(total[..., None] - rc[..., shifts])


def _dot_last(X: NDArray[np.float64], Y: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sum_k X[..., k] Y[..., k]`` for X (D, a, 1, N) and Y (D, 1, b, N) as one stacked product."""
    return np.asarray(X[:, :, 0, :] @ np.swapaxes(Y[:, 0, :, :], -1, -2))


def _grid_cost_batch(recs: Sequence[_Rec], dens: NDArray[np.float64], m: int
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_grid_cost` for a stack of denominators of one degree (D, n + 1) at once:
    (rss (D, S), numerator coefficients (D, S, m)).

    The exact systems come one by one from the project's discretization; the filters of all
    regressors of one denominator run as one recursion (``w = v / a(z)`` then the state
    numerators as a short FIR), and the inner products for every delay as stacked tail sums
    and one matrix product.
    """
    shifts = recs[0].shifts
    S = shifts.size
    D, n1 = dens.shape
    n = n1 - 1
    A = np.zeros((D, S, m, m))
    g = np.zeros((D, S, m))
    yy = np.zeros((D, S))
    for rc in recs:
        p = rc.p
        N = p.n
        Phi, Gv, Gb = discrete_systems(dens, p.dt)
        a = _charpoly(Phi)
        # state numerators (Faddeev-LeVerrier, stacked): Bn[d, j, k + 1] = (M_k G)_j
        Bn = np.zeros((D, n, n + 1))
        w = Gv.copy()
        for k in range(n):
            Bn[:, :, k + 1] = w
            w = np.einsum("dij,dj->di", Phi, w) + a[:, k + 1:k + 2] * Gv
        rows = [n - 1 - i for i in range(m)]
        # one recursion per denominator: w = v / a(z) and, for the free modes, the impulse
        # response h of 1/a(z); every regressor is then a short FIR of w or of h
        Wv = np.empty((D, N))
        Hh = np.empty((D, N)) if p.estimate_initial else None
        drive = np.zeros((2, N))
        drive[0] = p.v
        drive[1, 0] = 1.0
        for d in range(D):
            if Hh is not None:
                Wv[d], Hh[d] = lfilter([1.0], a[d], drive, axis=-1)
            else:
                Wv[d] = lfilter([1.0], a[d], p.v)
        SH = np.zeros((D, n + 1, N))
        for i in range(n + 1):
            SH[:, i, i:] = Wv[:, : N - i]
        Z = (Bn[:, rows] @ SH + Gb[:, rows, None] * p.v) / dens[:, 0, None, None]
        M = np.empty((D, n, N))
        if Hh is not None:
            # e' Phi^k e_j, k = 0..N-1: the homogeneous recursion of a from its first n values,
            # x0 = (a * first)[:n], i.e. sum_i x0[j, i] h[k - i]
            first = np.empty((D, n, n))
            P = np.broadcast_to(np.eye(n), (D, n, n)).copy()
            for k in range(n):
                first[:, :, k] = P[:, n - 1, :]
                P = P @ Phi
            X0 = np.zeros((D, n, n))
            for i in range(n):
                for q in range(i + 1):
                    X0[:, :, i] += a[:, q, None] * first[:, :, i - q]
            SHh = np.zeros((D, n, N))
            for i in range(n):
                SHh[:, i, i:] = Hh[:, : N - i]
            M = X0 @ SHh
        # a window's first k0 output samples are not in the criterion (Prepared.skip): the sums
        # run over the others, the output is zero there
        k0 = p.skip

        def tails(X: NDArray[np.float64], Y: NDArray[np.float64] | None, k0: int = k0) -> NDArray[np.float64]:
            if not k0:
                return _tails(X, Y, shifts)
            return _window_tails(X if Y is None else X * Y, shifts, k0)

        ym = _masked_y(p)
        ZZ = np.moveaxis(tails(Z[:, :, None, :], Z[:, None, :, :]), -1, 1)  # (D, S, m, m)
        if rc.Wy is not None:
            Zy = (rc.Wy @ Z.reshape(D * m, N).T).reshape(S, D, m).transpose(1, 0, 2)  # (D, S, m)
        else:
            Zy = np.stack([np.einsum("dan,n->da", Z[:, :, : N - s], ym[s:]) for s in shifts.tolist()],
                          axis=1)
        blocks_zf: list[NDArray[np.float64]] = []
        Fs: list[NDArray[np.float64]] = []
        if p.offsets:
            blocks_zf.append(np.moveaxis(tails(Z, None), -1, 1)[..., None])        # (D, S, m, 1)
            Fs.append(np.ones((D, 1, N)))
        if p.estimate_initial and k0:
            # a window: the modes of the state at k0 (_late: M shifted by k0, zero before), their
            # products with the regressors by shift directly
            M = _late(M[..., : N - k0], k0)
            blocks_zf.append(np.stack([np.einsum("dan,dcn->dac", Z[:, :, : N - s], M[:, :, s:])
                                       for s in shifts.tolist()], axis=1))                   # (D, S, m, n)
            Fs.append(M)
        elif p.estimate_initial:
            T = _tails(Z[:, :, None, :], M[:, None, :, :], shifts)                  # (D, m, n, S)
            Pw = np.empty((D, S, n, n))
            want = {int(x): i for i, x in enumerate(shifts.tolist())}
            pw = np.broadcast_to(np.eye(n), (D, n, n)).copy()
            for k in range(int(shifts.max()) + 1):
                if k in want:
                    Pw[:, want[k]] = pw
                pw = pw @ Phi
            blocks_zf.append(np.einsum("dajs,dsjc->dsac", T, Pw))
            Fs.append(M)
        Ai, gi, yyi = ZZ, Zy, np.full((D, S), rc.yy)
        if Fs:
            ZF = np.concatenate(blocks_zf, axis=-1)                                  # (D, S, m, q)
            if p.offsets and p.estimate_initial:        # F = [ones; M]: its Gram matrix by blocks
                q = n + 1
                FF = np.empty((D, q, q))
                FF[:, 0, 0] = N - k0
                Mk = M[..., k0:]
                ms = Mk.sum(axis=-1)
                FF[:, 0, 1:] = ms
                FF[:, 1:, 0] = ms
                FF[:, 1:, 1:] = Mk @ np.swapaxes(Mk, 1, 2)
                Fy = np.concatenate([np.full((D, 1), float(ym.sum())), M @ ym], axis=1)   # (D, q)
            else:
                F = np.concatenate(Fs, axis=1)                                       # (D, q, N)
                Fk = F[..., k0:]
                FF = Fk @ np.swapaxes(Fk, 1, 2)
                Fy = F @ ym
            fs = np.sqrt(np.maximum(np.einsum("dii->di", FF), 1e-300))
            q = FF.shape[-1]
            FFn = FF / fs[:, :, None] / fs[:, None, :] + 1e-12 * np.eye(q)
            FFi = np.linalg.pinv(FFn, rcond=1e-12) / fs[:, :, None] / fs[:, None, :]
            W = ZF @ FFi[:, None]                                                     # (D, S, m, q)
            Ai = ZZ - W @ np.swapaxes(ZF, -1, -2)
            gi = Zy - np.einsum("dsaq,dq->dsa", W, Fy)
            yyi = yyi - np.einsum("dq,dqr,dr->d", Fy, FFi, Fy)[:, None]
        A += Ai
        g += gi
        yy += yyi
    dg = np.sqrt(np.maximum(np.einsum("dsii->dsi", A), 1e-300))
    An = A / dg[..., :, None] / dg[..., None, :] + 1e-12 * np.eye(m)
    c = np.linalg.solve(An, (g / dg)[..., None])[..., 0] / dg
    rss = yy - np.einsum("dsi,dsi->ds", g, c)
    return rss, c


#: The grid runs on every q-th sample where the recording is sampled finer than this (s): it
#: only seeds the refinement, which uses every sample; a pilot's dynamics (poles below ~40
#: rad/s, delays resolved to a few hundredths of a second) are seen as well at this step.
GRID_STEP = 0.04

#: Denominators evaluated together by the grid (bounds the memory of the stacked products).
GRID_CHUNK = 24

#: ... and keeps at least this many samples.
GRID_MIN_SAMPLES = 1024


def _coarse(p: Prepared) -> Prepared:
    """Every q-th sample of ``p`` for the grid (q = 1 when the step is already coarse)."""
    q = max(1, min(int(GRID_STEP / p.dt + 1e-9), p.n // GRID_MIN_SAMPLES))
    if q == 1:
        return p
    return Prepared(t_rel=p.t_rel[::q], dt=p.dt * q, v=p.v[::q], y=p.y[::q], u_ref=p.u_ref,
                    offsets=p.offsets, estimate_initial=p.estimate_initial, name=p.name,
                    skip=-(-p.skip // q))


def _lead_ok(name: str, bounds: Mapping[str, tuple[float, float]], fixed: Mapping[str, float], m: int,
             rss: NDArray[np.float64], coef: NDArray[np.float64]) -> NDArray[np.float64]:
    """The grid's costs, infinite where the cost is not finite or the eliminated lead TL lies
    outside its bounds (when some candidate's lies inside)."""
    rss = np.where(np.isfinite(rss), rss, np.inf)
    lead = "T3" if name == "paper" else "TL"
    if lead in bounds and lead not in fixed and m == 2 and name != "coeffs":
        # the eliminated numerator must be a lead the bounds allow: in closed loop a negative
        # "lead" with no delay mimics the inverse controlled element (u/e at the remnant's
        # frequencies) and would take every seed; the paper's T3 likewise (as its own grid does:
        # on short windows a lead past its 10 s bound took the seeds, and the refinement, held to
        # the bound, ended up to 11 % above the truth start's cost)
        with np.errstate(divide="ignore", invalid="ignore"):
            tl = coef[..., 1] / coef[..., 0]
        lo_tl, hi_tl = bounds[lead]
        ok = (tl >= lo_tl) & (tl <= hi_tl)
        if np.any(ok & np.isfinite(rss)):
            rss = np.where(ok, rss, np.inf)
    return rss


@dataclass(frozen=True, kw_only=True, slots=True)
class _Seed:
    values: dict[str, float]
    rss: float


def _grid(preps: Sequence[Prepared], st: Structure, bounds: Mapping[str, tuple[float, float]],
          fixed: Mapping[str, float], taus: NDArray[np.float64], per_decade: int, max_starts: int
          ) -> tuple[list[_Seed], int]:
    name = st.name
    axes = _axes(name, bounds, fixed, per_decade)
    m = _n_num(name)
    preps = [_coarse(p) for p in preps]
    dt = preps[0].dt
    shifts = np.unique(np.clip(np.rint(taus / dt).astype(np.int64), 0, min(p.n for p in preps) - 2))
    recs = [_rec(p, shifts) for p in preps]
    mesh = np.meshgrid(*[a for _, a in axes], indexing="ij")
    pts = np.stack([x.ravel() for x in mesh], axis=-1)
    names = [k for k, _ in axes]
    rss = np.full((pts.shape[0], shifts.size), np.inf)
    coef = np.zeros((pts.shape[0], shifts.size, m))
    dens = _dens(name, names, pts)
    for i0 in range(0, pts.shape[0], GRID_CHUNK):
        sl = slice(i0, i0 + GRID_CHUNK)
        rss[sl], coef[sl] = _grid_cost_batch(recs, dens[sl], m)
    rss = _lead_ok(name, bounds, fixed, m, rss, coef)
    # seeds: minima of the delay profile (best denominator per delay), then of the profile over
    # the first axis (best delay and other axes per value): distinct basins of both kinds
    picks: list[tuple[int, int]] = []
    prof = rss.min(axis=0)
    arg = rss.argmin(axis=0)
    left, right = np.r_[np.inf, prof[:-1]], np.r_[prof[1:], np.inf]
    mins = np.flatnonzero((prof <= left) & (prof <= right))
    mins = mins[np.argsort(prof[mins])]
    top = float(prof[mins[0]])
    for k in mins[:max_starts]:
        if prof[k] <= 2.0 * max(top, 1e-300) or not picks:
            picks.append((int(arg[k]), int(k)))
    first = mesh[0].shape[0]
    by_first = rss.reshape(first, -1)
    prof1 = by_first.min(axis=1)
    left1, right1 = np.r_[np.inf, prof1[:-1]], np.r_[prof1[1:], np.inf]
    mins1 = np.flatnonzero((prof1 <= left1) & (prof1 <= right1))
    mins1 = mins1[np.argsort(prof1[mins1])][:2]
    for i1 in mins1:
        flat = int(np.argmin(by_first[i1]))
        rest, k = divmod(flat, shifts.size)
        idx = int(i1) * (pts.shape[0] // first) + rest
        if (idx, k) not in picks and prof1[i1] <= 2.0 * max(top, 1e-300):
            picks.append((idx, k))
    cube = rss.reshape(*mesh[0].shape, shifts.size)        # the grid's axes x the delay
    if EXTRA_SEEDS:
        # further seeds: the best local minima of the whole grid (every axis and the delay), so a
        # basin that neither profile shows (a resonance at another frequency and delay within a
        # fraction of a percent of the best, as at a high remnant) is refined too
        low = np.flatnonzero((cube == minimum_filter(cube, size=3, mode="constant", cval=np.inf)).ravel()
                             & np.isfinite(rss.ravel()))
        low = low[np.argsort(rss.ravel()[low])]
        added = 0
        cut = top * (1.0 + EXTRA_WITHIN / sum(p.n - p.skip for p in preps))
        for at in low.tolist():
            if added == EXTRA_SEEDS or rss.ravel()[at] > cut:
                break
            idx, k = divmod(at, shifts.size)
            if (idx, k) not in picks:
                picks.append((idx, k))
                added += 1
    w_axis = next((i for i, k in enumerate(names) if k in ("omega_nm", "omega0")), None)
    if FLAT_SEEDS and w_axis is not None and mesh[0].shape[w_axis] > 1:
        # where the cost is flat along the resonance frequency (within a few noise variances of
        # the best), the best point at each such frequency seeds a refinement too: separate
        # basins along omega behind a ridge between two grid points (a high remnant) are not
        # local minima of the grid, and the best point's refinement goes to one of them only
        by_w = np.moveaxis(cube, w_axis, 0).reshape(cube.shape[w_axis], -1)
        prof_w = by_w.min(axis=1)
        cut_w = top * (1.0 + FLAT_WITHIN / sum(p.n - p.skip for p in preps))
        added = 0
        for iw in np.argsort(prof_w).tolist():
            if added == FLAT_SEEDS or not prof_w[iw] <= cut_w:
                break
            sub = np.unravel_index(int(np.argmin(by_w[iw])), np.moveaxis(cube, w_axis, 0).shape[1:])
            full = (*sub[:w_axis], iw, *sub[w_axis:])
            idx = int(np.ravel_multi_index(full[:-1], mesh[0].shape))
            k = int(full[-1])
            if (idx, k) not in picks:
                picks.append((idx, k))
                added += 1
    if TI_SEEDS and "TI" in names and mesh[0].shape[names.index("TI")] > 1:
        # the lead-lag pair (TL s + 1)/(TI s + 1) has a ridge where it nearly cancels (TL close to
        # TI, both running to the 10 s bound) and, at a high remnant, separate basins along TI
        # within a few noise variances; the best point's refinement follows the ridge to the
        # bound, and the other basins need not be local minima of the coarse grid: the best point
        # of each other TI value within a few noise variances seeds a refinement too
        it_axis = names.index("TI")
        by_t = np.moveaxis(cube, it_axis, 0).reshape(cube.shape[it_axis], -1)
        prof_t = by_t.min(axis=1)
        cut_t = top * (1.0 + TI_WITHIN / sum(p.n - p.skip for p in preps))
        have = {int(np.unravel_index(idx, mesh[0].shape)[it_axis]) for idx, _ in picks}
        added = 0
        for it in np.argsort(prof_t).tolist():
            if added == TI_SEEDS or not prof_t[it] <= cut_t:
                break
            if it in have:
                continue
            sub = np.unravel_index(int(np.argmin(by_t[it])), np.moveaxis(cube, it_axis, 0).shape[1:])
            full = (*sub[:it_axis], it, *sub[it_axis:])
            idx = int(np.ravel_multi_index(full[:-1], mesh[0].shape))
            picks.append((idx, int(full[-1])))
            have.add(it)
            added += 1
    seeds = []
    for idx, k in picks:
        gv = dict(zip(names, map(float, pts[idx]), strict=True))
        vals = _values(name, gv, coef[idx, k])
        vals["tau"] = float(shifts[k] * dt)
        seeds.append(_Seed(values=vals, rss=float(rss[idx, k])))
    return seeds, int(pts.shape[0] * shifts.size)


#: Precision's second, local grid around the best coarse-stage optimum: its resonance frequency
#: times ZOOM_OMEGA ** (-ZOOM_SPAN..ZOOM_SPAN) (a factor 3 each way), its damping times
#: ZOOM_ZETA ** (-1, 0, 1), the delays within ZOOM_DELAY of its delay, its TI held.  Its local
#: minima within ZOOM_WITHIN noise variances of its best point that lie more than one step from
#: every coarse-stage optimum seed a coarse refinement (at most ZOOM_SEEDS, the best first).
ZOOM_SEEDS = 3
ZOOM_OMEGA = 1.15
ZOOM_SPAN = 8
ZOOM_ZETA = 1.4
ZOOM_DELAY = 0.24
ZOOM_WITHIN = 8.0


def _zoom(cpreps: Sequence[Prepared], st: Structure, bounds: Mapping[str, tuple[float, float]],
          fixed: Mapping[str, float], taus: NDArray[np.float64], at: Mapping[str, float],
          known: Sequence[Mapping[str, float]]) -> list[_Seed]:
    """Seeds from the local grid around ``at`` (see :data:`ZOOM_SEEDS`), on the coarse samples.

    At a high remnant the resonance has basins a few noise variances apart along the ridge
    where a lower frequency trades against a shorter delay; the main grid (6 frequencies and 3
    dampings per decade) sees them only as a slope, a finer grid of the resonance alone around
    the optimum found shows them as local minima.
    """
    name = st.name
    m = _n_num(name)

    def ax(k: str, mult: NDArray[np.float64]) -> tuple[str, NDArray[np.float64]]:
        if k in fixed:
            return k, np.array([fixed[k]])
        lo, hi = bounds[k]
        return k, np.unique(np.clip(at[k] * mult, lo, hi))

    axes = [("TI", np.array([at["TI"]])),
            ax("omega_nm", ZOOM_OMEGA ** np.arange(-ZOOM_SPAN, ZOOM_SPAN + 1.0)),
            ax("zeta_nm", ZOOM_ZETA ** np.arange(-1.0, 2.0))]
    dt = cpreps[0].dt
    shifts = np.unique(np.clip(np.rint(taus / dt).astype(np.int64), 0, min(p.n for p in cpreps) - 2))
    shifts = shifts[np.abs(shifts * dt - at["tau"]) <= ZOOM_DELAY + 1e-9]
    if shifts.size == 0:
        return []
    recs = [_rec(p, shifts) for p in cpreps]
    mesh = np.meshgrid(*[a for _, a in axes], indexing="ij")
    pts = np.stack([x.ravel() for x in mesh], axis=-1)
    names = [k for k, _ in axes]
    rss, coef = _grid_cost_batch(recs, _dens(name, names, pts), m)
    rss = _lead_ok(name, bounds, fixed, m, rss, coef)
    if not np.isfinite(rss).any():
        return []
    cube = rss.reshape(*mesh[0].shape, shifts.size)
    low = np.flatnonzero((cube == minimum_filter(cube, size=3, mode="constant", cval=np.inf)).ravel()
                         & np.isfinite(rss.ravel()))
    low = low[np.argsort(rss.ravel()[low])]
    cut = float(rss.min()) * (1.0 + ZOOM_WITHIN / sum(p.n - p.skip for p in cpreps))

    def near(v: Mapping[str, float], tau: float) -> bool:
        return any(abs(math.log(v["omega_nm"] / o["omega_nm"])) <= 1.01 * math.log(ZOOM_OMEGA)
                   and abs(math.log(v["zeta_nm"] / o["zeta_nm"])) <= 1.01 * math.log(ZOOM_ZETA)
                   and abs(tau - o["tau"]) <= 1.01 * dt for o in known)

    out: list[_Seed] = []
    for flat in low.tolist():
        if len(out) == ZOOM_SEEDS or rss.ravel()[flat] > cut:
            break
        idx, k = divmod(flat, shifts.size)
        gv = dict(zip(names, map(float, pts[idx]), strict=True))
        tau = float(shifts[k] * dt)
        if near(gv, tau):
            continue
        vals = _values(name, gv, coef[idx, k])
        vals["tau"] = tau
        out.append(_Seed(values=vals, rss=float(rss[idx, k])))
    return out


# -- the refinement (variable projection) ---------------------------------------------------

@dataclass(frozen=True, kw_only=True, slots=True)
class GeneralFit:
    """A refined estimate of one structure and what the covariance and result need."""

    structure: Structure
    values: dict[str, float]
    free: tuple[str, ...]
    cov: NDArray[np.float64]                       # (len(free), len(free))
    residuals: tuple[NDArray[np.float64], ...]     # output error per recording
    y_model: tuple[NDArray[np.float64], ...]
    nuisance: tuple[NDArray[np.float64], ...]      # offset, mode coefficients / u_off per recording
    free_response: tuple[NDArray[np.float64], ...]  # the fitted free response per recording
    cost: float                                     # objective (prediction errors when whitened)
    n_eff: int
    n_nuisance: int
    whiten: tuple[NDArray[np.float64], ...] | None
    leftover: tuple[ARModel, ...]
    converged: bool
    nfev: int
    message: str
    n_grid: int
    n_starts: int


class _DenPart:
    """What one denominator gives one recording: the exact system, the nuisance regressors, an
    orthonormal basis ``Q`` of their (whitened) span for the projection and the inverse ``Tinv``
    of its triangular factor (the nuisance coefficients are ``Tinv Q' tgt``)."""

    __slots__ = ("AB", "Q", "R", "S", "Tinv", "X", "sc", "system")

    def __init__(self, system: tuple[NDArray[np.float64], ...],
                 AB: tuple[NDArray[np.float64], NDArray[np.float64]], X: NDArray[np.float64],
                 R: NDArray[np.float64], Q: NDArray[np.float64] | None, Tinv: NDArray[np.float64] | None,
                 sc: NDArray[np.float64]) -> None:
        self.system, self.AB, self.X, self.R, self.Q, self.Tinv, self.sc = system, AB, X, R, Q, Tinv, sc
        self.S: NDArray[np.float64] | None = None     # stack_states(X, v), made on first use


class _Problem:
    """Residuals of the projected problem for a structure on prepared recordings.

    The model output is ``sum_i c_i Z_i`` with ``Z_i = s^i/D e^(-tau s) [v]`` the exact delayed
    regressors of the denominator (:func:`._basis.delayed_basis`) and ``c`` the numerator; the
    nuisance terms (output offset, the free modes of the state at t0) are projected out through
    an orthonormal basis cached per denominator.  Recordings at rest with an input offset (a
    regressor bilinear in the numerator) take the general simulation path.
    """

    def __init__(self, preps: Sequence[Prepared], st: Structure, free: tuple[str, ...],
                 fixed: Mapping[str, float], whiten: Sequence[NDArray[np.float64]] | None) -> None:
        self.preps, self.st, self.free, self.fixed = list(preps), st, free, dict(fixed)
        self.whiten = None if whiten is None else [np.asarray(a, float) for a in whiten]
        self.ones = [np.ones(p.n) for p in preps]
        self.fast = all(p.estimate_initial or not p.offsets for p in self.preps)
        self._dens: dict[bytes, list[_DenPart]] = {}
        self._last: tuple[bytes, list[NDArray[np.float64]]] | None = None
        self._lastr: tuple[bytes, NDArray[np.float64], list[tuple[Any, ...]]] | None = None
        self.nsolve = 0

    def values(self, x: NDArray[np.float64]) -> dict[str, float]:
        v = dict(self.fixed)
        v.update(zip(self.free, map(float, x), strict=True))
        return {k: v[k] for k in self.st.names}

    def _filt(self, i: int, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """The objective's rows of a signal on recording ``i``'s samples: through the whitening
        filter (its first p samples dropped) when there is one, and from the recording's
        ``skip`` on (a window's first samples are not in the criterion)."""
        k = self.preps[i].skip
        if self.whiten is None or self.whiten[i].size == 0:
            return z[..., k:] if k else z
        a = self.whiten[i]
        return np.asarray(lfilter(np.concatenate([[1.0], -a]), [1.0], z, axis=-1)[..., a.size + k:])

    def _tf(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        v = self.values(x)
        num, den = self.st.tf(v)
        return np.asarray(num, dtype=np.float64), np.asarray(den, dtype=np.float64), float(v["tau"])

    def _den_parts(self, den: NDArray[np.float64]) -> list[_DenPart]:
        key = den.tobytes()
        hit = self._dens.get(key)
        if hit is not None:
            return hit
        systems: dict[float, tuple[tuple[NDArray[np.float64], ...], tuple[Any, Any]]] = {}
        A, B, _, _ = tf2ss([1.0], den)
        hit = []
        for i, p in enumerate(self.preps):
            if p.dt not in systems:
                sd = discrete_system(den, p.dt)
                systems[p.dt] = (sd, state_filters(sd[0], sd[1][:, 0]))
            sysd, filt = systems[p.dt]
            regs = []
            if p.offsets:
                regs.append(self.ones[i])
            if p.estimate_initial:
                regs += list(_late(free_modes_fast(sysd[0], p.n - p.skip, filt[0]), p.skip))
            R = np.vstack(regs) if regs else np.zeros((0, p.n))
            X = state_responses(den, p.v, p.dt, sysd, filt)
            Q = Tinv = None
            sc = np.ones(R.shape[0])
            if R.shape[0]:
                Rw = self._filt(i, R)
                sc = np.maximum(np.abs(Rw).max(axis=1), 1e-300)
                Q, T = np.linalg.qr((Rw / sc[:, None]).T)
                d = np.abs(np.diag(T))
                if not d.min() > 1e-10 * d.max():       # (nearly) dependent regressors: lstsq
                    Q = None
                else:
                    Tinv = solve_triangular(T, np.eye(T.shape[0]))
            hit.append(_DenPart(sysd, (A, B), X, R, Q, Tinv, sc))
        if len(self._dens) >= 32:
            self._dens.clear()
        self._dens[key] = hit
        return hit

    def _project(self, i: int, dp: _DenPart, tgt: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(tgt with the nuisance span removed, nuisance coefficients)."""
        if not dp.R.shape[0]:
            return tgt, np.zeros(0)
        if dp.Q is None:
            Rw = self._filt(i, dp.R)
            nu = np.linalg.lstsq((Rw / dp.sc[:, None]).T, tgt, rcond=None)[0] / dp.sc
            return tgt - nu @ Rw, nu
        c = dp.Q.T @ tgt
        assert dp.Tinv is not None               # set with Q
        nu = (dp.Tinv @ c) / dp.sc
        return tgt - dp.Q @ c, nu

    def _basis(self, x: NDArray[np.float64], num: NDArray[np.float64], den: NDArray[np.float64],
               tau: float, parts: list[_DenPart]) -> list[NDArray[np.float64]]:
        key = x.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        Zs = []
        for p, dp in zip(self.preps, parts, strict=True):
            if dp.S is None:
                dp.S = stack_states(dp.X, p.v)
            Zs.append(delayed_from_states(den, dp.X, p.v, p.dt, num.size, tau, dp.AB, dp.S))
        self._last = (key, Zs)
        return Zs

    def pieces(self, x: NDArray[np.float64]) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Per recording: (model output y0 without nuisance, nuisance regressors (q, N))."""
        v = self.values(x)
        num, den = self.st.tf(v)
        tau = v["tau"]
        out = []
        for p in self.preps:
            y0 = simulate_tf(num, den, p.t_rel, p.v, tau=tau).y
            regs = []
            if p.offsets:
                regs.append(np.ones(p.n))
            if p.estimate_initial:
                regs += list(_late(free_modes(den, p.n - p.skip, p.dt), p.skip))
            elif p.offsets:
                regs.append(-simulate_tf(num, den, p.t_rel, np.ones(p.n), tau=tau).y)
            R = np.vstack(regs) if regs else np.zeros((0, p.n))
            out.append((np.asarray(y0), R))
        return out

    def solve(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], list[tuple[Any, ...]]]:
        """Objective residuals (whitened when asked) and per recording (residual, yhat, nu, R)."""
        self.nsolve += 1
        x = np.asarray(x, dtype=np.float64)
        if self._lastr is not None and self._lastr[0] == x.tobytes():
            return self._lastr[1], self._lastr[2]
        if not self.fast:
            out = self._solve_general(x)
            self._lastr = (x.tobytes(), *out)
            return out
        num, den, tau = self._tf(x)
        parts_d = self._den_parts(den)
        Zs = self._basis(x, num, den, tau, parts_d)
        c = num[::-1]
        rows = []
        parts: list[tuple[Any, ...]] = []
        for i, (p, dp, Z) in enumerate(zip(self.preps, parts_d, Zs, strict=True)):
            y0 = c @ Z
            row, nu = self._project(i, dp, self._filt(i, p.y - y0))
            yhat = y0 + nu @ dp.R if nu.size else y0
            rows.append(row)
            parts.append((p.y - yhat, yhat, nu, dp.R))
        r = np.asarray(np.concatenate(rows))
        self._lastr = (x.tobytes(), r, parts)
        return r, parts

    def _solve_general(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], list[tuple[Any, ...]]]:
        rows = []
        parts: list[tuple[Any, ...]] = []
        for i, (p, (y0, R)) in enumerate(zip(self.preps, self.pieces(x), strict=True)):
            tgt = self._filt(i, p.y - y0)
            if R.shape[0]:
                Rw = self._filt(i, R)
                sc = np.maximum(np.abs(Rw).max(axis=1), 1e-300)
                nu = np.linalg.lstsq((Rw / sc[:, None]).T, tgt, rcond=None)[0] / sc
            else:
                nu = np.zeros(0)
            yhat = y0 + nu @ R
            rows.append(tgt - nu @ self._filt(i, R) if R.shape[0] else tgt)
            parts.append((p.y - yhat, yhat, nu, R))
        return np.asarray(np.concatenate(rows)), parts

    def residuals(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.solve(x)[0]

    def jac(self, x: NDArray[np.float64], r0: NDArray[np.float64], lo: NDArray[np.float64],
            hi: NDArray[np.float64], *, central: bool = True) -> NDArray[np.float64]:
        """Jacobian of the projected residuals: parameters that move only the numerator in
        closed form (the regressors are linear in it), the others by differences (central, or
        forward for the refinement's steps; one-sided at a bound)."""
        x = np.asarray(x, dtype=np.float64)
        J = np.empty((r0.size, x.size))
        fast = self.fast
        if fast:
            num, den, tau = self._tf(x)
            parts_d = self._den_parts(den)
            Zs = self._basis(x, num, den, tau, parts_d)
        for j in range(x.size):
            h = (1e-6 if central else 1e-7) * max(abs(x[j]), _scale(self.free[j]))
            up, dn = x.copy(), x.copy()
            up[j] = min(x[j] + h, hi[j])
            dn[j] = max(x[j] - h, lo[j]) if central else x[j]
            if up[j] == x[j]:
                dn[j] = max(x[j] - h, lo[j])
            if fast:
                nu_, du_, tu_ = self._tf(up)
                nd_, dd_, td_ = (num, den, tau) if dn[j] == x[j] else self._tf(dn)
                if (tu_ == tau and td_ == tau and np.array_equal(du_, den) and np.array_equal(dd_, den)
                        and nu_.size == num.size and nd_.size == num.size):
                    dc = (nu_[::-1] - nd_[::-1]) / (up[j] - dn[j])
                    cols = []
                    for i, (dp, Z) in enumerate(zip(parts_d, Zs, strict=True)):
                        cols.append(self._project(i, dp, self._filt(i, -(dc @ Z)))[0])
                    J[:, j] = np.concatenate(cols)
                    continue
                if not central and nu_.size == num.size:
                    # a refinement step: the derivative of the nuisance span is left out (Kaufman's
                    # variable-projection Jacobian), so a step needs the regressors only
                    cols = []
                    nus = self.solve(x)[1]
                    for i, (p, dp, Z) in enumerate(zip(self.preps, parts_d, Zs, strict=True)):
                        same = np.array_equal(du_, den)
                        Sp = None
                        if same:
                            if dp.S is None:
                                dp.S = stack_states(dp.X, p.v)
                            Xp, ABp, Sp = dp.X, dp.AB, dp.S
                        else:
                            Ap, Bp, _, _ = tf2ss([1.0], du_)
                            sd = discretize(Ap, Bp, np.eye(Ap.shape[0]), np.zeros((Ap.shape[0], 1)), p.dt)
                            fp = state_filters(sd.Phi, sd.G[:, 0])
                            Xp, ABp = state_responses(du_, p.v, p.dt, (sd.Phi, sd.G, sd.Gb), fp), (Ap, Bp)
                        Zp = delayed_from_states(du_, Xp, p.v, p.dt, num.size, tu_, ABp, Sp)
                        dy = nu_[::-1] @ Zp - num[::-1] @ Z
                        if p.estimate_initial and not same:   # the free modes move with the poles
                            k0 = 1 if p.offsets else 0
                            nu = nus[i][2][k0:]
                            dy = dy + nu @ _late(free_modes_fast(sd.Phi, p.n - p.skip, fp[0]), p.skip) \
                                - nu @ dp.R[k0:]
                        cols.append(self._project(i, dp, self._filt(i, -dy / (up[j] - x[j])))[0])
                    J[:, j] = np.concatenate(cols)
                    continue
            ru = self.solve(up)[0] if up[j] != x[j] else r0
            rd = self.solve(dn)[0] if dn[j] != x[j] else r0
            J[:, j] = (ru - rd) / (up[j] - dn[j])
        return J


def _scale(name: str) -> float:
    """A typical magnitude of a parameter (finite-difference steps near 0)."""
    return {"tau": 0.01, "zeta_nm": 0.01, "zeta": 0.01}.get(name, 1e-3)


def _clip_start(vals: dict[str, float], free: tuple[str, ...], lo: NDArray[np.float64],
                hi: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.array([vals[k] for k in free], dtype=float)
    for j, k in enumerate(free):
        a, b = lo[j], hi[j]
        if not math.isfinite(x[j]):
            x[j] = math.sqrt(a * b) if a > 0 and math.isfinite(b) else 1.0
        span = (b - a) if math.isfinite(b - a) else abs(x[j]) + 1.0
        x[j] = float(np.clip(x[j], a + 1e-9 * span, b - 1e-9 * span))
        if k == "K" and x[j] == 0.0:
            x[j] = 1e-6
    return x


#: Local minima of the whole grid seeded beside those of the delay and first-axis profiles.
EXTRA_SEEDS = 4

#: ... those whose grid cost is within this many noise variances of the best grid point's.
EXTRA_WITHIN = 60.0

#: The best grid points of at most this many other resonance frequencies seed the refinement
#: when their cost is within FLAT_WITHIN noise variances of the best grid point's.
FLAT_SEEDS = 2
FLAT_WITHIN = 3.0

#: The best grid point of each other value of precision's lag TI seeds a refinement too when its
#: cost is within TI_WITHIN noise variances of the best grid point's (at most TI_SEEDS, the
#: cheapest first; TI values that already seed one are skipped).
TI_SEEDS = 4
TI_WITHIN = 15.0

#: Coarse-stage optima within this many noise variances of the best are refined on every sample.
POLISH_WITHIN = 8.0

#: ... at most this many.
POLISH_MAX = 4

#: Coarse-stage optima whose parameters all agree within this relative tolerance (the delay within
#: half the grid's step) are one basin, polished once: the coarse stage stops a few per cent short
#: of its optimum.
POLISH_SAME = 0.1

#: Tolerances (scipy's ftol = xtol = gtol) of the coarse stage and of the refinement on every
#: sample (from a start a few Gauss-Newton steps from its optimum).
COARSE_TOL = 1e-4
POLISH_TOL = 1e-8

#: The best refinement is refined again on central differences (at most FINAL_NFEV evaluations)
#: when a bounded Gauss-Newton step from it predicts a decrease of more than FINAL_GAIN of the cost.
FINAL_NFEV = 30
FINAL_GAIN = 1e-7


def _refine(prob: _Problem, x0: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64],
            max_nfev: int = 200, tol: float = 1e-10, central: bool = False
            ) -> tuple[NDArray[np.float64], float, bool, int, str]:
    def jac(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return prob.jac(x, prob.residuals(x), lo, hi, central=central)

    sol = least_squares(prob.residuals, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                        ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev)
    r = prob.solve(sol.x)[0]
    return sol.x, float(r @ r), bool(sol.status > 0), int(sol.nfev), str(sol.message)


def fit_structure(preps: Sequence[Prepared], structure: str | Structure, *,
                  bounds: Mapping[str, tuple[float, float]], fixed: Mapping[str, float],
                  taus: NDArray[np.float64], noise: str, per_decade: int = 12, max_starts: int = 3,
                  starts: Sequence[Mapping[str, float]] = ()) -> GeneralFit:
    """Global grid + refinement of ``structure`` on ``preps`` (see the module docstring).

    ``noise``: "ar" refines again on the prediction errors of an AR model of the residuals (when
    they are coloured); "sandwich"/"white" keep output error.  ``starts``: further start values
    (every parameter of the structure, normalized data), refined beside the grid's seeds.
    """
    st = get_structure(structure)
    free = tuple(k for k in st.names if k not in fixed)
    lo = np.array([bounds[k][0] for k in free], dtype=float)
    hi = np.array([bounds[k][1] for k in free], dtype=float)
    seeds, n_grid = _grid(preps, st, bounds, fixed, taus, per_decade, max_starts)
    seeds += [_Seed(values={k: float(v[k]) for k in st.names}, rss=math.nan) for v in starts]
    prob = _Problem(preps, st, free, fixed, None)
    best: tuple[NDArray[np.float64], float, bool, int, str] | None = None
    tried: list[NDArray[np.float64]] = []
    # every seed is refined first on the grid's coarser samples (cheap; the basins are the same),
    # then the best of them, and any other within a few noise variances, on every sample
    cpreps = [_coarse(p) for p in preps]
    coarse = any(c is not p for c, p in zip(cpreps, preps, strict=True))
    cprob = _Problem(cpreps, st, free, fixed, None) if coarse else prob
    stage: list[tuple[NDArray[np.float64], float, bool, int, str]] = []
    for s in seeds:
        vals = dict(s.values)
        vals.update(fixed)
        x0 = _clip_start(vals, free, lo, hi)
        try:
            stage.append(_refine(cprob, x0, lo, hi, tol=COARSE_TOL if coarse else 1e-10))
        except (ValueError, np.linalg.LinAlgError):
            continue
    if coarse and stage and ZOOM_SEEDS and st.name == "precision" and {"omega_nm", "zeta_nm"} <= set(free):
        # a local grid of the resonance around the best coarse optimum (see _zoom)
        centre = cprob.values(min(stage, key=lambda c: c[1])[0])
        for s in _zoom(cpreps, st, bounds, fixed, taus, centre, [cprob.values(c[0]) for c in stage]):
            vals = dict(s.values)
            vals.update(fixed)
            try:
                stage.append(_refine(cprob, _clip_start(vals, free, lo, hi), lo, hi, tol=COARSE_TOL))
            except (ValueError, np.linalg.LinAlgError):
                continue
    nfev0 = sum(c[3] for c in stage)
    if coarse and stage:
        top = min(c[1] for c in stage)
        n_c = sum(p.n - p.skip for p in cpreps)
        near: list[tuple[NDArray[np.float64], float, bool, int, str]] = []
        same_atol = np.array([GRID_STEP / 2 if k == "tau" else 1e-3 for k in free])
        for c in sorted(stage, key=lambda c: c[1]):
            if c[1] > top + POLISH_WITHIN * top / max(n_c, 1) or len(near) == POLISH_MAX:
                break
            if not any(np.allclose(c[0], o[0], rtol=POLISH_SAME, atol=same_atol) for o in near):  # once
                near.append(c)
        polished = []
        for c in near:
            try:
                polished.append(_refine(prob, c[0], lo, hi, tol=POLISH_TOL))
            except (ValueError, np.linalg.LinAlgError):
                continue
        stage = polished
    for res in stage:
        tried.append(res[0])
        if best is None or res[1] < best[1]:
            best = res
    j_best: NDArray[np.float64] | None = None
    if best is not None and free:
        # the refinement can stop on its step size in a flat valley along a bound (a time
        # constant at its limit, a resonance running to its frequency bound) where the
        # forward-difference, Kaufman-form steps crawl: the central-difference Jacobian (needed
        # for the covariance anyway) predicts what a bounded Gauss-Newton step still gains, and
        # a few steps on it finish the valley when that is more than FINAL_GAIN of the cost
        r_b = prob.residuals(best[0])
        j_best = prob.jac(best[0], r_b, lo, hi)
        step = lsq_linear(j_best, -r_b, bounds=(lo - best[0], hi - best[0]), tol=1e-10).x
        rn = r_b + j_best @ step
        if float(r_b @ r_b - rn @ rn) > FINAL_GAIN * best[1]:
            try:
                fin = _refine(prob, best[0], lo, hi, max_nfev=FINAL_NFEV, central=True)
            except (ValueError, np.linalg.LinAlgError):
                fin = best
            if fin[1] < best[1]:
                best = (fin[0], fin[1], fin[2], best[3] + fin[3], fin[4])
                j_best = None
    if best is not None:
        best = (best[0], best[1], best[2], best[3] + nfev0, best[4])
    if best is None:
        raise ConvergenceError(f"structure {st.name!r}: no refinement succeeded from {len(seeds)} start(s)")
    whiten = None
    if noise == "ar":
        _, parts = prob.solve(best[0])
        models = [fit_ar(r[p.skip:]) for (r, *_), p in zip(parts, preps, strict=True)]
        if any(m.order for m in models):
            whiten = [m.a for m in models]
            prob = _Problem(preps, st, free, fixed, whiten)
            cand = [_refine(prob, x, lo, hi) for x in [best[0], *[t for t in tried if t is not best[0]]][:2]]
            best = min(cand, key=lambda c: c[1])
    xb = best[0]
    r_obj, parts = prob.solve(xb)
    J = j_best if j_best is not None and whiten is None else prob.jac(xb, r_obj, lo, hi)
    blocks, at = [], 0
    sizes = [p.n - p.skip - (0 if whiten is None else whiten[i].size) for i, p in enumerate(preps)]
    for n in sizes:
        blocks.append(J[at: at + n])
        at += n
    leftover, at = [], 0
    for n in sizes:
        leftover.append(ARModel(a=np.zeros(0), sigma2=float(r_obj[at: at + n] @ r_obj[at: at + n] / n))
                        if noise == "white" else fit_ar(r_obj[at: at + n]))
        at += n
    n_nu = sum(part[2].size for part in parts)
    n_ar = sum(a.size for a in whiten or ())
    n_eff = sum(sizes)
    cov = sandwich(blocks, leftover, n_eff / max(n_eff - len(free) - n_nu - n_ar, 1)) if free else \
        np.zeros((0, 0))
    free_resp = []
    for (_res, _yhat, nu, R), p in zip(parts, preps, strict=True):
        k0 = 1 if p.offsets else 0
        free_resp.append(nu[k0:] @ R[k0:] if p.estimate_initial else np.zeros(p.n))
    return GeneralFit(structure=st, values=prob.values(xb), free=free, cov=cov,
                      residuals=tuple(pt[0] for pt in parts), y_model=tuple(pt[1] for pt in parts),
                      nuisance=tuple(pt[2] for pt in parts), free_response=tuple(free_resp),
                      cost=float(r_obj @ r_obj), n_eff=n_eff, n_nuisance=n_nu,
                      whiten=None if whiten is None else tuple(whiten), leftover=tuple(leftover),
                      converged=best[2], nfev=best[3], message=best[4], n_grid=n_grid,
                      n_starts=len(seeds))


def wald(values: Mapping[str, float], std: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """95 % intervals: the Wald interval, widened to the one from the log of the parameter.

    For a parameter that cannot be negative (time constants, frequencies, dampings, A1, A2) and
    for a gain whose Wald interval excludes 0, the interval is the hull of ``v -+ z s`` and of the
    delta-method interval of ``ln |v|`` mapped back, ``v exp(-+ z s/|v|)``; the delay and
    gains of uncertain sign keep the Wald interval.  Clipped at 0 for parameters that cannot be
    negative.

    Why: on multisine data the information comes from a few lines, and the estimates of such
    parameters are skewed towards large values with a standard error that grows with the
    estimate (a resonance's frequency and damping, a coefficient A2 = omega0^2).  The interval
    in the log is the first-order one of that parametrization; the hull is never narrower than
    the Wald interval.  Measured on open-loop multisine tracking (30 pilots per structure,
    remnant 10-50 %): coverage of all parameters together precision 90.0 -> 93.3 %, lead-nm
    91.3 -> 93.3 %, coeffs 80.7 -> 84.0 %, paper 90.7 -> 92.0 % (BENCHMARKS.md, model structures).

    Examples
    --------
    >>> ci = wald({"omega_nm": 10.0, "tau": 0.2, "K": 0.1}, {"omega_nm": 2.0, "tau": 0.01, "K": 1.0})
    >>> [round(x, 3) for x in ci["omega_nm"]], [round(x, 3) for x in ci["tau"]], ci["K"][0] < 0
    ([6.08, 14.799], [0.18, 0.22], True)
    """
    out = {}
    for k, v in values.items():
        s = std.get(k, 0.0)
        lo, hi = v - Z_95 * s, v + Z_95 * s
        rule = PARAMETERS[k].rule
        a = abs(v)
        if s > 0 and a > 0 and k != "tau" and (rule == "positive" or a > Z_95 * s):
            g = math.exp(min(Z_95 * s / a, 700.0))
            lo, hi = (min(lo, a / g), max(hi, a * g)) if v > 0 else (min(lo, -a * g), max(hi, -a / g))
        if rule != "any":
            lo = max(lo, 0.0)
        out[k] = (lo, hi)
    return out
