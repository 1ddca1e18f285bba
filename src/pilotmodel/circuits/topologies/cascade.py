"""The cascade topology: any stable rational num(s)/den(s) as a chain of first- and second-order sections.

The poles are grouped into sections: each complex pair, and the real poles two by two
(slowest first), make a second-order section (a Tow-Thomas biquad with its summer,
numerator A3 s + A4); a real pole left over makes a first-order lag or lead-lag.  Each real
zero goes to one section (a left-half-plane zero to the first-order section first, the others
to the biquads, whose numerator takes a zero of either sign); a model with complex zeros,
or with more zeros than sections, is refused.  Each biquad is scaled to unity gain at its
natural frequency's DC (or its band-pass peak when its zero is at the origin); the gain
that is left, measured on the snapped part values of every section, is set by an inverting
gain stage at the end.  Signs follow from the sections (:func:`biquad_section`, the lead-lag
inverts, the gain stage inverts) and the dispatcher adds an inverter when their product and
the delay chain's disagree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError
from ...model import PilotCoeffs, TransferModel
from ..sections import Sign, sign_of, times
from ..sections.leadlag import LeadLag
from ..sections.summing import buffer, summer
from ..spec import SynthesisSpec, TopologyName
from ..stages import Stage, chain_transfer
from ..target import as_rational
from .base import FILTER_NODE, FilterBuild
from .state_variable import biquad_section

__all__ = ["CascadeTopology", "factor_sections"]

_Poly = NDArray[np.float64]


def factor_sections(num: _Poly, den: _Poly) -> tuple[float, list[tuple[_Poly, _Poly]]]:
    """``num/den = gain * prod(n_i/d_i)``: monic d_i of degree 1 or 2, n_i of degree <= 1.

    Examples
    --------
    >>> g, secs = factor_sections(np.array([6.0, 6.0]), np.array([1.0, 6.0, 11.0, 6.0]))
    >>> [d.round(6).tolist() for _, d in secs], [n.round(6).tolist() for n, _ in secs]
    ([[1.0, 3.0, 2.0], [1.0, 3.0]], [[2.0], [1.0, 1.0]])
    >>> round(g, 6)
    3.0
    """
    n = np.trim_zeros(np.asarray(num, float), "f")
    d = np.asarray(den, float) / den[0]
    n = n / den[0]
    poles = np.roots(d)
    if np.any(poles.real >= 0):
        raise RealizabilityError(
            f"the cascade builds stable models only, got poles {np.round(poles, 6).tolist()}"
        )
    zeros = np.roots(n) if n.size > 1 else np.zeros(0)
    if np.any(np.abs(zeros.imag) > 1e-9 * np.maximum(np.abs(zeros), 1.0)):
        raise RealizabilityError(
            "the cascade builds numerators with real zeros only (each section takes one)"
        )
    zeros = np.sort(zeros.real)
    cplx = sorted((p for p in poles if p.imag > 1e-9 * abs(p)), key=abs)
    real = sorted((float(p.real) for p in poles if abs(p.imag) <= 1e-9 * abs(p)), key=abs)
    dens: list[_Poly] = [np.array([1.0, -2.0 * p.real, abs(p) ** 2]) for p in cplx]
    while len(real) >= 2:
        a, b = real.pop(0), real.pop(0)
        dens.append(np.array([1.0, -(a + b), a * b]))
    first = np.array([1.0, -real[0]]) if real else None
    n_sections = len(dens) + (first is not None)
    if zeros.size > n_sections:
        raise RealizabilityError(
            f"the cascade gives each section one zero: {zeros.size} zeros but {n_sections} sections"
        )
    dens.sort(key=lambda x: x[-1])
    left = list(zeros)
    first_zero: float | None = None
    if first is not None:
        lhp = [z for z in left if z < 0]
        if lhp:  # a lead-lag for the first-order pole (as K (TL s + 1)/(TI s + 1) is built)
            first_zero = max(lhp)
            left.remove(first_zero)
    if len(left) > len(dens):
        raise RealizabilityError("the cascade's first-order section takes left-half-plane zeros only")
    sections: list[tuple[_Poly, _Poly]] = []
    for i, dd in enumerate(dens):
        if i < len(left):
            z = left[i]
            nn = np.array([1.0, -z]) * (dd[2] / abs(z)) if z != 0.0 else np.array([dd[1], 0.0])
        else:
            nn = np.array([dd[2]])
        sections.append((nn, dd))
    if first is not None:
        sections.append((np.array([1.0, -first_zero]) if first_zero is not None else np.array([1.0]), first))
    lead = float(np.prod([s[0][0] for s in sections])) if sections else 1.0
    return float(n[0]) / lead, sections


@dataclass(frozen=True, slots=True)
class CascadeTopology:
    """First- and second-order sections in series, a gain stage at the end (any stable num/den).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.target import RationalModel
    >>> m = RationalModel(num=[36.0], den=np.polymul([1.0, 1.0], [1.0, 3.6, 36.0]))  # a lag and omega_nm 6
    >>> b = CascadeTopology().build(m, SynthesisSpec(), want=1)
    >>> [st.kind for st in b.stages]
    ['buffer', 'tow_thomas', 'summer', 'leadlag', 'summer']
    """

    name: ClassVar[TopologyName] = "cascade"

    def build(self, target: TransferModel, spec: SynthesisSpec, *, want: Sign) -> FilterBuild:
        """See :class:`~pilotmodel.circuits.topologies.Topology`.

        The one free sign: a biquad without a zero (A3 = 0) reads either low-pass output, so
        when the chain would otherwise come out with the unwanted sign, the first such biquad
        reads the other one (the same parts) and the dispatcher needs no inverter.
        """
        r = as_rational(target)
        gain, factors = factor_sections(r.num, r.den)
        built = self._chain(factors, spec, gain, flip=None)
        if built.sign != want:
            free = [i for i, (nn, dd) in enumerate(factors) if dd.size == 3 and nn.size == 1]
            if free:
                built = self._chain(factors, spec, gain, flip=free[0])
        return built

    @staticmethod
    def _chain(
        factors: list[tuple[_Poly, _Poly]], spec: SynthesisSpec, gain: float, *, flip: int | None
    ) -> FilterBuild:
        stages: list[Stage] = [buffer("buf", "in", "buf")]
        notes: list[str] = []
        node = "buf"
        realized_lead = 1.0
        for i, (nn, dd) in enumerate(factors, start=1):
            dst = f"x{i}"
            if dd.size == 3:
                a3, a4 = (float(nn[0]), float(nn[1])) if nn.size == 2 else (0.0, float(nn[0]))
                c = PilotCoeffs(A1=float(dd[1]), A2=float(dd[2]), A3=a3, A4=a4)
                (tt, sm), _, more = biquad_section(c, spec, want=-1 if flip == i - 1 else 1, src=node,
                                                   dst=dst, label=f"s{i}", summer_label=f"s{i}sum",
                                                   prefix=f"s{i}_")
                new = [tt, sm]
                notes += list(more)
            else:
                section = LeadLag().build(spec, nn, dd, label=f"s{i}", src=node, dst=dst)
                if not section.in_range:
                    notes.append(f"section s{i} (lead-lag): no values inside the resistor range; "
                                 "closest used")
                new = [section.stage]
            rn, _ = chain_transfer(tuple(new), node, dst)
            realized_lead *= float(rn[0]) / float(nn[0])
            stages += new
            node = dst
        g = gain / realized_lead
        sign: Sign
        if abs(abs(g) - 1.0) <= 1e-9:
            stages.append(buffer("sum", node, FILTER_NODE, purpose="buffer"))
            sign = sign_of(g)
        else:
            stages.append(
                summer(spec, "sum", (node,), abs(g), FILTER_NODE, "inverting gain stage (total gain)")
            )
            sign = times(-1, sign_of(g))
        return FilterBuild(stages=tuple(stages), sign=sign, notes=tuple(notes))
