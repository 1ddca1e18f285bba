"""Population statistics of a study: summaries, variance components, trends, outliers.

Everything here works on a :class:`~pilotmodel.studies.table.ResultsTable` (the rows with status
``ok``) and returns frozen value objects; nothing touches files.

Methods (textbook formulas, e.g. Searle, Casella & McCulloch, *Variance Components*, 1992, ch. 3;
Draper & Smith, *Applied Regression Analysis*, 1998, ch. 1 and 14; Holm, *Scand. J. Stat.* 6, 1979):

* **Variance components** — one-way random-effects ANOVA per parameter: with k pilots, N trials,
  MSB and MSW the between- and within-pilot mean squares and
  n0 = (N - Σ n_i² / N) / (k - 1), the within-pilot variance is σ_w² = MSW and the between-pilot
  variance σ_b² = max(0, (MSB - MSW) / n0); ICC = σ_b² / (σ_b² + σ_w²); F = MSB / MSW tests σ_b² = 0
  on (k - 1, N - k) degrees of freedom.  The mean squared standard error of the fits shows how much
  of σ_w² is estimation noise rather than the pilot's own trial-to-trial variation.
* **Per-pilot trend** — least-squares slope of the parameter against the trial number (or session,
  or order) with its t-test on n - 2 degrees of freedom; the p-values of the pilots are
  Holm-adjusted per parameter, so the chance of any false trend among the pilots is at most alpha.
  Beside it, outlier-resistant checks: the Theil-Sen slope (median of pairwise slopes; Sen, JASA 63,
  1968) and Kendall's τ test of a monotonic trend (scipy.stats.theilslopes, kendalltau).
* **Population trend** — (a) the common within-pilot slope (fixed-effects ANCOVA: pilot intercepts,
  one slope; t-test on N - k - 1 d.o.f.) with an F-test of whether the pilots' slopes differ;
  (b) the two-stage random-effects test: the mean of the pilots' own slopes against zero
  (t-test on k - 1 d.o.f.), which generalizes to the population of pilots.
* **Learning** is a significantly falling τ or T1; **fatigue** a significantly rising τ.
* **Outliers** — robust z = (x - median) / s within each pilot, with s = 1.4826 × MAD, floored at
  the median standard error of that pilot's fits (so identical values do not make every small
  difference an outlier); |z| > ``outlier_z`` (3.5, Iglewicz & Hoaglin 1993) is flagged.  Fits whose
  fit percent is a low outlier of the whole study are flagged too.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats as sps

from .._display import html_block, html_table, one_line
from ..errors import DataError, ParameterError
from .table import PARAMS, ResultsTable

__all__ = [
    "MAD_CONSISTENCY",
    "Finding",
    "Outlier",
    "ParamSummary",
    "PilotSummary",
    "PopulationTrend",
    "StudyStats",
    "Trend",
    "VarianceComponents",
    "analyze",
    "holm",
    "ols_trend",
    "trend_x",
]

_NUM = re.compile(r"[-+]?\d+(?:\.\d+)?")
_STEP = {"trial": "trial", "session": "session", "order": "recording"}

#: MAD × this estimates the standard deviation of normal data (1 / Φ⁻¹(3/4)).
MAD_CONSISTENCY = 1.4826


@dataclass(frozen=True, kw_only=True, slots=True)
class ParamSummary:
    """One parameter over one pilot's trials: n, mean, sd, median, min, max, mean standard error."""

    n: int
    mean: float
    sd: float
    median: float
    min: float
    max: float
    mean_std: float


@dataclass(frozen=True, kw_only=True, slots=True)
class PilotSummary:
    """A pilot's trials: how many, their mean fit percent, and each parameter's summary."""

    pilot: str
    n_trials: int
    mean_fit_percent: float
    params: Mapping[str, ParamSummary]


@dataclass(frozen=True, kw_only=True, slots=True)
class VarianceComponents:
    """Between- and within-pilot spread of one parameter (one-way random-effects ANOVA)."""

    param: str
    n_pilots: int
    n_trials: int
    grand_mean: float
    between_var: float
    within_var: float
    between_sd: float
    within_sd: float
    icc: float
    f_stat: float
    df_between: int
    df_within: int
    p_value: float
    estimation_var: float
    estimation_sd: float


