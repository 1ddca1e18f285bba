"""The analysis of a study: per-pilot summaries, variance components, trends, outliers, findings.

Everything here works on a :class:`~pilotmodel.studies.table.ResultsTable` (the rows with status
``ok``) and returns a :class:`~pilotmodel.studies.stats.StudyStats`; nothing touches files.  The
methods are described in :mod:`pilotmodel.studies.stats`.

The parameters analysed are the table's: the structure the batch fitted (``K, T1, T2, T3, tau``
for ``paper``; ``K, omega_nm, zeta_nm, tau`` for ``gain-nm``, ...), with their units from
:data:`pilotmodel.model.PARAMETERS`.  A table whose fits are of several structures (a batch with
``--structure auto``) is *refused* unless one structure is chosen (``structure=``, ``study
--structure NAME``), and then only that structure's rows are analysed.  Why not analyse each
structure in turn: the statistics follow one parameter across a pilot's trials, and the
parameters of different structures are different quantities (T1 of ``paper`` is not ``omega_nm``
of ``gain-nm``, and even K and tau shift with the structure around them).  Split per structure, a
pilot's trend would run over the trials that happened to get that structure — a trend of the
structure choice as much as of the pilot — and the per-structure pages would each look complete.
Refusing, with the counts per structure in the message, makes the choice the user's: analyse one
structure's fits (the others are counted and named on the page), or refit the recordings with
one ``batch --structure NAME``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats as sps

from ..errors import DataError, ParameterError
from ..model import STRUCTURE_NAMES
from .stats import (
    Finding,
    Outlier,
    ParamSummary,
    PilotSummary,
    PopulationTrend,
    StudyStats,
    Trend,
    VarianceComponents,
)
from .table import ResultsTable
from .trend_axis import STEP_NAME, AxisChoice, pick_axis, trend_x
from .trend_tests import holm, ols_fit, robust_trend, robust_z, t_test

__all__ = ["FINDING_PARAMS", "analyze", "study_table"]

#: The parameters of the learning and fatigue findings (every structure has tau; T1 is paper's).
FINDING_PARAMS: tuple[str, ...] = ("tau", "T1")


def _counts(table: ResultsTable) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in table.rows:
        if r["status"] == "ok":
            s = r.structure  # type: ignore[attr-defined]
            out[s] = out.get(s, 0) + 1
    return dict(sorted(out.items()))


def study_table(table: ResultsTable, structure: str | None = None) -> ResultsTable:
    """The rows a study analyses: the table itself when its fits are of one structure, else the
    fits of ``structure`` (with every error row), as a table of that structure's columns.

    Raises
    ------
    DataError
        When the fits are of several structures and ``structure`` is None (the message counts
        the rows of each), or there is no fit of ``structure``.
    ParameterError
        When ``structure`` is not a structure name.

    Examples
    --------
    >>> from pilotmodel.studies import ResultsTable
    >>> rows = [{"file": "a.csv", "structure": "paper", "K": 1.0, "status": "ok"},
    ...         {"file": "b.csv", "structure": "gain-nm", "K": 2.0, "omega_nm": 9.0, "status": "ok"}]
    >>> mixed = ResultsTable(rows=tuple(rows), path="r.csv")
    >>> study_table(mixed, "gain-nm").params
    ('K', 'omega_nm', 'zeta_nm', 'tau')
    >>> try:
    ...     study_table(mixed)
    ... except DataError as exc:
    ...     print(str(exc).split(";")[0])
    r.csv: the fits are of 2 structures (gain-nm 1 row, paper 1 row)
    """
    counts = _counts(table)
    where = table.path or "results"
    if structure is not None:
        if structure not in STRUCTURE_NAMES:
            raise ParameterError(f"--structure {structure!r}: expected one of {', '.join(STRUCTURE_NAMES)}")
        if counts and structure not in counts:
            have = ", ".join(f"{k} {v} row{'s' if v != 1 else ''}" for k, v in counts.items())
            raise DataError(f"{where}: no fit of structure {structure!r} to analyse (the fits are of: "
                            f"{have})")
        return table.of_structure(structure)
    if len(counts) > 1:
        have = ", ".join(f"{k} {v} row{'s' if v != 1 else ''}" for k, v in counts.items())
        raise DataError(f"{where}: the fits are of {len(counts)} structures ({have}); a study follows one "
                        "structure's parameters across the trials: choose one with --structure NAME "
                        "(structure= in the API), or refit with batch --structure NAME")
    if len(counts) == 1 and table.structure == "auto":
        return table.of_structure(next(iter(counts)))
    return table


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
    t, p = t_test(b, se, df_common)
    ssr_sep = float(sum(ols_fit(x, y).ssr for x, y in zip(xs, ys, strict=True)))
    df_sep = n - 2 * k
    if k > 1 and df_sep > 0 and ssr_sep > 0:
        hf = ((ssr_common - ssr_sep) / (k - 1)) / (ssr_sep / df_sep)
        hp = float(sps.f.sf(hf, k - 1, df_sep))
    else:
        hf = hp = math.nan
    s = np.array([v for v in slopes if math.isfinite(v)])
    if s.size >= 2:
        ms, mse = float(s.mean()), float(s.std(ddof=1) / math.sqrt(s.size))
        mt, mp = t_test(ms, mse, s.size - 1)
    else:
        ms, mse, mt, mp = (float(s[0]) if s.size else math.nan), math.nan, math.nan, math.nan
    return PopulationTrend(param=param, x=axis, n_pilots=k, n_trials=n, common_slope=b, common_se=se,
                           common_t=t, common_df=max(df_common, 0), common_p=p, heterogeneity_f=hf,
                           heterogeneity_p=hp, mean_slope=ms, mean_slope_se=mse, mean_slope_t=mt,
                           mean_slope_df=max(int(s.size) - 1, 0), mean_slope_p=mp,
                           direction=_direction(ms, mp, alpha))


def analyze(table: ResultsTable, *, alpha: float = 0.05, by: AxisChoice = "auto", outlier_z: float = 3.5,
            params: Sequence[str] | None = None, structure: str | None = None) -> StudyStats:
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
    params : sequence of str, optional
        Parameters to analyse (default: every parameter of the table's structure).
    structure : str, optional
        With a table of several structures' fits (``batch --structure auto``): the structure whose
        fits are analysed (the others are counted in ``n_other``).  Without it such a table is
        refused (see the module's description for why).

    Raises
    ------
    DataError
        When the table has no successful fit, or fits of several structures and no ``structure``.
    ParameterError
        For a bad ``alpha``, ``by``, ``structure`` or a parameter the structure does not have.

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
    sub = study_table(table, structure)
    own = sub.params
    params = tuple(own if params is None else params)
    for p in params:
        if p not in own:
            raise ParameterError(f"unknown parameter {p!r}; the parameters of structure {sub.structure!r} "
                                 f"are {', '.join(own)}")
    ok_rows = [r for r in sub.rows if r["status"] == "ok"
               and all(math.isfinite(float(r[p])) for p in own)]
    n_other = sum(r["status"] == "ok" for r in table.rows) - sum(r["status"] == "ok" for r in sub.rows)
    if not ok_rows:
        raise DataError(f"{table.path or 'results'}: no successful fit to analyse "
                        f"({table.n_rows} rows, all errors)")
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in ok_rows:
        groups.setdefault(str(r["pilot"]), []).append(r)
    groups = dict(sorted(groups.items()))
    axis = pick_axis(by, groups)
    notes: list[str] = []
    if n_other:
        others = {k: v for k, v in _counts(table).items() if k != sub.structure}
        notes.append(f"structure {sub.structure!r} analysed; {n_other} fit(s) of other structures left out ("
                     + ", ".join(f"{k} {v}" for k, v in others.items()) + ")")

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
            f = ols_fit(x, y)
            raw.append((name, used, x.size, f, *robust_trend(x, y)))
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
                      n_error=table.n_rows - len(ok_rows) - n_other, pilots=tuple(pilots), variance=variance,
                      trends=tuple(trends), population=tuple(population), outliers=outliers,
                      findings=findings, notes=tuple(notes), structure=sub.structure, params=params,
                      n_other=n_other)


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
                                        f"s per {STEP_NAME[t.x]} "
                                        f"(Holm-adjusted p = {t.p_adjusted:.2g}, n = {t.n})"))
    for pt in population:
        for param, direction, kind, what in rules:
            if pt.param == param and pt.direction == direction:
                out.append(Finding(pilot="", kind=kind, param=param, what=what, slope=pt.mean_slope,
                                   p_value=pt.mean_slope_p, n=pt.n_pilots, x=pt.x,
                                   text=f"all pilots: {kind} — {what} by {abs(pt.mean_slope):.3g} s "
                                        f"per {STEP_NAME[pt.x]} on average (random-effects p = "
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
            z = robust_z(vals, float(np.median(good)) if good.size else 0.0)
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
        z[fin] = robust_z(fp[fin], 1.0)  # floor: one fit-percent point
        for r, v, zi in zip(ok_rows, fp, z, strict=True):
            if math.isfinite(zi) and zi < -limit:
                out.append(Outlier(file=str(r["file"]), pilot=str(r["pilot"]), trial=str(r["trial"]),
                                   quantity="fit_percent", value=float(v), z=float(zi),
                                   reason=f"poor fit: fit percent {v:.1f} is {abs(zi):.1f} robust SDs "
                                          "below the study's median"))
    return tuple(out)
