"""Assemble a report page from the report's typed facts and the series behind its figures.

The page is built from the facts of :mod:`pilotmodel.report.facts` (made from the
:class:`~pilotmodel.identify.FitResult`, the :class:`~pilotmodel.simulation.Verification`,
the delay error rows and the circuit's figures); every number is shown as a
:class:`~pilotmodel.report.html.Num` carrying the path of the same value in
``results.json`` (:meth:`ReportContent.to_results` writes that tree from the same facts), so
:func:`~pilotmodel.report.check.check_report` can prove the page shows only
``results.json`` numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._json import to_jsonable
from ..model import PilotParams, StructureModel, get_structure, parameter_symbol, parameter_unit
from ..signals import Recording
from . import bode, plots
from .circuit_stage import CircuitFacts, CircuitSeries
from .facts import (
    PARAM_NAMES,
    DelayTable,
    FitFacts,
    ModelForms,
    ModelSelection,
    RecordingFacts,
    Recovery,
    ReportModel,
    StateSpaceCheck,
    Trials,
    model_entry,
    params_of,
)
from .html import Block, Figure, Inline, Metrics, Note, Num, Page, Paragraph, Section, Table

__all__ = ["ReportContent", "build_page"]

_PARAM_LABEL = {"K": "K (gain)", "T1": "T1 (routine lag)", "T2": "T2 (neuromuscular lag)",
                "T3": "T3 (prediction lead)", "tau": "τ (transport delay)", "TL": "TL (lead)",
                "TI": "TI (lag)", "omega_nm": "ω_nm (neuromuscular frequency)",
                "zeta_nm": "ζ_nm (neuromuscular damping)"}


def _label(name: str) -> str:
    return _PARAM_LABEL.get(name, name)


def _structure_caption(c: ReportContent) -> str:
    if c.forms.structure == "paper":
        return "F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(−τ s), paper eq. (1)"
    return f"The {c.forms.structure} structure: F(s) = {get_structure(c.forms.structure).formula}"


def _poly_table(c: ReportContent) -> Table:
    """num and den in descending powers (a model that is not second order has no A1..A4)."""
    fm = c.forms
    n = max(len(fm.num), len(fm.den))
    cols = ("polynomial", *(f"s^{n - 1 - j}" if n - 1 - j > 1 else ("s" if n - 1 - j == 1 else "1")
                            for j in range(n)))

    def row(label: str, key: str, coeffs: tuple[float, ...]) -> tuple[Inline, ...]:
        pad: tuple[Inline, ...] = ("",) * (n - len(coeffs))
        return (label, *pad, *(_num(f"forms.{key}[{i}]", v, 5) for i, v in enumerate(coeffs)))

    return Table(columns=cols, rows=(row("numerator", "num", fm.num), row("denominator", "den", fm.den)),
                 caption="The rational part num(s)/den(s), descending powers of s; F(s) is this times "
                         "e^(−τ s)")


@dataclass(frozen=True, kw_only=True, slots=True)
class ReportContent:
    """Everything a report page and its ``results.json`` are made of.

    Attributes
    ----------
    model : PilotModel
        The model reported (fitted or given).
    source : {"fit", "given"}
    recordings : tuple of Recording
        The recordings, in the order of ``facts``.
    facts : tuple of RecordingFacts
        What the page says about each recording (names made unique).
    model_outputs : tuple of ndarray
        The model's output on each recording (same grid).
    skipped : tuple of int
        Per recording, the samples at its start the fit left out (``initial="window"``); empty: none.
    fit : FitFacts
        Fit measures (and estimates, for a fit).
    forms : ModelForms
        The model's coefficients and decomposition.
    recovery : Recovery, optional
        Against the truth, when known.
    trials : Trials, optional
        One fit per trial.
    selection : ModelSelection, optional
        The model-selection table (every structure compared) and the measured frequency response.
    state_space : StateSpaceCheck, optional
        The realization check of paper Fig. 8.
    delay : DelayTable, optional
        The delay-approximation table.
    circuit, circuit_series : CircuitFacts, CircuitSeries, optional
        The circuit's figures and curves.
    stages : tuple of str
        The pipeline's stages, in order.
    title, subtitle : str
    meta : tuple of (str, str)
        Facts for the page header.
    """

    model: ReportModel
    source: Literal["fit", "given"]
    recordings: tuple[Recording, ...]
    facts: tuple[RecordingFacts, ...]
    model_outputs: tuple[NDArray[np.float64], ...]
    fit: FitFacts
    skipped: tuple[int, ...] = ()
    forms: ModelForms
    recovery: Recovery | None = None
    trials: Trials | None = None
    selection: ModelSelection | None = None
    state_space: StateSpaceCheck | None = None
    delay: DelayTable | None = None
    circuit: CircuitFacts | None = None
    circuit_series: CircuitSeries | None = None
    stages: tuple[str, ...] = ()
    title: str = "Pilot model report"
    subtitle: str = ""
    meta: tuple[tuple[str, str], ...] = field(default_factory=tuple)

    @property
    def params(self) -> PilotParams | None:
        """The model's time-constant form (None for complex poles)."""
        return params_of(self.model)

    def to_results(self, *, tool: Mapping[str, str], timings: Mapping[str, float],
                   extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The results tree (``results.json``): JSON types only, non-finite numbers as null."""
        out: dict[str, Any] = {"model": model_entry(self.model), "source": self.source, "tool": dict(tool),
                               "recordings": [f.to_dict() for f in self.facts],
                               "forms": self.forms.to_dict(), "fit": self.fit.to_dict()}
        if self.recovery is not None:
            rc = self.recovery
            out.update(truth=rc.truth.to_dict(), recovery=dict(rc.errors), recovery_percent=rc.errors_percent,
                       recovery_within_tolerance=rc.within_tolerance, recovery_tolerance=dict(rc.tolerance),
                       recovery_tolerance_percent=rc.tolerance_percent)
        if self.trials is not None:
            out["trials"] = self.trials.to_dict()
        if self.selection is not None:
            out["model_selection"] = self.selection.to_dict()
        if self.state_space is not None:
            out["state_space"] = self.state_space.to_dict()
        if self.delay is not None:
            out["delay_approximation"] = self.delay.to_dict()
        if self.circuit is not None:
            out["circuit"] = self.circuit.to_dict()
        out["pipeline"] = list(self.stages)
        for k, v in (extra or {}).items():
            out[k] = v
        out["timings"] = {**dict(out.get("timings") or {}), **dict(timings)}
        return to_jsonable(out)  # type: ignore[no-any-return]


def _num(key: str, value: float | int | None, digits: int = 4, unit: str = "") -> Num:
    """A page number: ``value`` (from a fact) tied to its ``results.json`` path ``key``."""
    if value is not None and not np.isfinite(value):
        value = None  # written as null in results.json
    return Num(value=value, key=key, digits=digits, unit=unit)


def _png(canvas: plots.Canvas, name: str, caption: tuple[Inline, ...], alt: str) -> Figure:
    data = plots.figure_png(canvas.figure)
    canvas.figure.clear()
    return Figure(name=name, data=data, caption=caption, alt=alt)


# -- sections ----------------------------------------------------------------------------------------

def _recording_section(c: ReportContent) -> Section:
    rows = []
    for i, f in enumerate(c.facts):
        k = f"recordings[{i}]"
        rows.append((f.name, _num(f"{k}.n_samples", f.n_samples),
                     _num(f"{k}.rate_hz", f.rate_hz, 4, "Hz"), _num(f"{k}.duration_s", f.duration_s, 4, "s"),
                     (_num(f"{k}.input_min", f.input_min, 3), " … ", _num(f"{k}.input_max", f.input_max, 3)),
                     (_num(f"{k}.output_min", f.output_min, 3), " … ",
                      _num(f"{k}.output_max", f.output_max, 3))))
    table = Table(columns=("recording", "samples", "rate", "length", "input range", "output range"),
                  rows=tuple(rows))
    names = Table(columns=("recording", "input", "input unit", "output", "output unit"),
                  rows=tuple((f.name, f.signals.input, f.signals.input_unit or "—", f.signals.output,
                              f.signals.output_unit or "—") for f in c.facts),
                  caption="The signals, named after the recordings' own columns and units")
    shown = c.recordings[:4]
    canvas = plots.new_figure(nrows=len(shown), sharex=False, height=2.8 * len(shown) + 0.4)
    for ax, rec, f in zip(canvas.axes, shown, c.facts, strict=False):
        plots.plot_recording(rec, ax=ax, names=f.signals)
        ax.set_title(f.name, loc="left")
    more = " Only the first four recordings are drawn." if len(c.recordings) > len(shown) else ""
    sig = c.facts[0].signals
    if sig.paper_protocol:
        what = (f"The stimulus ({sig.input}) and the pilot's action ({sig.output}) against time, "
                f"as in the paper's Fig. 6.{more}")
    else:
        what = f"The pilot's input ({sig.input}) and output ({sig.output}) against time.{more}"
    fig = _png(canvas, "recording", (what,), f"{sig.input} and {sig.output} against time")
    return Section(title="The recordings", anchor="recording",
                   lead="What the pilot saw and what the pilot did.", blocks=(table, names, fig))


def _fit_section(c: ReportContent) -> Section:
    g = c.fit.overall
    blocks: list[Block] = [Metrics(items=(
        ("fit (NRMSE)", _num("fit.fit_percent", g.fit_percent, 4, "%")),
        ("VAF", _num("fit.vaf", g.vaf, 4, "%")),
        ("RMSE", _num("fit.rmse", g.rmse, 3)),
        ("samples", _num("fit.n_samples", g.n_samples)),
    ))]
    if c.source == "given":
        blocks.append(Note(parts=("The model was given (--model), not fitted: the figures below measure how "
                                  "well it explains the recordings.",)))
    shown = min(len(c.recordings), 3)
    sig = c.facts[0].signals
    canvas = plots.new_figure(nrows=2 * shown, sharex=False, height=3.6 * shown + 0.4,
                              height_ratios=[3.0, 1.3] * shown)
    skips = c.skipped or (0,) * len(c.recordings)
    for i in range(shown):
        rec, yh = c.recordings[i], c.model_outputs[i]
        ax, axr = canvas.axes[2 * i], canvas.axes[2 * i + 1]
        label = "model" if c.source == "given" else "fitted model"
        out = c.facts[i].signals
        plots.plot_fit(rec.t, rec.y, yh, ax=ax, model_label=label, measured_label=f"measured {out.output}",
                       ylabel=out.output_label, skip=skips[i])
        ax.set_title(c.facts[i].name, loc="left")
        plots.plot_residuals(rec.t, rec.y - yh, ax=axr, skip=skips[i])
    more = ""
    if len(c.recordings) > shown:
        more = " Only the first three recordings are drawn; the table gives every one."
    if any(skips):
        more += (" The shaded start of a recording was not fitted: it is a window of a running experiment, "
                 "whose output there is driven by input from before the window (initial 'window').")
    blocks.append(_png(canvas, "fit", (
        f"Measured {sig.output} against the model's response on the measured {sig.input}, and the residuals "
        f"(measured − model) with a ±2σ band.{more}",), f"measured {sig.output} against the fitted model, "
                                                        "residuals"))
    rec0, k0 = c.recordings[0], skips[0]
    canvas = plots.new_figure(nrows=1, height=3.4)
    plots.plot_residual_correlation((rec0.y - c.model_outputs[0])[k0:], rec0.u[k0:], rec0.dt,
                                    ax=canvas.axes[0])
    canvas.axes[0].set_title(c.facts[0].name, loc="left")
    blocks.append(_png(canvas, "residual_correlation", (
        "Residual analysis: the residuals' autocorrelation and their cross-correlation with the input. "
        "A model that has captured the pilot's response to the input leaves the cross-correlation inside "
        "the white-noise band at positive lags; an autocorrelation outside the band is coloured noise "
        "(remnant), which the standard errors account for.",), "residual correlation analysis"))
    if len(c.recordings) > 1:
        rows = tuple((pr.name, _num(f"fit.per_recording[{i}].fit_percent", pr.fit_percent, 4, "%"),
                      _num(f"fit.per_recording[{i}].vaf", pr.vaf, 4, "%"),
                      _num(f"fit.per_recording[{i}].rmse", pr.rmse, 3))
                     for i, pr in enumerate(c.fit.per_recording))
        blocks.append(Table(columns=("recording", "fit", "VAF", "RMSE"), rows=rows,
                            caption="The joint model on each recording"))
    return Section(title="Measured against model", anchor="fit",
                   lead="Output-error fit in the time domain: the model driven by the measured input.",
                   blocks=tuple(blocks))


def _params_section(c: ReportContent) -> Section:
    blocks: list[Block] = []
    rc = c.recovery
    if c.fit.params is not None:
        cols = ["parameter", "estimate", "std. error", "95 % interval"]
        if rc is not None:
            cols += ["truth", "error"]
        rows = []
        for est in c.fit.params:
            k = est.name
            base = f"fit.params.{k}"
            unit = parameter_unit(k)
            ci: Any = ((_num(f"{base}.ci95[0]", est.ci95[0]), " … ", _num(f"{base}.ci95[1]", est.ci95[1]))
                       if est.ci95 is not None else "—")
            row: list[Any] = [_label(k), _num(f"{base}.value", est.value, 4, unit),
                              _num(f"{base}.std", est.std, 3, unit) if est.std is not None else "—", ci]
            if rc is not None and k in PARAM_NAMES:
                row += [_num(f"truth.{k}", float(getattr(rc.truth, k)), 4, unit),
                        _num(f"recovery.{k}", rc.errors[k], 3, "s") if k == "tau"
                        else _num(f"recovery_percent.{k}", rc.errors_percent[k], 3, "%")]
            rows.append(tuple(row))
        blocks.append(Table(columns=tuple(cols), rows=tuple(rows), caption=_structure_caption(c)))
    co = c.forms.coeffs
    if co is None:      # not second order (the precision model): the polynomials are its other form
        blocks.append(_poly_table(c))
    else:
        coeff = tuple(_num(f"forms.coefficients.{k}", float(getattr(co, k)), 5)
                      for k in ("A1", "A2", "A3", "A4"))
        blocks.append(Table(columns=("A1 (1/s)", "A2 (1/s²)", "A3 (1/s)", "A4 (1/s²)", "τ (s)"),
                            rows=((*coeff, _num("forms.coefficients.tau", float(co.tau), 5)),),
                            caption="Coefficients, F(s) = (A3 s + A4)/(s² + A1 s + A2) e^(−τ s), "
                                    "paper eq. (2)"))
        fm = c.forms
        blocks.append(Table(
            columns=("ω0 (rad/s)", "Q", "band-pass centre gain A3/A1", "low-pass DC gain A4/A2"),
            rows=((_num("forms.decomposition.omega0", fm.omega0), _num("forms.decomposition.Q", fm.Q),
                   _num("forms.decomposition.bandpass_center_gain", fm.bandpass_center_gain),
                   _num("forms.decomposition.lowpass_dc_gain", fm.lowpass_dc_gain)),),
            caption="F = BP2 + LP2, paper eq. (7)–(8)"))
    if c.fit.warnings:
        # the fit's own words, as results.json holds them (a table cell: their numbers are that text's)
        blocks.append(Note(parts=("The fit warns about identifiability:",), kind="warning"))
        blocks.append(Table(columns=("warning",), rows=tuple((w,) for w in c.fit.warnings),
                            caption="Identifiability warnings of the fit"))
    elif c.source == "fit":
        blocks.append(Note(parts=("No identifiability warnings: every parameter is determined by the data.",),
                           kind="ok"))
    return Section(title="Parameters", anchor="parameters",
                   lead="Estimates with their standard errors and 95 % intervals; the model's other forms.",
                   blocks=tuple(blocks))


def _selection_bode(c: ReportContent, sel: ModelSelection) -> Figure:
    names = c.facts[0].signals
    models = {(f"{r.structure} (chosen)" if r.structure == sel.chosen else r.structure): r.model
              for r in sel.rows}
    canvas = plots.new_figure(nrows=2, sharex=True, height=6.2)
    bode.bode(sel.frf, models, ax=(canvas.axes[0], canvas.axes[1]))
    canvas.axes[0].set_xlabel("")
    canvas.axes[0].set_title(f"Frequency response {names.pair}")
    if sel.frf is not None:
        cap: tuple[Inline, ...] = (
            f"The measured frequency response {names.pair} at the forcing frequencies ({sel.frf.source}; "
            "error bars: one standard deviation, from the remnant at the neighbouring frequencies) "
            "and each compared structure's fitted model with its exact delay.",)
        alt = "Bode plot: measured frequency response and the compared models"
    else:
        cap = (f"Each compared structure's fitted model {names.pair} with its exact delay (no measured "
               "points: see the note below).",)
        alt = "Bode plot of the compared models"
    return _png(canvas, "compare_bode", cap, alt)


def _interval(key: str, est: Any) -> tuple[Inline, ...] | str:
    """``lo … hi`` (the unit is the estimate's, in the column beside it)."""
    if est.ci95 is None:
        return "—"
    return (_num(f"{key}.ci95[0]", est.ci95[0], 4), " … ", _num(f"{key}.ci95[1]", est.ci95[1], 4))


def _selection_section(c: ReportContent) -> Section:
    assert c.selection is not None
    sel = c.selection
    base = "model_selection"
    intro: list[Inline] = ["Every structure is fitted to the same data, ",
                           _num(f"{base}.n_identification", sel.n_identification), " recording(s)"]
    if sel.n_validation:
        intro += [", and validated on ", _num(f"{base}.n_validation", sel.n_validation),
                  " recording(s) not used in the fit"]
    intro.append("; the structure with the lowest BIC is chosen (where others come within a weak margin "
                 "of it, the one with fewer parameters).")
    rows = []
    for i, r in enumerate(sel.rows):
        k = f"{base}.rows[{i}]"
        name = f"{r.structure} (chosen)" if r.structure == sel.chosen else r.structure
        vv: Inline = (_num(f"{k}.vaf_validation", r.vaf_validation, 4, "%") if r.vaf_validation is not None
                      else "—")
        md: Inline = _num(f"{k}.median_db", r.median_db, 3, "dB") if r.median_db is not None else "—"
        rows.append((name, _num(f"{k}.n_params", r.n_params), _num(f"{k}.loglik", r.loglik, 6),
                     _num(f"{k}.aic", r.aic, 6), _num(f"{k}.bic", r.bic, 6),
                     _num(f"{k}.vaf", r.vaf, 4, "%"), vv, md))
    metrics = Table(columns=("structure", "estimated terms", "log-likelihood", "AIC", "BIC",
                             "VAF (identification)", "VAF (validation)", "median |ΔH|"), rows=tuple(rows),
                    caption="Model selection: information criteria, output-error VAF and the median miss "
                            "of the measured frequency response (estimated terms include the offsets and "
                            "initial states)")
    crows: list[tuple[Inline, ...]] = [("chosen", sel.chosen), ("reason", sel.reason),
                                       ("fitted to", sel.fitted_to)]
    if sel.n_validation:
        crows.append(("validated on", sel.validated_on))
    choice = Table(columns=("", ""), rows=tuple(crows),
                   caption="The choice and its reason", row_headers=True)
    prows = []
    for i, r in enumerate(sel.rows):
        k = f"{base}.rows[{i}]"
        for j, est in enumerate(r.params):
            pk = f"{k}.params.{est.name}"
            unit = est.unit
            prows.append((r.structure if j == 0 else "", parameter_symbol(est.name),
                          _num(f"{pk}.value", est.value, 4, unit),
                          _num(f"{pk}.std", est.std, 3, unit) if est.std is not None else "—",
                          _interval(pk, est)))
    params = Table(columns=("structure", "parameter", "estimate", "std. error", "95 % interval"),
                   rows=tuple(prows), caption="Each structure's parameters with their 95 % intervals")
    forms = Table(columns=("structure", "F(s)"), rows=tuple((r.structure, r.formula) for r in sel.rows),
                  caption="The structures compared")
    blocks: list[Block] = [Paragraph(parts=tuple(intro)), metrics, choice, params, forms,
                           _selection_bode(c, sel)]
    if sel.frf_note is not None:
        blocks.append(Note(parts=(f"No measured points in the Bode plot: {sel.frf_note}.",)))
    if c.source == "fit" and sel.chosen != "paper":
        blocks.append(Note(parts=(f"The data prefer the {sel.chosen} structure; the other sections report "
                                  "the paper's structure (the form the state-space and circuit stages "
                                  "realize).",)))
    return Section(title="Model selection", anchor="model-selection",
                   lead="Which structure the data support: the comparison table, the choice and the "
                        "measured frequency response against each model.", blocks=tuple(blocks))


def _state_space_section(c: ReportContent) -> Section:
    assert c.state_space is not None
    chk = c.state_space
    v = chk.verification
    t, ideal, ss = np.asarray(v.ideal.t), np.asarray(v.ideal.y), np.asarray(v.state_space.y)
    canvas = plots.new_figure(nrows=2, sharex=True, height=5.6, height_ratios=[2.6, 1.2])
    plots.plot_overlay(t, {"ideal transfer function (exact delay)": ideal,
                           "state-space integrator realization": ss}, ax=canvas.axes[0],
                       ylabel=c.facts[0].signals.output_label)
    canvas.axes[0].set_xlabel("")
    plots.plot_difference(t, ss - ideal, ax=canvas.axes[1], label="state space − ideal")
    diff = _num("state_space.max_abs_diff", v.max_abs_diff, 3)
    fig = _png(canvas, "state_space", (
        "The integrator (state-space) realization of paper eq. (5) against the ideal transfer "
        "function (1) on the measured input, as in the paper's Fig. 8; largest difference ",
        diff, "."), "state-space realization against ideal transfer function")
    blocks: list[Block] = [Paragraph(parts=(
        "Largest difference between the two responses: ", diff,
        " (", _num("state_space.relative_max_diff", v.relative_diff, 3), " of the response's peak ",
        _num("state_space.peak_output", chk.peak_output, 4), "), realization form ", v.form, ".")), fig]
    return Section(title="State-space realization", anchor="state-space",
                   lead="Paper section IV: integrator synthesis checked against the ideal model.",
                   blocks=tuple(blocks))


def _bode_section(c: ReportContent) -> Section:
    assert c.delay is not None
    tab = c.delay
    orders = [int(row.order) for row in tab.rows]
    chosen = tab.chosen_order
    shown = tuple(sorted({o for o in orders if o in (1, 2)} | {int(chosen)})) or tuple(orders[:3])
    canvas = plots.new_figure(nrows=2, sharex=True, height=6.2)
    plots.plot_bode_magnitude(c.model, ax=canvas.axes[0])
    canvas.axes[0].set_xlabel("")
    plots.plot_bode_phase(c.model, ax=canvas.axes[1], orders=shown)
    fig = _png(canvas, "bode", (
        "Frequency response of the model with the exact delay, without it, and with Padé "
        "approximants of the delay (a Padé approximant is all-pass: it changes the phase only).",),
        "Bode plot with and without delay approximation")
    rows = []
    for i, row in enumerate(tab.rows):
        k = f"delay_approximation.rows[{i}]"
        e = DelayTable.row_entry(row)
        rows.append((_num(f"{k}.order", e["order"]),
                     _num(f"{k}.phase_error_deg_at_omega0", e["phase_error_deg_at_omega0"], 3, "°"),
                     _num(f"{k}.phase_error_deg_at_2omega0", e["phase_error_deg_at_2omega0"], 3, "°"),
                     _num(f"{k}.step_max_error_percent", e["step_max_error_percent"], 3, "%"),
                     _num(f"{k}.step_rms_error_percent", e["step_rms_error_percent"], 3, "%"),
                     _num(f"{k}.recording_rms_error_percent", e["recording_rms_error_percent"], 3, "%")))
    table = Table(columns=("Padé order", "phase error at ω0", "phase error at 2ω0", "step: max error",
                           "step: RMS error", "recording: RMS error"), rows=tuple(rows),
                  caption="Error of the model with a Padé delay against the exact delay (step errors in % of "
                          "the step response's peak; recording error in % of the response's range)")
    blocks: list[Block] = [fig, table,
                           Paragraph(parts=(
                               "Smallest order whose step-response RMS error is within ",
                               _num("delay_approximation.target_percent", tab.target_percent, 3, "%"),
                               " of the peak: ", _num("delay_approximation.chosen_order", chosen), "."))]
    return Section(title="Frequency response and the delay approximation", anchor="bode",
                   lead="A circuit cannot delay exactly: it uses a rational (all-pass) approximation.",
                   blocks=tuple(blocks))


def _spice_figure(cf: CircuitFacts, cs: CircuitSeries, spice: NDArray[np.float64]) -> Figure:
    series: dict[str, Any] = {}
    if cs.exact is not None:
        series["model, exact delay"] = cs.exact
    if cs.rational is not None:
        series["model, rational delay"] = cs.rational
    series["ngspice: ARC circuit"] = spice
    canvas = plots.new_figure(nrows=2, sharex=True, height=5.8, height_ratios=[2.6, 1.2])
    plots.plot_overlay(cs.t, series, ax=canvas.axes[0], ylabel="output (V)")
    canvas.axes[0].set_xlabel("")
    ref = cs.rational if cs.rational is not None else cs.exact
    if ref is not None:
        plots.plot_difference(cs.t, spice - ref, ax=canvas.axes[1], label="SPICE − model (rational delay)")
    cap: list[Inline] = ["SPICE (ngspice) transient of the synthesized circuit on the measured input "
                         "against the model, as in the paper's Fig. 12"]
    if cf.spice_nrmse_vs_rational_percent is not None:
        cap += ["; NRMSE against the model with the same rational delay ",
                _num("circuit.spice_nrmse_vs_rational_percent", cf.spice_nrmse_vs_rational_percent, 3, "%"),
                ", against the exact delay ",
                _num("circuit.spice_nrmse_vs_exact_percent", cf.spice_nrmse_vs_exact_percent, 3, "%"),
                " (of the output's range)"]
    return _png(canvas, "spice_transient", (*cap, "."), "SPICE response against the model")


_BOM_COLUMNS = ("reference", "value", "series", "tolerance", "dielectric")


def _bom_table(bom: Sequence[Mapping[str, Any]], per_row: int = 2) -> Table:
    """The bill of materials, ``per_row`` parts side by side (it is long and narrow)."""
    cells = [tuple(str(row.get(col, "")) for col in _BOM_COLUMNS) for row in bom]
    height = -(-len(cells) // per_row)
    rows = []
    for i in range(height):
        row: list[Inline] = []
        for j in range(per_row):
            k = j * height + i
            row += list(cells[k]) if k < len(cells) else [""] * len(_BOM_COLUMNS)
        rows.append(tuple(row))
    return Table(columns=_BOM_COLUMNS * per_row, rows=tuple(rows),
                 caption="Bill of materials (E-series values, as written to circuit/bom.csv)")


def _present(cf: CircuitFacts, items: Sequence[tuple[str, str, str]]) -> list[tuple[str, Num]]:
    """(label, number) for each (label, field, unit) whose figure is known."""
    return [(label, _num(f"circuit.{name}", getattr(cf, name), 3, unit)) for label, name, unit in items
            if getattr(cf, name) is not None]


def _circuit_section(c: ReportContent) -> Section:
    assert c.circuit is not None and c.circuit_series is not None
    cf = c.circuit
    cs = c.circuit_series
    blocks: list[Block] = []
    items = _present(cf, (
        ("op-amps", "n_opamps", ""), ("R/C parts", "n_parts", ""),
        ("SPICE NRMSE vs rational", "spice_nrmse_vs_rational_percent", "%"),
        ("SPICE NRMSE vs exact", "spice_nrmse_vs_exact_percent", "%"),
        ("Monte Carlo yield", "monte_carlo_yield_percent", "%")))
    if items:
        blocks.append(Metrics(items=tuple(items)))
    if cf.stages:
        stages = ", ".join(label for label, _, _ in cf.stages)
        opamp = f"{cf.opamp}, {cf.opamp_model} macromodel in SPICE"
        delay = f"{cf.delay_kind} all-pass approximation"
        blocks.append(Paragraph(parts=(
            f"Topology “{cf.topology}”: stages {stages}, with ", _num("circuit.n_opamps", cf.n_opamps),
            f" op-amps ({opamp}), ", _num("circuit.n_resistors", cf.n_resistors),
            f" resistors ({cf.series}) and ", _num("circuit.n_capacitors", cf.n_capacitors),
            f" capacitors ({cf.cap_series}); "
            f"the delay is a {delay} of order ", _num("circuit.delay_order", cf.delay_order), ".")))
    if cs.schematic:
        blocks.append(Figure(name="schematic", data=cs.schematic, mime=cs.schematic_mime,
                             caption=("The ARC circuit: input buffer, LP2 and BP2 sections, summer and "
                                      "all-pass delay sections (paper section V).",),
                             alt="circuit schematic"))
    if cf.bom:
        blocks.append(_bom_table(cf.bom))
    figures = _present(cf, (
        ("ARC circuit (ngspice) vs model with the same rational delay: NRMSE",
         "spice_nrmse_vs_rational_percent", "%"),
        ("ARC circuit (ngspice) vs model with the exact delay: NRMSE", "spice_nrmse_vs_exact_percent", "%"),
        ("ARC circuit vs rational model: largest |difference|", "spice_max_abs_vs_rational", "V"),
        ("AC sweep: largest gain error", "ac_max_gain_error_db", "dB"),
        ("AC sweep: largest phase error", "ac_max_phase_error_deg", "°"),
        ("Laplace sources (s_xfer + lossless line) vs exact model: NRMSE",
         "laplace_nrmse_vs_exact_percent", "%"),
        ("Monte Carlo: median NRMSE vs rational model", "monte_carlo_median_percent", "%"),
        ("Monte Carlo: 95th percentile", "monte_carlo_p95_percent", "%"),
    ))
    if figures:
        blocks.append(Table(columns=("error figure (NRMSE in % of the output's range)", "value"),
                            rows=tuple(figures), caption="The circuit against the model", row_headers=True))
    if cs.spice is not None:
        blocks.append(_spice_figure(cf, cs, cs.spice))
    else:
        blocks.append(Note(parts=("The circuit was not simulated (run with --spice for the ngspice "
                                  "verification).",)))
    if cs.ac_omega is not None and cs.ac_spice is not None:
        canvas = plots.new_figure(nrows=2, sharex=True, height=5.4)
        w = cs.ac_omega
        mags = {"ngspice AC": 20 * np.log10(np.abs(cs.ac_spice))}
        phs = {"ngspice AC": np.degrees(np.unwrap(np.angle(cs.ac_spice)))}
        if cs.ac_model is not None:
            mags = {"model (rational delay)": 20 * np.log10(np.abs(cs.ac_model)), **mags}
            phs = {"model (rational delay)": np.degrees(np.unwrap(np.angle(cs.ac_model))), **phs}
        plots.plot_overlay(w, mags, ax=canvas.axes[0], ylabel="magnitude (dB)", xlabel="")
        plots.plot_overlay(w, phs, ax=canvas.axes[1], ylabel="phase (deg)", xlabel="ω (rad/s)")
        for ax in canvas.axes:
            ax.set_xscale("log")
        blocks.append(_png(canvas, "spice_ac", (
            "AC sweep of the circuit in ngspice against the model's frequency response.",),
            "SPICE AC sweep against the model"))
    if cs.monte_carlo is not None and np.isfinite(cs.monte_carlo).any():
        canvas = plots.new_figure(nrows=1, height=3.4)
        plots.plot_histogram(cs.monte_carlo, ax=canvas.axes[0], xlabel=cs.monte_carlo_label,
                             limit=cs.monte_carlo_limit, label="Monte Carlo runs")
        cap2: list[Inline] = ["Spread of the error over component tolerances (Monte Carlo"]
        if cf.monte_carlo_runs is not None:
            cap2 += [", ", _num("circuit.monte_carlo_runs", cf.monte_carlo_runs), " runs"]
        cap2.append(")")
        if cf.monte_carlo_median_percent is not None:
            mc = {name: _num(f"circuit.monte_carlo_{name}_percent",
                             getattr(cf, f"monte_carlo_{name}_percent"), 3, "%")
                  for name in ("median", "p95", "yield", "limit")}
            cap2 += [": median ", mc["median"], ", 95th percentile ", mc["p95"], ", yield ", mc["yield"],
                     " within the limit ", mc["limit"]]
        blocks.append(_png(canvas, "monte_carlo", (*cap2, "."), "Monte Carlo error spread"))
    return Section(title="The analog circuit", anchor="circuit",
                   lead="Paper section V: BP2 + LP2 active RC sections and an all-pass delay, built from "
                        "E-series parts and verified in SPICE.", blocks=tuple(blocks))


def _trials_section(c: ReportContent) -> Section:
    assert c.trials is not None
    tr = c.trials
    n = len(tr.rows)
    rc = c.recovery
    names = tuple(e.name for e in tr.rows[0].params)     # the structure's parameters
    canvas = plots.new_figure(nrows=2, ncols=3 if len(names) <= 5 else 4, width=10.0, height=5.8)
    for ax, k in zip(canvas.axes, names, strict=False):
        ests = [row.estimate(k) for row in tr.rows]
        vals = [e.value for e in ests]
        lo = hi = None
        if all(e.ci95 is not None for e in ests):
            lo = [e.ci95[0] for e in ests if e.ci95 is not None]
            hi = [e.ci95[1] for e in ests if e.ci95 is not None]
        truth = float(getattr(rc.truth, k)) if rc is not None and k in PARAM_NAMES else None
        pooled = c.fit.estimate(k).value if c.fit.params is not None else None
        plots.plot_parameter_trials(vals, ax=ax, name=k, low=lo, high=hi, truth=truth, pooled=pooled,
                                    labels=[str(i + 1) for i in range(n)], unit=parameter_unit(k))
        ax.set_xlabel("trial")
    legend_ax = canvas.axes[-1]
    handles, labels = canvas.axes[0].get_legend_handles_labels()
    legend_ax.axis("off")
    legend_ax.legend(handles, labels, loc="center", fontsize=10, frameon=False)
    fig = _png(canvas, "trials", (
        "Each parameter fitted trial by trial with its 95 % interval: a trend across trials is "
        "learning (falling τ or T1) or fatigue (rising τ).",), "parameters across trials")
    cols = ["trial", *[f"{k}{f' ({parameter_unit(k)})' if parameter_unit(k) else ''}" for k in names], "fit"]
    rows: list[tuple[Inline, ...]] = []
    for i, row in enumerate(tr.rows):
        base = f"trials.rows[{i}]"
        rows.append((row.name, *[_num(f"{base}.{k}.value", row.estimate(k).value, 4) for k in names],
                     _num(f"{base}.fit_percent", row.fit_percent, 3, "%")))
    blocks: list[Block] = [fig, Table(columns=tuple(cols), rows=tuple(rows),
                                      caption="One fit per trial")]
    slope = tr.slope("tau")
    if slope is not None:
        blocks.append(Paragraph(parts=("Trend of τ across trials (least-squares slope): ",
                                       _num("trials.tau_slope_s_per_trial", slope, 3, "s per trial"), ".")))
    return Section(title="Across trials", anchor="trials",
                   lead="Learning or fatigue: the parameters trial by trial.", blocks=tuple(blocks))


def _summary_section(c: ReportContent) -> Section:
    p = c.params
    blocks: list[Block] = []
    if isinstance(c.model, StructureModel):     # precision, gain-nm, lead-nm: the named parameters
        blocks.append(Metrics(items=tuple(
            (parameter_symbol(k), _num(f"model.{k}", float(v), 4, parameter_unit(k)))
            for k, v in c.model.values.items())))
        blocks.append(Note(parts=(f"A model of the {c.forms.structure} structure: its transfer function and "
                                  "its other forms are in the parameters section.",)))
    elif p is not None:
        labels = ("K", "T1", "T2", "T3", "τ")
        blocks.append(Metrics(items=tuple(
            (label, _num(f"model.{k}", float(getattr(p, k)), 4, parameter_unit(k)))
            for k, label in zip(PARAM_NAMES, labels, strict=True))))
    else:  # complex poles: no time-constant form, the coefficients are the model
        co = c.forms.coeffs
        assert co is not None       # a paper/coeffs model is second order
        # units of A1..A4 (1/s, 1/s²) are in the parameters section's column heads
        blocks.append(Metrics(items=(*((k, _num(f"model.{k}", float(getattr(co, k)), 4))
                                       for k in ("A1", "A2", "A3", "A4")),
                                     ("τ", _num("model.tau", float(co.tau), 4, "s")))))
        blocks.append(Note(parts=("The model has complex poles: it has no time-constant form "
                                  "(K, T1, T2, T3), so the coefficients are shown.",)))
    rc = c.recovery
    if rc is not None and p is not None:
        blocks.append(Table(
            columns=("", *PARAM_NAMES),
            rows=(("recovered", *[_num(f"model.{k}", float(getattr(p, k)), 4) for k in PARAM_NAMES]),
                  ("truth", *[_num(f"truth.{k}", float(getattr(rc.truth, k)), 4) for k in PARAM_NAMES]),
                  ("error", *[_num(f"recovery.{k}", rc.errors[k], 3, "s") if k == "tau"
                              else _num(f"recovery_percent.{k}", rc.errors_percent[k], 3, "%")
                              for k in PARAM_NAMES])),
            caption="Recovered parameters against the hidden truth (error: % for K…T3, seconds for τ)"))
        ok = rc.within_tolerance
        tol: list[Inline] = []
        for k in PARAM_NAMES:
            tol += [", " if tol else "", "τ " if k == "tau" else f"{k} ",
                    _num(f"recovery_tolerance.{k}", rc.tolerance[k], 3, "s") if k == "tau"
                    else _num(f"recovery_tolerance_percent.{k}", rc.tolerance_percent[k], 3, "%")]
        head = ("Every parameter is within the identification tolerances (" if ok
                else "Some parameters are outside the identification tolerances (")
        blocks.append(Note(parts=(head, *tol, ")."), kind="ok" if ok else "warning"))
    if c.stages:
        blocks.append(Paragraph(parts=("Stages run: " + " → ".join(c.stages) + ".",)))
    return Section(title="Summary", anchor="summary", lead="The pilot model the report is about.",
                   blocks=tuple(blocks))


def build_page(content: ReportContent) -> Page:
    """Build the report page; the sections present follow the facts present.

    Sections: summary, recordings (Fig. 6), measured vs model with residuals, parameters,
    model selection (the structures compared, a Bode figure with the measured frequency
    response) when there is one, state-space check (Fig. 8), Bode and delay approximation,
    circuit (schematic, BOM, SPICE
    Fig. 12, AC, Monte Carlo) when there is one, and trials when there are several.
    """
    sections = [_summary_section(content), _recording_section(content), _fit_section(content),
                _params_section(content)]
    if content.selection is not None:
        sections.append(_selection_section(content))
    if content.state_space is not None:
        sections.append(_state_space_section(content))
    if content.delay is not None:
        sections.append(_bode_section(content))
    if content.circuit is not None and content.circuit_series is not None:
        sections.append(_circuit_section(content))
    if content.trials is not None and len(content.trials.rows) > 1:
        sections.append(_trials_section(content))
    return Page(title=content.title, subtitle=content.subtitle, sections=tuple(sections),
                meta=content.meta, footer="Made by pilotmodel. Every number on this page is read from "
                                          "results.json beside it.")


def figure_names(page: Page) -> Sequence[str]:
    """The names of the page's figures (their PNG copies are ``<name>.png``)."""
    return [f.name for f in page.figures()]
