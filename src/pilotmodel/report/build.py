"""Assemble a report page from a results tree and the series behind its figures.

Every number on the page is looked up in the results tree with
:func:`_n` (a :class:`~pilotmodel.report.html.Num` that carries its
``results.json`` path), so the page cannot show a number that
``results.json`` does not hold.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model import PilotModel
from ..signals import Recording
from . import plots
from .html import Block, Figure, Inline, Metrics, Note, Num, Page, Paragraph, Section, Table
from .results import PARAM_NAMES, PARAM_UNITS, lookup

__all__ = ["CircuitSeries", "ReportContent", "build_page"]

_PARAM_LABEL = {"K": "K (gain)", "T1": "T1 (routine lag)", "T2": "T2 (neuromuscular lag)",
                "T3": "T3 (prediction lead)", "tau": "τ (transport delay)"}


@dataclass(frozen=True, kw_only=True, slots=True)
class CircuitSeries:
    """The curves and files of the circuit section (none of them numbers shown as text).

    Attributes
    ----------
    t : ndarray
        Time of the transient, s.
    spice : ndarray, optional
        The circuit's output simulated by ngspice on the measured input (None: not simulated).
    rational : ndarray
        The model's response with the circuit's rational delay approximation.
    exact : ndarray
        The model's response with the exact delay.
    ac_omega : ndarray, optional
        AC sweep frequencies, rad/s.
    ac_spice : ndarray, optional
        The circuit's complex frequency response.
    ac_model : ndarray, optional
        The model's (rational delay) response at the same frequencies.
    monte_carlo : ndarray, optional
        The error figure of each Monte Carlo run.
    monte_carlo_label : str
        What that error figure is.
    monte_carlo_limit : float, optional
        The user's limit on it.
    schematic : bytes, optional
        The schematic (SVG or PNG bytes).
    schematic_mime : str
        Its MIME type.
    """

    t: NDArray[np.float64]
    spice: NDArray[np.float64] | None = None
    rational: NDArray[np.float64] | None = None
    exact: NDArray[np.float64] | None = None
    ac_omega: NDArray[np.float64] | None = None
    ac_spice: NDArray[np.complex128] | None = None
    ac_model: NDArray[np.complex128] | None = None
    monte_carlo: NDArray[np.float64] | None = None
    monte_carlo_label: str = "NRMSE vs model"
    monte_carlo_limit: float | None = None
    schematic: bytes | None = None
    schematic_mime: str = "image/svg+xml"


@dataclass(frozen=True, kw_only=True, slots=True)
class ReportContent:
    """Everything a report page is made of.

    Attributes
    ----------
    results : mapping
        The results tree (written as results.json); the page's numbers.
    model : PilotModel
        The model reported (fitted or given).
    recordings : tuple of Recording
        The recordings, in the order of ``results["recordings"]``.
    model_outputs : tuple of ndarray
        The model's output on each recording (same grid).
    state_space : tuple (t, ideal, state_space), optional
        The realization check of paper Fig. 8.
    circuit : CircuitSeries, optional
        The circuit section's curves.
    title : str
        Page title.
    """

    results: Mapping[str, Any]
    model: PilotModel
    recordings: tuple[Recording, ...]
    model_outputs: tuple[NDArray[np.float64], ...]
    state_space: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None
    circuit: CircuitSeries | None = None
    title: str = "Pilot model report"
    subtitle: str = ""
    meta: tuple[tuple[str, str], ...] = field(default_factory=tuple)


def _n(results: Mapping[str, Any], key: str, digits: int = 4, unit: str = "") -> Num:
    """The number at ``key`` of the results, as a page number tied to that key."""
    value = lookup(results, key)
    if value is not None and not isinstance(value, int | float):
        raise TypeError(f"results[{key!r}] is {type(value).__name__}, not a number")
    return Num(value=value, key=key, digits=digits, unit=unit)


def _has(results: Mapping[str, Any], key: str) -> bool:
    try:
        return lookup(results, key) is not None
    except KeyError:
        return False


def _png(canvas: plots.Canvas, name: str, caption: tuple[Inline, ...], alt: str) -> Figure:
    data = plots.figure_png(canvas.figure)
    canvas.figure.clear()
    return Figure(name=name, data=data, caption=caption, alt=alt)


# -- sections ----------------------------------------------------------------------------------------

def _recording_section(c: ReportContent) -> Section:
    r = c.results
    rows = []
    for i, _ in enumerate(c.recordings):
        k = f"recordings[{i}]"
        rows.append((str(lookup(r, f"{k}.name")), _n(r, f"{k}.n_samples"),
                     _n(r, f"{k}.rate_hz", 4, "Hz"), _n(r, f"{k}.duration_s", 4, "s"),
                     (_n(r, f"{k}.input_min", 3), " … ", _n(r, f"{k}.input_max", 3)),
                     (_n(r, f"{k}.output_min", 3), " … ", _n(r, f"{k}.output_max", 3))))
    table = Table(columns=("recording", "samples", "rate", "length", "input range", "output range"),
                  rows=tuple(rows))
    shown = c.recordings[:4]
    canvas = plots.new_figure(nrows=len(shown), sharex=False, height=2.8 * len(shown) + 0.4)
    for ax, rec, i in zip(canvas.axes, shown, range(len(shown)), strict=True):
        plots.plot_recording(rec, ax=ax)
        ax.set_title(str(lookup(r, f"recordings[{i}].name")), loc="left")
    more = " Only the first four recordings are drawn." if len(c.recordings) > len(shown) else ""
    fig = _png(canvas, "recording", (
        "The stimulus (altitude deviation) and the pilot's action (yoke) against time, "
        f"as in the paper's Fig. 6.{more}",), "altitude deviation and yoke against time")
    return Section(title="The recordings", anchor="recording",
                   lead="What the pilot saw and what the pilot did.", blocks=(table, fig))


def _fit_section(c: ReportContent) -> Section:
    r = c.results
    src = lookup(r, "source")
    blocks: list[Block] = [Metrics(items=(
        ("fit (NRMSE)", _n(r, "fit.fit_percent", 4, "%")),
        ("VAF", _n(r, "fit.vaf", 4, "%")),
        ("RMSE", _n(r, "fit.rmse", 3)),
        ("samples", _n(r, "fit.n_samples")),
    ))]
    if src == "given":
        blocks.append(Note(parts=("The model was given (--model), not fitted: the figures below measure how "
                                  "well it explains the recordings.",)))
    shown = min(len(c.recordings), 3)
    canvas = plots.new_figure(nrows=2 * shown, sharex=False, height=3.6 * shown + 0.4,
                              height_ratios=[3.0, 1.3] * shown)
    for i in range(shown):
        rec, yh = c.recordings[i], c.model_outputs[i]
        ax, axr = canvas.axes[2 * i], canvas.axes[2 * i + 1]
        plots.plot_fit(rec.t, rec.y, yh, ax=ax, model_label="model" if src == "given" else "fitted model")
        ax.set_title(str(lookup(r, f"recordings[{i}].name")), loc="left")
        plots.plot_residuals(rec.t, rec.y - yh, ax=axr)
    more = ""
    if len(c.recordings) > shown:
        more = " Only the first three recordings are drawn; the table gives every one."
    blocks.append(_png(canvas, "fit", (
        "Measured yoke against the model's response on the measured input, and the residuals "
        f"(measured − model) with a ±2σ band.{more}",), "measured yoke against the fitted model, residuals"))
    rec0 = c.recordings[0]
    canvas = plots.new_figure(nrows=1, height=3.4)
    plots.plot_residual_correlation(rec0.y - c.model_outputs[0], rec0.u, rec0.dt, ax=canvas.axes[0])
    canvas.axes[0].set_title(str(lookup(r, "recordings[0].name")), loc="left")
    blocks.append(_png(canvas, "residual_correlation", (
        "Residual analysis: the residuals' autocorrelation and their cross-correlation with the input. "
        "A model that has captured the pilot's response to the input leaves the cross-correlation inside "
        "the white-noise band at positive lags; an autocorrelation outside the band is coloured noise "
        "(remnant), which the standard errors account for.",), "residual correlation analysis"))
    if len(c.recordings) > 1:
        rows = tuple((str(lookup(r, f"fit.per_recording[{i}].name")),
                      _n(r, f"fit.per_recording[{i}].fit_percent", 4, "%"),
                      _n(r, f"fit.per_recording[{i}].vaf", 4, "%"),
                      _n(r, f"fit.per_recording[{i}].rmse", 3))
                     for i in range(len(c.recordings)))
        blocks.append(Table(columns=("recording", "fit", "VAF", "RMSE"), rows=rows,
                            caption="The joint model on each recording"))
    return Section(title="Measured against model", anchor="fit",
                   lead="Output-error fit in the time domain: the model driven by the measured input.",
                   blocks=tuple(blocks))


def _params_section(c: ReportContent) -> Section:
    r = c.results
    blocks: list[Block] = []
    truth = _has(r, "truth.K")
    if _has(r, "fit.params.K.value"):
        cols = ["parameter", "estimate", "std. error", "95 % interval"]
        if truth:
            cols += ["truth", "error"]
        rows = []
        for k in PARAM_NAMES:
            base = f"fit.params.{k}"
            unit = PARAM_UNITS[k]
            ci: Any = ((_n(r, f"{base}.ci95[0]"), " … ", _n(r, f"{base}.ci95[1]"))
                       if _has(r, f"{base}.ci95") else "—")
            row: list[Any] = [_PARAM_LABEL[k], _n(r, f"{base}.value", 4, unit),
                              _n(r, f"{base}.std", 3, unit) if _has(r, f"{base}.std") else "—", ci]
            if truth:
                row += [_n(r, f"truth.{k}", 4, unit),
                        _n(r, f"recovery.{k}", 3, "s") if k == "tau"
                        else (_n(r, f"recovery_percent.{k}", 3, "%"))]
            rows.append(tuple(row))
        blocks.append(Table(columns=tuple(cols), rows=tuple(rows),
                            caption="F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(−τ s), paper eq. (1)"))
    coeff = tuple((k, _n(r, f"forms.coefficients.{k}", 5)) for k in ("A1", "A2", "A3", "A4"))
    blocks.append(Table(columns=("A1 (1/s)", "A2 (1/s²)", "A3 (1/s)", "A4 (1/s²)", "τ (s)"),
                        rows=((*(x for _, x in coeff), _n(r, "forms.coefficients.tau", 5)),),
                        caption="Coefficients, F(s) = (A3 s + A4)/(s² + A1 s + A2) e^(−τ s), paper eq. (2)"))
    blocks.append(Table(
        columns=("ω0 (rad/s)", "Q", "band-pass centre gain A3/A1", "low-pass DC gain A4/A2"),
        rows=((_n(r, "forms.decomposition.omega0"), _n(r, "forms.decomposition.Q"),
               _n(r, "forms.decomposition.bandpass_center_gain"),
               _n(r, "forms.decomposition.lowpass_dc_gain")),),
        caption="F = BP2 + LP2, paper eq. (7)–(8)"))
    warnings = lookup(r, "fit.warnings") if _has(r, "fit.warnings") else []
    if warnings:
        for w in warnings:
            blocks.append(Note(parts=(f"Identifiability: {w}",), kind="warning"))
    elif lookup(r, "source") == "fit":
        blocks.append(Note(parts=("No identifiability warnings: every parameter is determined by the data.",),
                           kind="ok"))
    return Section(title="Parameters", anchor="parameters",
                   lead="Estimates with their standard errors and 95 % intervals; the model's other forms.",
                   blocks=tuple(blocks))


def _state_space_section(c: ReportContent) -> Section:
    assert c.state_space is not None
    r = c.results
    t, ideal, ss = c.state_space
    canvas = plots.new_figure(nrows=2, sharex=True, height=5.6, height_ratios=[2.6, 1.2])
    plots.plot_overlay(t, {"ideal transfer function (exact delay)": ideal,
                           "state-space integrator realization": ss}, ax=canvas.axes[0], ylabel="yoke")
    canvas.axes[0].set_xlabel("")
    plots.plot_difference(t, ss - ideal, ax=canvas.axes[1], label="state space − ideal")
    fig = _png(canvas, "state_space", (
        "The integrator (state-space) realization of paper eq. (5) against the ideal transfer "
        "function (1) on the measured input, as in the paper's Fig. 8; largest difference ",
        _n(r, "state_space.max_abs_diff", 3), "."), "state-space realization against ideal transfer function")
    blocks: list[Block] = [Paragraph(parts=(
        "Largest difference between the two responses: ", _n(r, "state_space.max_abs_diff", 3),
        " (", _n(r, "state_space.relative_max_diff", 3), " of the response's peak ",
        _n(r, "state_space.peak_output", 4), "), realization form ",
        str(lookup(r, "state_space.form")), ".")), fig]
    return Section(title="State-space realization", anchor="state-space",
                   lead="Paper section IV: integrator synthesis checked against the ideal model.",
                   blocks=tuple(blocks))


def _bode_section(c: ReportContent) -> Section:
    r = c.results
    orders = [int(row["order"]) for row in lookup(r, "delay_approximation.rows")]
    key = "delay_approximation.chosen_order"
    chosen = lookup(r, key) if _has(r, key) else 4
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
    for i, _ in enumerate(orders):
        k = f"delay_approximation.rows[{i}]"
        rows.append((_n(r, f"{k}.order"), _n(r, f"{k}.phase_error_deg_at_omega0", 3, "°"),
                     _n(r, f"{k}.phase_error_deg_at_2omega0", 3, "°"),
                     _n(r, f"{k}.step_max_error_percent", 3, "%"),
                     _n(r, f"{k}.step_rms_error_percent", 3, "%"),
                     _n(r, f"{k}.recording_rms_error_percent", 3, "%")))
    table = Table(columns=("Padé order", "phase error at ω0", "phase error at 2ω0", "step: max error",
                           "step: RMS error", "recording: RMS error"), rows=tuple(rows),
                  caption="Error of the model with a Padé delay against the exact delay (step errors in % of "
                          "the step response's peak; recording error in % of the response's range)")
    blocks: list[Block] = [fig, table]
    if _has(r, "delay_approximation.chosen_order"):
        blocks.append(Paragraph(parts=(
            "Smallest order whose step-response RMS error is within ",
            _n(r, "delay_approximation.target_percent", 3, "%"), " of the peak: ",
            _n(r, "delay_approximation.chosen_order"), ".")))
    return Section(title="Frequency response and the delay approximation", anchor="bode",
                   lead="A circuit cannot delay exactly: it uses a rational (all-pass) approximation.",
                   blocks=tuple(blocks))


def _spice_figure(r: Mapping[str, Any], cs: CircuitSeries, spice: NDArray[np.float64]) -> Figure:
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
    if _has(r, "circuit.spice_nrmse_vs_rational_percent"):
        cap += ["; NRMSE against the model with the same rational delay ",
                _n(r, "circuit.spice_nrmse_vs_rational_percent", 3, "%"), ", against the exact delay ",
                _n(r, "circuit.spice_nrmse_vs_exact_percent", 3, "%"), " (of the output's range)"]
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


def _circuit_section(c: ReportContent) -> Section:
    assert c.circuit is not None
    r = c.results
    cs = c.circuit
    blocks: list[Block] = []
    items = [(label, _n(r, key, 3, unit)) for label, key, unit in (
        ("op-amps", "circuit.n_opamps", ""), ("R/C parts", "circuit.n_parts", ""),
        ("SPICE NRMSE vs rational", "circuit.spice_nrmse_vs_rational_percent", "%"),
        ("SPICE NRMSE vs exact", "circuit.spice_nrmse_vs_exact_percent", "%"),
        ("Monte Carlo yield", "circuit.monte_carlo_yield_percent", "%")) if _has(r, key)]
    if items:
        blocks.append(Metrics(items=tuple(items)))
    if _has(r, "circuit.stages") and _has(r, "circuit.n_resistors"):
        stages = ", ".join(str(st["label"]) for st in lookup(r, "circuit.stages"))
        opamp = f"{lookup(r, 'circuit.opamp')}, {lookup(r, 'circuit.opamp_model')} macromodel in SPICE"
        delay = f"{lookup(r, 'circuit.delay_kind')} all-pass approximation"
        blocks.append(Paragraph(parts=(
            f"Topology “{lookup(r, 'circuit.topology')}”: stages {stages}, with ", _n(r, "circuit.n_opamps"),
            f" op-amps ({opamp}), ", _n(r, "circuit.n_resistors"),
            f" resistors ({lookup(r, 'circuit.series')}) and ", _n(r, "circuit.n_capacitors"),
            f" capacitors ({lookup(r, 'circuit.cap_series')}); "
            f"the delay is a {delay} of order ", _n(r, "circuit.delay_order"), ".")))
    if cs.schematic:
        blocks.append(Figure(name="schematic", data=cs.schematic, mime=cs.schematic_mime,
                             caption=("The ARC circuit: input buffer, LP2 and BP2 sections, summer and "
                                      "all-pass delay sections (paper section V).",),
                             alt="circuit schematic"))
    if _has(r, "circuit.bom"):
        blocks.append(_bom_table(lookup(r, "circuit.bom")))
    figures = [(label, key, unit) for label, key, unit in (
        ("ARC circuit (ngspice) vs model with the same rational delay: NRMSE",
         "circuit.spice_nrmse_vs_rational_percent", "%"),
        ("ARC circuit (ngspice) vs model with the exact delay: NRMSE",
         "circuit.spice_nrmse_vs_exact_percent", "%"),
        ("ARC circuit vs rational model: largest |difference|", "circuit.spice_max_abs_vs_rational", "V"),
        ("AC sweep: largest gain error", "circuit.ac_max_gain_error_db", "dB"),
        ("AC sweep: largest phase error", "circuit.ac_max_phase_error_deg", "°"),
        ("Laplace sources (s_xfer + lossless line) vs exact model: NRMSE",
         "circuit.laplace_nrmse_vs_exact_percent", "%"),
        ("Monte Carlo: median NRMSE vs rational model", "circuit.monte_carlo_median_percent", "%"),
        ("Monte Carlo: 95th percentile", "circuit.monte_carlo_p95_percent", "%"),
    ) if _has(r, key)]
    if figures:
        blocks.append(Table(columns=("error figure (NRMSE in % of the output's range)", "value"),
                            rows=tuple((label, _n(r, key, 3, unit)) for label, key, unit in figures),
                            caption="The circuit against the model", row_headers=True))
    if cs.spice is not None:
        blocks.append(_spice_figure(r, cs, cs.spice))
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
        if _has(r, "circuit.monte_carlo_runs"):
            cap2 += [", ", _n(r, "circuit.monte_carlo_runs"), " runs"]
        cap2.append(")")
        if _has(r, "circuit.monte_carlo_median_percent"):
            cap2 += [": median ", _n(r, "circuit.monte_carlo_median_percent", 3, "%"), ", 95th percentile ",
                     _n(r, "circuit.monte_carlo_p95_percent", 3, "%"), ", yield ",
                     _n(r, "circuit.monte_carlo_yield_percent", 3, "%"), " within the limit ",
                     _n(r, "circuit.monte_carlo_limit_percent", 3, "%")]
        blocks.append(_png(canvas, "monte_carlo", (*cap2, "."), "Monte Carlo error spread"))
    return Section(title="The analog circuit", anchor="circuit",
                   lead="Paper section V: BP2 + LP2 active RC sections and an all-pass delay, built from "
                        "E-series parts and verified in SPICE.", blocks=tuple(blocks))


def _trials_section(c: ReportContent) -> Section:
    r = c.results
    n = len(lookup(r, "trials.rows"))
    names = [str(lookup(r, f"trials.rows[{i}].name")) for i in range(n)]
    canvas = plots.new_figure(nrows=2, ncols=3, width=10.0, height=5.8)
    for ax, k in zip(canvas.axes, PARAM_NAMES, strict=False):
        vals = [lookup(r, f"trials.rows[{i}].{k}.value") for i in range(n)]
        lo = hi = None
        if all(_has(r, f"trials.rows[{i}].{k}.ci95") for i in range(n)):
            lo = [lookup(r, f"trials.rows[{i}].{k}.ci95[0]") for i in range(n)]
            hi = [lookup(r, f"trials.rows[{i}].{k}.ci95[1]") for i in range(n)]
        truth = lookup(r, f"truth.{k}") if _has(r, f"truth.{k}") else None
        pooled = lookup(r, f"fit.params.{k}.value") if _has(r, f"fit.params.{k}.value") else None
        plots.plot_parameter_trials(vals, ax=ax, name=k, low=lo, high=hi, truth=truth, pooled=pooled,
                                    labels=[str(i + 1) for i in range(n)], unit=PARAM_UNITS[k])
        ax.set_xlabel("trial")
    legend_ax = canvas.axes[-1]
    handles, labels = canvas.axes[0].get_legend_handles_labels()
    legend_ax.axis("off")
    legend_ax.legend(handles, labels, loc="center", fontsize=10, frameon=False)
    fig = _png(canvas, "trials", (
        "Each parameter fitted trial by trial with its 95 % interval: a trend across trials is "
        "learning (falling τ or T1) or fatigue (rising τ).",), "parameters across trials")
    cols = ["trial", *[f"{k}{' (s)' if PARAM_UNITS[k] else ''}" for k in PARAM_NAMES], "fit"]
    rows: list[tuple[Inline, ...]] = []
    for i in range(n):
        base = f"trials.rows[{i}]"
        rows.append((names[i], *[_n(r, f"{base}.{k}.value", 4) for k in PARAM_NAMES],
                     _n(r, f"{base}.fit_percent", 3, "%")))
    blocks: list[Block] = [fig, Table(columns=tuple(cols), rows=tuple(rows),
                                      caption="One fit per trial")]
    if _has(r, "trials.tau_slope_s_per_trial"):
        blocks.append(Paragraph(parts=("Trend of τ across trials (least-squares slope): ",
                                       _n(r, "trials.tau_slope_s_per_trial", 3, "s per trial"), ".")))
    return Section(title="Across trials", anchor="trials",
                   lead="Learning or fatigue: the parameters trial by trial.", blocks=tuple(blocks))


def _summary_section(c: ReportContent) -> Section:
    r = c.results
    blocks: list[Block] = [Metrics(items=tuple((label, _n(r, f"model.{k}", 4, PARAM_UNITS[k]))
                                               for k, label in zip(PARAM_NAMES, ("K", "T1", "T2", "T3", "τ"),
                                                                   strict=True)))]
    if _has(r, "truth.K"):
        blocks.append(Table(
            columns=("", *PARAM_NAMES),
            rows=(("recovered", *[_n(r, f"model.{k}", 4) for k in PARAM_NAMES]),
                  ("truth", *[_n(r, f"truth.{k}", 4) for k in PARAM_NAMES]),
                  ("error", *[_n(r, f"recovery.{k}", 3, "s") if k == "tau"
                              else _n(r, f"recovery_percent.{k}", 3, "%") for k in PARAM_NAMES])),
            caption="Recovered parameters against the hidden truth (error: % for K…T3, seconds for τ)"))
        if _has(r, "recovery_within_tolerance"):
            ok = bool(lookup(r, "recovery_within_tolerance"))
            tol: list[Inline] = []
            for k in PARAM_NAMES:
                if _has(r, f"recovery_tolerance.{k}"):
                    tol += [", " if tol else "", "τ " if k == "tau" else f"{k} ",
                            _n(r, f"recovery_tolerance.{k}", 3, "s") if k == "tau"
                            else _n(r, f"recovery_tolerance_percent.{k}", 3, "%")]
            head = ("Every parameter is within the identification tolerances (" if ok
                    else "Some parameters are outside the identification tolerances (")
            blocks.append(Note(parts=(head, *tol, ")."), kind="ok" if ok else "warning"))
    if _has(r, "pipeline"):
        stages = lookup(r, "pipeline")
        blocks.append(Paragraph(parts=("Stages run: " + " → ".join(str(s) for s in stages) + ".",)))
    return Section(title="Summary", anchor="summary", lead="The pilot model the report is about.",
                   blocks=tuple(blocks))


def build_page(content: ReportContent) -> Page:
    """Build the report page; the sections present follow the results present.

    Sections: summary, recordings (Fig. 6), measured vs model with residuals, parameters,
    state-space check (Fig. 8), Bode and delay approximation, circuit (schematic, BOM, SPICE
    Fig. 12, AC, Monte Carlo) when the results hold one, and trials when there are several.
    """
    r = content.results
    sections = [_summary_section(content), _recording_section(content), _fit_section(content),
                _params_section(content)]
    if content.state_space is not None and _has(r, "state_space.max_abs_diff"):
        sections.append(_state_space_section(content))
    if _has(r, "delay_approximation.rows"):
        sections.append(_bode_section(content))
    if content.circuit is not None and _has(r, "circuit"):
        sections.append(_circuit_section(content))
    if _has(r, "trials.rows") and len(lookup(r, "trials.rows")) > 1:
        sections.append(_trials_section(content))
    return Page(title=content.title, subtitle=content.subtitle, sections=tuple(sections),
                meta=content.meta, footer="Made by pilotmodel. Every number on this page is read from "
                                          "results.json beside it.")


def figure_names(page: Page) -> Sequence[str]:
    """The names of the page's figures (their PNG copies are ``<name>.png``)."""
    return [f.name for f in page.figures()]
