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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..delay import DelayApproximation, choose_delay
from ..errors import ParameterError, RealizabilityError
from ..model import PilotCoeffs, PilotModel
from .eseries import SERIES, TOLERANCE, series_values, snap, snap_array
from .stages import Element, Rational, Stage, chain_transfer

__all__ = ["TOPOLOGIES", "Design", "Part", "SynthesisSpec", "synthesize"]

TOPOLOGIES = ("paper", "state-variable")


@dataclass(frozen=True, kw_only=True, slots=True)
class SynthesisSpec:
    """Options of the synthesis.

    Parameters
    ----------
    topology : {"paper", "state-variable"}
    series, cap_series : str
        E-series of the resistors (default E96) and capacitors (default E24).
    r_min, r_max : float
        Allowed resistor range, Ω (default 10 kΩ .. 1 MΩ).
    c_min, c_max : float
        Capacitor range searched, F (default 10 nF .. 10 µF, film capacitors).
    capacitor : float, optional
        Impedance level as a capacitor value, F: the capacitors are taken from
        [capacitor, 10 capacitor] instead of [c_min, c_max].
    unit_resistor : float
        Resistor of the summers, inverters and all-pass summers, Ω (100 kΩ).
    delay_order : int, optional
        Order of the delay approximation; ``None`` chooses it from ``delay_error``.
    delay_error : float
        Target RMS step error as a fraction of its peak (default 0.05).
    delay_kind : {"pade", "cascade"}
    r_tolerance, c_tolerance : float, optional
        Part tolerances (fractions); default the series' (E96 1 %, E24 5 %).
    dielectric : str
        Capacitor dielectric for the bill of materials (default polypropylene film).
    series_pairs : bool
        Allow a resistor to be built as two series parts (``R2`` + ``R2_2``) where one
        standard value per resistor misses the stage coefficients by more than 0.2 %.
    """

    topology: str = "paper"
    series: str = "E96"
    cap_series: str = "E24"
    r_min: float = 10e3
    r_max: float = 1e6
    c_min: float = 10e-9
    c_max: float = 10e-6
    capacitor: float | None = None
    unit_resistor: float = 100e3
    delay_order: int | None = None
    delay_error: float = 0.05
    delay_kind: str = "pade"
    r_tolerance: float | None = None
    c_tolerance: float | None = None
    dielectric: str = "PP film"
    series_pairs: bool = True

    def __post_init__(self) -> None:
        if self.topology not in TOPOLOGIES:
            raise ParameterError(f"topology must be one of {', '.join(TOPOLOGIES)}, got {self.topology!r}")
        for name in ("series", "cap_series"):
            v = str(getattr(self, name)).upper()
            if v not in SERIES:
                raise ParameterError(
                    f"{name} must be one of {', '.join(SERIES)}, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, v)
        for name in ("r_min", "r_max", "c_min", "c_max", "unit_resistor", "delay_error"):
            x = getattr(self, name)
            if not (isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {x!r}")
        if self.r_min >= self.r_max:
            raise ParameterError(f"r_min must be < r_max, got {self.r_min!r} >= {self.r_max!r}")
        if self.c_min > self.c_max:
            raise ParameterError(f"c_min must be <= c_max, got {self.c_min!r} > {self.c_max!r}")
        if self.capacitor is not None and not (math.isfinite(self.capacitor) and self.capacitor > 0):
            raise ParameterError(f"capacitor must be a finite number > 0, got {self.capacitor!r}")
        if self.delay_order is not None and (isinstance(self.delay_order, bool) or self.delay_order < 0):
            raise ParameterError(f"delay_order must be an integer >= 0, got {self.delay_order!r}")
        for name in ("r_tolerance", "c_tolerance"):
            x = getattr(self, name)
            if x is not None and not (0 <= x < 0.5):
                raise ParameterError(f"{name} must be in [0, 0.5), got {x!r}")

    @property
    def resistor_tolerance(self) -> float:
        """Resistor tolerance used (fraction)."""
        return TOLERANCE[self.series] if self.r_tolerance is None else float(self.r_tolerance)

    @property
    def capacitor_tolerance(self) -> float:
        """Capacitor tolerance used (fraction)."""
        return TOLERANCE[self.cap_series] if self.c_tolerance is None else float(self.c_tolerance)

    def capacitor_candidates(self) -> NDArray[np.float64]:
        """Capacitor values searched, F."""
        lo, hi = (
            (self.capacitor, 10 * self.capacitor) if self.capacitor is not None else (self.c_min, self.c_max)
        )
        vals = series_values(self.cap_series, lo, hi)
        if not vals:
            raise ParameterError(f"no {self.cap_series} capacitor between {lo:g} F and {hi:g} F")
        return np.array(vals)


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
# stage designers: vectorized search over capacitor pairs, snapped resistors, best realized error
# ----------------------------------------------------------------------------------------------

#: Realized-coefficient error a candidate may give up against the best one to use smaller
#: capacitors (cheaper, smaller film parts): 0.05 %, a tenth of an E96 step.
_ERROR_SLACK = 5e-4
#: Stage coefficient error above which series pairs of resistors are tried (0.2 %).
_PAIR_THRESHOLD = 2e-3


@dataclass(frozen=True, kw_only=True, slots=True)
class _Choice:
    values: dict[str, float]
    ideal: dict[str, float]
    error: float
    in_range: bool


def _pair_array(x: NDArray[np.float64], series: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two series values a + b closest to x, each about x/2 (a series pair breaks the E-series lattice)."""
    n = len(SERIES[series])
    base = snap_array(x / 2.0, series)
    best_a, best_b = base, snap_array(np.maximum(x - base, 1e-30), series)
    best_e = np.abs(best_a + best_b - x)
    for k in range(-8, 9):
        a = snap_array(base * 10.0 ** (k / n), series)
        rest = x - a
        b = snap_array(np.where(rest > 0, rest, 1.0), series)
        e = np.where(rest > 0, np.abs(a + b - x), np.inf)
        better = e < best_e
        best_a, best_b, best_e = (
            np.where(better, a, best_a),
            np.where(better, b, best_b),
            np.minimum(e, best_e),
        )
    return best_a, best_b


def _select(
    spec: SynthesisSpec,
    caps: dict[str, NDArray[np.float64]],
    physical: dict[str, NDArray[np.float64]],
    err: NDArray[np.float64],
    feasible: NDArray[np.bool_],
) -> tuple[int, bool]:
    """Index of the best candidate: in range, lowest error, then the smallest capacitors."""
    lo, hi = spec.r_min, spec.r_max
    viol = np.zeros(err.shape)
    for v in physical.values():
        viol = np.maximum(viol, np.maximum(np.log(lo / v), np.log(v / hi)))
    ok = feasible & (viol <= 1e-12)
    if np.any(ok):
        score = np.where(ok, err, np.inf)
        # among near-best candidates prefer the smallest capacitors (cheaper film parts)
        best = float(np.min(score))
        csum = sum(caps.values())
        return int(np.argmin(np.where(score <= best + _ERROR_SLACK, csum, np.inf))), True
    return int(np.argmin(np.where(feasible, viol * 1e3 + err, np.inf))), False


def _pick(
    spec: SynthesisSpec,
    caps: dict[str, NDArray[np.float64]],
    ideal: dict[str, NDArray[np.float64]],
    realized: Callable[[dict[str, NDArray[np.float64]]], NDArray[np.float64]],
    what: str,
) -> _Choice:
    """Snap every resistor in ``ideal``, evaluate ``realized`` error, keep the best candidate.

    When the best single-resistor candidate misses the stage coefficients by more than
    ``_PAIR_THRESHOLD`` (products R C of E96 and E24 values lie on a lattice 2.4 % apart, so a
    coefficient set by one R C product can be 1.2 % off whatever the capacitor) and
    ``spec.series_pairs`` is on, every resistor may be built as two series parts of about half
    the value each, which brings the error to a few 0.01 %.
    """
    shape = next(iter(caps.values())).shape
    feasible = np.ones(shape, dtype=bool)
    for v in ideal.values():
        feasible &= np.isfinite(v) & (v > 0)
    if not np.any(feasible):
        raise RealizabilityError(
            f"{what}: no capacitor pair from {spec.cap_series} in the searched range "
            "gives positive resistor values"
        )
    safe = {k: np.where(feasible, v, 1.0) for k, v in ideal.items()}
    snapped = {k: snap_array(v, spec.series) for k, v in safe.items()}
    allv = {**caps, **snapped}
    err = np.where(feasible, realized(allv), np.inf)
    i, in_range = _select(spec, caps, snapped, err, feasible)
    idx = np.unravel_index(i, shape)
    ideal_out = {
        **{k: float(v[idx]) for k, v in caps.items()},
        **{k: float(v[idx]) for k, v in ideal.items()},
    }
    values = {k: float(v[idx]) for k, v in allv.items()}
    error = float(err[idx])
    if spec.series_pairs and error > _PAIR_THRESHOLD:
        pairs = {k: _pair_array(v, spec.series) for k, v in safe.items()}
        phys = {**{k: a for k, (a, _) in pairs.items()}, **{k + "_2": b for k, (_, b) in pairs.items()}}
        sums = {k: a + b for k, (a, b) in pairs.items()}
        err2 = np.where(feasible, realized({**caps, **sums}), np.inf)
        j, ok2 = _select(spec, caps, phys, err2, feasible)
        jdx = np.unravel_index(j, shape)
        if (ok2 or not in_range) and float(err2[jdx]) < error / 2:
            idx, in_range, error = jdx, ok2, float(err2[jdx])
            values = {k: float(v[idx]) for k, v in caps.items()}
            ideal_out = {k: float(v[idx]) for k, v in caps.items()}
            for k, (a, b) in pairs.items():
                values[k], values[k + "_2"] = float(a[idx]), float(b[idx])
                x = float(ideal[k][idx])
                ideal_out[k] = x * values[k] / (values[k] + values[k + "_2"])
                ideal_out[k + "_2"] = x - ideal_out[k]
    return _Choice(values=values, ideal=ideal_out, error=error, in_range=in_range)


def _rel(a: NDArray[np.float64], b: float) -> NDArray[np.float64]:
    return np.abs(a / b - 1.0) if b != 0 else np.zeros_like(a)


def _grid(spec: SynthesisSpec) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    c = spec.capacitor_candidates()
    return np.meshgrid(c, c, indexing="ij")


def design_sk_lp(spec: SynthesisSpec, *, w2: float, bw: float, k: float) -> _Choice:
    """Sallen-Key unity-gain LP, den s^2 + bw s + w2, DC gain 0 < k <= 1 via R1a/R1b."""
    c1, c2 = _grid(spec)  # c1 feedback, c2 ground
    P = 1.0 / (w2 * c1 * c2)  # R1p R2
    S = bw / (w2 * c2)  # R1p + R2
    disc = S * S - 4.0 * P
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, np.nan))
    best: _Choice | None = None
    for sign in (1.0, -1.0):
        r1p = (S + sign * sq) / 2.0
        r2 = P / r1p
        ideal = {"R1a": r1p / k, "R2": r2}
        if k < 1.0 - 1e-9:
            ideal["R1b"] = r1p / (1.0 - k)

        def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
            if "R1b" in v:
                kk = v["R1b"] / (v["R1a"] + v["R1b"])
                rp = v["R1a"] * v["R1b"] / (v["R1a"] + v["R1b"])
            else:
                kk, rp = np.ones_like(v["R1a"]), v["R1a"]
            pw2 = 1.0 / (v["C1"] * v["C2"] * rp * v["R2"])
            pbw = (rp + v["R2"]) / (v["C1"] * rp * v["R2"])
            return np.maximum.reduce([_rel(pw2, w2), _rel(pbw, bw), _rel(kk * pw2, k * w2)])

        ch = _pick(spec, {"C1": c1, "C2": c2}, ideal, realized, "Sallen-Key low-pass")
        if best is None or (ch.in_range, -ch.error) > (best.in_range, -best.error):
            best = ch
    assert best is not None
    return best


def design_mfb_bp(spec: SynthesisSpec, *, w2: float, bw: float, b: float, what: str) -> _Choice:
    """MFB band-pass -(b s)/(s^2 + bw s + w2) with Cb = m Ca (any ratio from the series)."""
    ca, cb = _grid(spec)
    r3 = (ca + cb) / (ca * cb * bw)
    r1 = 1.0 / (b * ca)
    g2 = w2 * ca * cb * r3 - 1.0 / r1
    r2 = np.where(g2 > 0, 1.0 / np.where(g2 > 0, g2, 1.0), np.nan)

    def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        cc = v["Ca"] * v["Cb"] * v["R3"]
        pbw = (v["Ca"] + v["Cb"]) / cc
        pw2 = (1.0 / v["R1"] + 1.0 / v["R2"]) / cc
        pb = 1.0 / (v["R1"] * v["Ca"])
        return np.maximum.reduce([_rel(pw2, w2), _rel(pbw, bw), _rel(pb, b)])

    return _pick(spec, {"Ca": ca, "Cb": cb}, {"R1": r1, "R2": r2, "R3": r3}, realized, what)


def design_allpass1(spec: SynthesisSpec, *, p: float) -> _Choice:
    """First-order all-pass (p - s)/(p + s): R C = 1/p."""
    c = spec.capacitor_candidates()
    r = 1.0 / (p * c)

    def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        return _rel(1.0 / (v["R"] * v["C"]), p)

    return _pick(spec, {"C": c}, {"R": r}, realized, "first-order all-pass")


def design_tow_thomas(spec: SynthesisSpec, *, c: PilotCoeffs) -> _Choice:
    """Tow-Thomas biquad: bp = -(|A3| s)/D, lp = |A4|/D, D = s^2 + A1 s + A2 (R5 = R6)."""
    c1, c2 = _grid(spec)
    a3 = abs(c.A3) if c.A3 != 0 else c.A1
    a4 = abs(c.A4)
    r2 = 1.0 / (c.A1 * c1)
    r1 = 1.0 / (a3 * c1)
    if a4 > 0:
        r3 = 1.0 / (a4 * r1 * c1 * c2)
    else:
        r3 = 1.0 / (math.sqrt(c.A2) * np.sqrt(c1 * c2))
    r4 = 1.0 / (c.A2 * r3 * c1 * c2)

    def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        pa1 = 1.0 / (v["R2"] * v["C1"])
        pa2 = 1.0 / (v["R3"] * v["R4"] * v["C1"] * v["C2"])
        pa3 = 1.0 / (v["R1"] * v["C1"])
        pa4 = 1.0 / (v["R1"] * v["R3"] * v["C1"] * v["C2"])
        errs = [_rel(pa1, c.A1), _rel(pa2, c.A2), _rel(pa3, a3)]
        if a4 > 0:
            errs.append(_rel(pa4, a4))
        return np.maximum.reduce(errs)

    return _pick(
        spec, {"C1": c1, "C2": c2}, {"R1": r1, "R2": r2, "R3": r3, "R4": r4}, realized, "Tow-Thomas biquad"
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


def _gain_resistor(spec: SynthesisSpec, gain: float) -> float:
    return snap(spec.unit_resistor * gain, spec.series)


def _diff_amp(spec: SynthesisSpec, plus: str, minus: str, gain: float, dst: str) -> Stage:
    u = spec.unit_resistor
    rg = _gain_resistor(spec, gain) if gain != 1.0 else u
    els = [
        _el("Rp1", ("in0", "p"), value=u),
        _el("Rp2", ("p", "0"), value=rg),
        _el("Rn", ("in1", "n"), value=u),
        _el("Rf", ("n", "out"), value=rg),
        _el("U1", ("p", "n", "out")),
    ]
    els[1] = Element(role="Rp2", kind="R", nodes=("p", "0"), value=rg, ideal=u * gain)
    els[3] = Element(role="Rf", kind="R", nodes=("n", "out"), value=rg, ideal=u * gain)
    return Stage(
        label="sum",
        kind="diff_amp",
        inputs=(plus, minus),
        outputs={"out": dst},
        elements=tuple(els),
        purpose="difference amplifier: LP2 and BP2 summed with signs",
    )


def _summer(
    spec: SynthesisSpec, label: str, inputs: tuple[str, ...], gain: float, dst: str, purpose: str
) -> Stage:
    u = spec.unit_resistor
    rf = _gain_resistor(spec, gain) if gain != 1.0 else u
    els = [_el(f"Ri{i}", (f"in{i}", "n"), value=u) for i in range(len(inputs))]
    els += [
        Element(role="Rf", kind="R", nodes=("n", "out"), value=rf, ideal=u * gain),
        _el("U1", ("0", "n", "out")),
    ]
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
