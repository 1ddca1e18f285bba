"""The high-level entry point: model -> synthesized circuit -> SPICE verification -> Realization."""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._display import html_block, html_table, one_line
from .._validate import frozen_array, uniform_step
from ..delay import DelayChoice, DelayErrorRow, choose_delay, delay_error_table
from ..errors import ParameterError, PilotModelWarning
from ..model import PilotModel
from .analysis import BiasCheck, Realized, Sensitivity, bias_check, realized, sensitivity
from .eseries import format_value
from .montecarlo import MonteCarlo, monte_carlo
from .ngspice import NgspiceRunner, SpiceRunner
from .opamps import MODEL_KINDS, OpAmpSpec, get_opamp
from .spice import Deck, design_deck, laplace_deck, ltspice_netlist
from .synthesis import TOPOLOGIES, Design, SynthesisSpec, synthesize
from .verify import SpiceVerification, model_outputs, nrmse, parse_wrdata, tran_settings, verify_spice

__all__ = ["LaplaceCheck", "Realization", "default_input", "realize"]


def default_input(model: PilotModel, *, dt: float = 0.01) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The default test input: a unit step at 0.5 s (one-sample ramp), long enough to settle.

    Duration max(10 s, 0.5 + tau + 8 T_slow), rounded up to a whole second.
    """
    c = model.to_coeffs()
    slow = float(np.min(np.abs(c.poles().real)))
    t_end = math.ceil(max(10.0, 0.5 + c.tau + 8.0 / slow))
    t = np.round(np.arange(0.0, t_end + dt / 2, dt), 12)
    u = (t >= 0.5 - 1e-12).astype(float)
    return t, u


@dataclass(frozen=True, kw_only=True, slots=True)
class LaplaceCheck:
    """The paper's Laplace-source realization in ngspice (s_xfer + exact line delay)."""

    nrmse_exact_delay: float
    nrmse_rational_delay: float
    deck: Deck

    def to_dict(self) -> dict[str, float]:
        """JSON-ready figures: NRMSE of the s_xfer + lossless line vs the exact model, and of
        s_xfer F with s_xfer P vs the rational model."""
        return {
            "nrmse_sxfer_line_vs_exact": self.nrmse_exact_delay,
            "nrmse_sxfer_pade_vs_rational": self.nrmse_rational_delay,
        }


