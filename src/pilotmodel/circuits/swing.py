"""Signal levels: every op-amp's output on the circuit's input, against its output swing.

:func:`node_signals` simulates the design stage by stage (ideal op-amps, each stage's closed-form
transfer from :mod:`pilotmodel.circuits.stages` on the signals of the nodes it reads, from the
steady state of the first sample, as ngspice's operating point; the input is piecewise linear
between its samples, and each stage reads the previous stage's output as piecewise linear on a
grid :data:`REFINE` times finer, which puts the levels within about 0.05 % of the output's peak
at a 20 ms step), so every op-amp output is
known, the ones inside a stage included.  :func:`swing_check` gives each op-amp's peak |v|
against the swing of the part (rails minus headroom) and its noise gain (1 + Rf/(Ri1 || Ri2
|| ...) for the summing op-amps: the gain that the op-amp's own input noise sees).

Examples
--------
>>> import numpy as np
>>> from pilotmodel.circuits import SynthesisSpec, synthesize
>>> from pilotmodel.model import PilotCoeffs
>>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
...                SynthesisSpec(delay_order=2))
>>> t = np.arange(0.0, 10.0, 0.01)
>>> sw = swing_check(d, t, (t >= 0.5).astype(float), swing=13.5)
>>> len(sw.rows) == d.n_opamps, sw.within, round(sw.rows[-1].peak, 2)   # the output's peak
(True, True, 1.04)
>>> [(r.ref, round(r.peak, 2), r.noise_gain) for r in sw.rows][3:5]      # the summer, the all-pass's BP
[('U4', 1.07, 2.0), ('U5', 1.27, None)]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .design import Design
from .references import transfer_output
from .stages import Rational, Stage, internal_transfer, stage_transfer

__all__ = [
    "MAX_SWING_SAMPLES",
    "REFINE",
    "OpAmpLevel",
    "SwingCheck",
    "decimated",
    "node_signals",
    "noise_gain",
    "stage_signals",
    "swing_check",
]

#: Samples of the input used for the levels (a longer input is decimated to about this many).
MAX_SWING_SAMPLES = 5_000
#: Sub-steps per input sample of the stage-by-stage simulation (each stage reads the previous
#: stage's output as piecewise linear between sub-steps).
REFINE = 4


def _simulate(terms: list[Rational], inputs: list[NDArray[np.float64]], t: NDArray[np.float64]
              ) -> NDArray[np.float64]:
    y = np.zeros_like(t)
    for (num, den), x in zip(terms, inputs, strict=True):
        if num.size == 1 and den.size == 1:
            y = y + float(num[0] / den[0]) * x
        else:
            y = y + transfer_output((num, den), t, x)
    return y


def stage_signals(stages: tuple[Stage, ...], source: str, t: ArrayLike, u: ArrayLike
                  ) -> dict[str, NDArray[np.float64]]:
    """The signal of every node ``stages`` drive (op-amp outputs inside stages too) when ``source`` is u(t).

    Internal op-amp outputs are keyed by their circuit node (``ap1_bp``).  Ideal op-amps.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.sections.summing import summer
    >>> t = np.arange(0.0, 1.0, 0.1)
    >>> sig = stage_signals((summer(SynthesisSpec(), "s", ("a",), 2.0, "b", "x2"),), "a", t, np.ones_like(t))
    >>> float(sig["b"][-1])
    -2.0
    """
    t0 = np.asarray(t, dtype=np.float64)
    t0 = t0 - t0[0]
    u0 = np.asarray(u, dtype=np.float64)
    k = REFINE
    tt = np.linspace(0.0, float(t0[-1]), (t0.size - 1) * k + 1)
    sig: dict[str, NDArray[np.float64]] = {source: np.interp(tt, t0, u0)}  # the input, piecewise linear
    for st in stages:
        xs = [sig[n] for n in st.inputs]
        for port, terms in stage_transfer(st).items():
            sig[st.outputs[port]] = _simulate(terms, xs, tt)
        for local, terms in internal_transfer(st).items():
            sig[st.global_node(local)] = _simulate(terms, xs, tt)
    return {n: y[::k] for n, y in sig.items()}


def node_signals(design: Design, t: ArrayLike, u: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """Every driven node's signal of ``design`` (stage and inside-stage op-amp outputs) on ``u(t)``."""
    return stage_signals(design.stages, design.input_node, t, u)


def noise_gain(stage: Stage, role: str = "U1") -> float | None:
    """DC noise gain of op-amp ``role`` of ``stage`` (1 + R_feedback / R_to_ground-or-source, every source
    grounded); None for an op-amp whose feedback is a capacitor (an integrator, a band-pass).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.sections.summing import summer
    >>> noise_gain(summer(SynthesisSpec(), "sum", ("a", "b"), 1.0, "f", "two inputs"))
    3.0
    """
    v = stage.values()
    for k in [k for k in v if k.endswith("_2") and k[:-2] in v]:
        v[k[:-2]] += v.pop(k)
    kind = stage.kind
    if kind in ("buffer", "sk_lp"):
        return 1.0
    if kind in ("summer", "inverter", "diff_amp"):
        return 1.0 + v["Rf"] * sum(1.0 / x for k, x in v.items() if k.startswith(("Ri", "Rn")) or k == "Rg")
    if kind == "leadlag":
        return 1.0 + v["R2"] / v["R1"]
    if kind == "allpass1":
        return 1.0 + v["Rf"] / v["Ri"]
    if kind == "allpass2" and role == "U2":
        return 1.0 + v["Rf"] * (1.0 / v["Ra"] + 1.0 / v["Rb"])
    if kind == "tow_thomas" and role == "U1":
        return 1.0 + v["R2"] * (1.0 / v["R1"] + 1.0 / v["R4"])
    if kind == "tow_thomas" and role == "U3":
        return 1.0 + v["R6"] / v["R5"]
    return None