@dataclass(frozen=True, kw_only=True, slots=True)
class Trend:
    """The least-squares trend of one parameter over one pilot's trials, with its t-test.

    ``slope`` is in the parameter's unit per step of ``x`` (s per trial for τ); ``p_adjusted`` is
    Holm-adjusted over the pilots; ``direction`` is "falling", "rising" or "none" (not significant
    at ``alpha``).  ``theil_sen_slope`` (median of the pairwise slopes) and ``kendall_p`` (Kendall's
    τ test of a monotonic trend) are outlier-resistant checks of the same trend: a least-squares
    trend that one odd trial makes shows as a Theil-Sen slope near zero and a large Kendall p.
    """

    pilot: str
    param: str
    x: str
    n: int
    slope: float
    slope_se: float
    slope_lo: float
    slope_hi: float
    intercept: float
    t_stat: float
    df: int
    p_value: float
    p_adjusted: float
    direction: str
    theil_sen_slope: float
    kendall_p: float


@dataclass(frozen=True, kw_only=True, slots=True)
class PopulationTrend:
    """The trend of one parameter over all pilots: common within-pilot slope and mean pilot slope."""

    param: str
    x: str
    n_pilots: int
    n_trials: int
    common_slope: float
    common_se: float
    common_t: float
    common_df: int
    common_p: float
    heterogeneity_f: float
    heterogeneity_p: float
    mean_slope: float
    mean_slope_se: float
    mean_slope_t: float
    mean_slope_df: int
    mean_slope_p: float
    direction: str


@dataclass(frozen=True, kw_only=True, slots=True)
class Outlier:
    """A flagged trial: which file, which quantity, its value and robust z-score, and why."""

    file: str
    pilot: str
    trial: str
    quantity: str
    value: float
    z: float
    reason: str


@dataclass(frozen=True, kw_only=True, slots=True)
class Finding:
    """A conclusion: ``kind`` "learning" or "fatigue", for a pilot ("" = the population).

    ``slope`` is per step of ``x``; ``p_value`` is Holm-adjusted for a pilot, the random-effects
    test's for the population; ``n`` counts trials (a pilot) or pilots (the population); ``what``
    says it in words ("transport delay τ falls") and ``text`` is the whole sentence.
    """

    pilot: str
    kind: str
    param: str
    what: str
    slope: float
    p_value: float
    n: int
    x: str
    text: str


