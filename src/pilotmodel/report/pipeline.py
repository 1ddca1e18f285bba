"""The report pipeline: recordings → model (fitted or given) → checks → page and results.json.

:func:`make_report` runs the stages a report shows — the fit (joint over the
recordings, and one per trial when there are several; as ``pilotmodel fit`` does it,
:func:`~pilotmodel.identify.closed_loop.fit_recordings`: the closed-loop fit where the recordings
carry an external signal such as the drop protocol's events), the state-space check
of paper Fig. 8, the Padé delay table, and on request the analog circuit with
its SPICE verification — and returns a :class:`Report`; :func:`write_report`
writes ``report.html``, ``results.json`` and the PNG copies of the figures
(every file atomically).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._files import atomic_write_bytes, atomic_write_text
from .._json import dumps
from .._version import __version__
from ..circuits.spec import MAX_MONTE_CARLO_RUNS
from ..errors import DataError, ParameterError
from ..identify import FitResult, FitSpec
from ..identify.closed_loop import fit_recordings, fits_directly
from ..identify.fit import fit_auto
from ..model import PilotModel, get_structure
from ..progress import Progress, as_progress
from ..signals import Recording
from ..simulation import simulate, verify
from . import circuit_stage
from .facts import (
    MIN_FRF_POINTS,
    RECOVERY_TOLERANCE,
    DelayTable,
    FitFacts,
    ModelForms,
    ModelSelection,
    RecordingFacts,
    Recovery,
    ReportModel,
    StateSpaceCheck,
    Trials,
    params_of,
)
from .html import Page, render_page
from .page import ReportContent, build_page

__all__ = ["DEFAULT_STRUCTURES", "MULTISINE_STRUCTURES", "RECOVERY_TOLERANCE", "Report", "ReportFiles",
           "ReportSpec", "default_structures", "make_report", "write_report"]


#: The structures a report compares by default: the paper's time-constant form (real lags) and its
#: coefficient form (complex poles allowed).  Every structure costs a global fit; ask for more
#: (``ReportSpec(structures=STRUCTURE_NAMES)``, ``pilotmodel report --structures all``) where the
#: data may want a neuromuscular resonance.
DEFAULT_STRUCTURES: tuple[str, ...] = ("paper", "coeffs")

#: The default where the recordings carry multisine forcing (tracking data): the paper's two forms and
#: McRuer's precision model with neuromuscular dynamics, which a measured resonance asks for.
MULTISINE_STRUCTURES: tuple[str, ...] = ("paper", "coeffs", "precision")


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
    structures : tuple of str
        Model structures of the model-selection section (:func:`pilotmodel.identify.compare.compare`:
        parameters with intervals, log-likelihood, AIC, BIC, VAF, the miss of the measured
        frequency response, the choice, a Bode figure); ``()``: no such section.  Only for a
        fitted model.  None (default): :func:`default_structures` of the recordings, the
        paper's two forms (:data:`DEFAULT_STRUCTURES`), and the precision model too where the
        recordings carry multisine forcing (:data:`MULTISINE_STRUCTURES`).
    forcing : str, optional
        Forcing channel for the measured frequency response (default: the input's line spectrum).
    title : str
        Page title.

    Examples
    --------
    >>> spec = ReportSpec(realize=True, spice=False, title="Pilot A")
    >>> spec.realize, spec.monte_carlo, spec.title
    (True, 0, 'Pilot A')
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
    structures: tuple[str, ...] | None = None
    forcing: str | None = None
    title: str = "Pilot model report"

    def __post_init__(self) -> None:
        if isinstance(self.structures, str):
            raise ParameterError(f"structures must be a tuple of names, got the string {self.structures!r}")
        for name in self.structures or ():
            get_structure(name)  # one line naming the known structures
        if self.structures is not None and len(set(self.structures)) != len(self.structures):
            raise ParameterError(f"structures names a structure twice: {list(self.structures)!r}")
        if self.circuit_window_s is not None and not self.circuit_window_s > 0:
            raise ParameterError(f"circuit_window_s must be > 0 s, got {self.circuit_window_s!r}")
        if isinstance(self.monte_carlo, bool) or int(self.monte_carlo) < 0:
            raise ParameterError(f"monte_carlo must be an integer >= 0, got {self.monte_carlo!r}")
        if int(self.monte_carlo) > MAX_MONTE_CARLO_RUNS:
            raise ParameterError(f"--monte-carlo must be <= {MAX_MONTE_CARLO_RUNS} runs (a yield figure's "
                                 f"standard error is below 0.5 points there), got {self.monte_carlo}")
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
    circuit : CircuitOutcome, optional
        The circuit stage's result, written beside the report by :func:`write_report`.
    content : ReportContent, optional
        The typed facts the page and the results were made from.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> from pilotmodel.signals import Recording
    >>> from pilotmodel.simulation import simulate
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(0.0, 20.0, 0.05)
    >>> u = np.where(t >= 1.0, 1.0, 0.0)
    >>> rec = Recording(t=t, u=u, y=simulate(p, t, u).y)
    >>> rep = make_report([rec], model=p, spec=ReportSpec(title="Pilot A"))
    >>> rep.fit is None, rep.model == p, "<title>Pilot A</title>" in rep.html
    (True, True, True)
    """

    results: dict[str, Any]
    page: Page
    html: str
    model: ReportModel
    fit: FitResult[Any] | None = None
    circuit: circuit_stage.CircuitOutcome | None = None
    content: ReportContent | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class ReportFiles:
    """Paths written by :func:`write_report`.

    Examples
    --------
    >>> files = ReportFiles(html=Path("out/report.html"), results=Path("out/results.json"),
    ...                     figures=(Path("out/figures/fit.png"),))
    >>> files.html.name, [f.name for f in files.figures], files.circuit
    ('report.html', ['fit.png'], ())
    """

    html: Path
    results: Path
    figures: tuple[Path, ...]
    circuit: tuple[Path, ...] = field(default_factory=tuple)


