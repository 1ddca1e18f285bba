"""Op-amp stages of the ARC realization: elements, wiring and closed-form transfer functions.

Every stage is a :class:`Stage` value: a kind, the global nodes it reads and
drives, and its elements (resistors, capacitors, op-amps) with stage-local
node names.  :func:`stage_transfer` gives each output as a sum of rational
functions of the inputs, computed from the element values with an ideal
op-amp (infinite gain).  The formulas are checked against nodal analysis of
the element list in the tests.

Conventions (one fixed set; sources name them differently):

* ``sk_lp`` Sallen-Key unity-gain low-pass with the paper's input divider:
  R1a in->x, R1b x->0, R2 x->p, C1 (feedback) x->out, C2 (ground) p->0.
  H = k / (C1 C2 R1p R2 s^2 + C2 (R1p + R2) s + 1), k = R1b/(R1a+R1b),
  R1p = R1a || R1b.
* ``mfb_bp`` multiple-feedback band-pass: R1 in->x, R2 x->0, Ca x->out,
  Cb x->n, R3 n->out, + input grounded.
  H = -(s/(R1 Ca)) / (s^2 + s (Ca+Cb)/(Ca Cb R3) + (1/R1 + 1/R2)/(Ca Cb R3)).
* ``allpass2``: an ``mfb_bp`` (centre gain 2) and an inverting summer of the
  input (Ra) and the band-pass (Rb) with feedback Rf:
  H = -Rf/Ra + (Rf/Rb) (s/(R1 Ca))/D = -(s^2 - a s + b)/(s^2 + a s + b).
* ``allpass1``: R in->p, C p->0, Ri in->n, Rf n->out;
  H = (1 - g s R C)/(1 + s R C), g = Rf/Ri.
* ``tow_thomas``: lossy integrator (R1 in->n1, R2 and C1 n1->bp, R4 lpn->n1),
  integrator (R3 bp->n2, C2 n2->lp), inverter (R5 lp->n3, R6 n3->lpn).
  bp = -(s/(R1 C1))/D, lp = (1/(R1 R3 C1 C2))/D, lpn = -(R6/R5) lp,
  D = s^2 + s/(R2 C1) + (R6/R5)/(R3 R4 C1 C2).
* ``diff_amp``: in0 -> Rp1 -> p, Rp2 p->0; in1 -> Rn -> n, Rf n->out;
  out = (Rp2/(Rp1+Rp2)) (1 + Rf/Rn) in0 - (Rf/Rn) in1.
* ``summer``: inverting summer, in_i -> Ri_i -> n, Rf n->out; out = -sum Rf/Ri_i in_i.  An
  input may instead go to the + input (in_j -> Rp_j -> p, optional Rpg p->0, optional Rg n->0):
  out_j = (1 + Rf (sum 1/Ri + 1/Rg)) (1/Rp_j) / (sum 1/Rp + 1/Rpg) in_j (a summer of either sign).
* ``inverter``: out = -(Rf/Ri) in0.  ``buffer``: out = in0.
* ``leadlag``: R1 (and C1, if any) in->n, R2 and C2 n->out, + input grounded:
  H = -(R2/R1) (1 + s R1 C1)/(1 + s R2 C2) (C1 = 0 without it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError

__all__ = [
    "Element",
    "ElementKind",
    "Rational",
    "Stage",
    "StageKind",
    "chain_transfer",
    "internal_transfer",
    "rat_add",
    "rat_mul",
    "stage_transfer",
]

Rational = tuple[NDArray[np.float64], NDArray[np.float64]]
GROUND = "0"

#: Kinds of element: resistor (Ω), capacitor (F), op-amp.
ElementKind = Literal["R", "C", "OPAMP"]
#: Kinds of stage (the module docstring gives each one's wiring and transfer function).
StageKind = Literal[
    "buffer", "sk_lp", "mfb_bp", "allpass2", "allpass1", "tow_thomas", "diff_amp", "summer", "inverter",
    "leadlag",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class Element:
    """One element of a stage.

    Parameters
    ----------
    role : str
        Name inside the stage (``"R1a"``, ``"C2"``, ``"U1"``).
    kind : str
        ``"R"`` (Ω), ``"C"`` (F) or ``"OPAMP"``.
    nodes : tuple of str
        Stage-local nodes: two for R and C; ``(inp, inn, out)`` for an op-amp.
        ``"0"`` is ground; the names ``in0``, ``in1``, ... and the output ports
        are mapped to global nodes by the stage.
    value : float
        The chosen (snapped) value; 0 for op-amps.
    ideal : float
        The exact value the design equations asked for.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> lp = next(s for s in design.stages if s.label == "lp")
    >>> [(e.role, e.kind) for e in lp.elements][:3]
    [('R1a', 'R'), ('R1b', 'R'), ('R2', 'R')]
    >>> e = lp.elements[0]
    >>> abs(e.value - e.ideal) / e.ideal < 0.01          # the snapped value against the design's
    True
    """

    role: str
    kind: ElementKind
    nodes: tuple[str, ...]
    value: float = 0.0
    ideal: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Stage:
    """An op-amp stage wired into the circuit.

    Parameters
    ----------
    label : str
        Unique stage name, used as a node-name prefix (``"lp"``, ``"ap1"``).
    kind : str
        One of the kinds in the module docstring.
    inputs : tuple of str
        Global nodes feeding ``in0``, ``in1``, ...
    outputs : Mapping[str, str]
        Output port -> global node (``{"out": "lp"}``; Tow-Thomas has
        ``bp``, ``lp`` and ``lpn``).
    elements : tuple of Element
    purpose : str
        One line for the schematic and the report.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> [(s.label, s.kind) for s in design.stages]
    [('buf', 'buffer'), ('lp', 'sk_lp'), ('bp', 'mfb_bp'), ('sum', 'diff_amp'), ('ap1', 'allpass2')]
    >>> lp = design.stages[1]
    >>> lp.inputs, dict(lp.outputs)
    (('buf',), {'out': 'lp'})
    """

    label: str
    kind: StageKind
    inputs: tuple[str, ...]
    outputs: Mapping[str, str]
    elements: tuple[Element, ...]
    purpose: str = ""
    _index: Mapping[str, Element] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in _FORMULAS:
            raise ParameterError(f"stage kind must be one of {sorted(_FORMULAS)}, got {self.kind!r}")
        object.__setattr__(self, "outputs", dict(self.outputs))
        object.__setattr__(self, "_index", {e.role: e for e in self.elements})

    def values(self) -> dict[str, float]:
        """Role -> chosen value for the passive elements."""
        return {e.role: e.value for e in self.elements if e.kind in "RC"}

    def ideal_values(self) -> dict[str, float]:
        """Role -> ideal (unsnapped) value for the passive elements."""
        return {e.role: e.ideal for e in self.elements if e.kind in "RC"}

    @property
    def n_opamps(self) -> int:
        """Number of op-amps in the stage."""
        return sum(1 for e in self.elements if e.kind == "OPAMP")

    def global_node(self, local: str) -> str:
        """Map a stage-local node to its circuit node."""
        if local == GROUND:
            return GROUND
        if local.startswith("in") and local[2:].isdigit():
            return self.inputs[int(local[2:])]
        if local in self.outputs:
            return self.outputs[local]
        return f"{self.label}_{local}"


def _poly(*c: float) -> NDArray[np.float64]:
    return np.array(c, dtype=np.float64)


def _f(x: object) -> NDArray[np.float64]:
    return np.asarray(x, dtype=np.float64)


def rat_mul(a: Rational, b: Rational) -> Rational:
    """Product of two rational functions (descending coefficients).

    Examples
    --------
    >>> import numpy as np
    >>> num, den = rat_mul((np.array([1.0]), np.array([1.0, 1.0])), (np.array([2.0]), np.array([1.0, 2.0])))
    >>> num.tolist(), den.tolist()                     # 2 / ((s + 1)(s + 2))
    ([2.0], [1.0, 3.0, 2.0])
    """
    return _f(np.polymul(a[0], b[0])), _f(np.polymul(a[1], b[1]))


def rat_add(a: Rational, b: Rational) -> Rational:
    """Sum of two rational functions; equal denominators are kept as they are.

    Examples
    --------
    >>> import numpy as np
    >>> den = np.array([1.0, 3.0, 2.0])
    >>> num, d = rat_add((np.array([1.0, 0.0]), den), (np.array([2.0]), den))   # same denominator: kept
    >>> num.tolist(), d.tolist()
    ([1.0, 2.0], [1.0, 3.0, 2.0])
    """
    if a[1].shape == b[1].shape and np.array_equal(a[1], b[1]):
        return _f(np.polyadd(a[0], b[0])), a[1]
    return _f(np.polyadd(np.polymul(a[0], b[1]), np.polymul(b[0], a[1]))), _f(np.polymul(a[1], b[1]))


def _sk_lp(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    r1a, r2, c1, c2 = v["R1a"], v["R2"], v["C1"], v["C2"]
    if "R1b" in v:
        r1b = v["R1b"]
        k, r1p = r1b / (r1a + r1b), r1a * r1b / (r1a + r1b)
    else:
        k, r1p = 1.0, r1a
    return {"out": [(_poly(k), _poly(c1 * c2 * r1p * r2, c2 * (r1p + r2), 1.0))]}


def _mfb(v: Mapping[str, float]) -> Rational:
    r1, ca, cb, r3 = v["R1"], v["Ca"], v["Cb"], v["R3"]
    g2 = 1.0 / v["R2"] if "R2" in v else 0.0
    return (
        _poly(-1.0 / (r1 * ca), 0.0),
        _poly(1.0, (ca + cb) / (ca * cb * r3), (1.0 / r1 + g2) / (ca * cb * r3)),
    )


def _mfb_bp(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    return {"out": [_mfb(v)]}


def _allpass2(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    num, den = _mfb(v)
    ga, gb = v["Rf"] / v["Ra"], v["Rf"] / v["Rb"]
    return {"out": [(_f(np.polyadd(-ga * den, -gb * num)), den)]}


def _allpass1(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    rc, g = v["R"] * v["C"], v["Rf"] / v["Ri"]
    return {"out": [(_poly(-g * rc, 1.0), _poly(rc, 1.0))]}


def _tow_thomas(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    r1, r2, r3, r4, c1, c2 = (v[k] for k in ("R1", "R2", "R3", "R4", "C1", "C2"))
    r = v["R6"] / v["R5"]
    den = _poly(1.0, 1.0 / (r2 * c1), r / (r3 * r4 * c1 * c2))
    lp = _poly(1.0 / (r1 * r3 * c1 * c2))
    return {"bp": [(_poly(-1.0 / (r1 * c1), 0.0), den)], "lp": [(lp, den)], "lpn": [(-r * lp, den)]}


def _diff_amp(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    beta = v["Rf"] / v["Rn"]
    div = v["Rp2"] / (v["Rp1"] + v["Rp2"]) if "Rp2" in v else 1.0
    return {"out": [(_poly(div * (1.0 + beta)), _poly(1.0)), (_poly(-beta), _poly(1.0))]}


def _summer(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    idx = sorted({int(k[2:]) for k in v if k[:2] in ("Ri", "Rp") and k[2:].isdigit()})
    rf = v["Rf"]
    g_n = sum(1.0 / v[f"Ri{i}"] for i in idx if f"Ri{i}" in v) + (1.0 / v["Rg"] if "Rg" in v else 0.0)
    g_p = sum(1.0 / v[f"Rp{i}"] for i in idx if f"Rp{i}" in v) + (1.0 / v["Rpg"] if "Rpg" in v else 0.0)
    noise = 1.0 + rf * g_n  # the non-inverting gain, from node p to the output
    terms = [-rf / v[f"Ri{i}"] if f"Ri{i}" in v else noise / (v[f"Rp{i}"] * g_p) for i in range(len(idx))]
    return {"out": [(_poly(g), _poly(1.0)) for g in terms]}


def _inverter(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    return {"out": [(_poly(-v["Rf"] / v["Ri"]), _poly(1.0))]}


def _leadlag(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    r1, r2, c2 = v["R1"], v["R2"], v["C2"]
    c1 = v.get("C1", 0.0)
    return {"out": [(_poly(-r2 * c1, -r2 / r1), _poly(r2 * c2, 1.0))]}


def _buffer(v: Mapping[str, float]) -> dict[str, list[Rational]]:
    return {"out": [(_poly(1.0), _poly(1.0))]}


_FORMULAS = {
    "buffer": _buffer,
    "sk_lp": _sk_lp,
    "mfb_bp": _mfb_bp,
    "allpass2": _allpass2,
    "allpass1": _allpass1,
    "tow_thomas": _tow_thomas,
    "diff_amp": _diff_amp,
    "summer": _summer,
    "inverter": _inverter,
    "leadlag": _leadlag,
}


#: Op-amp outputs inside a stage that are not its output ports: stage kind -> local node -> formula
#: (one term per stage input, as :func:`stage_transfer`).  The all-pass's band-pass op-amp.
_INTERNAL = {"allpass2": {"bp": lambda v: [_mfb(v)]}}


def internal_transfer(stage: Stage) -> dict[str, list[Rational]]:
    """Transfer to each op-amp output inside ``stage`` that is not an output port (local node -> terms).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.sections import AllPass2
    >>> b = AllPass2().build(SynthesisSpec(), np.array([1.0, -9.0, 27.0]), np.array([1.0, 9.0, 27.0]),
    ...                      label="ap1", src="f", dst="d1")
    >>> [(k, len(v)) for k, v in internal_transfer(b.stage).items()]     # the band-pass op-amp
    [('bp', 1)]
    """
    forms = _INTERNAL.get(stage.kind, {})
    if not forms:
        return {}
    v = stage.values()
    for k in [k for k in v if k.endswith("_2") and k[:-2] in v]:
        v[k[:-2]] += v.pop(k)
    return {node: f(v) for node, f in forms.items()}


def stage_transfer(stage: Stage, values: Mapping[str, float] | None = None) -> dict[str, list[Rational]]:
    """Closed-form transfer of each output port from each input (ideal op-amps).

    Parameters
    ----------
    stage : Stage
    values : Mapping[str, float], optional
        Role -> value overrides (Monte Carlo, sensitivity); default the
        stage's chosen values.

    Returns
    -------
    dict
        Port -> list of (num, den), one per input, so that
        ``out = sum_i num_i/den_i * in_i``.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> lp = design.stages[1]
    >>> (num, den), = stage_transfer(lp)["out"]
    >>> round(float(num[-1] / den[-1]), 4)               # the low-pass's DC gain, K = A4/A2
    0.7332
    """
    v = stage.values()
    if values:
        v.update(values)
    for k in [k for k in v if k.endswith("_2") and k[:-2] in v]:  # a resistor built as a series pair
        v[k[:-2]] += v.pop(k)
    return _FORMULAS[stage.kind](v)


def chain_transfer(
    stages: tuple[Stage, ...], source: str, sink: str, values: Mapping[str, Mapping[str, float]] | None = None
) -> Rational:
    """Transfer function from node ``source`` to node ``sink`` through ``stages`` (in order).

    ``values`` maps a stage label to role -> value overrides.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> num, den = chain_transfer(design.stages, design.input_node, design.filter_node)
    >>> round(float(num[-1] / den[-1]), 3)    # DC gain at node f: K, with the sign realized there
    -0.733
    """
    node: dict[str, Rational] = {source: (_poly(1.0), _poly(1.0))}
    for st in stages:
        tf = stage_transfer(st, (values or {}).get(st.label))
        for port, terms in tf.items():
            acc: Rational | None = None
            for inp, term in zip(st.inputs, terms, strict=True):
                if inp not in node:
                    raise ParameterError(f"stage {st.label!r} reads node {inp!r} before it is driven")
                part = rat_mul(term, node[inp])
                acc = part if acc is None else rat_add(acc, part)
            assert acc is not None
            node[st.outputs[port]] = acc
    if sink not in node:
        raise ParameterError(f"node {sink!r} is not driven by any stage")
    num, den = node[sink]
    lead = den[0] if den[0] != 0 else 1.0
    return np.trim_zeros(num / lead, "f") if np.any(num) else np.zeros(1), den / lead
