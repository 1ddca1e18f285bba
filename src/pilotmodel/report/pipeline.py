"""The report pipeline: recordings → model (fitted or given) → checks → page and results.json.

:func:`make_report` runs the stages a report shows — the fit (joint over the
recordings, and one per trial when there are several), the state-space check
of paper Fig. 8, the Padé delay table, and on request the analog circuit with
its SPICE verification — and returns a :class:`Report`; :func:`write_report`
writes ``report.html``, ``results.json`` and the PNG copies of the figures
(every file atomically).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._files import atomic_write_bytes, atomic_write_text
from .._version import __version__
from ..errors import DataError, ParameterError
from ..identify import FitResult, FitSpec, fit
from ..model import PilotModel
from ..signals import Recording
from ..simulation import simulate, verify
from . import circuit_stage
from .build import CircuitSeries, ReportContent, build_page
from .delay_table import delay_error_table
from .html import Page, render_page
from .results import (
    PARAM_NAMES,
    errors_against,
    goodness_of_fit,
    jsonable,
    model_entry,
    model_forms,
    param_table,
    params_of,
    recording_entry,
)

__all__ = ["Report", "ReportFiles", "ReportSpec", "make_report", "write_report"]

#: Identification tolerances used to judge recovery against a known truth
#: (relative for K, T1, T2, T3; seconds for tau) — those of the project's identification issue.
RECOVERY_TOLERANCE: Mapping[str, float] = {"K": 0.10, "T1": 0.15, "T2": 0.25, "T3": 0.15, "tau": 0.03}

Progress = Callable[[str], None]


@dataclass(frozen=True, kw_only=True, slots=True)
class ReportSpec:
    """What a report holds.

    Attributes
    ----------
    fit_spec : FitSpec, optional
        Options of the fit (bounds, fixed parameters, offsets); the identification defaults when None.
    per_trial : bool
        With several recordings, also fit each one alone (the "across trials" section).
    realize : bool
        Synthesize the ARC circuit (schematic, bill of materials).
    spice : bool
        Verify the circuit in ngspice on the first recording's input (implies ``realize``).
    monte_carlo : int
        Monte Carlo runs over component tolerances (0: none; needs ``spice``).
    series, cap_series, opamp : str
        E-series of resistors and capacitors and the op-amp model of the circuit.
    delay_orders : tuple of int
        Padé orders in the delay-approximation table.
    delay_target_percent : float
        Step-response RMS error target (% of peak) that picks the table's suggested order.
    circuit_window_s : float, optional
        Drive the circuit (SPICE transient and Monte Carlo) with only the first this-many
        seconds of the first recording (the Monte Carlo cost grows with the length); None: all of it.
    title : str
        Page title.
    """

    fit_spec: FitSpec | None = None
    per_trial: bool = True
    realize: bool = False
    spice: bool = False
    monte_carlo: int = 0
    series: str = "E96"
    cap_series: str = "E24"
    opamp: str = "TL072"
    delay_orders: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    delay_target_percent: float = 5.0
    circuit_window_s: float | None = None
    title: str = "Pilot model report"

    def __post_init__(self) -> None:
        if self.circuit_window_s is not None and not self.circuit_window_s > 0:
            raise ParameterError(f"circuit_window_s must be > 0 s, got {self.circuit_window_s!r}")
        if isinstance(self.monte_carlo, bool) or int(self.monte_carlo) < 0:
            raise ParameterError(f"monte_carlo must be an integer >= 0, got {self.monte_carlo!r}")
        if self.monte_carlo and not self.spice:
            raise ParameterError("monte_carlo needs spice=True (the Monte Carlo runs are SPICE runs)")


@dataclass(frozen=True, kw_only=True, slots=True)
class Report:
    """A finished report: its results tree, page and rendered HTML.

    Attributes
    ----------
    results : dict
        The numbers (written as results.json); JSON types only.
    page : Page
        The page (its figures carry the PNG bytes).
    html : str
        The rendered self-contained HTML document.
    model : PilotModel
        The model reported.
    fit : FitResult, optional
        The joint fit (None when the model was given).
    circuit : object, optional
        The circuit stage's result, written beside the report by :func:`write_report`.
    """

    results: dict[str, Any]
    page: Page
    html: str
    model: PilotModel
    fit: FitResult | None = None
    circuit: circuit_stage.CircuitOutcome | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class ReportFiles:
    """Paths written by :func:`write_report`."""

    html: Path
    results: Path
    figures: tuple[Path, ...]
    circuit: tuple[Path, ...] = field(default_factory=tuple)


def _say(progress: Progress | None, text: str) -> None:
    if progress is not None:
        progress(text)


def _fit_entry(result: FitResult, recordings: Sequence[Recording]) -> dict[str, Any]:
    d = result.to_dict()
    params = params_of(result.params)
    if params is None:  # pragma: no cover - a fit always returns real lags
        raise DataError("the fit returned a model with no time-constant form")
    entry: dict[str, Any] = {
        "params": param_table(params.to_dict(), d.get("std"), d.get("ci95")),
    }
    for key in ("fit_percent", "vaf", "rmse", "aic", "bic", "n_samples"):
        entry[key] = d.get(key)
    entry["warnings"] = [str(w) for w in (d.get("warnings") or [])]
    entry["method"] = d.get("method")
    keep = ("file", "output_offset", "input_offset", "initial_output", "initial_slope")
    entry["recordings"] = [{k: v for k, v in rec.items() if k in keep} for rec in d.get("recordings") or []]
    entry["noise"] = d.get("noise")
    return entry


def _split_outputs(values: Any, recordings: Sequence[Recording]) -> tuple[NDArray[np.float64], ...] | None:
    """The model output per recording from a fit's ``y_model`` (a sequence, or one concatenated array)."""
    if values is None:
        return None
    if isinstance(values, list | tuple):
        arrays = tuple(np.asarray(v, dtype=float) for v in values)
    else:
        flat = np.asarray(values, dtype=float)
        if flat.ndim == 1 and flat.size == sum(r.n_samples for r in recordings):
            cuts = np.cumsum([r.n_samples for r in recordings])[:-1]
            arrays = tuple(np.split(flat, cuts))
        elif flat.ndim == 2 and flat.shape[0] == len(recordings):
            arrays = tuple(flat)
        else:
            return None
    if len(arrays) != len(recordings) or any(a.shape != r.y.shape for a, r in zip(arrays, recordings,
                                                                                 strict=True)):
        return None
    return arrays