class _Stages:
    """Counts the report's stages for a :class:`~pilotmodel.progress.Progress` (total unknown)."""

    def __init__(self, progress: Progress | None) -> None:
        self._progress = as_progress(progress)
        self._done = 0

    def __call__(self, text: str) -> None:
        self._progress(self._done, None, text)
        self._done += 1

    def as_progress(self) -> Progress:
        """Stage messages of an inner step (the circuit's) through the same counter."""
        def inner(done: int, total: int | None, message: str = "") -> None:
            if message:
                self(message)
        return inner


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


def _model_outputs(model: ReportModel, recordings: Sequence[Recording],
                   result: FitResult[Any] | None) -> tuple[NDArray[np.float64], ...]:
    if result is not None:
        outs = _split_outputs(getattr(result, "y_model", None), recordings)
        if outs is not None:
            return outs
    return tuple(np.asarray(simulate(model, r.t, r.u).y, dtype=float) for r in recordings)


def _trial_fits(recordings: Sequence[Recording], spec: ReportSpec, names: Sequence[str],
                say: _Stages) -> Trials:
    results = []
    for i, (rec, name) in enumerate(zip(recordings, names, strict=True)):
        say(f"fit of trial {i + 1}/{len(recordings)} ({name})")
        results.append(fit_recordings([rec], spec.fit_spec))
    return Trials.of(results, names)


def default_structures(recordings: Sequence[Recording], forcing: str | None = None) -> tuple[str, ...]:
    """The structures a report compares when none are named.

    :data:`MULTISINE_STRUCTURES` where the recordings carry multisine forcing (a measured
    frequency response at :data:`~pilotmodel.report.facts.MIN_FRF_POINTS` frequencies or more),
    else :data:`DEFAULT_STRUCTURES`.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.signals import Recording
    >>> t = np.arange(1024) * 0.04
    >>> e = sum(np.sin(2 * np.pi * k * t / 40.96) for k in (3, 7, 17, 31))
    >>> default_structures([Recording(t=t, u=e, y=0.5 * e)])
    ('paper', 'coeffs', 'precision')
    >>> default_structures([Recording(t=t, u=np.where(t > 1.0, 1.0, 0.0), y=np.zeros(1024))])
    ('paper', 'coeffs')
    """
    from ..identify.frf import measure_frf

    try:
        frf = measure_frf(list(recordings), forcing=forcing)
    except DataError:
        return DEFAULT_STRUCTURES
    return MULTISINE_STRUCTURES if frf.omega.size >= MIN_FRF_POINTS else DEFAULT_STRUCTURES


