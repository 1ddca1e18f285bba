"""The small-sample threshold of the likelihood ratio of the weighted line criterion (open loop).

The open-loop intervals (:func:`pilotmodel.identify._profile.line_likelihood_intervals`) are the
likelihood-ratio region of ``c = sum_k 2 |Y_k - H(j w_k) E_k|^2 / var_k`` over an input's lines,
each line weighted by the remnant's variance read off its neighbouring bins.  Two things make the
ratio heavier-tailed than the chi-square(1) or F(1, nu) that a threshold would take from theory,
and both are small-sample effects of a few lines: the weights are estimates (a parameter that
many lines share has a ratio whose mean is ``(nu - 2)/(nu - 4)``, not 1), and the model is not
linear in a resonance seen at 3-4 lines.  Both are measured here by a parametric bootstrap at
the lines, tiny problems of tens of complex points, vectorized over the draws.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["line_lr_calibration"]

#: The linearization is singular when the smallest singular value of its column-scaled Jacobian
#: is below this share of the largest (finite differences at 1e-6 leave about that much of two
#: equal columns apart).
_SINGULAR = 1e-5


def _batch_response(structure: str, values: dict[str, float], free: Sequence[str], Z: NDArray[np.float64],
                    w: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``H(j w)`` of ``structure`` at every row of ``Z`` (the free parameters; the others from
    ``values``): shape (rows, lines).  The structure's polynomials row by row, then evaluated at
    once (every row's polynomials have the same degrees)."""
    from ..model import get_structure

    st = get_structure(structure)
    names = list(st.names)
    full = np.tile(np.array([float(values[k]) for k in names]), (len(Z), 1))
    full[:, [names.index(k) for k in free]] = Z
    tf = st.tf
    pairs = [tf(dict(zip(names, row, strict=True))) for row in full.tolist()]
    s = 1j * np.asarray(w, dtype=float)
    N = np.array([a for a, _ in pairs], dtype=float)
    D = np.array([b for _, b in pairs], dtype=float)
    pn = s[None, :] ** np.arange(N.shape[1] - 1, -1, -1)[:, None]
    pd = s[None, :] ** np.arange(D.shape[1] - 1, -1, -1)[:, None]
    taus = full[:, names.index("tau")] if "tau" in names else np.zeros(len(Z))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        h = (N @ pn) / (D @ pd) * np.exp(-np.outer(taus, s))
    return np.asarray(h, dtype=np.complex128)