def _model_outputs(model: PilotModel, recordings: Sequence[Recording],
                   result: FitResult | None) -> tuple[NDArray[np.float64], ...]:
    if result is not None:
        outs = _split_outputs(getattr(result, "y_model", None), recordings)
        if outs is not None:
            return outs
    return tuple(np.asarray(simulate(model, r.t, r.u).y, dtype=float) for r in recordings)


def _trial_rows(recordings: Sequence[Recording], spec: ReportSpec, names: Sequence[str],
                progress: Progress | None) -> dict[str, Any]:
    rows = []
    for i, (rec, name) in enumerate(zip(recordings, names, strict=True)):
        _say(progress, f"fit of trial {i + 1}/{len(recordings)} ({name})")
        res = fit([rec], spec.fit_spec) if spec.fit_spec is not None else fit([rec])
        entry = _fit_entry(res, [rec])
        rows.append({"name": name, **entry["params"], "fit_percent": entry["fit_percent"],
                     "vaf": entry["vaf"], "warnings": entry["warnings"]})
    out: dict[str, Any] = {"rows": rows}
    if len(rows) >= 3:
        x = np.arange(len(rows), dtype=float)
        for k in ("tau", "T1", "K"):
            slope = float(np.polyfit(x, [row[k]["value"] for row in rows], 1)[0])
            out[f"{k}_slope{'_s' if k != 'K' else ''}_per_trial"] = slope
    return out


