"""Synthesis: the pilot model (and its rational delay) as op-amp stages with standard parts.

Two topologies:

``"paper"`` (paper section V): input buffer; Sallen-Key unity-gain low-pass
with the R1a/R1b divider setting the LP gain A4/A2; multiple-feedback
band-pass with unequal capacitors Cb = m Ca (m >= H0/Q^2 - 1), since the
equal-capacitor MFB cannot reach the paper's centre gain 1.1135 at Q = 0.416
(its limit is 2 Q^2 = 0.346); a difference amplifier (the SK output is
non-inverted, the MFB output inverted) or, for mixed signs, an inverting
summer; then the all-pass sections of the delay; an inverter only if the
sign still needs it.

``"state-variable"``: one Tow-Thomas biquad gives the band-pass and low-pass
outputs from one shared pair of integrators, so both terms have the same
poles by construction; an inverting summer adds them.

Component values: for every stage the capacitors are picked from the
capacitor series (all pairs in [c_min, c_max], or one decade from a given
``capacitor``), the resistors are computed from the stage equations and
snapped to the resistor series, and the candidate whose *snapped* values
realize the stage's coefficients most closely, with every resistor in
[r_min, r_max], is kept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..delay import DelayApproximation, choose_delay
from ..errors import ParameterError, RealizabilityError
from ..model import PilotCoeffs, PilotModel
from .designers import (
    _PAIR_THRESHOLD,
    _Choice,
    _pair_array,
    design_allpass1,
    design_mfb_bp,
    design_sk_lp,
    design_tow_thomas,
)
from .eseries import series_values, snap
from .spec import TOPOLOGIES, SynthesisSpec
from .stages import Element, Rational, Stage, chain_transfer

__all__ = ["TOPOLOGIES", "Design", "Part", "SynthesisSpec", "synthesize"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Part:
    """One part of the circuit with its bill-of-materials reference.

    ``ref`` is ``R1``, ``C3``, ``U2``; ``stage`` and ``role`` say where it sits;
    ``nodes`` are circuit nodes; ``value`` is the standard value (Ω, F),
    ``ideal`` the exact one asked for by the design equations.
    """

    ref: str
    kind: str
    stage: str
    role: str
    nodes: tuple[str, ...]
    value: float
    ideal: float
    series: str
    tolerance: float
    dielectric: str


@dataclass(frozen=True, kw_only=True, slots=True)
class Design:
    """A synthesized circuit: the stages, their parts and the target they realize.

    Use :meth:`transfer` for the realized transfer function (ideal op-amps),
    ``parts`` for the bill of materials.
    """

    topology: str
    target: PilotCoeffs
    delay: DelayApproximation
    stages: tuple[Stage, ...]
    parts: tuple[Part, ...]
    spec: SynthesisSpec
    notes: tuple[str, ...] = ()
    filter_node: str = "f"
    input_node: str = "in"
    output_node: str = "out"
    _refs: Mapping[tuple[str, str], str] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_opamps(self) -> int:
        """Number of op-amps."""
        return sum(st.n_opamps for st in self.stages)

    def transfer(self, values: Mapping[str, float] | None = None, *, upto: str | None = None) -> Rational:
        """Realized transfer function from the input to ``upto`` (default the output).

        ``values`` maps part references (``"R3"``) to values overriding the
        chosen ones (Monte Carlo, sensitivity).
        """
        per_stage: dict[str, dict[str, float]] = {}
        if values:
            index = {p.ref: p for p in self.parts}
            for ref, v in values.items():
                if ref not in index:
                    raise ParameterError(f"no part {ref!r} in the design")
                p = index[ref]
                per_stage.setdefault(p.stage, {})[p.role] = float(v)
        return chain_transfer(self.stages, self.input_node, upto or self.output_node, per_stage)

    def target_transfer(self) -> Rational:
        """F(s) P(s) of the target with its rational delay (descending coefficients)."""
        c = self.target
        return (
            np.asarray(np.polymul(c.num, self.delay.num), dtype=np.float64),
            np.asarray(np.polymul(c.den, self.delay.den), dtype=np.float64),
        )


# ----------------------------------------------------------------------------------------------
# assembling the stages
# ----------------------------------------------------------------------------------------------


def _el(
    role: str, nodes: tuple[str, ...], ch: _Choice | None = None, *, value: float | None = None
) -> Element:
    kind = "OPAMP" if role.startswith("U") else role[0]
    if kind == "OPAMP":
        return Element(role=role, kind=kind, nodes=nodes)
    v = value if value is not None else ch.values[role]  # type: ignore[union-attr]
    ideal = value if value is not None else ch.ideal[role]  # type: ignore[union-attr]
    return Element(role=role, kind=kind, nodes=nodes, value=v, ideal=ideal)


def _with_pairs(els: list[Element] | tuple[Element, ...], ch: _Choice) -> tuple[Element, ...]:
    """Split each resistor the design built as a series pair into ``R`` and ``R_2`` (mid node ``Rm``)."""
    out: list[Element] = []
    for e in els:
        second = f"{e.role}_2"
        if e.kind == "R" and second in ch.values:
            mid = f"{e.role}m"
            out.append(Element(role=e.role, kind="R", nodes=(e.nodes[0], mid), value=e.value, ideal=e.ideal))
            out.append(
                Element(
                    role=second,
                    kind="R",
                    nodes=(mid, e.nodes[1]),
                    value=ch.values[second],
                    ideal=ch.ideal[second],
                )
            )
        else:
            out.append(e)
    return tuple(out)


def _buffer(src: str, dst: str) -> Stage:
    return Stage(
        label="buf",
        kind="buffer",
        inputs=(src,),
        outputs={"out": dst},
        elements=(_el("U1", ("in0", "out", "out")),),
        purpose="unity-gain input buffer",
    )


def _sk_stage(ch: _Choice, src: str, dst: str) -> Stage:
    els = [_el("R1a", ("in0", "x"), ch)]
    if "R1b" in ch.values:
        els.append(_el("R1b", ("x", "0"), ch))
    els += [
        _el("R2", ("x", "p"), ch),
        _el("C1", ("x", "out"), ch),
        _el("C2", ("p", "0"), ch),
        _el("U1", ("p", "out", "out")),
    ]
    return Stage(
        label="lp",
        kind="sk_lp",
        inputs=(src,),
        outputs={"out": dst},
        elements=_with_pairs(els, ch),
        purpose="LP2: Sallen-Key low-pass, unity gain, R1a/R1b divider sets A4/A2",
    )


def _mfb_elements(ch: _Choice) -> list[Element]:
    els = [_el("R1", ("in0", "x"), ch)]
    if "R2" in ch.values:
        els.append(_el("R2", ("x", "0"), ch))
    return [
        *els,
        _el("Ca", ("x", "bp"), ch),
        _el("Cb", ("x", "n"), ch),
        _el("R3", ("n", "bp"), ch),
        _el("U1", ("0", "n", "bp")),
    ]


def _mfb_stage(ch: _Choice, src: str, dst: str) -> Stage:
    els = [
        Element(
            role=e.role,
            kind=e.kind,
            nodes=tuple("out" if n == "bp" else n for n in e.nodes),
            value=e.value,
            ideal=e.ideal,
        )
        for e in _mfb_elements(ch)
    ]
    return Stage(
        label="bp",
        kind="mfb_bp",
        inputs=(src,),
        outputs={"out": dst},
        elements=_with_pairs(els, ch),
        purpose="BP2: multiple-feedback band-pass (inverting), Cb = m Ca for the centre gain",
    )


def _allpass2_stage(label: str, ch: _Choice, unit: float, src: str, dst: str) -> Stage:
    els = [
        *_mfb_elements(ch),
        _el("Ra", ("in0", "s"), value=unit),
        _el("Rb", ("bp", "s"), value=unit),
        _el("Rf", ("s", "out"), value=unit),
        _el("U2", ("0", "s", "out")),
    ]
    return Stage(
        label=label,
        kind="allpass2",
        inputs=(src,),
        outputs={"out": dst},
        elements=_with_pairs(els, ch),
        purpose="2nd-order all-pass (delay): MFB band-pass, centre gain 2, + inverting summer",
    )


def _allpass1_stage(label: str, ch: _Choice, unit: float, src: str, dst: str) -> Stage:
    els = (
        _el("R", ("in0", "p"), ch),
        _el("C", ("p", "0"), ch),
        _el("Ri", ("in0", "n"), value=unit),
        _el("Rf", ("n", "out"), value=unit),
        _el("U1", ("p", "n", "out")),
    )
    return Stage(
        label=label,
        kind="allpass1",
        inputs=(src,),
        outputs={"out": dst},
        elements=_with_pairs(els, ch),
        purpose="1st-order all-pass (delay)",
    )


def _inverter(unit: float, src: str, dst: str) -> Stage:
    return Stage(
        label="inv",
        kind="inverter",
        inputs=(src,),
        outputs={"out": dst},
        elements=(
            _el("Ri", ("in0", "n"), value=unit),
            _el("Rf", ("n", "out"), value=unit),
            _el("U1", ("0", "n", "out")),
        ),
        purpose="unity inverter (sign)",
    )


def _gain_pair(spec: SynthesisSpec, gain: float) -> tuple[float, tuple[float, ...]]:
    """Input resistor and the feedback resistor(s) (one part, or a series pair) for ``gain``.

    r_in runs over the series values within a factor 3 of the unit resistor (and the range);
    a ratio of two E-series values is itself on the series' lattice, so when it misses ``gain``
    by more than 0.2 % and ``spec.series_pairs`` is on, the feedback side becomes two series parts.
    """
    u = spec.unit_resistor
    if gain == 1.0:
        return u, (u,)
    lo, hi = max(spec.r_min, u / 3), min(spec.r_max, 3 * u)
    best: tuple[float, float, tuple[float, ...]] = (math.inf, u, (snap(u * gain, spec.series),))
    for r_in in series_values(spec.series, lo, hi):
        r_f = snap(r_in * gain, spec.series)
        err = abs(r_f / r_in / gain - 1.0)
        if err < best[0] - 1e-12:
            best = (err, r_in, (r_f,))
    if spec.series_pairs and best[0] > _PAIR_THRESHOLD:
        a, b = _pair_array(np.array([best[1] * gain]), spec.series)
        if abs((a[0] + b[0]) / (best[1] * gain) - 1.0) < best[0]:
            best = (0.0, best[1], (float(a[0]), float(b[0])))
    return best[1], best[2]


def _feedback(role: str, nodes: tuple[str, str], parts: tuple[float, ...], ideal: float) -> list[Element]:
    if len(parts) == 1:
        return [Element(role=role, kind="R", nodes=nodes, value=parts[0], ideal=ideal)]
    mid = f"{role}m"
    share = ideal * parts[0] / (parts[0] + parts[1])
    return [
        Element(role=role, kind="R", nodes=(nodes[0], mid), value=parts[0], ideal=share),
        Element(role=f"{role}_2", kind="R", nodes=(mid, nodes[1]), value=parts[1], ideal=ideal - share),
    ]


def _diff_amp(spec: SynthesisSpec, plus: str, minus: str, gain: float, dst: str) -> Stage:
    r_in, r_f = _gain_pair(spec, gain)
    els = (
        Element(role="Rp1", kind="R", nodes=("in0", "p"), value=r_in, ideal=r_in),
        *_feedback("Rp2", ("p", "0"), r_f, r_in * gain),
        Element(role="Rn", kind="R", nodes=("in1", "n"), value=r_in, ideal=r_in),
        *_feedback("Rf", ("n", "out"), r_f, r_in * gain),
        _el("U1", ("p", "n", "out")),
    )
    return Stage(
        label="sum",
        kind="diff_amp",
        inputs=(plus, minus),
        outputs={"out": dst},
        elements=els,
        purpose="difference amplifier: LP2 and BP2 summed with signs",
    )


def _summer(
    spec: SynthesisSpec, label: str, inputs: tuple[str, ...], gain: float, dst: str, purpose: str
) -> Stage:
    r_in, r_f = _gain_pair(spec, gain)
    els = [
        Element(role=f"Ri{i}", kind="R", nodes=(f"in{i}", "n"), value=r_in, ideal=r_in)
        for i in range(len(inputs))
    ]
    els += [*_feedback("Rf", ("n", "out"), r_f, r_in * gain), _el("U1", ("0", "n", "out"))]
    return Stage(
        label=label, kind="summer", inputs=inputs, outputs={"out": dst}, elements=tuple(els), purpose=purpose
    )


def _delay_stages(spec: SynthesisSpec, delay: DelayApproximation, src: str) -> tuple[list[Stage], str]:
    stages: list[Stage] = []
    node = src
    for i, sec in enumerate(delay.sections, start=1):
        dst = f"d{i}"
        if len(sec) == 2:
            ch = design_allpass1(spec, p=sec[1])
            stages.append(_allpass1_stage(f"ap{i}", ch, spec.unit_resistor, node, dst))
        else:
            a, b = sec[1], sec[2]
            ch = design_mfb_bp(spec, w2=b, bw=a, b=2.0 * a, what=f"all-pass section {i}")
            stages.append(_allpass2_stage(f"ap{i}", ch, spec.unit_resistor, node, dst))
        node = dst
    return stages, node


def _assign_parts(
    stages: list[Stage], spec: SynthesisSpec
) -> tuple[tuple[Part, ...], dict[tuple[str, str], str]]:
    counters = {"R": 0, "C": 0, "OPAMP": 0}
    parts: list[Part] = []
    refs: dict[tuple[str, str], str] = {}
    for st in stages:
        for e in st.elements:
            counters[e.kind] += 1
            prefix = "U" if e.kind == "OPAMP" else e.kind
            ref = f"{prefix}{counters[e.kind]}"
            refs[(st.label, e.role)] = ref
            nodes = tuple(st.global_node(n) for n in e.nodes)
            if e.kind == "R":
                parts.append(
                    Part(
                        ref=ref,
                        kind="R",
                        stage=st.label,
                        role=e.role,
                        nodes=nodes,
                        value=e.value,
                        ideal=e.ideal,
                        series=spec.series,
                        tolerance=spec.resistor_tolerance,
                        dielectric="",
                    )
                )
            elif e.kind == "C":
                parts.append(
                    Part(
                        ref=ref,
                        kind="C",
                        stage=st.label,
                        role=e.role,
                        nodes=nodes,
                        value=e.value,
                        ideal=e.ideal,
                        series=spec.cap_series,
                        tolerance=spec.capacitor_tolerance,
                        dielectric=spec.dielectric,
                    )
                )
            else:
                parts.append(
                    Part(
                        ref=ref,
                        kind="OPAMP",
                        stage=st.label,
                        role=e.role,
                        nodes=nodes,
                        value=0.0,
                        ideal=0.0,
                        series="",
                        tolerance=0.0,
                        dielectric="",
                    )
                )
    return tuple(parts), refs


def _sign_error(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    tnum: NDArray[np.float64],
    tden: NDArray[np.float64],
    omega: NDArray[np.float64],
) -> float:
    s = 1j * omega
    h = np.polyval(num, s) / np.polyval(den, s)
    ht = np.polyval(tnum, s) / np.polyval(tden, s)
    return float(np.max(np.abs(h - ht)) / np.max(np.abs(ht)))


def synthesize(
    model: PilotModel, spec: SynthesisSpec | None = None, *, delay: DelayApproximation | None = None
) -> Design:
    """Synthesize the op-amp circuit of ``model`` with standard part values.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
        Real or complex poles; A1, A2 > 0.
    spec : SynthesisSpec, optional
    delay : DelayApproximation, optional
        The rational delay to build; default chosen by
        :func:`pilotmodel.delay.choose_delay` from ``spec.delay_order`` / ``spec.delay_error``.

    Returns
    -------
    Design

    Raises
    ------
    RealizabilityError
        When the model is zero (A3 = A4 = 0) or no part values exist.

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> d = synthesize(m, SynthesisSpec(delay_order=2))
    >>> d.n_opamps, [st.label for st in d.stages]
    (6, ['buf', 'lp', 'bp', 'sum', 'ap1'])
    """
    spec = spec or SynthesisSpec()
    c = model.to_coeffs()
    if c.A3 == 0.0 and c.A4 == 0.0:
        raise RealizabilityError("A3 = A4 = 0: the model is identically zero, nothing to realize")
    if delay is None:
        delay = choose_delay(
            c, order=spec.delay_order, target=spec.delay_error, kind=spec.delay_kind
        ).approximation
    notes: list[str] = []
    w2, bw = c.A2, c.A1
    front: list[Stage] = [_buffer("in", "buf")]
    combos: list[list[Stage]] = []
    if spec.topology == "paper":
        K = c.A4 / c.A2
        G = max(1.0, abs(K))
        lp = bp = None
        if c.A4 != 0.0:
            ch = design_sk_lp(spec, w2=w2, bw=bw, k=abs(K) / G)
            lp = _sk_stage(ch, "buf", "lp")
            if not ch.in_range:
                notes.append("Sallen-Key low-pass: no values inside the resistor range; closest used")
            front.append(lp)
        if c.A3 != 0.0:
            ch = design_mfb_bp(spec, w2=w2, bw=bw, b=abs(c.A3) / G, what="MFB band-pass")
            bp = _mfb_stage(ch, "buf", "bpn")
            if not ch.in_range:
                notes.append("MFB band-pass: no values inside the resistor range; closest used")
            front.append(bp)
        if lp is not None and bp is not None:
            combos = [
                [_diff_amp(spec, "lp", "bpn", G, "f")],
                [_diff_amp(spec, "bpn", "lp", G, "f")],
                [_summer(spec, "sum", ("lp", "bpn"), G, "f", "inverting summer of LP2 and BP2")],
            ]
        else:
            only = "lp" if lp is not None else "bpn"
            combos = [
                [_summer(spec, "sum", (only,), G, "f", "inverting gain stage")],
                [
                    Stage(
                        label="sum",
                        kind="buffer",
                        inputs=(only,),
                        outputs={"out": "f"},
                        elements=(_el("U1", ("in0", "out", "out")),),
                        purpose="buffer",
                    )
                ],
            ]
    else:
        ch = design_tow_thomas(spec, c=c)
        if not ch.in_range:
            notes.append("Tow-Thomas biquad: no values inside the resistor range; closest used")
        u = spec.unit_resistor
        tt = Stage(
            label="tt",
            kind="tow_thomas",
            inputs=("buf",),
            outputs={"bp": "bpn", "lp": "lp", "lpn": "lpn"},
            elements=_with_pairs(
                (
                    _el("R1", ("in0", "n1"), ch),
                    _el("R2", ("n1", "bp"), ch),
                    _el("C1", ("n1", "bp"), ch),
                    _el("R4", ("lpn", "n1"), ch),
                    _el("U1", ("0", "n1", "bp")),
                    _el("R3", ("bp", "n2"), ch),
                    _el("C2", ("n2", "lp"), ch),
                    _el("U2", ("0", "n2", "lp")),
                    _el("R5", ("lp", "n3"), value=u),
                    _el("R6", ("n3", "lpn"), value=u),
                    _el("U3", ("0", "n3", "lpn")),
                ),
                ch,
            ),
            purpose="Tow-Thomas state-variable biquad: BP and LP share one denominator",
        )
        front.append(tt)
        lp_nodes = ("lpn", "lp") if c.A4 != 0.0 else ()
        for lpn in lp_nodes or ("",):
            ins = tuple(x for x in (("bpn",) if c.A3 != 0.0 else ()) + ((lpn,) if lpn else ()))
            combos.append([_summer(spec, "sum", ins, 1.0, "f", "inverting summer of BP and LP outputs")])
    ap, last = _delay_stages(spec, delay, "f")
    tnum = np.asarray(np.polymul(c.num, delay.num), dtype=np.float64)
    tden = np.asarray(np.polymul(c.den, delay.den), dtype=np.float64)
    omega = np.sqrt(c.A2) * np.logspace(-2, 2, 81)
    best: tuple[float, int, list[Stage]] | None = None
    for combo in combos:
        for invert in (False, True):
            stages = front + combo + ap
            if invert:
                stages = [*stages, _inverter(spec.unit_resistor, last, "out")]
            else:
                st = stages[-1]
                stages[-1] = Stage(
                    label=st.label,
                    kind=st.kind,
                    inputs=st.inputs,
                    outputs={k: ("out" if v == last else v) for k, v in st.outputs.items()},
                    elements=st.elements,
                    purpose=st.purpose,
                )
            num, den = chain_transfer(tuple(stages), "in", "out")
            err = _sign_error(num, den, tnum, tden, omega)
            n_op = sum(s.n_opamps for s in stages)
            if (
                best is None
                or (err < 0.5 and (best[0] >= 0.5 or n_op < best[1]))
                or (err < best[0] and best[0] >= 0.5)
            ):
                best = (err, n_op, stages)
    assert best is not None
    if best[0] >= 0.5:
        raise RealizabilityError(
            f"internal sign/structure error: realized response differs from the target by {best[0]:.3g}"
        )
    stages = best[2]
    driven = {n for st in stages for n in st.outputs.values()}
    parts, refs = _assign_parts(stages, spec)
    return Design(
        topology=spec.topology,
        target=c,
        delay=delay,
        stages=tuple(stages),
        parts=parts,
        spec=spec,
        notes=tuple(notes),
        filter_node="f" if "f" in driven else "out",
        _refs=refs,
    )
