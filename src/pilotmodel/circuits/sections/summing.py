"""Stages that join sections: input buffer, inverting summer, difference amplifier, inverter.

Gains are set by a pair of standard resistors (or a series pair on the feedback side where one
ratio of series values misses the gain by more than 0.2 %); see :func:`gain_pair`.

* ``buffer``: out = in0 (sign +1);
* ``summer``: out = -g (in0 + in1 + …);
* ``diff_amp``: out = g in0 - g in1 (divider Rp2/(Rp1 + Rp2) = g/(1 + g) on the + input);
* ``inverter``: out = -in0.
"""

from __future__ import annotations

import math

import numpy as np

from ..designers import _PAIR_THRESHOLD, _pair_array
from ..eseries import series_values, snap
from ..spec import SynthesisSpec
from ..stages import Element, Stage
from ._elements import element, feedback, opamp

__all__ = ["buffer", "diff_amp", "gain_pair", "inverter", "summer"]


def gain_pair(spec: SynthesisSpec, gain: float) -> tuple[float, tuple[float, ...]]:
    """Input resistor and the feedback resistor(s) (one part, or a series pair) for ``gain``.

    r_in runs over the series values within a factor 3 of the unit resistor (and the range);
    a ratio of two E-series values is itself on the series' lattice, so when it misses ``gain``
    by more than 0.2 % and ``spec.series_pairs`` is on, the feedback side becomes two series parts.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> gain_pair(SynthesisSpec(), 1.0)
    (100000.0, (100000.0,))
    >>> r_in, r_f = gain_pair(SynthesisSpec(), 1.8)
    >>> abs(sum(r_f) / r_in / 1.8 - 1) < 2e-3
    True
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


def buffer(label: str, src: str, dst: str, *, purpose: str = "unity-gain input buffer") -> Stage:
    """A voltage follower ``label`` from ``src`` to ``dst``.

    Examples
    --------
    >>> from pilotmodel.circuits.stages import stage_transfer
    >>> st = buffer("buf", "in", "b")
    >>> st.kind, [(n.tolist(), d.tolist()) for n, d in stage_transfer(st)["out"]]
    ('buffer', [([1.0], [1.0])])
    """
    return Stage(
        label=label,
        kind="buffer",
        inputs=(src,),
        outputs={"out": dst},
        elements=(opamp("U1", ("in0", "out", "out")),),
        purpose=purpose,
    )


def summer(
    spec: SynthesisSpec, label: str, inputs: tuple[str, ...], gain: float, dst: str, purpose: str
) -> Stage:
    """Inverting summer: ``dst = -gain * sum(inputs)``.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.stages import stage_transfer
    >>> st = summer(SynthesisSpec(), "sum", ("lp", "bp"), 2.0, "f", "LP2 and BP2 summed")
    >>> [(n.tolist(), d.tolist()) for n, d in stage_transfer(st)["out"]]    # -2 lp - 2 bp
    [([-2.0], [1.0]), ([-2.0], [1.0])]
    >>> [(e.role, e.value) for e in st.elements if e.kind == "R"]
    [('Ri0', 59000.0), ('Ri1', 59000.0), ('Rf', 118000.0)]
    """
    r_in, r_f = gain_pair(spec, gain)
    els: list[Element] = [
        Element(role=f"Ri{i}", kind="R", nodes=(f"in{i}", "n"), value=r_in, ideal=r_in)
        for i in range(len(inputs))
    ]
    els += [*feedback("Rf", ("n", "out"), r_f, r_in * gain), opamp("U1", ("0", "n", "out"))]
    return Stage(
        label=label, kind="summer", inputs=inputs, outputs={"out": dst}, elements=tuple(els), purpose=purpose
    )


def diff_amp(spec: SynthesisSpec, plus: str, minus: str, gain: float, dst: str) -> Stage:
    """Difference amplifier ``sum``: ``dst = gain * (plus - minus)``.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.stages import stage_transfer
    >>> st = diff_amp(SynthesisSpec(), "lp", "bp", 1.0, "f")
    >>> [(n.tolist(), d.tolist()) for n, d in stage_transfer(st)["out"]]    # lp - bp
    [([1.0], [1.0]), ([-1.0], [1.0])]
    """
    r_in, r_f = gain_pair(spec, gain)
    els = (
        Element(role="Rp1", kind="R", nodes=("in0", "p"), value=r_in, ideal=r_in),
        *feedback("Rp2", ("p", "0"), r_f, r_in * gain),
        Element(role="Rn", kind="R", nodes=("in1", "n"), value=r_in, ideal=r_in),
        *feedback("Rf", ("n", "out"), r_f, r_in * gain),
        opamp("U1", ("p", "n", "out")),
    )
    return Stage(
        label="sum",
        kind="diff_amp",
        inputs=(plus, minus),
        outputs={"out": dst},
        elements=els,
        purpose="difference amplifier: LP2 and BP2 summed with signs",
    )


def inverter(spec: SynthesisSpec, src: str, dst: str) -> Stage:
    """Unity inverter ``inv``: ``dst = -src``.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.stages import stage_transfer
    >>> st = inverter(SynthesisSpec(), "a", "out")
    >>> st.label, [(n.tolist(), d.tolist()) for n, d in stage_transfer(st)["out"]]
    ('inv', [([-1.0], [1.0])])
    """
    unit = spec.unit_resistor
    return Stage(
        label="inv",
        kind="inverter",
        inputs=(src,),
        outputs={"out": dst},
        elements=(
            element("Ri", ("in0", "n"), value=unit),
            element("Rf", ("n", "out"), value=unit),
            opamp("U1", ("0", "n", "out")),
        ),
        purpose="unity inverter (sign)",
    )