def _model_selection(recs: Sequence[Recording], names: Sequence[str], facts: Sequence[RecordingFacts],
                     spec: ReportSpec, validate: tuple[Recording, ...], compare_on: Sequence[int] | None,
                     say: _Stages, fitted: Sequence[FitResult[Any]] = ()) -> ModelSelection:
    """Every structure of ``spec.structures`` fitted (:func:`~pilotmodel.identify.compare.compare`).

    ``fitted``: the report's direct fits of all the recordings (its main fit, or with ``auto``
    every structure's), which fill their rows instead of being made again.
    """
    from ..identify.compare import compare

    ident = list(range(len(recs)))
    if compare_on is not None:
        ident = sorted({int(i) for i in compare_on})
        if not ident or ident[0] < 0 or ident[-1] >= len(recs):
            raise ParameterError(f"compare_on must name recordings 0..{len(recs) - 1}, "
                                 f"got {list(compare_on)!r}")
    val_names = [RecordingFacts.of(r).name for r in validate]
    if compare_on is not None and not validate:
        validate = tuple(recs[i] for i in range(len(recs)) if i not in ident)
        val_names = [names[i] for i in range(len(recs)) if i not in ident]
    chosen = spec.structures if spec.structures is not None else default_structures(
        [recs[i] for i in ident], spec.forcing)
    say(f"model selection: {', '.join(chosen)} fitted to {len(ident)} recording(s)")
    cmp = compare([recs[i] for i in ident], validate=validate, structures=chosen,
                  spec=spec.fit_spec, forcing=spec.forcing, fitted=fitted if len(ident) == len(recs) else (),
                  progress=lambda done, total, message="": say(f"model selection: {message} fitted "
                                                                f"({done}/{total})"))
    return ModelSelection.of(cmp, signals=facts[ident[0]].signals, identification=[names[i] for i in ident],
                             validation=val_names)