def make_report(recordings: Sequence[Recording], *, spec: ReportSpec | None = None,
                model: PilotModel | None = None, truth: PilotModel | None = None,
                extra: Mapping[str, Any] | None = None, progress: Progress | None = None,
                meta: Sequence[tuple[str, str]] = ()) -> Report:
    """Run the report's stages on recordings and build the page.

    Parameters
    ----------
    recordings : sequence of Recording
        One or more recordings of the same pilot (input: altitude deviation; output: yoke).
    spec : ReportSpec, optional
        What to include; defaults to fit + checks without the circuit.
    model : PilotParams or PilotCoeffs, optional
        A model to report instead of fitting one.
    truth : PilotParams, optional
        The true parameters, when known (simulated pilots): the report compares.
    extra : mapping, optional
        Further JSON-ready entries for results.json (e.g. the demo's timings).
    progress : callable, optional
        Called with a line of text at each stage.
    meta : sequence of (str, str)
        Facts for the page header.

    Returns
    -------
    Report

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> from pilotmodel.signals import Recording
    >>> from pilotmodel.simulation import simulate
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(0.0, 20.0, 0.05)
    >>> u = np.where(t >= 1.0, 1.0, 0.0)
    >>> rep = make_report([Recording(t=t, u=u, y=simulate(p, t, u).y)], model=p)
    >>> rep.results["source"], round(rep.results["fit"]["fit_percent"], 6)
    ('given', 100.0)
    >>> [f.name for f in rep.page.figures()]
    ['recording', 'fit', 'residual_correlation', 'state_space', 'bode']
    """
    spec = spec or ReportSpec()
    recs = tuple(recordings)
    if not recs:
        raise DataError("a report needs at least one recording")
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    stages: list[str] = ["recordings"]
    rec_entries = [recording_entry(r) for r in recs]
    names = [e["name"] for e in rec_entries]
    if len(set(names)) != len(names):
        for i, e in enumerate(rec_entries):
            e["name"] = f"{i + 1}: {e['name']}"
        names = [e["name"] for e in rec_entries]

    fit_result: FitResult | None = None
    if model is None:
        _say(progress, f"fitting the model to {len(recs)} recording(s)")
        t0 = time.perf_counter()
        fit_result = fit(list(recs), spec.fit_spec) if spec.fit_spec is not None else fit(list(recs))
        timings["fit_s"] = time.perf_counter() - t0
        model = fit_result.params
        stages.append("identification")
    outputs = _model_outputs(model, recs, fit_result)

    results: dict[str, Any] = {"model": model_entry(model)}
    results["source"] = "fit" if fit_result is not None else "given"
    results["tool"] = {"name": "pilotmodel", "version": __version__}
    results["recordings"] = rec_entries
    results["forms"] = model_forms(model)
    if fit_result is not None:
        fit_entry = _fit_entry(fit_result, recs)
    else:
        y_all = np.concatenate([r.y for r in recs])
        fit_entry = {**goodness_of_fit(y_all, np.concatenate(outputs)), "warnings": []}
    fit_entry["per_recording"] = [{"name": n, **goodness_of_fit(r.y, o)}
                                  for n, r, o in zip(names, recs, outputs, strict=True)]
    results["fit"] = fit_entry
    if truth is not None:
        tp = params_of(truth)
        if tp is not None and "K" in results["model"]:
            results["truth"] = tp.to_dict()
            err = errors_against(results["truth"], results["model"])
            results["recovery"] = err
            results["recovery_percent"] = {k: (v if k == "tau" else 100.0 * v) for k, v in err.items()}
            results["recovery_within_tolerance"] = all(abs(err[k]) <= RECOVERY_TOLERANCE[k]
                                                       for k in PARAM_NAMES)
            results["recovery_tolerance"] = dict(RECOVERY_TOLERANCE)
            results["recovery_tolerance_percent"] = {k: (v if k == "tau" else 100.0 * v)
                                                     for k, v in RECOVERY_TOLERANCE.items()}

    if len(recs) > 1 and spec.per_trial and fit_result is not None:
        t0 = time.perf_counter()
        results["trials"] = _trial_rows(recs, spec, names, progress)
        timings["trial_fits_s"] = time.perf_counter() - t0
        stages.append("per-trial fits")

    _say(progress, "state-space realization against the ideal transfer function")
    first = recs[0]
    ver = verify(model, first.t, first.u)
    peak = float(np.max(np.abs(ver.ideal.y)))
    results["state_space"] = {"form": ver.form, "max_abs_diff": ver.max_abs_diff,
                              "relative_max_diff": ver.relative_diff, "peak_output": peak,
                              "recording": names[0]}
    stages.append("state-space verification")
    ss_series = (np.asarray(first.t), np.asarray(ver.ideal.y), np.asarray(ver.state_space.y))

    _say(progress, "delay-approximation table")
    results["delay_approximation"] = delay_error_table(model, orders=spec.delay_orders, t=first.t, u=first.u,
                                                       target_percent=spec.delay_target_percent)

    circuit: circuit_stage.CircuitOutcome | None = None
    circuit_series: CircuitSeries | None = None
    if spec.realize or spec.spice:
        t0 = time.perf_counter()
        drive = first
        if spec.circuit_window_s is not None and first.duration > spec.circuit_window_s:
            drive = first.window(float(first.t[0]), float(first.t[0]) + spec.circuit_window_s)
        circuit = circuit_stage.run_circuit(model, drive, series=spec.series, cap_series=spec.cap_series,
                                            opamp=spec.opamp, spice=spec.spice, monte_carlo=spec.monte_carlo,
                                            progress=progress)
        timings["circuit_s"] = time.perf_counter() - t0
        results["circuit"] = circuit.results
        circuit_series = circuit.series
        stages.append("ARC synthesis")
        if spec.spice:
            stages.append("ngspice verification")
    results["pipeline"] = stages
    if extra:
        for k, v in extra.items():
            results[k] = v
    timings["report_s"] = time.perf_counter() - t_start
    results["timings"] = {**dict(results.get("timings") or {}), **timings}
    results = jsonable(results)

    _say(progress, "drawing the figures")
    content = ReportContent(results=results, model=model, recordings=recs, model_outputs=outputs,
                            state_space=ss_series, circuit=circuit_series, title=spec.title,
                            subtitle=_subtitle(results), meta=(("pilotmodel", __version__), *meta))
    page = build_page(content)
    return Report(results=results, page=page, html=render_page(page), model=model, fit=fit_result,
                  circuit=circuit)


