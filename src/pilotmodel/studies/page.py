"""The study page: population statistics of a batch written as ``study.html`` + ``study.json``.

:func:`write_study` reads nothing and guesses nothing: it takes a results table, runs
:func:`~pilotmodel.studies.stats.analyze`, draws the figures, and writes into the output folder

* ``study.html`` — a self-contained page in the report's style (figures inlined, no network);
* ``study.json`` — every number on the page (each number's ``data-key`` on the page is its path here);
* ``pilots.csv`` and ``trends.csv`` — the per-pilot summaries and trend tests as tables;
* one PNG per figure.

The page names the structure whose fits it analyses and its parameters, each with its unit and
meaning from :data:`pilotmodel.model.PARAMETERS`.  Every file is written atomically.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._files import atomic_write_bytes, atomic_write_text
from .._json import dumps
from .._version import __version__
from ..model import PARAMETERS, get_structure, parameter_unit
from ..report.html import Figure, Metrics, Note, Num, Page, Paragraph, Section, Table, render_page
from .analysis import FINDING_PARAMS, analyze, study_table
from .plots import slopes_figure, spread_figure, trends_figure, variance_figure
from .stats import StudyStats, label, symbol
from .table import ResultsTable
from .trend_axis import AxisChoice
from .trend_tests import MAD_CONSISTENCY

__all__ = ["StudyOutput", "build_page", "write_study"]


@dataclass(frozen=True, kw_only=True, slots=True)
class StudyOutput:
    """The files a study wrote and the statistics behind them.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies import ResultsTable, analyze
    >>> from pilotmodel.studies.table import empty_row
    >>> rows = [empty_row() | {"file": f"{p}_{i}.csv", "pilot": p, "trial": str(i), "status": "ok",
    ...                        "K": 1.0, "T1": 0.7, "T2": 0.2, "T3": 1.3, "tau": 0.3 + 0.01 * i * (p == "b"),
    ...                        "fit_percent": 90.0} for p in ("a", "b") for i in range(1, 4)]
    >>> out = write_study(ResultsTable(rows=tuple(rows)), tempfile.mkdtemp(), plots=False)
    >>> [pathlib.Path(f).name for f in (out.html, out.json, out.pilots_csv, out.trends_csv)]
    ['study.html', 'study.json', 'pilots.csv', 'trends.csv']
    >>> len(out.stats.pilots)
    2
    """

    html: str
    json: str
    pilots_csv: str
    trends_csv: str
    figures: tuple[str, ...]
    stats: StudyStats


def _n(value: float | int | None, key: str, digits: int = 4, unit: str = "") -> Num:
    v = None if value is None or (isinstance(value, float) and not math.isfinite(value)) else value
    return Num(value=v, key=key, digits=digits, unit=unit)


def build_page(table: ResultsTable, stats: StudyStats, *, title: str, source: str,
               figures: Sequence[Figure]) -> Page:
    """The study page (a :class:`pilotmodel.report.html.Page`) for ``stats`` of ``table``."""
    figs = {f.name: f for f in figures}
    n_pilots = len(stats.pilots)
    learn = [p for p in FINDING_PARAMS if p in stats.params]
    learn_text = " or ".join(symbol(p) for p in learn)
    overview: list[Any] = [Metrics(items=(
        ("recordings", _n(stats.n_rows, "n_rows", 6)),
        ("fitted", _n(stats.n_ok, "n_ok", 6)),
        ("error rows", _n(stats.n_error, "n_error", 6)),
        ("pilots", _n(n_pilots, "n_pilots", 6)),
    ))]
    step = {"trial": "trial", "session": "session", "order": "recording"}
    for i, f in enumerate(stats.findings):
        k = f"findings[{i}]"
        who = f"{f.pilot}: " if f.pilot else "all pilots: "
        test = "Holm-adjusted p = " if f.pilot else "random-effects p = "
        count = " trials" if f.pilot else " pilots"
        overview.append(Note(parts=(
            f"{who}{f.kind} — {f.what}: slope ", _n(f.slope, f"{k}.slope", 3, f"s per {step[f.x]}"),
            f" ({test}", _n(f.p_value, f"{k}.p_value", 2), ", ", _n(f.n, f"{k}.n", 6), f"{count})."),
            kind="warning" if f.kind == "fatigue" else "info"))
    if not stats.findings:
        overview.append(Note(parts=(f"No significant learning (falling {learn_text}) or fatigue (rising τ) "
                                    "at α = ",
                                    _n(stats.alpha, "alpha", 3), " (Holm-adjusted over the pilots)."),
                             kind="ok"))
    for j, pt in enumerate(stats.population):
        if pt.param in learn and pt.heterogeneity_p < stats.alpha:
            overview.append(Note(parts=(
                f"The pilots' {symbol(pt.param)} trends differ (F-test p = ",
                _n(pt.heterogeneity_p, f"population[{j}].heterogeneity_p", 2),
                "): read each pilot's trend rather than the population's mean slope."), kind="info"))
    for note in stats.notes:
        overview.append(Note(parts=(note,), kind="info"))
    structure = get_structure(stats.structure)
    prow_params = tuple((symbol(p), PARAMETERS[p].unit or "—", PARAMETERS[p].description)
                        for p in stats.params)
    overview.append(Table(columns=("parameter", "unit", "meaning"), rows=prow_params,
                          caption=f"The parameters of the {structure.name!r} structure, F(s) = "
                                  f"{structure.formula}"))
    sections = [Section(title="Overview", anchor="overview", blocks=tuple(overview),
                        lead=f"Population statistics of {source}: fits of the {structure.name!r} structure.")]

    # trends
    idx = {(t.pilot, t.param): i for i, t in enumerate(stats.trends)}
    trend_blocks: list[Any] = []
    for p in learn:
        unit = parameter_unit(p)
        rows = []
        for t in stats.trends:
            if t.param != p:
                continue
            i = idx[(t.pilot, p)]
            k = f"trends[{i}]"
            rows.append((t.pilot, _n(t.n, f"{k}.n", 6),
                         _n(t.slope, f"{k}.slope", 3, f"{unit}/{t.x}" if unit else f"/{t.x}"),
                         (_n(t.slope_lo, f"{k}.slope_lo", 3), " … ", _n(t.slope_hi, f"{k}.slope_hi", 3)),
                         _n(t.p_value, f"{k}.p_value", 2), _n(t.p_adjusted, f"{k}.p_adjusted", 2),
                         _n(t.theil_sen_slope, f"{k}.theil_sen_slope", 3),
                         _n(t.kendall_p, f"{k}.kendall_p", 2),
                         t.direction))
        trend_blocks.append(Table(
            columns=("pilot", "n", "slope", "95 % interval", "p", "p (Holm)", "Theil–Sen slope",
                     "Kendall p", "trend"),
            rows=tuple(rows), caption=f"Trend of {symbol(p)} per pilot (least squares, t-test)"))
    prow = []
    for j, pt in enumerate(stats.population):
        prow.append((label(pt.param), _n(pt.common_slope, f"population[{j}].common_slope", 3),
                     _n(pt.common_p, f"population[{j}].common_p", 2),
                     _n(pt.heterogeneity_p, f"population[{j}].heterogeneity_p", 2),
                     _n(pt.mean_slope, f"population[{j}].mean_slope", 3),
                     _n(pt.mean_slope_p, f"population[{j}].mean_slope_p", 2), pt.direction))
    trend_blocks.append(Table(
        columns=("parameter", "common slope", "p", "slopes differ: p", "mean pilot slope", "p",
                 "population trend"),
        rows=tuple(prow),
        caption=f"Population trends per {stats.x}: common within-pilot slope (fixed effects), test of "
                "different slopes, and the mean of the pilots' slopes (random effects)"))
    for name in ("slopes", "trends"):
        if name in figs:
            trend_blocks.append(figs[name])
    sections.append(Section(title="Learning and fatigue", anchor="trends", blocks=tuple(trend_blocks),
                            lead=f"Learning: {learn_text} falls over the trials; fatigue: τ rises. Every "
                                 "parameter's trend is in trends.csv and study.json."))

    # per-pilot summaries
    srows = []
    for i, ps in enumerate(stats.pilots):
        cells: list[Any] = [ps.pilot, _n(ps.n_trials, f"pilots[{i}].n_trials", 6),
                            _n(ps.mean_fit_percent, f"pilots[{i}].mean_fit_percent", 3)]
        for p in stats.params:
            s = ps.params.get(p)
            if s is None:
                cells.append("—")
                continue
            cells.append((_n(s.mean, f"pilots[{i}].params.{p}.mean", 3), " ± ",
                          _n(s.sd, f"pilots[{i}].params.{p}.sd", 2)))
        srows.append(tuple(cells))
    sections.append(Section(title="Pilots", anchor="pilots", blocks=(Table(
        columns=("pilot", "trials", "fit %",
                 *(label(p) for p in stats.params)),
        rows=tuple(srows), caption="Mean ± SD over each pilot's trials"),)))

    # variance components
    vrows = []
    for j, v in enumerate(stats.variance):
        vrows.append((label(v.param), _n(v.grand_mean, f"variance[{j}].grand_mean", 4),
                      _n(v.between_sd, f"variance[{j}].between_sd", 3),
                      _n(v.within_sd, f"variance[{j}].within_sd", 3),
                      _n(v.estimation_sd, f"variance[{j}].estimation_sd", 3),
                      _n(v.icc, f"variance[{j}].icc", 3), _n(v.f_stat, f"variance[{j}].f_stat", 3),
                      _n(v.p_value, f"variance[{j}].p_value", 2)))
    vblocks: list[Any] = []
    if vrows:
        vblocks.append(Table(columns=("parameter", "mean", "between-pilot SD", "within-pilot SD",
                                      "fit SE (RMS)", "ICC", "F", "p"), rows=tuple(vrows),
                             caption="One-way random-effects ANOVA; the fits' RMS standard error shows how "
                                     "much of the within-pilot spread is estimation noise"))
    for name in ("variance", "spread"):
        if name in figs:
            vblocks.append(figs[name])
    if vblocks:
        sections.append(Section(title="Between and within pilots", anchor="spread", blocks=tuple(vblocks)))

    # outliers and errors
    if stats.outliers:
        orows = tuple((os.path.basename(o.file), o.pilot, o.trial, o.quantity,
                       _n(o.value, f"outliers[{k}].value", 4), _n(o.z, f"outliers[{k}].z", 3), o.reason)
                      for k, o in enumerate(stats.outliers))
        oblock: Any = Table(columns=("file", "pilot", "trial", "quantity", "value", "robust z", "why"),
                            rows=orows)
    else:
        oblock = Note(parts=("No trial flagged.",), kind="ok")
    sections.append(Section(title="Outliers", anchor="outliers", blocks=(oblock,)))
    err = table.errors()
    if err.n_rows:
        erows = tuple((os.path.basename(str(r["file"])), str(r["pilot"]), str(r["error"])) for r in err.rows)
        sections.append(Section(title="Files not fitted", anchor="errors", blocks=(
            Table(columns=("file", "pilot", "reason"), rows=erows),)))
    sections.append(Section(title="Method", anchor="method", blocks=(Paragraph(parts=(
        "Trends: least-squares slope of each parameter against the ", stats.x,
        " for each pilot, with a two-sided t-test on the residual degrees of freedom; the pilots' p-values "
        "are Holm-adjusted per parameter. Population: common within-pilot slope (pilot intercepts, one "
        "slope), an F-test of whether the pilots' slopes differ, and a t-test of the mean of the pilots' "
        "slopes (two-stage random effects). Spread: one-way random-effects ANOVA (between-pilot variance "
        "from the difference of the mean squares). Outliers: robust z-score within a pilot (median, and ",
        _n(MAD_CONSISTENCY, "methods.mad_consistency", 5), " × MAD floored at the fits' standard error) "
        "above ", _n(stats.outlier_z, "outlier_z", 3), "."),),)))
    return Page(title=title, subtitle=f"{stats.n_ok} fits of {n_pilots} pilots", sections=tuple(sections),
                meta=(("results", source), ("structure", stats.structure), ("α", f"{stats.alpha:g}"),
                      ("trend axis", stats.x),
                      ("pilotmodel", __version__)),
                footer="Generated by pilotmodel study. Every number is in study.json.")


def _csv_text(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if isinstance(c, float) and not math.isfinite(c) else
                    (repr(c) if isinstance(c, float) else c) for c in r])
    return buf.getvalue()


def write_study(table: ResultsTable, out_dir: str | os.PathLike[str], *, alpha: float = 0.05,
                by: AxisChoice = "auto", outlier_z: float = 3.5, title: str = "Pilot study",
                plots: bool = True, structure: str | None = None) -> StudyOutput:
    """Analyse ``table`` and write the study page and its data into ``out_dir``.

    Parameters
    ----------
    table : ResultsTable
        A batch's results (see :func:`pilotmodel.studies.read_results`).
    out_dir : path
        Output folder (created if needed).
    alpha, by, outlier_z, structure
        As for :func:`pilotmodel.studies.analyze` (``structure``: which structure's fits of a
        table that holds several, from ``batch --structure auto``; such a table is refused
        without it, before anything is written).
    title : str
        Page title.
    plots : bool
        Draw the figures (needs matplotlib, the ``plot`` extra).

    Returns
    -------
    StudyOutput

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies import make_study, read_results, run_batch
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> st = make_study(d / "rec", n_pilots=2, n_trials=3, duration_s=10.0, rate_hz=20.0)
    >>> res = run_batch(st.folder, out=d / "r.csv", workers=1, handle_signals=False)
    >>> out = write_study(read_results(res.path), d / "study", plots=False)
    >>> pathlib.Path(out.html).name, out.stats.n_ok
    ('study.html', 6)
    """
    stats = analyze(table, alpha=alpha, by=by, outlier_z=outlier_z, structure=structure)
    table = study_table(table, stats.structure)  # an auto table: the rows analysed
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[Figure] = []
    if plots:
        learn = " and ".join(symbol(p) for p in FINDING_PARAMS if p in stats.params)
        figures.append(Figure(name="slopes", data=slopes_figure(stats),
                              caption=(f"Slope of {learn} per pilot with its 95 % interval.",)))
        figures.append(Figure(name="trends", data=trends_figure(table, stats),
                              caption=("Each parameter across the trials, per pilot, with 95 % intervals and "
                                       "the pilot's trend line (solid: significant).",)))
        if stats.variance:
            figures.append(Figure(name="variance", data=variance_figure(stats),
                                  caption=("Between-pilot SD, within-pilot SD and the fits' standard error, "
                                           "relative to the mean.",)))
        figures.append(Figure(name="spread", data=spread_figure(table),
                              caption=("Every trial's estimate by pilot, with the pilot's mean ± SD "
                                       "(black).",)))
    source = os.path.basename(table.path) if table.path else "results"
    page = build_page(table, stats, title=title, source=source, figures=figures)
    data = stats.to_dict() | {
        "n_pilots": len(stats.pilots), "source": table.path, "pilotmodel_version": __version__,
        "methods": {"mad_consistency": MAD_CONSISTENCY},
        "errors": [{"file": str(r["file"]), "pilot": str(r["pilot"]), "error": str(r["error"])}
                   for r in table.errors().rows]}
    fig_paths = []
    for f in figures:
        fpath = out / f"{f.name}.png"
        atomic_write_bytes(fpath, f.data)
        fig_paths.append(str(fpath))
    pil_rows = []
    for ps in stats.pilots:
        row: list[Any] = [ps.pilot, ps.n_trials, ps.mean_fit_percent]
        for p in stats.params:
            s = ps.params[p]
            row += [s.mean, s.sd, s.median, s.mean_std]
        pil_rows.append(row)
    pil_head = ["pilot", "n_trials", "mean_fit_percent"] + [
        f"{p}_{k}" for p in stats.params for k in ("mean", "sd", "median", "mean_std")]
    tr_head = ["pilot", "param", "x", "n", "slope", "slope_se", "slope_lo", "slope_hi", "t_stat", "df",
               "p_value", "p_adjusted", "direction", "theil_sen_slope", "kendall_p"]
    tr_rows = [[getattr(t, k) for k in tr_head] for t in stats.trends]
    paths = {"json": out / "study.json", "html": out / "study.html", "pilots": out / "pilots.csv",
             "trends": out / "trends.csv"}
    atomic_write_text(paths["pilots"], _csv_text(pil_head, pil_rows))
    atomic_write_text(paths["trends"], _csv_text(tr_head, tr_rows))
    atomic_write_text(paths["json"], dumps(data, indent=2) + "\n")
    atomic_write_text(paths["html"], render_page(page))
    return StudyOutput(html=str(paths["html"]), json=str(paths["json"]), pilots_csv=str(paths["pilots"]),
                       trends_csv=str(paths["trends"]), figures=tuple(fig_paths), stats=stats)
