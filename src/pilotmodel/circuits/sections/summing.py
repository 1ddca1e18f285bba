"""Stages that join sections: input buffer, inverting summer, difference amplifier, inverter.

Gains are set by a pair of standard resistors (or a series pair on the feedback side where one
ratio of series values misses the gain by more than 0.2 %); see :func:`gain_pair`.

* ``buffer``: out = in0 (sign +1);
* ``summer``: out = -g (in0 + in1 + …);
* ``diff_amp``: out = g in0 - g in1 (divider Rp2/(Rp1 + Rp2) = g/(1 + g) on the + input);
* ``inverter``: out = -in0;
* ``weighted_summer``: out = sum g_i in_i with gains of either sign (a negative gain through the
  inverting input, one positive gain through the + input and its divider).
"""

from __future__ import annotations

import math

import numpy as np

from ..designers import _PAIR_THRESHOLD, _pair_array
from ..eseries import series_values, snap
from ..spec import SynthesisSpec
from ..stages import Element, Stage
from ._elements import element, feedback, opamp

__all__ = ["buffer", "diff_amp", "gain_pair", "inverter", "summer", "weighted_summer"]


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


#: Largest divider ratio Rpg/(Rp + Rpg) a weighted summer builds (Rpg/Rp <= 30: both parts in range
#: with room for a series pair); a + gain closer to the noise gain raises the noise gain instead.
_K_MAX = 30.0 / 31.0


def _parts(spec: SynthesisSpec, ideal: float) -> tuple[float, ...]:
    """One standard value for ``ideal``, or a series pair (both parts in the resistor range) when one
    misses it by more than 0.2 %."""
    one = snap(ideal, spec.series)
    if spec.series_pairs and abs(one / ideal - 1.0) > _PAIR_THRESHOLD:
        a, b = _pair_array(np.array([ideal]), spec.series)
        in_range = all(spec.r_min <= x <= spec.r_max for x in (a[0], b[0]))
        if in_range and abs((a[0] + b[0]) / ideal - 1.0) < abs(one / ideal - 1.0):
            return float(a[0]), float(b[0])
    return (one,)


def weighted_summer(
    spec: SynthesisSpec, label: str, terms: tuple[tuple[str, float], ...], dst: str, purpose: str
) -> Stage:
    """Summer ``dst = sum g_i * node_i`` for ``terms = ((node_i, g_i), ...)``, g_i of either sign.

    Negative gains go to the inverting input (Ri_i = Rf/|g_i|), at most one positive gain to
    the + input: through a divider Rp/Rpg when it is below the noise gain 1 + sum |g_i|, else
    straight (Rp only) with Rg from the summing node to ground raising the noise gain to it.
    Rf is the series value in the resistor range that keeps every resistor in range, snaps them
    best (to 0.01 %) and is closest to the unit resistor; a resistor one standard value misses by
    more than 0.2 % is built as a series pair.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.stages import stage_transfer
    >>> st = weighted_summer(SynthesisSpec(), "s", (("a", -1.0), ("b", -0.5), ("c", 2.0)), "y", "sum")
    >>> [round(float(n[0]), 3) for n, _ in stage_transfer(st)["out"]]
    [-1.0, -0.5, 2.0]
    """
    pos = [(i, g) for i, (_, g) in enumerate(terms) if g > 0]
    if len(pos) > 1 or any(g == 0 or not math.isfinite(g) for _, g in terms):
        raise ValueError(f"weighted summer {label}: nonzero finite gains, at most one positive, got {terms}")
    neg = [abs(g) for _, g in terms if g < 0]
    lo, hi = spec.r_min, spec.r_max
    u = spec.unit_resistor
    noise = 1.0 + sum(neg)
    extra = [gp - noise for _, gp in pos if gp > noise * (1.0 + 1e-9)]  # Rf/Rg for a large + gain
    cands = [r for r in series_values(spec.series, lo, hi)
             if all(lo <= r / g <= hi for g in neg + extra)] or [snap(u, spec.series)]

    def miss(r: float) -> float:  # the worst snapping error of the resistors Rf sets
        return max((abs(snap(r / g, spec.series) * g / r - 1.0) for g in neg + extra), default=0.0)

    rf = min(cands, key=lambda r: (round(miss(r), 4), abs(math.log(r / u))))
    els: list[Element] = []
    for i, (_, g) in enumerate(terms):
        if g < 0:
            els += feedback(f"Ri{i}", (f"in{i}", "n"), _parts(spec, rf / abs(g)), rf / abs(g))
    plus = "0"
    if pos:
        (j, gp), = pos
        plus = "p"
        rg = rf / (gp - noise) if gp > noise else math.inf
        if gp <= noise * _K_MAX:  # a divider k = gp/noise on the + input
            k = gp / noise
        elif lo <= rg <= hi:  # Rg raises the noise gain to gp, the + input taken straight
            k = 1.0
        else:  # gp within a few % of the noise gain: Rg raises it to 2 gp, a divider k = 1/2
            rg, k = rf / (2.0 * gp - noise), 0.5
        if k < 1.0:
            rp = u
            rpg = rp * k / (1.0 - k)  # divider Rpg/(Rp + Rpg), both in the resistor range
            scale = lo / rpg if rpg < lo else (hi / rpg if rpg > hi else 1.0)
            rp, rpg = min(max(rp * scale, lo), hi), rpg * scale
            els += feedback(f"Rp{j}", (f"in{j}", "p"), _parts(spec, rp), rp)
            els += feedback("Rpg", ("p", "0"), _parts(spec, rpg), rpg)
        else:
            els.append(element(f"Rp{j}", (f"in{j}", "p"), value=snap(u, spec.series)))
        if math.isfinite(rg):
            els += feedback("Rg", ("n", "0"), _parts(spec, rg), rg)
    els += [element("Rf", ("n", "out"), value=rf), opamp("U1", (plus, "n", "out"))]
    return Stage(label=label, kind="summer", inputs=tuple(n for n, _ in terms), outputs={"out": dst},
                 elements=tuple(els), purpose=purpose)
