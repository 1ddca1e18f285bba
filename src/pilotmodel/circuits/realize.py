"""The high-level entry point: model -> synthesized circuit -> SPICE verification -> Realization.

:func:`realize` takes the model and three option values (:class:`SynthesisSpec`,
:class:`VerificationSpec`, :class:`MonteCarloSpec`), the op-amp as an :class:`OpAmpModel`
and the input as a :class:`~pilotmodel.signals.Recording`, and returns a
:class:`Realization`.  It refuses, with the bound named, what cannot be simulated in
bounded time and memory (a transient of more than :data:`MAX_TRANSIENT_POINTS` points), and
treats a delay within rounding of zero (below :data:`pilotmodel.allpass.TAU_NEGLIGIBLE`) as zero.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._display import html_block, html_table, one_line
from ..allpass import TAU_NEGLIGIBLE, check_delay
from ..delay import DelayChoice, DelayErrorRow, choose_delay, delay_error_table
from ..errors import ParameterError, PilotModelWarning, RealizabilityError
from ..model import PilotCoeffs, TransferModel
from ..progress import Progress, as_progress
from ..signals import Provenance, Recording
from .analysis import BiasCheck, Realized, Sensitivity, bias_check, realized, sensitivity
from .comparison import TopologyComparison, compare_topologies
from .design import Design
from .eseries import format_value
from .montecarlo import MonteCarlo
from .montecarlo import monte_carlo as run_monte_carlo
from .ngspice import NgspiceRunner, SpiceRunner
from .opamps import OpAmpModel
from .references import exact_output, rational_output
from .spec import MonteCarloSpec, SynthesisSpec, VerificationSpec
from .spice import Deck, design_deck, laplace_deck, ltspice_netlist
from .swing import SwingCheck, swing_check
from .synthesis import check_time_scale, synthesize, target_of
from .target import RationalModel, as_rational
from .verify import SPICE_MAX_STEP, SpiceVerification, nrmse, parse_wrdata, tran_settings, verify_spice

__all__ = [
    "MAX_INPUT_VOLTS",
    "MAX_TRANSIENT_POINTS",
    "Decks",
    "DesignAnalysis",
    "LaplaceCheck",
    "Realization",
    "SpiceChecks",
    "Stimulus",
    "default_input",
    "realize",
    "without_negligible_delay",
]

#: Largest transient (points of the ngspice output grid, one per input sample or finer) that
#: :func:`realize` builds and simulates: about a minute of ngspice with macromodels and a few
#: hundred MB of memory.  Longer inputs are refused, naming this bound.
MAX_TRANSIENT_POINTS = 1_000_000
#: Largest input amplitude, as a multiple of the op-amp supply: a larger input only clips.
MAX_INPUT_VOLTS = 100.0
def without_negligible_delay(c: PilotCoeffs | RationalModel) -> PilotCoeffs | RationalModel:
    """``c`` with tau = 0 when the delay is below :data:`pilotmodel.allpass.TAU_NEGLIGIBLE`.

    Every rational approximation of such a delay is the identity, so the circuit has no
    all-pass section, and the decks hold no delay line (an ngspice line of 1e-30 s would
    only shrink its time step).

    Examples
    --------
    >>> import dataclasses
    >>> c = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=1e-30)
    >>> without_negligible_delay(c).tau, without_negligible_delay(dataclasses.replace(c, tau=0.1)).tau
    (0.0, 0.1)
    """
    return dataclasses.replace(c, tau=0.0) if 0.0 < c.tau < TAU_NEGLIGIBLE else c


def _check_points(duration: float, dt: float, what: str) -> None:
    m = max(1, math.ceil(dt / SPICE_MAX_STEP - 1e-9)) if dt > 0 else 1
    points = duration / dt * m + 1 if dt > 0 else math.inf
    if not (math.isfinite(points) and points <= MAX_TRANSIENT_POINTS):
        step = dt / m
        raise RealizabilityError(
            f"{what} needs a transient of {points:.3g} points ({duration:.3g} s on a "
            f"{step * 1e3:.3g} ms grid): more than the {MAX_TRANSIENT_POINTS:,} points realize "
            "simulates in bounded time and memory"
        )


def default_input(model: TransferModel, *, dt: float = 0.01) -> Recording:
    """The default test input: a unit step at 0.5 s (one-sample ramp), long enough to settle.

    Duration max(10 s, 0.5 + tau + 8 T_slow), rounded up to a whole second.

    Parameters
    ----------
    model : TransferModel
    dt : float
        Sampling step, s.

    Returns
    -------
    Recording
        ``u`` the step, ``y`` zeros, provenance notes saying what it is.

    Raises
    ------
    RealizabilityError
        When the duration needs more than :data:`MAX_TRANSIENT_POINTS` transient points
        (a delay or time constant too long to simulate in bounded time and memory).

    Examples
    --------
    >>> rec = default_input(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667))
    >>> rec.duration, rec.dt, float(rec.u[49]), float(rec.u[50])
    (10.0, 0.01, 0.0, 1.0)
    """
    c = as_rational(model)
    slow = float(np.min(np.abs(c.poles().real)))
    t_span = max(10.0, 0.5 + c.tau + 8.0 / slow) if slow > 0 else math.inf
    _check_points(t_span, dt, f"the default step input for tau = {c.tau:g} s and a slowest time constant of "
                              f"{1.0 / slow if slow > 0 else math.inf:.3g} s")
    t_end = math.ceil(t_span)
    t = np.round(np.arange(0.0, t_end + dt / 2, dt), 12)
    u = (t >= 0.5 - 1e-12).astype(float)
    return Recording(t=t, u=u, y=np.zeros_like(t),
                     provenance=Provenance(notes=("default: unit step at 0.5 s",)))


@dataclass(frozen=True, kw_only=True, slots=True)
class LaplaceCheck:
    """The paper's Laplace-source realization in ngspice (s_xfer + exact line delay).

    Attributes
    ----------
    nrmse_exact_delay : float
        s_xfer F plus a lossless line against the exact model (fraction of range).
    nrmse_rational_delay : float
        s_xfer F and s_xfer P against the model with the same rational delay.
    deck : Deck

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, realize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> rz = realize(p, SynthesisSpec(delay_order=2))               # runs ngspice
    >>> lap = rz.checks.laplace
    >>> isinstance(lap, LaplaceCheck), lap.nrmse_exact_delay < 0.01   # s_xfer + a lossless line
    (True, True)
    """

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
class Stimulus:
    """The input a realization was built for and verified on.

    Attributes
    ----------
    recording : Recording
        ``u`` on uniform ``t``.
    label : str
        Where it came from (``"default: unit step at 0.5 s"``, a file and column).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.signals import Recording
    >>> t = np.arange(0.0, 1.0, 0.5)
    >>> Stimulus(recording=Recording(t=t, u=t, y=t), label="ramp").to_dict()
    {'source': 'ramp', 'n_samples': 2, 'dt': 0.5, 'duration': 0.5}
    """

    recording: Recording
    label: str

    def to_dict(self) -> dict[str, object]:
        """The ``input`` block of summary.json."""
        t = self.recording.t
        return {"source": self.label, "n_samples": int(t.size), "dt": float(t[1] - t[0]),
                "duration": float(t[-1] - t[0])}


@dataclass(frozen=True, kw_only=True, slots=True)
class DesignAnalysis:
    """What is known of a design without running SPICE.

    Attributes
    ----------
    delay : DelayChoice
        The rational delay, why that order, and its error row.
    delay_table : tuple of DelayErrorRow
        Error figures (phase at 1, 2, 5 rad/s; step and input max/RMS) of orders 1..8 of the
        chosen kind, for comparison (empty without a delay).
    realized : Realized
        Realized coefficients, poles, gains, delay and their deviation from the target.
    sensitivity : Sensitivity
    bias : tuple of BiasCheck
    comparison : TopologyComparison
        Every topology that builds the model, side by side.
    swing : SwingCheck
        Every op-amp's peak output on the input against its swing, and the noise gains.

    Examples
    --------
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> a = realize(m, SynthesisSpec(delay_order=2), verification=VerificationSpec(spice=False)).analysis
    >>> a.delay.approximation.order, len(a.delay_table), a.swing.within
    (2, 8, True)
    """

    delay: DelayChoice
    delay_table: tuple[DelayErrorRow, ...]
    realized: Realized
    sensitivity: Sensitivity
    bias: tuple[BiasCheck, ...]
    comparison: TopologyComparison
    swing: SwingCheck


@dataclass(frozen=True, kw_only=True, slots=True)
class Decks:
    """The SPICE decks of a realization.

    Attributes
    ----------
    circuit : Deck
        ``circuit.cir`` (runs as it is with ``ngspice -b`` in its folder).
    extra : tuple of Deck
        ``laplace.cir`` (s_xfer + exact delay) and, on request, the LTspice netlist.

    Examples
    --------
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> r = realize(m, SynthesisSpec(delay_order=2), verification=VerificationSpec(spice=False))
    >>> [d.name for d in r.decks.all]
    ['circuit.cir', 'laplace.cir']
    """

    circuit: Deck
    extra: tuple[Deck, ...] = ()

    @property
    def all(self) -> tuple[Deck, ...]:
        """Every deck, ``circuit`` first."""
        return (self.circuit, *self.extra)


@dataclass(frozen=True, kw_only=True, slots=True)
class SpiceChecks:
    """What the simulations found (each None when it was not run).

    Attributes
    ----------
    spice : SpiceVerification or None
        The circuit in ngspice against the exact and the rational-delay model.
    laplace : LaplaceCheck or None
        The paper's Laplace-source realization in ngspice.
    monte_carlo : MonteCarlo or None
        The part tolerances drawn, analytic and (with SPICE) in ngspice.

    Examples
    --------
    >>> SpiceChecks().to_dict()
    {'spice': None, 'laplace': None, 'monte_carlo': None}
    """

    spice: SpiceVerification | None = None
    laplace: LaplaceCheck | None = None
    monte_carlo: MonteCarlo | None = None

    def to_dict(self) -> dict[str, object]:
        """The ``spice``, ``laplace`` and ``monte_carlo`` blocks of summary.json."""
        return {
            "spice": self.spice.to_dict() if self.spice is not None else None,
            "laplace": self.laplace.to_dict() if self.laplace is not None else None,
            "monte_carlo": self.monte_carlo.to_dict() if self.monte_carlo is not None else None,
        }


@dataclass(frozen=True, kw_only=True, slots=True)
class Realization:
    """Everything about one analog realization of a pilot model, as a few typed values.

    Attributes
    ----------
    design : Design
        Stages and parts with their standard values.
    opamp : OpAmpModel
        The op-amp part and its model in the decks (``opamp.kind``: boyle, single-pole, ideal).
    stimulus : Stimulus
        The input used and where it came from.
    analysis : DesignAnalysis
        Delay choice, realized coefficients, sensitivity, bias, topology comparison, levels.
    decks : Decks
        The SPICE decks.
    checks : SpiceChecks
        The ngspice verification, Laplace-source check and Monte Carlo, where run.
    warnings : tuple of str

    Examples
    --------
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> r = realize(m, SynthesisSpec(delay_order=2), verification=VerificationSpec(spice=False))
    >>> r.opamp.name, r.opamp.kind, r.bom_rows()[1]["reference"], r.t.size
    ('TL072', 'boyle', 'R1', 1001)
    >>> r.checks.spice is None, r.analysis.realized.response_deviation < 0.01
    (True, True)
    """

    design: Design
    opamp: OpAmpModel
    stimulus: Stimulus
    analysis: DesignAnalysis
    decks: Decks
    checks: SpiceChecks = SpiceChecks()
    warnings: tuple[str, ...] = ()

    def _figures(self) -> list[tuple[str, object]]:
        d, a = self.design, self.analysis.delay.approximation
        sw = self.analysis.swing
        rows: list[tuple[str, object]] = [
            ("topology", d.topology), ("op-amps", f"{d.n_opamps} x {self.opamp.name} ({self.opamp.kind})"),
            ("parts", len(d.parts)), ("delay", f"{a.kind} order {a.order}, tau = {a.tau:.5g} s"),
            ("response deviation", f"{self.analysis.realized.response_deviation:.3%}"),
            ("input", self.stimulus.label),
            ("largest op-amp output", f"{sw.worst.peak:.3g} V ({sw.worst.ref}, {sw.worst.ratio:.0%} of "
                                      f"{sw.worst.swing:g} V swing)")]
        spice = self.checks.spice
        if spice is not None:
            rows += [("ngspice NRMSE vs rational", f"{spice.nrmse_vs_rational:.3%}"),
                     ("ngspice NRMSE vs exact delay", f"{spice.nrmse_vs_exact:.3%}")]
        if self.checks.monte_carlo is not None:
            mc = self.checks.monte_carlo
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

    @property
    def t(self) -> NDArray[np.float64]:
        """Times of the input, s."""
        return self.stimulus.recording.t

    @property
    def u(self) -> NDArray[np.float64]:
        """The input samples."""
        return self.stimulus.recording.u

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

    def _swing_dict(self) -> dict[str, object]:
        """The levels on the input: predicted (ideal op-amps) and, with SPICE, measured by ngspice."""
        out = self.analysis.swing.to_dict()
        spice = self.checks.spice
        if spice is not None and spice.opamp_peaks:
            measured = dict(spice.opamp_peaks)
            rows = out["opamps"]
            assert isinstance(rows, list)
            for row in rows:
                row["spice_peak_v"] = measured.get(str(row["node"]))
        return out

    def summary(self) -> dict[str, object]:
        """The summary.json content: target, design, realized figures and every error figure."""
        d = self.design
        c = d.target
        an = self.analysis
        target: dict[str, object]
        if isinstance(c, PilotCoeffs):
            try:
                params: dict[str, float] | None = c.to_params().to_dict()
            except ValueError:
                params = None
            target = {"coefficients": c.to_dict(), "params": params, "has_real_poles": c.has_real_poles}
        else:
            poles = c.poles()
            target = {"coefficients": c.to_dict(), "params": None,
                      "has_real_poles": bool(np.all(np.abs(poles.imag) <= 1e-9 * np.abs(poles)))}
        part = self.opamp.part
        out: dict[str, object] = {
            "target": target,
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
                "model": self.opamp.kind,
                "gbw_hz": part.gbw_hz if part else None,
                "slew_v_per_us": part.slew_v_per_us if part else None,
                "a0": part.a0 if part else None,
                "ib": part.ib if part else None,
                "ios": part.ios if part else None,
                "rout": part.rout if part else None,
                "supply": part.supply if part else None,
                "source": part.source if part else None,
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
            "delay": {**an.delay.to_dict(), "orders": [r.to_dict() for r in an.delay_table]},
            "realized": an.realized.to_dict(),
            "sensitivity": an.sensitivity.to_dict(),
            "comparison": an.comparison.to_dict(),
            "bias_check": [b.to_dict() for b in an.bias],
            "swing": self._swing_dict(),
            "input": self.stimulus.to_dict(),
            **self.checks.to_dict(),
            "notes": list(d.notes),
            "warnings": list(self.warnings),
        }
        return out


def _laplace(design: Design, rec: Recording, runner: SpiceRunner, deck: Deck) -> LaplaceCheck:
    run = runner.run(deck)
    tab = parse_wrdata(run.outputs["laplace.txt"], what="laplace.txt")
    t, u = rec.t, rec.u
    tran = tran_settings(t)
    n = round(tran.tstop / tran.tstep) + 1
    grid = np.arange(n) * tran.tstep
    ug = np.interp(grid, t - t[0], u)
    ye = np.interp(grid, tab[:, 0], tab[:, 2])
    yr = np.interp(grid, tab[:, 0], tab[:, 3])
    return LaplaceCheck(
        nrmse_exact_delay=nrmse(ye, exact_output(design, grid, ug)),
        nrmse_rational_delay=nrmse(yr, rational_output(design, grid, ug)),
        deck=deck,
    )


def _check_input(rec: Recording, opamp: OpAmpModel) -> None:
    _check_points(rec.duration, rec.dt, f"the input ({rec.n_samples} samples at {rec.dt:g} s)")
    supply = opamp.part.supply if opamp.part is not None else 15.0
    peak = float(np.max(np.abs(rec.u)))
    if peak > MAX_INPUT_VOLTS * supply:
        raise ParameterError(
            f"input amplitude max |u| = {peak:.3g} is more than {MAX_INPUT_VOLTS:g} x the op-amp supply "
            f"({supply:g} V): the circuit would only clip; scale the input to volts"
        )


def realize(
    model: TransferModel,
    spec: SynthesisSpec | None = None,
    *,
    opamp: OpAmpModel | str = "TL072",
    recording: Recording | None = None,
    input_label: str = "",
    verification: VerificationSpec | None = None,
    monte_carlo: MonteCarloSpec | None = None,
    runner: SpiceRunner | None = None,
    progress: Progress | None = None,
) -> Realization:
    """Synthesize, build the decks and (optionally) verify the analog realization of ``model``.

    Parameters
    ----------
    model : PilotParams, PilotCoeffs or a TransferModel of that form
    spec : SynthesisSpec, optional
        Topology, E-series, impedance level, delay order/target.
    opamp : OpAmpModel or str
        The op-amp and its model in the decks; a name (``"TL072"``, ``"OPA2277"``,
        ``"LM358"``) means its Boyle-type macromodel.
    recording : Recording, optional
        The input (``u`` on uniform ``t``); default :func:`default_input` (a unit step).
    input_label : str
        Where the input came from (for the summary).
    verification : VerificationSpec, optional
        SPICE transient, AC sweep, Laplace-source deck, LTspice netlist, bias threshold
        (default ``VerificationSpec()``: all but the LTspice netlist).
    monte_carlo : MonteCarloSpec, optional
        The Monte Carlo over the part tolerances; None for none.  Its SPICE runs happen with
        ``verification.spice``; without, only the analytic runs.
    runner : SpiceRunner, optional
        Default :class:`~pilotmodel.circuits.ngspice.NgspiceRunner`.
    progress : Progress, optional
        Called as ``progress(step, None, what)`` at each step and
        ``progress(runs, total, "monte carlo")`` during the Monte Carlo.

    Returns
    -------
    Realization

    Raises
    ------
    RealizabilityError
        A model the topologies cannot build, no part values, or an input (default or given)
        longer than :data:`MAX_TRANSIENT_POINTS` transient points.
    ParameterError
        An input larger than :data:`MAX_INPUT_VOLTS` times the op-amp supply.

    Examples
    --------
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> r = realize(m, SynthesisSpec(delay_order=2), verification=VerificationSpec(spice=False))
    >>> r.design.n_opamps, r.summary()["spice"] is None, r.summary()["swing"]["within_swing"]
    (6, True, True)
    """
    spec = spec or SynthesisSpec()
    check = verification or VerificationSpec()
    ops = opamp if isinstance(opamp, OpAmpModel) else OpAmpModel.named(opamp)
    report = as_progress(progress)
    c = without_negligible_delay(target_of(model, spec))
    check_time_scale(c, spec)
    check_delay(c.tau)  # every check before the first progress line, so an error is one line
    step = 0

    def stage(text: str) -> None:
        nonlocal step
        step += 1
        report(step, None, text)

    if recording is None:
        rec = default_input(c)
        label = input_label or "default: unit step at 0.5 s"
    else:
        if not isinstance(recording, Recording):
            raise ParameterError(f"recording must be a Recording, got {type(recording).__name__}")
        rec = recording
        label = input_label or "recording"
    _check_input(rec, ops)
    t, u = rec.t, rec.u
    stage("choosing the delay approximation")
    choice = choose_delay(
        c, order=spec.delay_order, target=spec.delay_error, kind=spec.delay_kind, recording=rec
    )
    stage(
        f"synthesizing ({spec.topology}, delay {choice.approximation.kind} "
        f"order {choice.approximation.order})"
    )
    design = synthesize(c, spec, delay=choice.approximation, drive=rec)
    real = realized(design)
    sens = sensitivity(design)
    bias = bias_check(design, ops.part, threshold=check.bias_threshold)
    notes: list[str] = []
    for b in bias:
        if b.warn and ops.part is not None:
            msg = (
                f"{b.opamp} ({b.stage}): input bias current {ops.part.ib:g} A x "
                f"{max(b.r_plus, b.r_minus):.3g} ohm "
                f"gives about {b.error_v * 1e3:.3g} mV DC error "
                f"(threshold {check.bias_threshold * 1e3:g} mV); use a FET-input op-amp or lower impedances"
            )
            notes.append(msg)
            warnings.warn(msg, PilotModelWarning, stacklevel=2)
    comparison = compare_topologies(c, spec, design)  # the topologies that build this model
    swing = ops.part.supply - ops.part.headroom if ops.part is not None else 13.5
    levels = swing_check(design, t, u, swing=swing)
    for row in levels.rows:
        if row.ratio > 1.0:
            msg = (f"{row.ref} ({row.stage}) would reach {row.peak:.3g} V on this input, beyond its "
                   f"{row.swing:g} V swing: scale the input down")
            notes.append(msg)
            warnings.warn(msg, PilotModelWarning, stacklevel=2)
    tran = tran_settings(t)
    deck = design_deck(
        design,
        opamp=ops,
        t=t,
        u=u,
        tran=tran,
        ac=(1e-3, 100.0) if check.ac else None,
        title=f"pilotmodel {design.topology} realization, {ops.name}",
        probe_opamps=True,
    )
    extra: list[Deck] = []
    ldeck = laplace_deck(design, t=t, u=u, tran=tran) if check.laplace else None
    if ldeck is not None:
        extra.append(ldeck)
    if check.ltspice:
        extra.append(ltspice_netlist(design, opamp=ops, t=t, u=u, tran=tran))
    ver = lap = mc = None
    if check.spice or monte_carlo is not None:
        runner = runner or NgspiceRunner()
    if check.spice:
        assert runner is not None
        stage(f"ngspice transient{' + AC' if check.ac else ''} ({ops.name} {ops.kind} model)")
        ver = verify_spice(design, t, u, runner=runner, opamp=ops, ac=check.ac, deck=deck)
        if ldeck is not None:
            stage("ngspice Laplace-source realization (s_xfer + exact line delay)")
            lap = _laplace(design, rec, runner, ldeck)
    if monte_carlo is not None:
        stage(
            f"Monte Carlo: {monte_carlo.runs} runs (R {spec.resistor_tolerance:.0%}, "
            f"C {spec.capacitor_tolerance:.0%}, {monte_carlo.opamp_kind} op-amps)"
        )
        mc = run_monte_carlo(
            design,
            t,
            u,
            runner=runner if check.spice else None,
            opamp=ops.part,
            spec=monte_carlo,
            progress=report,
        )
    return Realization(
        design=design,
        opamp=ops,
        stimulus=Stimulus(recording=rec, label=label),
        analysis=DesignAnalysis(
            delay=choice,
            delay_table=delay_error_table(
                c, orders=tuple(range(1, 9)), kind=spec.delay_kind, recording=rec
            )
            if c.tau > 0
            else (),
            realized=real,
            sensitivity=sens,
            bias=bias,
            comparison=comparison,
            swing=levels,
        ),
        decks=Decks(circuit=deck, extra=tuple(extra)),
        checks=SpiceChecks(spice=ver, laplace=lap, monte_carlo=mc),
        warnings=tuple(notes),
    )