@dataclass(frozen=True, kw_only=True, slots=True)
class StudyStats:
    """Everything :func:`analyze` found.  ``to_dict()`` gives the ``study.json`` content."""

    alpha: float
    outlier_z: float
    x: str
    n_rows: int
    n_ok: int
    n_error: int
    pilots: tuple[PilotSummary, ...]
    variance: tuple[VarianceComponents, ...]
    trends: tuple[Trend, ...]
    population: tuple[PopulationTrend, ...]
    outliers: tuple[Outlier, ...]
    findings: tuple[Finding, ...]
    notes: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (non-finite numbers are left for the JSON writer to turn into null)."""
        d = asdict(self)
        for p in d["pilots"]:
            p["params"] = dict(p["params"])
        return d

    def __repr__(self) -> str:
        return one_line("StudyStats", [("pilots", len(self.pilots)), ("n_ok", self.n_ok),
                                       ("n_error", self.n_error), ("findings", len(self.findings)),
                                       ("outliers", len(self.outliers))])

    def _repr_html_(self) -> str:
        """Findings, variance components and each pilot's means as HTML tables (Jupyter's display)."""
        var = [(v.param, v.grand_mean, v.between_sd, v.within_sd, v.icc, v.p_value) for v in self.variance]
        pilots = [(p.pilot, p.n_trials, p.mean_fit_percent, *(p.params[k].mean if k in p.params else None
                                                              for k in PARAMS)) for p in self.pilots]
        return html_block(
            f"StudyStats: {len(self.pilots)} pilots, {self.n_ok} fitted trials",
            html_table(pilots, header=("pilot", "trials", "mean fit %", *(f"mean {k}" for k in PARAMS)),
                       digits=4, caption="per pilot"),
            html_table(var, header=("parameter", "mean", "between-pilot sd", "within-pilot sd", "ICC",
                                    "p (ANOVA)"), digits=4, caption="variance components"),
            notes=tuple(f.text for f in self.findings) or ("no significant trend",))

    def trend(self, pilot: str, param: str) -> Trend:
        """The trend of ``param`` for ``pilot``."""
        for t in self.trends:
            if t.pilot == pilot and t.param == param:
                return t
        raise KeyError(f"no trend of {param} for pilot {pilot!r}")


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
class _Fit:
    slope: float
    intercept: float
    se: float
    t: float
    df: int
    p: float
    ssr: float


def _ols(x: NDArray[np.float64], y: NDArray[np.float64]) -> _Fit:
    n = x.size
    xm, ym = float(x.mean()), float(y.mean())
    sxx = float(np.sum((x - xm) ** 2))
    if n < 2 or sxx <= 0:
        return _Fit(slope=math.nan, intercept=math.nan, se=math.nan, t=math.nan, df=max(n - 2, 0),
                    p=math.nan, ssr=math.nan)
    b = float(np.sum((x - xm) * (y - ym)) / sxx)
    a = ym - b * xm
    ssr = float(np.sum((y - a - b * x) ** 2))
    df = n - 2
    if df < 1:
        return _Fit(slope=b, intercept=a, se=math.nan, t=math.nan, df=0, p=math.nan, ssr=ssr)
    se = math.sqrt(ssr / df / sxx)
    t, p = _t_test(b, se, df)
    return _Fit(slope=b, intercept=a, se=se, t=t, df=df, p=p, ssr=ssr)


def _t_test(est: float, se: float, df: int) -> tuple[float, float]:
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
    f = _ols(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    half = float(sps.t.ppf(1 - alpha / 2, f.df)) * f.se if f.df >= 1 else math.nan
    return {"slope": f.slope, "slope_se": f.se, "slope_lo": f.slope - half, "slope_hi": f.slope + half,
            "intercept": f.intercept, "t_stat": f.t, "df": float(f.df), "p_value": f.p}


def _number(text: str) -> float | None:
    m = _NUM.search(str(text))
    return float(m.group()) if m else None


def trend_x(rows: Sequence[Mapping[str, Any]], by: str) -> tuple[NDArray[np.float64], str]:
    """The trend's abscissa for one pilot's rows, and what it is ("trial", "session" or "order").

    ``by`` "trial" or "session" takes the first number in each row's trial (session) name; when a
    name holds no number, or ``by`` is "order", the rows are ranked by session, then trial (1, 2…).
    """
    trial = [_number(r["trial"]) for r in rows]
    sess = [_number(r["session"]) for r in rows]
    if by == "trial" and all(v is not None for v in trial):
        return np.array(trial, dtype=float), "trial"
    if by == "session" and all(v is not None for v in sess):
        return np.array(sess, dtype=float), "session"

    def key(i: int) -> tuple[float, str, float, str, str]:
        r = rows[i]
        s, t = sess[i], trial[i]
        return (s if s is not None else math.inf, str(r["session"]),
                t if t is not None else math.inf, str(r["trial"]), str(r["file"]))

    order = sorted(range(len(rows)), key=key)
    x = np.empty(len(rows))
    x[order] = np.arange(1, len(rows) + 1, dtype=float)
    return x, "order"


def _pick_axis(by: str, groups: Mapping[str, Sequence[Mapping[str, Any]]]) -> str:
    if by not in ("auto", "trial", "session", "order"):
        raise ParameterError(f"--by must be auto, trial, session or order, got {by!r}")
    if by != "auto":
        return by
    multi_session = any(len({r["session"] for r in rows}) > 1 for rows in groups.values())
    if multi_session:
        return "order"
    if all(_number(r["trial"]) is not None for rows in groups.values() for r in rows):
        return "trial"
    return "order"


def _summary(vals: NDArray[np.float64], stds: NDArray[np.float64]) -> ParamSummary:
    good = stds[np.isfinite(stds)]
    return ParamSummary(n=int(vals.size), mean=float(vals.mean()),
                        sd=float(vals.std(ddof=1)) if vals.size > 1 else math.nan,
                        median=float(np.median(vals)), min=float(vals.min()), max=float(vals.max()),
                        mean_std=float(good.mean()) if good.size else math.nan)


def _variance(param: str, groups: Mapping[str, Sequence[Mapping[str, Any]]]) -> VarianceComponents:
    data = [np.array([float(r[param]) for r in rows]) for rows in groups.values()]
    stds = np.array([float(r[f"{param}_std"]) for rows in groups.values() for r in rows])
    k = len(data)
    n_i = np.array([d.size for d in data], dtype=float)
    n = float(n_i.sum())
    allv = np.concatenate(data)
    gm = float(allv.mean())
    ssb = float(sum(d.size * (d.mean() - gm) ** 2 for d in data))
    ssw = float(sum(np.sum((d - d.mean()) ** 2) for d in data))
    dfb, dfw = k - 1, int(n) - k
    msb = ssb / dfb if dfb > 0 else math.nan
    msw = ssw / dfw if dfw > 0 else math.nan
    n0 = (n - float(np.sum(n_i**2)) / n) / dfb if dfb > 0 else math.nan
    sb2 = max(0.0, (msb - msw) / n0) if math.isfinite(msb) and math.isfinite(msw) else math.nan
    icc = sb2 / (sb2 + msw) if math.isfinite(sb2) and (sb2 + msw) > 0 else math.nan
    if math.isfinite(msb) and math.isfinite(msw) and msw > 0:
        f = msb / msw
        p = float(sps.f.sf(f, dfb, dfw))
    else:
        f = p = math.nan
    good = stds[np.isfinite(stds)]
    return VarianceComponents(
        param=param, n_pilots=k, n_trials=int(n), grand_mean=gm, between_var=sb2, within_var=msw,
        between_sd=math.sqrt(sb2) if math.isfinite(sb2) else math.nan,
        within_sd=math.sqrt(msw) if math.isfinite(msw) else math.nan, icc=icc, f_stat=f,
        df_between=dfb, df_within=max(dfw, 0), p_value=p,
        estimation_var=float(np.mean(good**2)) if good.size else math.nan,
        estimation_sd=float(np.sqrt(np.mean(good**2))) if good.size else math.nan)


def _direction(slope: float, p: float, alpha: float) -> str:
    if not (math.isfinite(p) and math.isfinite(slope)) or p >= alpha or slope == 0:
        return "none"
    return "falling" if slope < 0 else "rising"


def _population(param: str, axis: str, series: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
                slopes: Sequence[float], alpha: float) -> PopulationTrend:
    xs = [x for x, _ in series.values() if x.size >= 2 and np.ptp(x) > 0]
    ys = [y for x, y in series.values() if x.size >= 2 and np.ptp(x) > 0]
    k = len(xs)
    n = int(sum(x.size for x in xs))
    if k == 0:
        nan = math.nan
        return PopulationTrend(param=param, x=axis, n_pilots=0, n_trials=0, common_slope=nan, common_se=nan,
                               common_t=nan, common_df=0, common_p=nan, heterogeneity_f=nan,
                               heterogeneity_p=nan, mean_slope=nan, mean_slope_se=nan, mean_slope_t=nan,
                               mean_slope_df=0, mean_slope_p=nan, direction="none")
    xc = np.concatenate([x - x.mean() for x in xs])
    yc = np.concatenate([y - y.mean() for y in ys])
    sxx = float(np.sum(xc**2))
    b = float(np.sum(xc * yc) / sxx)
    ssr_common = float(np.sum((yc - b * xc) ** 2))
    df_common = n - k - 1
    se = math.sqrt(ssr_common / df_common / sxx) if df_common > 0 else math.nan
    t, p = _t_test(b, se, df_common)
    ssr_sep = float(sum(_ols(x, y).ssr for x, y in zip(xs, ys, strict=True)))
    df_sep = n - 2 * k
    if k > 1 and df_sep > 0 and ssr_sep > 0:
        hf = ((ssr_common - ssr_sep) / (k - 1)) / (ssr_sep / df_sep)
        hp = float(sps.f.sf(hf, k - 1, df_sep))
    else:
        hf = hp = math.nan
    s = np.array([v for v in slopes if math.isfinite(v)])
    if s.size >= 2:
        ms, mse = float(s.mean()), float(s.std(ddof=1) / math.sqrt(s.size))
        mt, mp = _t_test(ms, mse, s.size - 1)
    else:
        ms, mse, mt, mp = (float(s[0]) if s.size else math.nan), math.nan, math.nan, math.nan
    return PopulationTrend(param=param, x=axis, n_pilots=k, n_trials=n, common_slope=b, common_se=se,
                           common_t=t, common_df=max(df_common, 0), common_p=p, heterogeneity_f=hf,
                           heterogeneity_p=hp, mean_slope=ms, mean_slope_se=mse, mean_slope_t=mt,
                           mean_slope_df=max(int(s.size) - 1, 0), mean_slope_p=mp,
                           direction=_direction(ms, mp, alpha))


def _robust_trend(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float]:
    """Theil-Sen slope and Kendall's τ p-value (NaN with fewer than 3 distinct x)."""
    if x.size < 3 or np.unique(x).size < 3:
        return math.nan, math.nan
    ts = float(sps.theilslopes(y, x).slope)
    kp = float(sps.kendalltau(x, y).pvalue)
    return ts, kp if math.isfinite(kp) else 1.0


