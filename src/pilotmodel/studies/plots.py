"""Figures of a study page, in the report's style (drawn through :mod:`pilotmodel.report.plots`).

Each ``plot_*`` function takes the axes as ``ax=`` and returns it; the ``*_figure`` functions
make a whole figure and return its PNG bytes.  matplotlib itself is imported only by
:mod:`pilotmodel.report.plots`.  The figures draw the parameters of the table's structure (the
statistics' ``params``), each named by its symbol and unit (:func:`pilotmodel.studies.stats.label`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model import parameter_unit
from ..report.plots import COLORS, figure_png, new_figure
from .analysis import FINDING_PARAMS, study_table
from .stats import StudyStats, label, symbol
from .table import ResultsTable
from .trend_axis import trend_x

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

__all__ = [
    "plot_parameter_by_pilot",
    "plot_parameter_trend",
    "plot_slopes",
    "slopes_figure",
    "spread_figure",
    "trends_figure",
    "variance_figure",
]

_PALETTE = ("#1f5fa8", "#e8590c", "#2b8a3e", "#862e9c", "#495057", "#f08c00", "#0b7285", "#c2255c",
            "#5c940d", "#364fc7")
_MAX_PILOTS_DRAWN = 40


def _color(i: int) -> str:
    return _PALETTE[i % len(_PALETTE)]


def _own(table: ResultsTable, structure: str | None) -> ResultsTable:
    """The table's rows of one structure (an ``auto`` table's, or ``structure``'s)."""
    if structure is None and table.structure != "auto":
        return table
    if structure is not None and table.structure == structure:
        return table
    return study_table(table, structure)


def _groups(table: ResultsTable) -> dict[str, list[Mapping[str, Any]]]:
    g: dict[str, list[Mapping[str, Any]]] = {}
    params = table.params
    for r in table.rows:
        if r["status"] == "ok" and all(math.isfinite(float(r[p])) for p in params):
            g.setdefault(str(r["pilot"]), []).append(r)
    return dict(sorted(g.items()))


def plot_parameter_trend(table: ResultsTable, stats: StudyStats, param: str, *, ax: Axes,
                         pilots: Sequence[str] | None = None, legend: bool = True) -> Axes:
    """One parameter against the trend axis for each pilot: estimates with their 95 % intervals and
    the pilot's least-squares line (solid when significant, dotted when not).

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> ax = plot_parameter_trend(table, stats, "tau", ax=new_figure().axes[0])
    >>> ax.get_xlabel()
    'trial'
    """
    table = _own(table, stats.structure)
    groups = _groups(table)
    names = list(pilots) if pilots is not None else list(groups)[:_MAX_PILOTS_DRAWN]
    for i, name in enumerate(names):
        rows = groups.get(name, [])
        if not rows:
            continue
        x, _ = trend_x(rows, stats.x)
        v = np.array([float(r[param]) for r in rows])
        lo = np.array([float(r[f"{param}_lo"]) for r in rows])
        hi = np.array([float(r[f"{param}_hi"]) for r in rows])
        order = np.argsort(x)
        x, v, lo, hi = x[order], v[order], lo[order], hi[order]
        off = (i - (len(names) - 1) / 2) * 0.04  # small offsets keep overlapping bars readable
        yerr = np.vstack([np.nan_to_num(np.maximum(v - lo, 0)), np.nan_to_num(np.maximum(hi - v, 0))])
        c = _color(i)
        ax.errorbar(x + off, v, yerr=yerr, fmt="o", color=c, ecolor=c, elinewidth=1.0, capsize=2.5,
                    markersize=4, label=name)
        try:
            t = stats.trend(name, param)
        except KeyError:
            continue
        if math.isfinite(t.slope) and x.size >= 2:
            xx = np.array([x.min(), x.max()])
            ax.plot(xx, t.intercept + t.slope * xx, color=c,
                    linestyle="-" if t.direction != "none" else ":", linewidth=1.6)
    ax.set_xlabel(stats.x)
    ax.set_ylabel(label(param))
    ax.set_title(f"{symbol(param)} across {stats.x}s")
    if legend and 1 < len(names) <= 12:
        ax.legend(fontsize=7.5, ncol=2, frameon=True, framealpha=0.9, edgecolor="#d9dee7")
    return ax