def make_report(recordings: Sequence[Recording], *, spec: ReportSpec | None = None,
                model: ReportModel | None = None, truth: PilotModel | None = None,
                validate: Sequence[Recording] = (), compare_on: Sequence[int] | None = None,
                extra: Mapping[str, Any] | None = None, progress: Progress | None = None,
                meta: Sequence[tuple[str, str]] = ()) -> Report:
    """Run the report's stages on recordings and build the page.

    Parameters
    ----------
    recordings : sequence of Recording
        One or more recordings of the same pilot (the page names their signals after the
        recordings' own columns and units).
    spec : ReportSpec, optional
        What to include; defaults to fit + checks without the circuit.
    model : PilotParams or PilotCoeffs, optional
        A model to report instead of fitting one.
    truth : PilotParams, optional
        The true parameters, when known (simulated pilots): the report compares.
    validate : sequence of Recording
        Recordings used only to validate the compared structures (their output-error VAF).
    compare_on : sequence of int, optional
        Indices of ``recordings`` the structures are compared on (default: all of them); with
        ``validate`` empty, the others validate (e.g. the last trial held out).
    extra : mapping, optional
        Further JSON-ready entries for results.json (e.g. the demo's timings).
    progress : Progress, optional
        ``progress(done, None, message)`` at each stage (:mod:`pilotmodel.progress`).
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
    say = _Stages(progress)
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    stages: list[str] = ["recordings"]
    facts = [RecordingFacts.of(r) for r in recs]
    if len({f.name for f in facts}) != len(facts):
        facts = [f.renamed(f"{i + 1}: {f.name}") for i, f in enumerate(facts)]
    names = [f.name for f in facts]

    fit_result: FitResult[Any] | None = None
    direct: tuple[FitResult[Any], ...] = ()
    if model is None:
        say(f"fitting the model to {len(recs)} recording(s)")
        t0 = time.perf_counter()
        auto = spec.fit_spec is not None and spec.fit_spec.structure == "auto"
        if auto and fits_directly(recs):    # every structure's direct fit, which the table reuses
            fit_result, direct = fit_auto(list(recs), spec.fit_spec)
        else:
            fit_result = fit_recordings(list(recs), spec.fit_spec)
            direct = (fit_result,) if fits_directly(recs) else ()   # a direct fit fills its row
        timings["fit_s"] = time.perf_counter() - t0
        model = fit_result.params
        stages.append("identification")
    outputs = _model_outputs(model, recs, fit_result)
    fit_facts = (FitFacts.of_fit(fit_result, names) if fit_result is not None
                 else FitFacts.of_model(recs, outputs, names))
    recovery = None
    estimate = params_of(model)
    if truth is not None and estimate is not None:
        tp = params_of(truth)
        if tp is not None:
            recovery = Recovery.of(tp, estimate)

    trials = None
    if len(recs) > 1 and spec.per_trial and fit_result is not None:
        t0 = time.perf_counter()
        trials = _trial_fits(recs, spec, names, say)
        timings["trial_fits_s"] = time.perf_counter() - t0
        stages.append("per-trial fits")

    selection = None
    if spec.structures != () and fit_result is not None:
        t0 = time.perf_counter()
        selection = _model_selection(recs, names, facts, spec, tuple(validate), compare_on, say, direct)
        timings["compare_s"] = time.perf_counter() - t0
        stages.append("model selection")

    say("state-space realization against the ideal transfer function")
    first = recs[0]
    check = StateSpaceCheck(verification=verify(model, first.t, first.u), recording=names[0])
    stages.append("state-space verification")

    say("delay-approximation table")
    table = DelayTable.of(model, orders=spec.delay_orders, recording=first,
                          target_percent=spec.delay_target_percent)

    circuit: circuit_stage.CircuitOutcome | None = None
    if spec.realize or spec.spice:
        t0 = time.perf_counter()
        drive = first
        if spec.circuit_window_s is not None and first.duration > spec.circuit_window_s:
            drive = first.window(float(first.t[0]), float(first.t[0]) + spec.circuit_window_s)
        circuit = circuit_stage.run_circuit(model, drive, series=spec.series, cap_series=spec.cap_series,
                                            opamp=spec.opamp, spice=spec.spice, monte_carlo=spec.monte_carlo,
                                            progress=say.as_progress())
        timings["circuit_s"] = time.perf_counter() - t0
        stages.append("ARC synthesis")
        if spec.spice:
            stages.append("ngspice verification")
    source: Literal["fit", "given"] = "fit" if fit_result is not None else "given"
    content = ReportContent(
        model=model, source=source, recordings=recs, facts=tuple(facts), model_outputs=outputs,
        skipped=tuple(f.skipped for f in fit_result.recordings)
        if fit_result is not None and len(fit_result.recordings) == len(recs) else (),
        fit=fit_facts, forms=ModelForms.of(model), recovery=recovery, trials=trials, selection=selection,
        state_space=check,
        delay=table, circuit=None if circuit is None else circuit.facts,
        circuit_series=None if circuit is None else circuit.series, stages=tuple(stages), title=spec.title,
        subtitle=_subtitle(source, len(recs)), meta=(("pilotmodel", __version__), *meta))
    timings["report_s"] = time.perf_counter() - t_start
    results = content.to_results(tool={"name": "pilotmodel", "version": __version__}, timings=timings,
                                 extra=extra)

    say("drawing the figures")
    page = build_page(content)
    return Report(results=results, page=page, html=render_page(page), model=model, fit=fit_result,
                  circuit=circuit, content=content)


def _subtitle(source: str, n_recordings: int) -> str:
    # no counts here: every number on the page is a results.json number shown through format_number
    how = "fitted to" if source == "fit" else "checked on"
    what = "a recording" if n_recordings == 1 else "the recordings"
    return f"F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(−τ s), {how} {what}"


def write_report(report: Report, out_dir: str | os.PathLike[str]) -> ReportFiles:
    """Write ``report.html``, ``results.json``, ``figures/<name>.png`` (and the circuit files) to a folder.

    Every file is written atomically; the page is written last, so a folder with a
    ``report.html`` holds everything the page refers to.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> from pilotmodel.signals import Recording
    >>> from pilotmodel.simulation import simulate
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(0.0, 20.0, 0.05)
    >>> u = np.where(t >= 1.0, 1.0, 0.0)
    >>> rec = Recording(t=t, u=u, y=simulate(p, t, u).y)
    >>> import json, tempfile
    >>> files = write_report(make_report([rec], model=p), tempfile.mkdtemp())
    >>> results = json.loads(files.results.read_text())
    >>> results["source"], sorted(f.name for f in files.figures)[:2]
    ('given', ['bode.png', 'fit.png'])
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
    atomic_write_text(res_path, dumps(report.results, indent=2) + "\n")
    html_path = out / "report.html"
    atomic_write_text(html_path, report.html)
    return ReportFiles(html=html_path, results=res_path, figures=tuple(figs), circuit=circuit_files)