def _robust_z(vals: NDArray[np.float64], floor: float) -> NDArray[np.float64]:
    med = float(np.median(vals))
    mad = float(np.median(np.abs(vals - med)))
    scale = max(MAD_CONSISTENCY * mad, floor, 1e-12 * max(abs(med), 1.0))
    return (vals - med) / scale


def analyze(table: ResultsTable, *, alpha: float = 0.05, by: str = "auto", outlier_z: float = 3.5,
            params: Sequence[str] = PARAMS) -> StudyStats:
    """Population statistics of a batch's results.

    Parameters
    ----------
    table : ResultsTable
        The batch's results; error rows are counted and left out.
    alpha : float
        Significance level of the trend tests (family-wise over the pilots, per parameter).
    by : {"auto", "trial", "session", "order"}
        Abscissa of the trends: the trial number, the session number, or the order of the
        pilot's recordings (session, then trial).  "auto" takes the trial number, or the order
        when a pilot has several sessions or a trial name holds no number.
    outlier_z : float
        Robust z-score above which a trial's parameter is flagged.
    params : sequence of str
        Parameters to analyse (default all five).

    Raises
    ------
    DataError
        When the table has no successful fit.

    Examples
    --------
    >>> from pilotmodel.studies.table import empty_row
    >>> rows = [empty_row() | {"file": f"p{p}_{i}.csv", "pilot": f"p{p}", "trial": str(i),
    ...          "status": "ok", "K": 1.0, "T1": 1.0, "T2": 0.1, "T3": 2.0,
    ...          "tau": 0.5 - (0.04 * i if p == 1 else 0.001 * (-1) ** i)}
    ...         for p in (1, 2, 3) for i in range(1, 7)]
    >>> st = analyze(ResultsTable(rows=tuple(rows)))
    >>> [(f.pilot, f.kind) for f in st.findings]
    [('p1', 'learning')]
    """
    if not 0 < alpha < 1:
        raise ParameterError(f"alpha must be between 0 and 1, got {alpha}")
    for p in params:
        if p not in PARAMS:
            raise ParameterError(f"unknown parameter {p!r}; the parameters are {', '.join(PARAMS)}")
    ok_rows = [r for r in table.rows if r["status"] == "ok"
               and all(math.isfinite(float(r[p])) for p in PARAMS)]
    if not ok_rows:
        raise DataError(f"{table.path or 'results'}: no successful fit to analyse "
                        f"({table.n_rows} rows, all errors)")
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in ok_rows:
        groups.setdefault(str(r["pilot"]), []).append(r)
    groups = dict(sorted(groups.items()))
    axis = _pick_axis(by, groups)
    notes: list[str] = []

    pilots = []
    for name, rows in groups.items():
        fp = np.array([float(r["fit_percent"]) for r in rows])
        fp = fp[np.isfinite(fp)]
        pilots.append(PilotSummary(
            pilot=name, n_trials=len(rows), mean_fit_percent=float(fp.mean()) if fp.size else math.nan,
            params={p: _summary(np.array([float(r[p]) for r in rows]),
                                np.array([float(r[f"{p}_std"]) for r in rows])) for p in params}))

    variance = tuple(_variance(p, groups) for p in params) if len(groups) >= 2 else ()
    if len(groups) < 2:
        notes.append("one pilot only: no between-pilot variance components")

    trends: list[Trend] = []
    population: list[PopulationTrend] = []
    for p in params:
        series: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        raw = []
        for name, rows in groups.items():
            x, used = trend_x(rows, axis)
            y = np.array([float(r[p]) for r in rows])
            series[name] = (x, y)
            f = _ols(x, y)
            raw.append((name, used, x.size, f, *_robust_trend(x, y)))
        adj = holm([f.p for _, _, _, f, _, _ in raw])
        for (name, used, n, f, ts, kp), pa in zip(raw, adj, strict=True):
            half = float(sps.t.ppf(1 - alpha / 2, f.df)) * f.se if f.df >= 1 else math.nan
            trends.append(Trend(pilot=name, param=p, x=used, n=n, slope=f.slope, slope_se=f.se,
                                slope_lo=f.slope - half, slope_hi=f.slope + half, intercept=f.intercept,
                                t_stat=f.t, df=f.df, p_value=f.p, p_adjusted=float(pa),
                                direction=_direction(f.slope, float(pa), alpha), theil_sen_slope=ts,
                                kendall_p=kp))
        population.append(_population(p, axis, series, [r[3].slope for r in raw], alpha))
    short = [name for name, rows in groups.items() if len(rows) < 3]
    if short:
        notes.append(f"fewer than 3 trials, no trend test: {', '.join(short)}")

    findings = _findings(trends, population, alpha)
    outliers = _outliers(groups, params, outlier_z, ok_rows)
    return StudyStats(alpha=alpha, outlier_z=outlier_z, x=axis, n_rows=table.n_rows, n_ok=len(ok_rows),
                      n_error=table.n_rows - len(ok_rows), pilots=tuple(pilots), variance=variance,
                      trends=tuple(trends), population=tuple(population), outliers=outliers,
                      findings=findings, notes=tuple(notes))


