"""Residual noise models and the covariance of the estimates.

For least squares with residual covariance Sigma, the estimate's covariance is the sandwich
``(J'J)^-1 J' Sigma J (J'J)^-1``; with white residuals it reduces to ``s^2 (J'J)^-1``.  Each
recording's residuals get an autoregressive model AR(p), p chosen by BIC (least squares),
whose spectrum ``S(w) = s_e^2 / |A(e^jw)|^2`` gives ``J' Sigma J`` through
the FFT of the Jacobian columns (zero-padded to at least 2N, so the lagged products are
linear, not circular).  This keeps the intervals honest under coloured remnant.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ARModel", "block_length", "fit_ar", "sandwich"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ARModel:
    """r[n] = sum_k a[k] r[n-k] + e[n], var(e) = sigma2."""

    a: NDArray[np.float64]
    sigma2: float

    @property
    def order(self) -> int:
        return int(self.a.size)

    def spectrum(self, nfft: int) -> NDArray[np.float64]:
        """Two-sided power spectrum at the nfft FFT frequencies (per sample)."""
        if nfft <= self.a.size:
            raise ValueError(f"nfft {nfft} must exceed the AR order {self.a.size}")
        poly = np.zeros(nfft)
        poly[0] = 1.0
        poly[1: self.a.size + 1] = -self.a
        A = np.fft.fft(poly)
        return self.sigma2 / np.abs(A) ** 2

    @property
    def variance(self) -> float:
        """Variance of r implied by the model (sigma2 / integral of |A|^-2)."""
        return float(np.mean(self.spectrum(4096)))

    @property
    def corr_time(self) -> float:
        """Sum of the autocorrelations (in samples): 1 for white residuals."""
        if self.order == 0:
            return 1.0
        s0 = self.sigma2 / (1.0 - float(self.a.sum())) ** 2  # spectrum at frequency 0
        return float(s0 / self.variance)


def fit_ar(r: NDArray[np.float64], *, pmax: int | None = None) -> ARModel:
    """AR model of the residuals, order 0..pmax chosen by BIC.

    Least squares (the covariance method, one QR of the lagged matrix serves every order):
    unlike the Yule-Walker equations it is not biased towards zero for strongly correlated
    remnant (an AR(1) coefficient near 1), which matters for the whitening.  Coefficients whose
    polynomial has a root at or outside 0.995 are shrunk inside, so the spectrum stays finite.
    """
    n = r.size
    if pmax is None:
        pmax = int(min(30, max(0, n // 20)))
    x = r - r.mean()
    var0 = float(x @ x / n)
    if var0 <= 0 or pmax == 0:
        return ARModel(a=np.zeros(0), sigma2=max(var0, 0.0))
    X = np.lib.stride_tricks.sliding_window_view(x, pmax + 1)[:, ::-1]   # rows: x[t], x[t-1], ...
    target, lags = X[:, 0], X[:, 1:]
    m = target.size
    # one triangular factor of [lags, target]: R[:p, :p] for every order, its last column Q' target
    Ra = np.asarray(np.linalg.qr(np.column_stack([lags, target]), mode="r"))
    R, qy = Ra[:pmax, :pmax], Ra[:pmax, pmax]
    rss = float(target @ target) - np.concatenate([[0.0], np.cumsum(qy * qy)])  # RSS for p = 0..pmax
    rss = np.maximum(rss, 1e-300)
    bic = m * np.log(rss / m) + np.arange(pmax + 1) * np.log(m)
    p = int(np.argmin(bic))
    if p == 0:
        return ARModel(a=np.zeros(0), sigma2=var0)
    a = np.linalg.solve(R[:p, :p], qy[:p])
    roots = np.roots(np.concatenate([[1.0], -a]))
    big = float(np.max(np.abs(roots))) if roots.size else 0.0
    if big >= 0.995:
        a = a * (0.995 / big) ** np.arange(1, p + 1)
    return ARModel(a=np.asarray(a), sigma2=float(rss[p] / m))


def sandwich(J_blocks: Sequence[NDArray[np.float64]], models: Sequence[ARModel],
             dof_scale: float) -> NDArray[np.float64]:
    """Covariance of the least-squares estimate: (J'J)^-1 (sum_r J_r' Sigma_r J_r) (J'J)^-1.

    ``J_blocks``: each recording's rows of the Jacobian; ``dof_scale``: N/(N - n_params),
    the small-sample correction of the residual variance.
    """
    npar = J_blocks[0].shape[1]
    JtJ = np.zeros((npar, npar))
    M = np.zeros((npar, npar))
    for J, ar in zip(J_blocks, models, strict=True):
        JtJ += J.T @ J
        if ar.order == 0:
            M += ar.sigma2 * (J.T @ J)
            continue
        n = J.shape[0]
        nfft = 1 << int(np.ceil(np.log2(2 * n)))
        F = np.fft.rfft(J, nfft, axis=0)
        S = ar.spectrum(nfft)[: F.shape[0]]
        w = np.full(F.shape[0], 2.0)
        w[0] = 1.0
        if nfft % 2 == 0:
            w[-1] = 1.0
        M += np.real((np.conj(F) * (w * S)[:, None]).T @ F) / nfft
    scale = np.sqrt(np.diag(JtJ))
    scale[scale == 0] = 1.0
    JtJn = JtJ / np.outer(scale, scale)
    inv = np.linalg.pinv(JtJn, rcond=1e-13) / np.outer(scale, scale)
    cov = inv @ M @ inv * dof_scale
    return np.asarray(0.5 * (cov + cov.T))


def block_length(models: Sequence[ARModel], n: int) -> int:
    """Block length for the moving-block bootstrap: a few correlation times, >= n^(1/3)."""
    ct = max(m.corr_time for m in models) if models else 1.0
    return int(max(1, min(n // 4, max(round(n ** (1 / 3)), round(3 * ct)))))