@dataclass(frozen=True, kw_only=True, slots=True)
class Realization:
    """Everything about one analog realization of a pilot model.

    Attributes
    ----------
    design : Design
        Stages and parts with their standard values.
    opamp : OpAmpSpec
    opamp_model : str
        ``"boyle"``, ``"single-pole"`` or ``"ideal"`` in the decks.
    delay : DelayChoice
        The rational delay, its error row and the error table of the orders tried.
    delay_table : tuple of DelayErrorRow
        Error figures (phase at 1, 2, 5 rad/s; step and input max/RMS) of orders 1..8 of the
        chosen kind, for comparison.
    realized : Realized
        Realized coefficients, poles, gains, delay and their deviation from the target.
    sensitivity : Sensitivity
    bias : tuple of BiasCheck
    comparison : dict
        Both topologies side by side: op-amp count, part count, sensitivity, deviation.
    deck : Deck
        ``circuit.cir`` (runs as it is with ``ngspice -b`` in its folder).
    extra_decks : tuple of Deck
        ``laplace.cir`` (s_xfer + exact delay) and, on request, the LTspice netlist.
    t, u : ndarray
        The input used; ``input_label`` says where it came from.
    spice : SpiceVerification or None
    laplace : LaplaceCheck or None
    monte_carlo : MonteCarlo or None
    warnings : tuple of str
    """

    design: Design
    opamp: OpAmpSpec
    opamp_model: str
    delay: DelayChoice
    realized: Realized
    sensitivity: Sensitivity
    bias: tuple[BiasCheck, ...]
    comparison: dict[str, dict[str, object]]
    deck: Deck
    extra_decks: tuple[Deck, ...]
    t: NDArray[np.float64]
    u: NDArray[np.float64]
    input_label: str
    spice: SpiceVerification | None = None
    laplace: LaplaceCheck | None = None
    monte_carlo: MonteCarlo | None = None
    warnings: tuple[str, ...] = ()
    delay_table: tuple[DelayErrorRow, ...] = ()

    def _figures(self) -> list[tuple[str, object]]:
        d, a = self.design, self.delay.approximation
        rows: list[tuple[str, object]] = [
            ("topology", d.topology), ("op-amps", f"{d.n_opamps} x {self.opamp.name} ({self.opamp_model})"),
            ("parts", len(d.parts)), ("delay", f"{a.kind} order {a.order}, tau = {a.tau:.5g} s"),
            ("response deviation", f"{self.realized.response_deviation:.3%}"), ("input", self.input_label)]
        if self.spice is not None:
            rows += [("ngspice NRMSE vs rational", f"{self.spice.nrmse_vs_rational:.3%}"),
                     ("ngspice NRMSE vs exact delay", f"{self.spice.nrmse_vs_exact:.3%}")]
        if self.monte_carlo is not None:
            mc = self.monte_carlo
            rows.append(("Monte Carlo yield", f"{mc.yield_fraction:.1%} of {mc.n_runs} runs"))
        return rows

    def __repr__(self) -> str:
        return one_line("Realization", self._figures()[:5])

    def _repr_html_(self) -> str:
        """The figures and the bill of materials as HTML tables (Jupyter's display)."""
        bom = [(r["reference"], r["value"], r["series"], r["tolerance"], r["stage"], r["role"])
               for r in self.bom_rows()]
        return html_block(
            "Analog realization", html_table(self._figures(), header=("", "value")),
            html_table(bom, header=("reference", "value", "series", "tolerance", "stage", "role"),
                       caption="bill of materials"),
            notes=tuple(f"warning: {w}" for w in self.warnings))

    def bom_rows(self) -> list[dict[str, str]]:
        """Bill of materials: reference, value (``1.02k``, ``470n``), series, tolerance, dielectric,
        plus the stage and role of each part."""
        rows = []
        for p in self.design.parts:
            if p.kind == "OPAMP":
                rows.append(
                    {
                        "reference": p.ref,
                        "value": self.opamp.name,
                        "series": "",
                        "tolerance": "",
                        "dielectric": "",
                        "stage": p.stage,
                        "role": p.role,
                    }
                )
            else:
                rows.append(
                    {
                        "reference": p.ref,
                        "value": format_value(p.value),
                        "series": p.series,
                        "tolerance": f"{p.tolerance * 100:g}%",
                        "dielectric": p.dielectric,
                        "stage": p.stage,
                        "role": p.role,
                    }
                )
        return rows

    def summary(self) -> dict[str, object]:
        """The summary.json content: target, design, realized figures and every error figure."""
        d = self.design
        c = d.target
        try:
            params: dict[str, float] | None = c.to_params().to_dict()
        except ValueError:
            params = None
        out: dict[str, object] = {
            "target": {"coefficients": c.to_dict(), "params": params, "has_real_poles": c.has_real_poles},
            "topology": d.topology,
            "n_opamps": d.n_opamps,
            "n_parts": {
                "R": sum(p.kind == "R" for p in d.parts),
                "C": sum(p.kind == "C" for p in d.parts),
                "opamps": d.n_opamps,
            },
            "stages": [
                {"label": s.label, "kind": s.kind, "purpose": s.purpose, "opamps": s.n_opamps}
                for s in d.stages
            ],
            "opamp": {
                "name": self.opamp.name,
                "model": self.opamp_model,
                "gbw_hz": self.opamp.gbw_hz,
                "slew_v_per_us": self.opamp.slew_v_per_us,
                "a0": self.opamp.a0,
                "ib": self.opamp.ib,
                "ios": self.opamp.ios,
                "rout": self.opamp.rout,
                "supply": self.opamp.supply,
                "source": self.opamp.source,
            },
            "spec": {
                "series": d.spec.series,
                "cap_series": d.spec.cap_series,
                "r_min": d.spec.r_min,
                "r_max": d.spec.r_max,
                "r_tolerance": d.spec.resistor_tolerance,
                "c_tolerance": d.spec.capacitor_tolerance,
                "dielectric": d.spec.dielectric,
            },
            "delay": {**self.delay.to_dict(), "orders": [r.to_dict() for r in self.delay_table]},
            "realized": self.realized.to_dict(),
            "sensitivity": self.sensitivity.to_dict(),
            "comparison": self.comparison,
            "bias_check": [b.to_dict() for b in self.bias],
            "input": {
                "source": self.input_label,
                "n_samples": int(self.t.size),
                "dt": float(self.t[1] - self.t[0]),
                "duration": float(self.t[-1] - self.t[0]),
            },
            "spice": self.spice.to_dict() if self.spice is not None else None,
            "laplace": self.laplace.to_dict() if self.laplace is not None else None,
            "monte_carlo": self.monte_carlo.to_dict() if self.monte_carlo is not None else None,
            "notes": list(d.notes),
            "warnings": list(self.warnings),
        }
        return out