def _linear_ratios(J: NDArray[np.float64], noise: NDArray[np.float64], weight: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """Each parameter's likelihood ratio of the linear model ``J`` (2K x p) for every draw of the
    noise (B x 2K, unit variance) and the criterion's weights (B x 2K): ``beta_j^2 / (A^-1)_jj``
    with ``A = J' W J`` and ``beta = A^-1 J' W n``, shape (B, p)."""
    A = np.einsum("bk,ki,kj->bij", weight, J, J)
    g = (weight * noise) @ J
    d = np.sqrt(np.maximum(np.einsum("bii->bi", A), 1e-300))
    An = A / d[:, :, None] / d[:, None, :]
    with np.errstate(all="ignore"):
        try:
            Ai = np.linalg.inv(An)
        except np.linalg.LinAlgError:
            Ai = np.linalg.pinv(An, rcond=1e-13)
        Ai = Ai / d[:, :, None] / d[:, None, :]
        beta = np.einsum("bij,bj->bi", Ai, g)
        out = beta * beta / np.einsum("bii->bi", Ai)
    return np.where(np.isfinite(out), out, 0.0)


def line_lr_calibration(structure: str, values: dict[str, float], free: Sequence[str],
                        w: NDArray[np.float64], E: NDArray[np.complex128], lo: NDArray[np.float64],
                        hi: NDArray[np.float64], nu: int | None, *, level: float = 0.95, draws: int = 40,
                        reference_draws: int = 4000, seed: int = 0, iterations: int = 12,
                        order: Sequence[tuple[int, int]] = ()) -> NDArray[np.float64]:
    """Each free parameter's threshold on the weighted line criterion's likelihood ratio, for its
    small sample: the linearized ratio's quantile times a Bartlett-type factor of the nonlinearity,
    both by a parametric bootstrap at the lines.

    The data are drawn at the estimate ``theta`` (``values``): ``Y*_k = H(j w_k; theta) E_k +
    n_k``, ``n_k`` complex Gaussian of the line's variance (unit real and imaginary parts: ``E``
    is already weighted), and, for variances estimated with ``nu`` degrees of freedom, each
    line's weight in the criterion redrawn as ``(nu - 2)/chi2(nu)`` (the criterion's own weights
    are estimates: with many lines they make the ratio's mean ``(nu - 2)/(nu - 4)``, not 1, and
    its quantile that of neither chi-square(1) nor F(1, nu)).

    1. The linearized ratio ``Q_j``, of the model's Jacobian at ``theta`` under those draws, has
       a distribution that the draws give cheaply (``reference_draws`` of them: linear algebra
       only); its ``level`` quantile ``q_j`` is the threshold of a linear model: 3.93 for a
       parameter that one line determines (``nu = 16``), up to 1.17 x 3.84 = 4.48 for one that
       many lines share alike.
    2. ``draws`` of them are refitted in full (Levenberg-Marquardt from ``theta``, all at once),
       with every parameter free and with parameter ``j`` held at ``theta_j``: ``LR*_j`` is the
       rise.  The threshold is ``q_j max(1, sum LR*_j / sum Q*_j)`` over the same draws:
       Bartlett's correction of the ratio's mean for the model's nonlinearity (a resonance seen
       at 3-4 lines), a ratio of two correlated sums.  It only widens: a criterion flatter than
       its linearization (refits held by a bound, a near-cancellation family) is not taken as
       evidence of a narrower region at the truth.

    A parameter the model is linear in (the others held) has the factor 1 exactly.

    Parameters
    ----------
    structure : str
        The structure.
    values : dict of str to float
        The estimate (every parameter).
    free : sequence of str
        The free parameters (the order of ``lo``, ``hi`` and of the thresholds).
    w : ndarray
        The lines (rad/s).
    E : ndarray of complex
        The input at the lines, weighted by ``sqrt(2 / var_k)``.
    lo, hi : ndarray
        The free parameters' bounds (refits are kept within them).
    nu : int or None
        Degrees of freedom of the lines' variance estimates; None: known variances.
    level : float
        Confidence level.
    draws, reference_draws : int
        Bootstrap draws refitted, and draws of the linearized ratio.
    seed : int
        Seed of the draws (the caller derives it from the data: the result is deterministic).
    iterations : int
        Levenberg-Marquardt iterations of each refit.
    order : sequence of (int, int)
        Pairs of free parameters ``(a, b)`` with ``x[a] >= x[b]`` by convention (the paper's two
        lags): a refit holding one keeps the other on its side, as the profile does.

    Returns
    -------
    ndarray
        The threshold of each free parameter; where the linearization at ``theta`` is singular
        (the paper's two lags equal), one line's: ``(nu - 2)/nu F(1, nu)`` (chi-square(1)'s
        quantile for known variances), for every parameter.

    Examples
    --------
    A gain alone is linear, seen at one line: the threshold is the (nu - 2)/nu F(1, nu) of one
    line's estimated variance, 3.93 for ``nu = 16`` (to the draws' accuracy).  At eight lines
    the estimated weights make the ratio heavier: about 1.17 x 3.84.

    >>> v = {"K": 2.0, "omega_nm": 11.0, "zeta_nm": 0.2, "tau": 0.2}
    >>> one = line_lr_calibration("gain-nm", v, ["K"], np.array([2.0]), np.array([6.0 + 0j]),
    ...                           np.array([-10.0]), np.array([10.0]), 16, reference_draws=40000)
    >>> bool(abs(one[0] - 3.93) < 0.15)
    True
    >>> w = np.array([0.4, 1.0, 2.3, 4.1, 6.6, 10.5, 14.3, 18.0])
    >>> E = 6.0 * np.exp(1j * np.arange(8.0))
    >>> many = line_lr_calibration("gain-nm", v, ["K"], w, E, np.array([-10.0]), np.array([10.0]), 16,
    ...                            reference_draws=40000)
    >>> bool(4.2 < many[0] < 4.8)
    True
    """
    from scipy.stats import chi2
    from scipy.stats import f as f_dist

    free = list(free)
    p = len(free)
    w = np.asarray(w, dtype=float)
    E = np.asarray(E, dtype=complex)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    x = np.array([values[k] for k in free], dtype=float)
    base_thr = float(chi2.ppf(level, 1))
    # one line's ratio: (nu - 2)/nu F(1, nu) for an estimated variance, chi-square(1) for a known one
    single = float(f_dist.ppf(level, 1, nu) * (nu - 2.0) / nu) if nu is not None and nu > 2 else base_thr
    if p == 0:
        return np.full(p, base_thr)
    K = w.size
    rng = np.random.default_rng(seed)
    est = nu is not None and nu > 2

    def weights(n: int) -> NDArray[np.float64]:
        wt = (nu - 2.0) / rng.chisquare(nu, (n, K)) if est and nu is not None else np.ones((n, K))
        return np.concatenate([wt, wt], axis=1)

    h = 1e-6 * np.maximum(np.abs(x), 1e-3)

    def model(Z: NDArray[np.float64]) -> NDArray[np.float64]:
        m = _batch_response(structure, values, free, Z, w) * E[None, :]
        return np.concatenate([m.real, m.imag], axis=1)

    y0 = model(x[None, :])[0]
    J0 = (model(x[None, :] + np.diag(h)) - y0[None, :]).T / h          # (2K, p): the linearization
    # a singular linearization (the paper's two lags equal: their columns alike) has no linear
    # model to calibrate against: the threshold of one line's estimated variance, for every one
    norms = np.sqrt(np.sum(J0 * J0, axis=0))
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(J0 / np.where(norms > 0, norms, 1.0), compute_uv=False)
    if not (np.all(np.isfinite(sv)) and np.all(norms > 0) and sv[-1] > _SINGULAR * sv[0]):
        return np.full(p, single)
    # 1. the linearized ratio's quantile
    ref = _linear_ratios(J0, rng.standard_normal((reference_draws, 2 * K)), weights(reference_draws))
    q_lin = np.quantile(ref, level, axis=0) if reference_draws >= 20 else np.full(p, base_thr)
    if draws < 2:
        return np.asarray(q_lin, dtype=float)
    # 2. the nonlinear refits: (draw, held parameter or none), masks of the free ones
    noise = rng.standard_normal((draws, 2 * K))
    wts = weights(draws)
    S = np.sqrt(wts)
    Q = _linear_ratios(J0, noise, wts)
    P = draws * (p + 1)
    held = np.tile(np.arange(-1, p), draws)                             # -1: every parameter free
    pick = np.repeat(np.arange(draws), p + 1)
    M = np.ones((P, p))
    M[held >= 0, held[held >= 0]] = 0.0
    data = y0[None, :] + noise[pick]                                    # (P, 2K)
    Sp = S[pick]
    Z = np.tile(x, (P, 1))
    r = (data - y0[None, :]) * Sp
    c = np.einsum("ij,ij->i", r, r)
    lam = np.full(P, 1e-3)
    eye = np.eye(p)
    # each problem's Jacobian (unweighted), fresh where its last step was taken: the estimate's
    # own to begin with
    Jall = np.repeat(J0[None, :, :], P, axis=0)
    stale = np.zeros(P, dtype=bool)
    active = np.arange(P)
    for _ in range(iterations):
        if active.size == 0:
            break
        redo = active[stale[active]]
        if redo.size:                   # the point and its forward steps in each parameter, at once
            Zs = np.repeat(Z[redo][None, :, :], p + 1, axis=0)
            Zs[np.arange(1, p + 1), :, np.arange(p)] += h[:, None]
            ms = model(Zs.reshape(-1, p)).reshape(p + 1, redo.size, 2 * K)
            Jall[redo] = np.transpose((ms[1:] - ms[:1]) / h[:, None, None], (1, 2, 0))
            stale[redo] = False
        Za, Sa, Ma = Z[active], Sp[active], M[active]
        J = Jall[active] * Sa[:, :, None] * Ma[:, None, :]
        ra = r[active]
        A = np.einsum("pki,pkj->pij", J, J)
        g = np.einsum("pki,pk->pi", J, ra)
        dg = np.einsum("pii->pi", A)
        Al = (A + lam[active, None, None] * dg[:, :, None] * eye + (1.0 - Ma)[:, :, None] * eye
              + 1e-12 * eye)
        with np.errstate(all="ignore"):
            step = np.linalg.solve(Al, g[..., None])[..., 0] * Ma
        Zt = np.clip(Za + np.where(np.isfinite(step), step, 0.0), lo, hi)
        for a, b in order:              # x[a] >= x[b]: the held one bounds the other
            ha, hb = held[active] == a, held[active] == b
            Zt[ha, b] = np.minimum(Zt[ha, b], Zt[ha, a])
            Zt[hb, a] = np.maximum(Zt[hb, a], Zt[hb, b])
        rt = (data[active] - model(Zt)) * Sa
        ct = np.einsum("ij,ij->i", rt, rt)
        ct = np.where(np.isfinite(ct), ct, np.inf)
        ca = c[active]
        ok = ct < ca
        # converged: the criterion moves by less than 1e-6 of itself (the ratios are needed to a
        # small fraction of a unit)
        done = np.abs(ca - ct) <= 1e-6 * (1.0 + ca)
        idx = active[ok]
        Z[idx], r[idx], c[idx] = Zt[ok], rt[ok], ct[ok]
        stale[idx] = True
        lam[active] = np.where(ok, lam[active] / 4.0, lam[active] * 8.0)
        active = active[~done & (lam[active] < 1e8)]
    c = c.reshape(draws, p + 1)
    lr = np.maximum(c[:, 1:] - np.min(c, axis=1, keepdims=True), 0.0)   # (B, p)
    num, den = np.sum(lr, axis=0), np.sum(Q, axis=0)
    ok = np.isfinite(num) & (den > 0)
    fac = np.where(ok, num / np.where(ok, den, 1.0), 1.0)
    # the correction only widens: a criterion flatter than its linearization (refits held by a
    # bound, a near-cancellation family) says nothing of a narrower region at the truth, and the
    # region's other minima and open sides already cover those directions
    return np.asarray(q_lin * np.maximum(fac, 1.0), dtype=float)
