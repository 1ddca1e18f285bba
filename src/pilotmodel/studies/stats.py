"""The statistics of a study as frozen values: summaries, variance components, trends, outliers.

:func:`pilotmodel.studies.analysis.analyze` computes them from a
:class:`~pilotmodel.studies.table.ResultsTable` (the rows with status ``ok``); the tests it uses
are in :mod:`pilotmodel.studies.trend_tests`, the trend axis in :mod:`pilotmodel.studies.trend_axis`.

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
* **Learning** is a significantly falling τ or T1; **fatigue** a significantly rising τ.  Every
  structure has τ; T1 is the ``paper`` structure's (the lag of learned routines), so for the other
  structures the findings are about τ only, while every parameter's trends are still tested.
* **Outliers** — robust z = (x - median) / s within each pilot, with s = 1.4826 × MAD, floored at
  the median standard error of that pilot's fits (so identical values do not make every small
  difference an outlier); |z| > ``outlier_z`` (3.5, Iglewicz & Hoaglin 1993) is flagged.  Fits whose
  fit percent is a low outlier of the whole study are flagged too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from .._display import html_block, html_table, one_line
from ..model import parameter_symbol, parameter_unit
from .table import PARAMS

__all__ = [
    "Finding",
    "Outlier",
    "ParamSummary",
    "PilotSummary",
    "PopulationTrend",
    "StudyStats",
    "Trend",
    "VarianceComponents",
    "label",
    "symbol",
]


def symbol(name: str) -> str:
    """A parameter as the page writes it (:func:`pilotmodel.model.parameter_symbol`): ``τ`` for
    tau, ``ω_nm`` for omega_nm, else the name.

    Examples
    --------
    >>> symbol("tau"), symbol("omega_nm"), symbol("T1")
    ('τ', 'ω_nm', 'T1')
    """
    return parameter_symbol(name)


def label(name: str) -> str:
    """The symbol with its unit from :data:`pilotmodel.model.PARAMETERS`: ``τ (s)``, ``K``.

    Examples
    --------
    >>> label("tau"), label("omega_nm"), label("K"), label("zeta_nm")
    ('τ (s)', 'ω_nm (rad/s)', 'K', 'ζ_nm')
    """
    unit = parameter_unit(name)
    return f"{symbol(name)} ({unit})" if unit else symbol(name)


@dataclass(frozen=True, kw_only=True, slots=True)
class ParamSummary:
    """One parameter over one pilot's trials: n, mean, sd, median, min, max, mean standard error.

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> s = stats.pilots[0].params["tau"]
    >>> s.n, round(s.mean, 4), round(s.min, 4), round(s.max, 4)
    (5, 0.3496, 0.248, 0.448)
    """

    n: int
    mean: float
    sd: float
    median: float
    min: float
    max: float
    mean_std: float


@dataclass(frozen=True, kw_only=True, slots=True)
class PilotSummary:
    """A pilot's trials: how many, their mean fit percent, and each parameter's summary.

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> [(p.pilot, p.n_trials, p.mean_fit_percent) for p in stats.pilots]
    [('a', 5, 90.0), ('b', 5, 90.0)]
    """

    pilot: str
    n_trials: int
    mean_fit_percent: float
    params: Mapping[str, ParamSummary]


@dataclass(frozen=True, kw_only=True, slots=True)
class VarianceComponents:
    """Between- and within-pilot spread of one parameter (one-way random-effects ANOVA).

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> v = next(v for v in stats.variance if v.param == "tau")
    >>> v.n_pilots, v.n_trials, v.df_between, v.df_within
    (2, 10, 1, 8)
    """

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

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> tr = stats.trend("a", "tau")
    >>> round(tr.slope, 3), tr.direction, tr.p_adjusted < 0.05
    (-0.05, 'falling', True)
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
    """The trend of one parameter over all pilots: common within-pilot slope and mean pilot slope.

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> pop = next(t for t in stats.population if t.param == "tau")
    >>> pop.n_pilots, pop.n_trials, round(pop.common_slope, 3)
    (2, 10, -0.025)
    """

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
    """A flagged trial: which file, which quantity, its value and robust z-score, and why.

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> [(o.pilot, o.trial, o.quantity) for o in stats.outliers if o.quantity == "K"]
    [('b', '5', 'K')]
    """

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

    Examples
    --------
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> stats = analyze(example_table())
    >>> [(f.pilot, f.kind, f.param) for f in stats.findings if f.pilot]
    [('a', 'learning', 'tau')]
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
    """Everything :func:`analyze` found.  ``to_dict()`` gives the ``study.json`` content.

    ``structure`` is the structure whose fits were analysed and ``params`` its parameters (their
    units in ``to_dict()["units"]``); ``n_rows = n_ok + n_error + n_other``, ``n_other`` counting
    the fits of other structures left out of a mixed (``auto``) table.

    Examples
    --------
    >>> from pilotmodel.studies import ResultsTable, analyze
    >>> from pilotmodel.studies.table import empty_row
    >>> rows = [empty_row() | {"file": f"{p}_{i}.csv", "pilot": p, "trial": str(i), "status": "ok",
    ...                        "K": 1.0, "T1": 0.7, "T2": 0.2, "T3": 1.3,
    ...                        "tau": 0.5 - 0.05 * i + 0.001 * i * i,
    ...                        "fit_percent": 90.0} for p in ("a", "b") for i in range(1, 6)]
    >>> stats = analyze(ResultsTable(rows=tuple(rows)))
    >>> stats.n_ok, [p.pilot for p in stats.pilots]
    (10, ['a', 'b'])
    >>> round(stats.trend("a", "tau").slope, 3)
    -0.044
    >>> stats.structure, stats.params, stats.to_dict()["units"]["tau"]
    ('paper', ('K', 'T1', 'T2', 'T3', 'tau'), 's')
    """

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
    structure: str = "paper"
    params: tuple[str, ...] = PARAMS
    n_other: int = 0

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (non-finite numbers are left for the JSON writer to turn into null)."""
        d = asdict(self)
        for p in d["pilots"]:
            p["params"] = dict(p["params"])
        d["params"] = list(self.params)
        d["units"] = {p: parameter_unit(p) for p in self.params}
        return d

    def __repr__(self) -> str:
        return one_line("StudyStats", [("pilots", len(self.pilots)), ("n_ok", self.n_ok),
                                       ("n_error", self.n_error), ("findings", len(self.findings)),
                                       ("outliers", len(self.outliers)),
                                       *([("structure", self.structure)]
                                         if self.structure != "paper" else [])])

    def _repr_html_(self) -> str:
        """Findings, variance components and each pilot's means as HTML tables (Jupyter's display)."""
        var = [(v.param, v.grand_mean, v.between_sd, v.within_sd, v.icc, v.p_value) for v in self.variance]
        pilots = [(p.pilot, p.n_trials, p.mean_fit_percent, *(p.params[k].mean if k in p.params else None
                                                              for k in self.params)) for p in self.pilots]
        return html_block(
            f"StudyStats: {len(self.pilots)} pilots, {self.n_ok} fitted trials"
            + ("" if self.structure == "paper" else f" (structure {self.structure})"),
            html_table(pilots, header=("pilot", "trials", "mean fit %",
                                       *(f"mean {label(k)}" for k in self.params)),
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