def _findings(trends: Sequence[Trend], population: Sequence[PopulationTrend],
              alpha: float) -> tuple[Finding, ...]:
    out: list[Finding] = []
    rules = (("tau", "falling", "learning", "transport delay τ falls"),
             ("T1", "falling", "learning", "lag T1 falls"),
             ("tau", "rising", "fatigue", "transport delay τ rises"))
    for t in trends:
        for param, direction, kind, what in rules:
            if t.param == param and t.direction == direction:
                out.append(Finding(pilot=t.pilot, kind=kind, param=param, what=what, slope=t.slope,
                                   p_value=t.p_adjusted, n=t.n, x=t.x,
                                   text=f"{t.pilot}: {kind} — {what} by {abs(t.slope):.3g} "
                                        f"s per {_STEP[t.x]} "
                                        f"(Holm-adjusted p = {t.p_adjusted:.2g}, n = {t.n})"))
    for pt in population:
        for param, direction, kind, what in rules:
            if pt.param == param and pt.direction == direction:
                out.append(Finding(pilot="", kind=kind, param=param, what=what, slope=pt.mean_slope,
                                   p_value=pt.mean_slope_p, n=pt.n_pilots, x=pt.x,
                                   text=f"all pilots: {kind} — {what} by {abs(pt.mean_slope):.3g} s "
                                        f"per {_STEP[pt.x]} on average (random-effects p = "
                                        f"{pt.mean_slope_p:.2g}, {pt.n_pilots} pilots)"))
    return tuple(out)