@dataclass(frozen=True, kw_only=True, slots=True)
class OpAmpLevel:
    """One op-amp's output level on the input.

    Attributes
    ----------
    ref, stage, node : str
        The op-amp's reference (``U3``), its stage and its output node.
    peak : float
        max |v| of its output, V (ideal op-amps, from the steady state of the first sample).
    swing : float
        The part's output swing, V (rails minus headroom).
    noise_gain : float or None
        Its DC noise gain where the stage is a summing one (None otherwise).

    Examples
    --------
    >>> row = OpAmpLevel(ref="U4", stage="sum", node="f", peak=1.07, swing=13.5, noise_gain=2.0)
    >>> round(row.ratio, 4), row.to_dict()["peak_over_swing"] == row.ratio
    (0.0793, True)
    """

    ref: str
    stage: str
    node: str
    peak: float
    swing: float
    noise_gain: float | None = None

    @property
    def ratio(self) -> float:
        """peak / swing (above 1: the op-amp clips)."""
        return self.peak / self.swing if self.swing > 0 else math.inf

    def to_dict(self) -> dict[str, object]:
        """JSON form."""
        return {"ref": self.ref, "stage": self.stage, "node": self.node, "peak_v": self.peak,
                "swing_v": self.swing, "peak_over_swing": self.ratio, "noise_gain": self.noise_gain}


@dataclass(frozen=True, kw_only=True, slots=True)
class SwingCheck:
    """Every op-amp's peak output against its swing, and the largest noise gain.

    Attributes
    ----------
    rows : tuple of OpAmpLevel
        One per op-amp, in part order.
    input_peak : float
        max |u| of the input.

    Examples
    --------
    >>> rows = (OpAmpLevel(ref="U1", stage="buf", node="buf", peak=1.0, swing=13.5, noise_gain=1.0),
    ...         OpAmpLevel(ref="U2", stage="sum", node="f", peak=20.0, swing=13.5, noise_gain=3.0))
    >>> sw = SwingCheck(rows=rows, input_peak=1.0)
    >>> sw.within, sw.worst.ref, sw.max_noise_gain
    (False, 'U2', 3.0)
    """

    rows: tuple[OpAmpLevel, ...]
    input_peak: float

    @property
    def worst(self) -> OpAmpLevel:
        """The op-amp closest to (or beyond) its swing."""
        return max(self.rows, key=lambda r: r.ratio)

    @property
    def within(self) -> bool:
        """True when every op-amp's peak is inside its swing."""
        return all(r.ratio <= 1.0 for r in self.rows)

    @property
    def max_noise_gain(self) -> float:
        """The largest noise gain among the summing stages (1 when there are none)."""
        return max((r.noise_gain for r in self.rows if r.noise_gain is not None), default=1.0)

    def to_dict(self) -> dict[str, object]:
        """JSON form (the ``swing`` block of summary.json)."""
        w = self.worst
        return {"within_swing": self.within, "input_peak_v": self.input_peak, "max_peak_over_swing": w.ratio,
                "worst_opamp": w.ref, "max_noise_gain": self.max_noise_gain,
                "opamps": [r.to_dict() for r in self.rows]}


def decimated(t: ArrayLike, u: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(t, u)`` with every k-th sample, k the smallest that leaves at most :data:`MAX_SWING_SAMPLES`."""
    t, u = np.asarray(t, dtype=np.float64), np.asarray(u, dtype=np.float64)
    step = max(1, math.ceil(t.size / MAX_SWING_SAMPLES))
    return t[::step], u[::step]


def swing_check(design: Design, t: ArrayLike, u: ArrayLike, *, swing: float) -> SwingCheck:
    """Each op-amp's peak output on ``u(t)`` against ``swing`` (V), with the summers' noise gains.

    An input longer than :data:`MAX_SWING_SAMPLES` samples is decimated (the peaks of the
    slow signals a pilot model passes change by far less than the percent shown).
    """
    tt, uu = decimated(t, u)
    sig = node_signals(design, tt, uu)
    stages = {st.label: st for st in design.stages}
    rows = []
    for p in design.parts:
        if p.kind != "OPAMP":
            continue
        node = p.nodes[2]
        y = sig.get(node)
        peak = float(np.max(np.abs(y))) if y is not None else math.nan
        rows.append(OpAmpLevel(ref=p.ref, stage=p.stage, node=node, peak=peak, swing=float(swing),
                               noise_gain=noise_gain(stages[p.stage], p.role)))
    return SwingCheck(rows=tuple(rows), input_peak=float(np.max(np.abs(uu))))