def plot_parameter_by_pilot(table: ResultsTable, param: str, *, ax: Axes) -> Axes:
    """Every trial's estimate of one parameter, one column per pilot, with the pilot's mean ± SD.

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> ax = plot_parameter_by_pilot(table, "tau", ax=new_figure().axes[0])
    >>> [t.get_text() for t in ax.get_xticklabels()]
    ['a', 'b']
    """
    table = _own(table, None)
    groups = _groups(table)
    names = list(groups)[:_MAX_PILOTS_DRAWN]
    rng = np.random.default_rng(0)  # fixed jitter: the same page for the same table
    for i, name in enumerate(names):
        v = np.array([float(r[param]) for r in groups[name]])
        ax.plot(i + rng.uniform(-0.12, 0.12, v.size), v, "o", color=_color(i), alpha=0.75, markersize=4)
        if v.size > 1:
            m, s = float(v.mean()), float(v.std(ddof=1))
            ax.errorbar([i + 0.3], [m], yerr=[s], fmt="s", color=COLORS["ink"], markersize=4, capsize=3)
    allv = np.array([float(r[param]) for n in names for r in groups[n]])
    if allv.size:
        ax.axhline(float(allv.mean()), color=COLORS["measured"], linestyle="--", linewidth=1.0)
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, rotation=45 if len(names) > 8 else 0, fontsize=8)
    ax.set_ylabel(label(param))
    ax.set_title(f"{symbol(param)} by pilot")
    return ax


def plot_slopes(stats: StudyStats, param: str, *, ax: Axes) -> Axes:
    """Forest plot: each pilot's slope of ``param`` with its 95 % interval, and the population mean.

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> ax = plot_slopes(stats, "tau", ax=new_figure().axes[0])
    >>> len(ax.get_yticklabels()) >= 2
    True
    """
    trends = [t for t in stats.trends if t.param == param and math.isfinite(t.slope)]
    trends = sorted(trends, key=lambda t: (t.p_adjusted if math.isfinite(t.p_adjusted) else 2.0))
    trends = sorted(trends[:_MAX_PILOTS_DRAWN], key=lambda t: t.pilot, reverse=True)
    y = np.arange(len(trends))
    for yi, t in zip(y, trends, strict=True):
        sig = t.direction != "none"
        c = COLORS["second"] if sig else COLORS["model"]
        lo = t.slope_lo if math.isfinite(t.slope_lo) else t.slope
        hi = t.slope_hi if math.isfinite(t.slope_hi) else t.slope
        ax.plot([lo, hi], [yi, yi], color=c, linewidth=2.0)
        ax.plot([t.slope], [yi], "o", color=c, markersize=5)
    ax.axvline(0.0, color=COLORS["ink"], linewidth=0.9)
    pop = next((p for p in stats.population if p.param == param), None)
    if pop is not None and math.isfinite(pop.mean_slope):
        ax.axvline(pop.mean_slope, color=COLORS["fourth"], linestyle="--", linewidth=1.2,
                   label=f"mean slope {pop.mean_slope:.3g}")
        ax.legend(fontsize=7.5, loc="lower right")
    ax.set_yticks(y)
    ax.set_yticklabels([t.pilot for t in trends], fontsize=8)
    unit = parameter_unit(param)
    ax.set_xlabel(f"slope of {symbol(param)} ({unit + ' ' if unit else ''}per {stats.x})")
    ax.set_title(f"{symbol(param)}: trend per pilot (orange: significant)")
    return ax


