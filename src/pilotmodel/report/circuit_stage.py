"""The circuit stage of a report: ARC synthesis, ngspice verification and Monte Carlo.

A thin layer over :func:`pilotmodel.circuits.realize`: it drives the
realization with the first recording's input (the paper's Fig. 12), turns the
:class:`~pilotmodel.circuits.realize.Realization` into the report's numbers
(percentages of the output's range, as the page shows them) and curves, and
writes the circuit's own files (``circuit.cir``, ``bom.csv``, ``schematic.svg``,
``summary.json`` …) beside the report.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._json import to_jsonable
from ..allpass import DelayKind
from ..circuits.files import write_realization
from ..circuits.realize import Realization, realize
from ..circuits.schematic import draw_schematic
from ..circuits.spec import MonteCarloSpec, SynthesisSpec, VerificationSpec
from ..errors import MissingDependencyError, PilotModelWarning
from ..model import PilotModel, StructureModel
from ..progress import Progress, as_progress
from ..signals import Recording

__all__ = ["CircuitFacts", "CircuitOutcome", "CircuitSeries", "run_circuit", "write_circuit"]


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
class CircuitFacts:
    """The circuit's figures as the report states them (errors in % of the output's range).

    Optional figures are None when the stage that gives them did not run (no SPICE,
    no AC sweep, no Laplace check, no Monte Carlo).
    """

    topology: str
    n_opamps: int
    n_parts: int
    n_resistors: int
    n_capacitors: int
    opamp: str
    opamp_model: str
    delay_kind: DelayKind
    delay_order: int
    series: str
    cap_series: str
    stages: tuple[tuple[str, str, str], ...]  # (label, kind, purpose)
    bom: tuple[Mapping[str, str], ...]
    warnings: tuple[str, ...]
    summary: Mapping[str, Any]
    spice_nrmse_vs_rational_percent: float | None = None
    spice_nrmse_vs_exact_percent: float | None = None
    spice_max_abs_vs_rational: float | None = None
    spice_max_abs_vs_exact: float | None = None
    spice_seconds: float | None = None
    ac_max_gain_error_db: float | None = None
    ac_max_phase_error_deg: float | None = None
    laplace_nrmse_vs_exact_percent: float | None = None
    laplace_nrmse_vs_rational_percent: float | None = None
    monte_carlo_runs: int | None = None
    monte_carlo_yield_percent: float | None = None
    monte_carlo_limit_percent: float | None = None
    monte_carlo_median_percent: float | None = None
    monte_carlo_p95_percent: float | None = None
    monte_carlo_opamp_model: str | None = None

    @property
    def spice_run(self) -> bool:
        """True when the circuit was simulated in ngspice."""
        return self.spice_seconds is not None

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the figures present (a stage that did not run leaves its keys out)."""
        out: dict[str, Any] = {
            "topology": self.topology, "n_opamps": self.n_opamps, "n_parts": self.n_parts,
            "n_resistors": self.n_resistors, "n_capacitors": self.n_capacitors, "opamp": self.opamp,
            "opamp_model": self.opamp_model, "delay_kind": self.delay_kind, "delay_order": self.delay_order,
            "series": self.series, "cap_series": self.cap_series,
            "stages": [{"label": a, "kind": b, "purpose": c} for a, b, c in self.stages],
            "bom": [dict(r) for r in self.bom], "warnings": list(self.warnings)}
        groups = (("spice_", self.spice_seconds is not None), ("ac_", self.ac_max_gain_error_db is not None),
                  ("laplace_", self.laplace_nrmse_vs_exact_percent is not None
                   or self.laplace_nrmse_vs_rational_percent is not None),
                  ("monte_carlo_", self.monte_carlo_runs is not None))
        for f in fields(self):
            for prefix, ran in groups:
                if f.name.startswith(prefix) and ran:
                    out[f.name] = getattr(self, f.name)
        out["summary"] = to_jsonable(dict(self.summary))
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class CircuitOutcome:
    """The circuit's figures (for results.json and the page), curves (for the figures) and the realization."""

    facts: CircuitFacts
    series: CircuitSeries
    realization: Realization

    @property
    def results(self) -> dict[str, Any]:
        """The figures as JSON (``results.json``'s ``circuit`` entry)."""
        return to_jsonable(self.facts.to_dict())  # type: ignore[no-any-return]


class _Stages:
    """The circuit's steps as report stages: ``circuit: <step>`` (the Monte Carlo count is not shown)."""

    def __init__(self, progress: Progress | None) -> None:
        self._progress = as_progress(progress)
        self._done = 0

    def __call__(self, done: int, total: int | None, message: str = "") -> None:
        if total is None and message:
            self._progress(self._done, None, f"circuit: {message}")
            self._done += 1


def _percent(x: object) -> float | None:
    return 100.0 * float(x) if isinstance(x, int | float) and math.isfinite(float(x)) else None


