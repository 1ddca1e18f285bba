"""Fit metrics, computed in one place from the residuals and the Gaussian log-likelihood.

Everything that reports a fit (the CLI, the report, studies) reads these from
:class:`~pilotmodel.identify.FitResult`; nothing recomputes them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["FitMetrics", "fit_metrics", "gaussian_loglik"]


@dataclass(frozen=True, kw_only=True, slots=True)
class FitMetrics:
    """Log-likelihood, information criteria and the fit measures of one fit.

    Attributes
    ----------
    loglik : float
        Gaussian log-likelihood at the estimate, ``-N_eff/2 (ln(2 pi cost/N_eff) + 1)`` with
        ``cost`` the objective's sum of squares (prediction errors under an AR noise model).
        For an output-error fit with intervals for coloured residuals (``noise="sandwich"``) it
        is the likelihood of the residuals under the AR model fitted to them,
        ``sum_r -N_r/2 (ln(2 pi sigma_r^2) + 1)`` with ``sigma_r^2`` its innovation variance:
        coloured residuals are not taken for independent samples, so that a structure is not
        preferred for fitting the remnant's slow colour (model selection would otherwise count
        every correlated sample as new evidence).
    aic, bic : float
        ``-2 loglik + 2 k`` and ``-2 loglik + (k - k_0) ln N_eff``; k counts every estimated
        parameter (the noise model's coefficients included); k_0 of them, the initial state's
        coefficients, are not charged ln N_eff: their information does not grow with the record
        (the free response decays), so the Laplace approximation the BIC stands for gives them a
        term that stays bounded as N grows, not ``(1/2) ln N`` each.  Without this a structure of
        higher order paid ln N for every extra initial-state coefficient, and precision pilots were
        taken for the paper structure (BENCHMARKS.md, structure selection).
    fit_percent : float
        NRMSE fit ``100 (1 - ||y - yhat|| / ||y - mean y||)`` over all recordings, %.
    vaf : float
        ``100 (1 - var(y - yhat)/var(y))`` (variances per recording, pooled), %: output error.
    rmse : float
        Root mean square of ``y - yhat``.
    n_params, n_eff : int
    """

    loglik: float
    aic: float
    bic: float
    fit_percent: float
    vaf: float
    rmse: float
    n_params: int
    n_eff: int


def gaussian_loglik(cost: float, n_eff: int) -> float:
    """The profiled Gaussian log-likelihood of ``n_eff`` errors with sum of squares ``cost``.

    Examples
    --------
    >>> round(gaussian_loglik(100.0, 100), 6) == round(-50 * (math.log(2 * math.pi) + 1), 6)
    True
    """
    return -0.5 * n_eff * (math.log(2.0 * math.pi * max(cost, 1e-300) / max(n_eff, 1)) + 1.0)


def fit_metrics(ys: Sequence[NDArray[np.float64]], residuals: Sequence[NDArray[np.float64]], *,
                cost: float, n_eff: int, n_params: int, y_scale: float = 1.0,
                innovations: Sequence[tuple[float, int]] | None = None, n_transient: int = 0) -> FitMetrics:
    """All metrics of a fit: outputs ``ys`` and output-error ``residuals`` per recording.

    ``ys``, ``residuals`` and ``cost`` may be of the output divided by ``y_scale`` (the fit's
    normalized data, where squares cannot overflow); the metrics are those of the output itself.
    ``innovations``: per recording (innovation variance, samples) of an AR model of the
    residuals; the log-likelihood is then theirs (``n_params`` must count the AR coefficients).
    ``n_transient``: how many of ``n_params`` are initial-state coefficients (not charged in the BIC).

    Examples
    --------
    >>> import numpy as np
    >>> y = np.array([1.0, -1.0, 1.0, -1.0]); r = np.array([0.1, -0.1, 0.1, -0.1])
    >>> m = fit_metrics([y], [r], cost=float(r @ r), n_eff=4, n_params=1)
    >>> round(m.vaf, 6), round(m.fit_percent, 6)
    (99.0, 90.0)
    """
    dev = float(sum(np.sum((y - y.mean()) ** 2) for y in ys))
    rss = float(sum(r @ r for r in residuals))
    n = int(sum(y.size for y in ys))
    fitp = 100.0 * (1.0 - math.sqrt(rss / dev)) if dev > 0 else math.nan
    var_r = float(sum(r.size * np.var(r) for r in residuals))
    vaf = 100.0 * (1.0 - var_r / dev) if dev > 0 else math.nan
    rmse = y_scale * math.sqrt(rss / n) if n else math.nan
    if innovations:
        ll = sum(gaussian_loglik(max(s2, 1e-300) * n_i, n_i) for s2, n_i in innovations) \
            - n_eff * math.log(y_scale)
    else:
        ll = gaussian_loglik(cost, n_eff) - n_eff * math.log(y_scale)
    bic = -2.0 * ll + (n_params - n_transient) * math.log(max(n_eff, 1))
    return FitMetrics(loglik=ll, aic=-2.0 * ll + 2 * n_params, bic=bic, fit_percent=fitp, vaf=vaf,
                      rmse=rmse, n_params=n_params, n_eff=n_eff)
