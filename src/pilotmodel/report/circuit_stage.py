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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..circuits.files import write_realization
from ..circuits.realize import Realization, realize
from ..circuits.schematic import draw_schematic
from ..circuits.synthesis import SynthesisSpec
from ..errors import MissingDependencyError, PilotModelWarning
from ..model import PilotModel
from ..signals import Recording
from .build import CircuitSeries
from .results import jsonable

__all__ = ["CircuitOutcome", "run_circuit", "write_circuit"]


@dataclass(frozen=True, kw_only=True, slots=True)
class CircuitOutcome:
    """The circuit's numbers (for results.json), curves (for the figures) and the realization."""

    results: dict[str, Any]
    series: CircuitSeries
    realization: Realization


class _Stages:
    """Adapts a ``progress(text)`` callable to the ``.stage(text)`` object :func:`realize` takes."""

    def __init__(self, progress: Callable[[str], None] | None) -> None:
        self._progress = progress

    def stage(self, text: str) -> None:
        if self._progress is not None:
            self._progress(f"circuit: {text}")


def _percent(x: object) -> float | None:
    return 100.0 * float(x) if isinstance(x, int | float) and math.isfinite(float(x)) else None


def run_circuit(model: PilotModel, recording: Recording, *, series: str = "E96", cap_series: str = "E24",
                opamp: str = "TL072", spice: bool = True, monte_carlo: int = 0,
                progress: Callable[[str], None] | None = None) -> CircuitOutcome:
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
    progress : callable, optional
        Called with a line of text at each step.

    Returns
    -------
    CircuitOutcome
    """
    spec = SynthesisSpec(series=series, cap_series=cap_series)
    name = recording.provenance.file.replace("\\", "/").rsplit("/", 1)[-1] or "recording"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PilotModelWarning)
        real = realize(model, spec, opamp=opamp, recording_t=recording.t, recording_u=recording.u,
                       input_label=f"measured input of {name}", spice=spice,
                       monte_carlo_runs=int(monte_carlo), progress=_Stages(progress))
    notes = [str(w.message) for w in caught if issubclass(w.category, PilotModelWarning)]
    design = real.design
    summary = jsonable(real.summary())
    n_r = sum(p.kind == "R" for p in design.parts)
    n_c = sum(p.kind == "C" for p in design.parts)
    approx = real.delay.approximation
    res: dict[str, Any] = {
        "topology": design.topology,
        "n_opamps": int(design.n_opamps),
        "n_parts": int(n_r + n_c),
        "n_resistors": int(n_r),
        "n_capacitors": int(n_c),
        "opamp": real.opamp.name,
        "opamp_model": real.opamp_model,
        "delay_kind": approx.kind,
        "delay_order": int(approx.order),
        "series": series,
        "cap_series": cap_series,
        "stages": [{"label": st.label, "kind": st.kind, "purpose": st.purpose} for st in design.stages],
        "bom": [{k: str(v) for k, v in row.items()} for row in real.bom_rows()],
        "warnings": sorted(set(notes) | set(real.warnings)),
    }
    t = real.t
    curves: dict[str, Any] = {"t": np.asarray(t), "spice": None}
    if real.spice is not None:
        v = real.spice
        res["spice_nrmse_vs_rational_percent"] = _percent(v.nrmse_vs_rational)
        res["spice_nrmse_vs_exact_percent"] = _percent(v.nrmse_vs_exact)
        res["spice_max_abs_vs_rational"] = float(v.max_abs_vs_rational)
        res["spice_max_abs_vs_exact"] = float(v.max_abs_vs_exact)
        res["spice_seconds"] = float(v.elapsed)
        curves = {"t": np.asarray(v.t), "spice": np.asarray(v.y_spice), "rational": np.asarray(v.y_rational),
                  "exact": np.asarray(v.y_exact)}
        if v.ac is not None:
            res["ac_max_gain_error_db"] = float(v.ac.max_gain_error_db)
            res["ac_max_phase_error_deg"] = float(v.ac.max_phase_error_deg)
            curves["ac_omega"] = 2.0 * np.pi * np.asarray(v.ac.f_hz)
            curves["ac_spice"] = np.asarray(v.ac.h_spice)
            curves["ac_model"] = np.asarray(v.ac.h_rational)
    if real.laplace is not None:
        res["laplace_nrmse_vs_exact_percent"] = _percent(real.laplace.nrmse_exact_delay)
        res["laplace_nrmse_vs_rational_percent"] = _percent(real.laplace.nrmse_rational_delay)
    mc_errors = None
    mc_limit = None
    if real.monte_carlo is not None and real.monte_carlo.errors.size:
        m = real.monte_carlo
        e = np.asarray(m.errors, dtype=float)
        res["monte_carlo_runs"] = int(m.n_runs)
        res["monte_carlo_yield_percent"] = _percent(m.yield_fraction)
        res["monte_carlo_limit_percent"] = _percent(m.limit)
        res["monte_carlo_median_percent"] = _percent(float(np.median(e)))
        res["monte_carlo_p95_percent"] = _percent(float(np.percentile(e, 95)))
        res["monte_carlo_opamp_model"] = m.model_kind
        mc_errors = 100.0 * e
        mc_limit = 100.0 * float(m.limit)
    schematic = None
    try:
        schematic = draw_schematic(design, opamp_name=real.opamp.name).encode("utf-8")
    except MissingDependencyError as exc:
        res["warnings"].append(f"no schematic: {exc}")
    res["summary"] = summary
    series_obj = CircuitSeries(
        t=curves["t"], spice=curves["spice"], rational=curves.get("rational"), exact=curves.get("exact"),
        ac_omega=curves.get("ac_omega"), ac_spice=curves.get("ac_spice"), ac_model=curves.get("ac_model"),
        monte_carlo=mc_errors, monte_carlo_label="NRMSE against the rational-delay model (% of range)",
        monte_carlo_limit=mc_limit, schematic=schematic, schematic_mime="image/svg+xml")
    return CircuitOutcome(results=jsonable(res), series=series_obj, realization=real)


def write_circuit(outcome: CircuitOutcome, out_dir: Path) -> tuple[Path, ...]:
    """Write the circuit's files (deck, BOM, schematic, summary) to ``out_dir``; return their paths."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PilotModelWarning)
        names = write_realization(out_dir, outcome.realization)
    return tuple(Path(out_dir) / n for n in names)