def run_circuit(model: PilotModel | StructureModel, recording: Recording, *, series: str = "E96",
                cap_series: str = "E24", opamp: str = "TL072", spice: bool = True, monte_carlo: int = 0,
                progress: Progress | None = None) -> CircuitOutcome:
    """Synthesize the circuit for ``model`` and (with ``spice``) verify it on the recording's input.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    recording : Recording
        Its input drives the transient (the measured altitude deviation).
    series, cap_series : str
        E-series of the resistors and capacitors.
    opamp : str
        Op-amp (Boyle-type macromodel from datasheet figures), e.g. "TL072".
    spice : bool
        Run ngspice (transient and AC) and compare with the model.
    monte_carlo : int
        Monte Carlo runs over the component tolerances (0: none).
    progress : Progress, optional
        ``progress(done, None, "circuit: ...")`` at each step.

    Returns
    -------
    CircuitOutcome
    """
    spec = SynthesisSpec(series=series, cap_series=cap_series)
    name = recording.provenance.file.replace("\\", "/").rsplit("/", 1)[-1] or "recording"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PilotModelWarning)
        real = realize(model, spec, opamp=opamp, recording=recording,
                       input_label=f"measured input of {name}", verification=VerificationSpec(spice=spice),
                       monte_carlo=MonteCarloSpec(runs=int(monte_carlo)) if monte_carlo else None,
                       progress=_Stages(progress))
    notes = [str(w.message) for w in caught if issubclass(w.category, PilotModelWarning)]
    design = real.design
    n_r = sum(p.kind == "R" for p in design.parts)
    n_c = sum(p.kind == "C" for p in design.parts)
    approx = real.analysis.delay.approximation
    fig: dict[str, Any] = {}
    t = real.t
    curves: dict[str, Any] = {"t": np.asarray(t), "spice": None}
    checks = real.checks
    if checks.spice is not None:
        v = checks.spice
        fig.update(spice_nrmse_vs_rational_percent=_percent(v.nrmse_vs_rational),
                   spice_nrmse_vs_exact_percent=_percent(v.nrmse_vs_exact),
                   spice_max_abs_vs_rational=float(v.max_abs_vs_rational),
                   spice_max_abs_vs_exact=float(v.max_abs_vs_exact), spice_seconds=float(v.elapsed))
        curves = {"t": np.asarray(v.t), "spice": np.asarray(v.y_spice), "rational": np.asarray(v.y_rational),
                  "exact": np.asarray(v.y_exact)}
        if v.ac is not None:
            fig.update(ac_max_gain_error_db=float(v.ac.max_gain_error_db),
                       ac_max_phase_error_deg=float(v.ac.max_phase_error_deg))
            curves["ac_omega"] = 2.0 * np.pi * np.asarray(v.ac.f_hz)
            curves["ac_spice"] = np.asarray(v.ac.h_spice)
            curves["ac_model"] = np.asarray(v.ac.h_rational)
    if checks.laplace is not None:
        fig.update(laplace_nrmse_vs_exact_percent=_percent(checks.laplace.nrmse_exact_delay),
                   laplace_nrmse_vs_rational_percent=_percent(checks.laplace.nrmse_rational_delay))
    mc_errors = None
    mc_limit = None
    if checks.monte_carlo is not None and checks.monte_carlo.errors.size:
        m = checks.monte_carlo
        e = np.asarray(m.errors, dtype=float)
        fig.update(monte_carlo_runs=int(m.n_runs), monte_carlo_yield_percent=_percent(m.yield_fraction),
                   monte_carlo_limit_percent=_percent(m.limit),
                   monte_carlo_median_percent=_percent(float(np.median(e))),
                   monte_carlo_p95_percent=_percent(float(np.percentile(e, 95))),
                   monte_carlo_opamp_model=m.model_kind)
        mc_errors = 100.0 * e
        mc_limit = 100.0 * float(m.limit)
    warn = sorted(set(notes) | set(real.warnings))
    schematic = None
    try:
        schematic = draw_schematic(design, opamp_name=real.opamp.name).encode("utf-8")
    except MissingDependencyError as exc:
        warn.append(f"no schematic: {exc}")
    facts = CircuitFacts(
        topology=design.topology, n_opamps=int(design.n_opamps), n_parts=int(n_r + n_c),
        n_resistors=int(n_r), n_capacitors=int(n_c), opamp=real.opamp.name, opamp_model=real.opamp.kind,
        delay_kind=approx.kind, delay_order=int(approx.order), series=series, cap_series=cap_series,
        stages=tuple((st.label, st.kind, st.purpose) for st in design.stages),
        bom=tuple({k: str(v) for k, v in row.items()} for row in real.bom_rows()),
        warnings=tuple(warn), summary=to_jsonable(real.summary()), **fig)
    series_obj = CircuitSeries(
        t=curves["t"], spice=curves["spice"], rational=curves.get("rational"), exact=curves.get("exact"),
        ac_omega=curves.get("ac_omega"), ac_spice=curves.get("ac_spice"), ac_model=curves.get("ac_model"),
        monte_carlo=mc_errors, monte_carlo_label="NRMSE against the rational-delay model (% of range)",
        monte_carlo_limit=mc_limit, schematic=schematic, schematic_mime="image/svg+xml")
    return CircuitOutcome(facts=facts, series=series_obj, realization=real)


def write_circuit(outcome: CircuitOutcome, out_dir: Path) -> tuple[Path, ...]:
    """Write the circuit's files (deck, BOM, schematic, summary) to ``out_dir``; return their paths."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PilotModelWarning)
        names = write_realization(out_dir, outcome.realization)
    return tuple(Path(out_dir) / n for n in names)