def trends_figure(table: ResultsTable, stats: StudyStats) -> bytes:
    """PNG: every parameter (and the fit percent) against the trend axis, per pilot.

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> trends_figure(table, stats)[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    table = _own(table, stats.structure)
    params = stats.params
    nrows = (len(params) + 2) // 2
    canvas = new_figure(nrows=nrows, ncols=2, width=11.0, height=3.5 * nrows)
    for ax, p in zip(canvas.axes, params, strict=False):
        plot_parameter_trend(table, stats, p, ax=ax, legend=(p == "tau"))
    for extra in canvas.axes[len(params) + 1:]:
        extra.set_visible(False)
    ax = canvas.axes[len(params)]
    groups = _groups(table)
    for i, rows in enumerate(list(groups.values())[:_MAX_PILOTS_DRAWN]):
        x, _ = trend_x(rows, stats.x)
        fp = np.array([float(r["fit_percent"]) for r in rows])
        o = np.argsort(x)
        ax.plot(x[o], fp[o], "o-", color=_color(i), markersize=4, linewidth=0.8)
    ax.set_xlabel(stats.x)
    ax.set_ylabel("fit (%)")
    ax.set_title("fit percent (NRMSE)")
    return figure_png(canvas.figure)


def spread_figure(table: ResultsTable, params: Sequence[str] | None = None) -> bytes:
    """PNG: each parameter's trials by pilot (between- and within-pilot spread at a glance).

    ``params``: default every parameter of the table's structure.

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> spread_figure(table)[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    table = _own(table, None)
    params = tuple(table.params if params is None else params)
    nrows = (len(params) + 1) // 2
    canvas = new_figure(nrows=nrows, ncols=2, width=11.0, height=3.4 * nrows)
    for ax, p in zip(canvas.axes, params, strict=False):
        plot_parameter_by_pilot(table, p, ax=ax)
    for extra in canvas.axes[len(params):]:
        extra.set_visible(False)
    return figure_png(canvas.figure)


def variance_figure(stats: StudyStats) -> bytes:
    """PNG: between-pilot SD, within-pilot SD and fit standard error of each parameter, relative to
    its mean (coefficients of variation, %).

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> variance_figure(stats)[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    canvas = new_figure(nrows=1, ncols=1, width=9.0, height=3.8)
    ax = canvas.axes[0]
    vc = list(stats.variance)
    x = np.arange(len(vc))
    scale = np.array([abs(v.grand_mean) if v.grand_mean else 1.0 for v in vc])
    between = np.array([v.between_sd for v in vc]) / scale * 100
    within = np.array([v.within_sd for v in vc]) / scale * 100
    est = np.sqrt(np.array([v.estimation_var for v in vc])) / scale * 100
    w = 0.27
    ax.bar(x - w, between, w, color=COLORS["model"], label="between pilots")
    ax.bar(x, within, w, color=COLORS["second"], label="within pilot (trial to trial)")
    ax.bar(x + w, est, w, color=COLORS["measured"], label="fit standard error (RMS)")
    ax.set_xticks(x)
    ax.set_xticklabels([symbol(v.param) for v in vc])
    ax.set_ylabel("SD / mean (%)")
    ax.set_title("Spread of each parameter: between and within pilots")
    ax.legend(fontsize=8)
    return figure_png(canvas.figure)


def slopes_figure(stats: StudyStats, params: Sequence[str] | None = None) -> bytes:
    """PNG: forest plots of the per-pilot slopes of ``params`` (learning and fatigue).

    ``params``: default those of the learning and fatigue findings the structure has (τ, and T1
    for ``paper``).

    Examples
    --------
    >>> from pilotmodel.report.plots import new_figure
    >>> from pilotmodel.studies import analyze
    >>> from pilotmodel.studies.synthetic import example_table
    >>> table = example_table()
    >>> stats = analyze(table)
    >>> slopes_figure(stats, params=("tau",))[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    if params is None:
        params = [p for p in FINDING_PARAMS if p in stats.params]
    n = max(1, len({t.pilot for t in stats.trends}))
    canvas = new_figure(nrows=1, ncols=len(params), width=11.0,
                        height=min(2.0 + 0.28 * min(n, _MAX_PILOTS_DRAWN), 12.0))
    for ax, p in zip(canvas.axes, params, strict=True):
        plot_slopes(stats, p, ax=ax)
    return figure_png(canvas.figure)