def _outliers(groups: Mapping[str, Sequence[Mapping[str, Any]]], params: Sequence[str], limit: float,
              ok_rows: Sequence[Mapping[str, Any]]) -> tuple[Outlier, ...]:
    out: list[Outlier] = []
    for name, rows in groups.items():
        if len(rows) < 4:
            continue
        for p in params:
            vals = np.array([float(r[p]) for r in rows])
            stds = np.array([float(r[f"{p}_std"]) for r in rows])
            good = stds[np.isfinite(stds)]
            z = _robust_z(vals, float(np.median(good)) if good.size else 0.0)
            for r, v, zi in zip(rows, vals, z, strict=True):
                if abs(zi) > limit:
                    out.append(Outlier(file=str(r["file"]), pilot=name, trial=str(r["trial"]), quantity=p,
                                       value=float(v), z=float(zi),
                                       reason=f"{p} is {abs(zi):.1f} robust SDs "
                                              f"{'above' if zi > 0 else 'below'} pilot {name}'s median"))
    fp = np.array([float(r["fit_percent"]) for r in ok_rows])
    if np.count_nonzero(np.isfinite(fp)) >= 5:
        fin = np.isfinite(fp)
        z = np.full(fp.shape, np.nan)
        z[fin] = _robust_z(fp[fin], 1.0)  # floor: one fit-percent point
        for r, v, zi in zip(ok_rows, fp, z, strict=True):
            if math.isfinite(zi) and zi < -limit:
                out.append(Outlier(file=str(r["file"]), pilot=str(r["pilot"]), trial=str(r["trial"]),
                                   quantity="fit_percent", value=float(v), z=float(zi),
                                   reason=f"poor fit: fit percent {v:.1f} is {abs(zi):.1f} robust SDs "
                                          "below the study's median"))
    return tuple(out)