def _compare(model: PilotModel, spec: SynthesisSpec, design: Design) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for topo in TOPOLOGIES:
        dd = (
            design
            if topo == design.topology
            else synthesize(
                model,
                dataclasses.replace(spec, topology=topo),
                delay=design.delay,
            )
        )
        s = sensitivity(dd)
        r = realized(dd)
        out[topo] = {
            "n_opamps": dd.n_opamps,
            "n_passives": sum(p.kind != "OPAMP" for p in dd.parts),
            "max_sensitivity": s.max_value,
            "max_sensitivity_part": s.max_part,
            "predicted_spread": s.spread,
            "response_deviation": r.response_deviation,
            "shared_poles": topo == "state-variable",
        }
    return out


def _laplace(
    design: Design, t: NDArray[np.float64], u: NDArray[np.float64], runner: SpiceRunner, deck: Deck
) -> LaplaceCheck:
    run = runner.run(deck)
    tab = parse_wrdata(run.outputs["laplace.txt"], what="laplace.txt")
    tran = tran_settings(t)
    n = round(tran.tstop / tran.tstep) + 1
    grid = np.arange(n) * tran.tstep
    ug = np.interp(grid, t - t[0], u)
    refs = model_outputs(design, grid, ug)
    ye = np.interp(grid, tab[:, 0], tab[:, 2])
    yr = np.interp(grid, tab[:, 0], tab[:, 3])
    return LaplaceCheck(
        nrmse_exact_delay=nrmse(ye, refs["exact"]),
        nrmse_rational_delay=nrmse(yr, refs["rational"]),
        deck=deck,
    )