def _subtitle(results: Mapping[str, Any]) -> str:
    # no counts here: every number on the page is a results.json number shown through format_number
    how = "fitted to" if results["source"] == "fit" else "checked on"
    what = "a recording" if len(results["recordings"]) == 1 else "the recordings"
    return f"F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(−τ s), {how} {what}"


def write_report(report: Report, out_dir: str | os.PathLike[str]) -> ReportFiles:
    """Write ``report.html``, ``results.json``, ``figures/<name>.png`` (and the circuit files) to a folder.

    Every file is written atomically; the page is written last, so a folder with a
    ``report.html`` holds everything the page refers to.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = []
    for f in report.page.figures():
        ext = "png" if f.mime == "image/png" else "svg"
        path = out / "figures" / f"{f.name}.{ext}"
        atomic_write_bytes(path, f.data)
        figs.append(path)
    circuit_files: tuple[Path, ...] = ()
    if report.circuit is not None:
        circuit_files = circuit_stage.write_circuit(report.circuit, out / "circuit")
    res_path = out / "results.json"
    atomic_write_text(res_path, json.dumps(report.results, indent=2, allow_nan=False) + "\n")
    html_path = out / "report.html"
    atomic_write_text(html_path, report.html)
    return ReportFiles(html=html_path, results=res_path, figures=tuple(figs), circuit=circuit_files)
