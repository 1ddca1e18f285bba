"""The statistical tests of a study's trends: least-squares slope with its t-test, Holm's adjustment,
the outlier-resistant Theil-Sen slope with Kendall's tau test, and the robust z-score.

References: Draper & Smith, *Applied Regression Analysis*, 1998, ch. 1; Holm, *Scand. J. Stat.* 6,
1979; Sen, *JASA* 63, 1968; Iglewicz & Hoaglin, *How to Detect and Handle Outliers*, 1993.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats as sps

__all__ = ["MAD_CONSISTENCY", "OlsFit", "holm", "ols_fit", "ols_trend", "robust_trend", "robust_z", "t_test"]

#: MAD × this estimates the standard deviation of normal data (1 / Φ⁻¹(3/4)).
MAD_CONSISTENCY = 1.4826


def holm(p_values: Sequence[float]) -> NDArray[np.float64]:
    """Holm step-down adjusted p-values (NaN entries stay NaN and do not count).

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03]).round(3).tolist()
    [0.03, 0.06, 0.06]
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


@dataclass(frozen=True, kw_only=True, slots=True)
class OlsFit:
    """Least-squares line ``y = intercept + slope x`` with the slope's standard error and t-test.

    Examples
    --------
    >>> import numpy as np
    >>> f = ols_fit(np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.50, 0.46, 0.41, 0.38]))
    >>> isinstance(f, OlsFit), round(f.slope, 3), round(f.intercept, 3), f.df
    (True, -0.041, 0.54, 2)
    """

    slope: float
    intercept: float
    se: float
    t: float
    df: int
    p: float
    ssr: float


def ols_fit(x: NDArray[np.float64], y: NDArray[np.float64]) -> OlsFit:
    """The least-squares line of ``y`` on ``x`` (NaN figures when it is not determined).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.arange(1.0, 6.0)
    >>> f = ols_fit(x, 2.0 + 0.5 * x)                  # an exact line: no residual
    >>> f.slope, f.intercept, f.ssr, f.p
    (0.5, 2.0, 0.0, 0.0)
    >>> bool(np.isnan(ols_fit(np.ones(3), x[:3]).slope))   # x does not vary: not determined
    True
    """
    n = x.size
    xm, ym = float(x.mean()), float(y.mean())
    sxx = float(np.sum((x - xm) ** 2))
    if n < 2 or sxx <= 0:
        return OlsFit(slope=math.nan, intercept=math.nan, se=math.nan, t=math.nan, df=max(n - 2, 0),
                    p=math.nan, ssr=math.nan)
    b = float(np.sum((x - xm) * (y - ym)) / sxx)
    a = ym - b * xm
    ssr = float(np.sum((y - a - b * x) ** 2))
    df = n - 2
    if df < 1:
        return OlsFit(slope=b, intercept=a, se=math.nan, t=math.nan, df=0, p=math.nan, ssr=ssr)
    se = math.sqrt(ssr / df / sxx)
    t, p = t_test(b, se, df)
    return OlsFit(slope=b, intercept=a, se=se, t=t, df=df, p=p, ssr=ssr)


def t_test(est: float, se: float, df: int) -> tuple[float, float]:
    """(t, two-sided p) of ``est / se`` on ``df`` degrees of freedom.

    Examples
    --------
    >>> t, p = t_test(-0.041, 0.0022, 2)
    >>> round(t, 2), round(p, 4)
    (-18.64, 0.0029)
    """
    if not (math.isfinite(est) and math.isfinite(se)) or df < 1:
        return math.nan, math.nan
    if se == 0.0:
        return (math.copysign(math.inf, est), 0.0) if est != 0 else (0.0, 1.0)
    t = est / se
    return t, float(2.0 * sps.t.sf(abs(t), df))


def ols_trend(x: Sequence[float], y: Sequence[float], *, alpha: float = 0.05) -> dict[str, float]:
    """Least-squares slope of ``y`` on ``x`` with its standard error, t-test and (1 - alpha) interval.

    Examples
    --------
    >>> r = ols_trend([1, 2, 3, 4], [0.50, 0.46, 0.41, 0.38])
    >>> round(r["slope"], 3), r["df"], r["p_value"] < 0.01
    (-0.041, 2.0, True)
    """
    f = ols_fit(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    half = float(sps.t.ppf(1 - alpha / 2, f.df)) * f.se if f.df >= 1 else math.nan
    return {"slope": f.slope, "slope_se": f.se, "slope_lo": f.slope - half, "slope_hi": f.slope + half,
            "intercept": f.intercept, "t_stat": f.t, "df": float(f.df), "p_value": f.p}


def robust_trend(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float]:
    """Theil-Sen slope and Kendall's τ p-value (NaN with fewer than 3 distinct x).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.arange(1.0, 8.0)
    >>> y = 0.5 - 0.02 * x
    >>> y[-1] = 2.0                                    # one wild trial, the last
    >>> slope, p = robust_trend(x, y)
    >>> round(slope, 3), round(ols_fit(x, y).slope, 3)   # Theil-Sen keeps the trend; OLS does not
    (-0.02, 0.156)
    """
    if x.size < 3 or np.unique(x).size < 3:
        return math.nan, math.nan
    ts = float(sps.theilslopes(y, x).slope)
    kp = float(sps.kendalltau(x, y).pvalue)
    return ts, kp if math.isfinite(kp) else 1.0


def robust_z(vals: NDArray[np.float64], floor: float) -> NDArray[np.float64]:
    med = float(np.median(vals))
    mad = float(np.median(np.abs(vals - med)))
    scale = max(MAD_CONSISTENCY * mad, floor, 1e-12 * max(abs(med), 1.0))
    return (vals - med) / scale