def realize(
    model: PilotModel,
    spec: SynthesisSpec | None = None,
    *,
    opamp: str | OpAmpSpec = "TL072",
    opamp_model: str = "boyle",
    recording_t: ArrayLike | None = None,
    recording_u: ArrayLike | None = None,
    input_label: str = "",
    runner: SpiceRunner | None = None,
    spice: bool = True,
    ac: bool = True,
    laplace: bool = True,
    monte_carlo_runs: int = 0,
    monte_carlo_limit: float = 0.02,
    monte_carlo_model: str = "single-pole",
    seed: int | None = 0,
    ltspice: bool = False,
    bias_threshold: float = 1e-3,
    progress: object = None,
    mc_progress: Callable[[int], None] | None = None,
) -> Realization:
    """Synthesize, build the decks and (optionally) verify the analog realization of ``model``.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    spec : SynthesisSpec, optional
        Topology, E-series, impedance level, delay order/target.
    opamp : str or OpAmpSpec
        ``"TL072"``, ``"OPA2277"``, ``"LM358"`` or datasheet figures.
    opamp_model : {"boyle", "single-pole", "ideal"}
    recording_t, recording_u : array_like, optional
        The input (uniform t, s); default :func:`default_input` (a unit step).
    input_label : str
        Where the input came from (for the summary).
    runner : SpiceRunner, optional
        Default :class:`~pilotmodel.circuits.ngspice.NgspiceRunner`.
    spice : bool
        Run the transient (and AC) in SPICE and compare.
    ac, laplace : bool
        Also the AC sweep; also the Laplace-source (s_xfer + exact delay) deck.
    monte_carlo_runs : int
        0 for none; >= 200 recommended.
    monte_carlo_limit : float
        Yield limit on the NRMSE (fraction of range).
    monte_carlo_model : str
        Op-amp model of the Monte Carlo runs (default single-pole, see :func:`monte_carlo`).
    seed : int or None
    ltspice : bool
        Also build an LTspice-compatible netlist.
    bias_threshold : float
        DC error (V) above which the bias-current check warns (PilotModelWarning).
    progress : object, optional
        Anything with ``stage(text)`` (the CLI's Progress).
    mc_progress : callable, optional
        Called with the number of Monte Carlo runs finished, after each chunk.

    Returns
    -------
    Realization

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> r = realize(m, SynthesisSpec(delay_order=2), spice=False)
    >>> r.design.n_opamps, r.summary()["spice"] is None
    (6, True)
    """
    spec = spec or SynthesisSpec()
    ops = opamp if isinstance(opamp, OpAmpSpec) else get_opamp(opamp)
    if opamp_model not in MODEL_KINDS:
        raise ParameterError(f"opamp_model must be one of {', '.join(MODEL_KINDS)}, got {opamp_model!r}")
    c = model.to_coeffs()

    def stage(text: str) -> None:
        fn = getattr(progress, "stage", None)
        if callable(fn):
            fn(text)

    if recording_t is None or recording_u is None:
        t, u = default_input(c)
        label = input_label or "default: unit step at 0.5 s"
    else:
        t = np.array(frozen_array("recording t", recording_t))
        u = np.array(frozen_array("recording u", recording_u))
        if t.shape != u.shape:
            raise ParameterError(f"recording t and u must have the same length, got {t.size} and {u.size}")
        uniform_step(t, name="recording time")
        label = input_label or "recording"
    stage("choosing the delay approximation")
    choice = choose_delay(
        c, order=spec.delay_order, target=spec.delay_error, kind=spec.delay_kind, recording_t=t, recording_u=u
    )
    stage(
        f"synthesizing ({spec.topology}, delay {choice.approximation.kind} "
        f"order {choice.approximation.order})"
    )
    design = synthesize(c, spec, delay=choice.approximation)
    real = realized(design)
    sens = sensitivity(design)
    bias = bias_check(design, ops, threshold=bias_threshold)
    notes: list[str] = []
    for b in bias:
        if b.warn:
            msg = (
                f"{b.opamp} ({b.stage}): input bias current {ops.ib:g} A x "
                f"{max(b.r_plus, b.r_minus):.3g} ohm "
                f"gives about {b.error_v * 1e3:.3g} mV DC error (threshold {bias_threshold * 1e3:g} mV); "
                "use a FET-input op-amp or lower impedances"
            )
            notes.append(msg)
            warnings.warn(msg, PilotModelWarning, stacklevel=2)
    comparison = _compare(c, spec, design)
    tran = tran_settings(t)
    deck = design_deck(
        design,
        opamp=ops,
        model_kind=opamp_model,
        t=t,
        u=u,
        tran=tran,
        ac=(1e-3, 100.0) if ac else None,
        title=f"pilotmodel {design.topology} realization, {ops.name}",
    )
    extra: list[Deck] = []
    ldeck = laplace_deck(design, t=t, u=u, tran=tran) if laplace else None
    if ldeck is not None:
        extra.append(ldeck)
    if ltspice:
        extra.append(ltspice_netlist(design, opamp=ops, model_kind=opamp_model, t=t, u=u, tran=tran))
    ver = lap = mc = None
    if spice or monte_carlo_runs:
        runner = runner or NgspiceRunner()
    if spice:
        assert runner is not None
        stage(f"ngspice transient{' + AC' if ac else ''} ({ops.name} {opamp_model} model)")
        ver = verify_spice(design, t, u, runner=runner, opamp=ops, model_kind=opamp_model, ac=ac, deck=deck)
        if ldeck is not None:
            stage("ngspice Laplace-source realization (s_xfer + exact line delay)")
            lap = _laplace(design, t, u, runner, ldeck)
    if monte_carlo_runs:
        stage(
            f"Monte Carlo: {monte_carlo_runs} runs (R {spec.resistor_tolerance:.0%}, "
            f"C {spec.capacitor_tolerance:.0%}, {monte_carlo_model} op-amps)"
        )
        mc = monte_carlo(
            design,
            t,
            u,
            n=int(monte_carlo_runs),
            seed=seed,
            limit=monte_carlo_limit,
            runner=runner if spice else None,
            opamp=ops,
            model_kind=monte_carlo_model,
            progress=mc_progress,
        )
    return Realization(
        design=design,
        opamp=ops,
        opamp_model=opamp_model,
        delay=choice,
        realized=real,
        sensitivity=sens,
        bias=bias,
        comparison=comparison,
        deck=deck,
        extra_decks=tuple(extra),
        t=t,
        u=u,
        input_label=label,
        spice=ver,
        laplace=lap,
        monte_carlo=mc,
        warnings=tuple(notes),
        delay_table=delay_error_table(
            c, orders=tuple(range(1, 9)), kind=spec.delay_kind, recording_t=t, recording_u=u
        )
        if c.tau > 0
        else (),
    )
