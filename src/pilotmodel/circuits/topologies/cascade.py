"""The cascade topology: any stable rational num(s)/den(s) as a chain of first- and second-order sections.

The poles are grouped into sections: each complex pair, and the real poles two by two
(slowest first), make a second-order section (a Tow-Thomas biquad with its summer,
:class:`~pilotmodel.circuits.sections.biquad.TowThomasBiquad`, numerator of degree <= 2: real
or complex zeros, the input fed forward into the summer for the s^2 term); a real pole left
over makes a first-order lag or lead-lag.  The zeros are shared out by
:func:`factor_sections` (a complex pair to the biquad of the nearest natural frequency); more
zeros than the sections hold (two per biquad, one left-half-plane zero in the first-order
section) are refused.  Order and gains: with the circuit's input, by measured peak (see
:class:`CascadeTopology`); the gain that is left, measured on the snapped part values of every
section, is set by a gain stage at the end.  Signs follow from the sections (the biquad
derives its own, the lead-lag inverts); the gain stage reads the chain on its inverting or
non-inverting input, whichever gives the sign the delay chain needs, so no inverter is added.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError
from ...model import TransferModel
from ...signals import Recording
from ..references import transfer_output
from ..sections import Sign
from ..sections.biquad import TowThomasBiquad
from ..sections.leadlag import LeadLag
from ..sections.summing import buffer, weighted_summer
from ..spec import SynthesisSpec, TopologyName
from ..stages import Stage, chain_transfer
from ..swing import decimated, noise_gain, stage_signals
from ..target import as_rational
from .base import FILTER_NODE, FilterBuild

__all__ = ["MAX_ORDERED_SECTIONS", "CascadeTopology", "factor_sections"]

_Poly = NDArray[np.float64]


def _unit_peak(nn: _Poly, dd: _Poly) -> _Poly:
    """``nn`` scaled so that |nn/dd| peaks at 1 over frequency (0.01 .. 100 times the natural one)."""
    w0 = float(abs(dd[-1])) ** (1.0 / (dd.size - 1))
    s = 1j * w0 * np.logspace(-2, 2, 801)
    peak = float(np.max(np.abs(np.polyval(nn, s) / np.polyval(dd, s))))
    return nn / peak if peak > 0 else nn


def factor_sections(num: _Poly, den: _Poly) -> tuple[float, list[tuple[_Poly, _Poly]]]:
    """``num/den = gain * prod(n_i/d_i)``: monic d_i of degree 1 or 2, n_i of degree <= that of d_i.

    The poles make the sections (complex pairs, real poles two by two, slowest first; one real
    pole left over makes the first-order section, last).  Zeros: each complex pair goes to the
    biquad whose natural frequency is nearest its magnitude (the pairing that keeps each
    section's gain flat); a left-half-plane real zero to the first-order section; the other
    real zeros one per biquad, then a second per biquad.  A section with zeros is scaled to
    unity DC gain (a first-order zero) or unity peak gain (a zero pair, or a zero at the
    origin), without zeros to unity DC gain.

    Examples
    --------
    >>> g, secs = factor_sections(np.array([6.0, 6.0]), np.array([1.0, 6.0, 11.0, 6.0]))
    >>> [d.round(6).tolist() for _, d in secs], [n.round(6).tolist() for n, _ in secs]
    ([[1.0, 3.0, 2.0], [1.0, 3.0]], [[2.0], [1.0, 1.0]])
    >>> round(g, 6)
    3.0
    >>> g, secs = factor_sections(np.array([1.0, 0.4, 16.0]), np.array([1.0, 1.0, 9.0]))   # complex zeros
    >>> [n.size for n, _ in secs]
    [3]
    """
    n = np.trim_zeros(np.asarray(num, float), "f")
    d = np.asarray(den, float) / den[0]
    n = n / den[0]
    poles = np.roots(d)
    if np.any(poles.real >= 0):
        raise RealizabilityError(
            f"the cascade builds stable models only, got poles {np.round(poles, 6).tolist()}"
        )
    zeros = np.roots(n) if n.size > 1 else np.zeros(0, dtype=complex)
    is_cz = np.abs(zeros.imag) > 1e-9 * np.maximum(np.abs(zeros), 1.0)
    cz = sorted((complex(z) for z in zeros[is_cz] if z.imag > 0), key=abs)
    rz = sorted(float(z.real) for z in zeros[~is_cz])
    cplx = sorted((p for p in poles if p.imag > 1e-9 * abs(p)), key=abs)
    real = sorted((float(p.real) for p in poles if abs(p.imag) <= 1e-9 * abs(p)), key=abs)
    dens: list[_Poly] = [np.array([1.0, -2.0 * p.real, abs(p) ** 2]) for p in cplx]
    while len(real) >= 2:
        a, b = real.pop(0), real.pop(0)
        dens.append(np.array([1.0, -(a + b), a * b]))
    first = np.array([1.0, -real[0]]) if real else None
    dens.sort(key=lambda x: x[-1])
    capacity = 2 * len(dens) + (first is not None)
    if zeros.size > capacity:
        raise RealizabilityError(
            f"the cascade gives each biquad two zeros and the first-order section one: {zeros.size} zeros "
            f"but room for {capacity}"
        )
    if len(cz) > len(dens):
        raise RealizabilityError(
            f"the cascade builds each complex zero pair in a biquad: {len(cz)} pairs but {len(dens)} biquads"
        )
    held: list[list[complex]] = [[] for _ in dens]
    for z in cz:  # nearest natural frequency among the biquads still free
        free = [i for i in range(len(dens)) if not held[i]]
        i = min(free, key=lambda k: abs(math.log(abs(z) / math.sqrt(dens[k][2]))))
        held[i] += [z, z.conjugate()]
    first_zero: float | None = None
    if first is not None:
        lhp = [z for z in rz if z < 0]
        if lhp:  # a lead-lag for the first-order pole (as K (TL s + 1)/(TI s + 1) is built)
            first_zero = max(lhp)
            rz.remove(first_zero)
    for room in (1, 2):
        for i in range(len(dens)):
            if rz and len(held[i]) < room:
                held[i].append(complex(rz.pop(0)))
    if rz:
        raise RealizabilityError("the cascade's first-order section takes left-half-plane zeros only")
    sections: list[tuple[_Poly, _Poly]] = []
    for dd, zs in zip(dens, held, strict=True):
        if not zs:
            nn = np.array([dd[2]])
        elif len(zs) == 1 and zs[0] != 0:
            z = zs[0].real
            nn = np.array([1.0, -z]) * (dd[2] / abs(z))
        else:
            nn = _unit_peak(np.real(np.poly(zs)), dd)
        sections.append((nn, dd))
    if first is not None:
        sections.append((np.array([1.0, -first_zero]) if first_zero is not None else np.array([1.0]), first))
    lead = float(np.prod([s[0][0] for s in sections])) if sections else 1.0
    return float(n[0]) / lead, sections


#: Most sections whose orders are all tried on the input (4! = 24 chains); beyond, the default order.
MAX_ORDERED_SECTIONS = 4


@dataclass(frozen=True, kw_only=True, slots=True)
class _Chain:
    build: FilterBuild
    peak: float  # the largest op-amp output on the drive (inf without a drive)
    noise: float  # the largest noise gain of the chain's summing op-amps


@dataclass(frozen=True, slots=True)
class CascadeTopology:
    """First- and second-order sections in series, a gain stage at the end (any stable num/den).

    With the input the circuit will see (``drive``), the section order and the gain of each
    section are chosen by measured peak: every order of the sections (up to
    :data:`MAX_ORDERED_SECTIONS` of them) is built, each section scaled so that its output
    peaks at the larger of the input's and the output's peak (a lead-lag's gain only to its
    capacitor ratios; the next section makes up the rest) (equal maximum levels: no node
    larger than the signals the circuit must carry anyway, none smaller, so no section's
    noise is amplified by a later one), and the chain whose largest op-amp output
    (the biquads' internal integrator outputs included) is lowest is kept, the lower largest
    noise gain breaking ties within 2 %.  Without a drive: the default order (biquads by
    natural frequency, the first-order section last) and the static scaling of
    :func:`factor_sections`.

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

    def build(
        self, target: TransferModel, spec: SynthesisSpec, *, want: Sign, drive: Recording | None = None
    ) -> FilterBuild:
        """See :class:`~pilotmodel.circuits.topologies.Topology`.

        The sign is free: the gain stage at the end takes its input on the inverting or the
        non-inverting side (:func:`~pilotmodel.circuits.sections.summing.weighted_summer`), so the
        chain always gives ``want`` and the dispatcher needs no inverter.
        """
        r = as_rational(target)
        gain, factors = factor_sections(r.num, r.den)
        tu = decimated(drive.t, drive.u) if drive is not None else None
        orders = [factors]
        if tu is not None and 1 < len(factors) <= MAX_ORDERED_SECTIONS:
            orders = [[factors[i] for i in perm] for perm in itertools.permutations(range(len(factors)))]
        if len(orders) == 1:
            return self._chain(orders[0], spec, gain, want=want, drive=tu).build
        # rank the orders on single standard parts (the series-pair search is most of a build's
        # cost and moves a level by well under 1 %), then build the best one with the spec's parts
        quick = dataclasses.replace(spec, series_pairs=False)
        best: tuple[_Chain, list[tuple[_Poly, _Poly]]] | None = None
        for fs in orders:
            chain = self._chain(fs, quick, gain, want=want, drive=tu)
            if best is None or chain.peak < best[0].peak * 0.98 or (
                    chain.peak <= best[0].peak * 1.02 and chain.noise < best[0].noise - 1e-9):
                best = (chain, fs)
        assert best is not None
        return self._chain(best[1], spec, gain, want=want, drive=tu).build

    @staticmethod
    def _levels(factors: list[tuple[_Poly, _Poly]], gain: float,
                drive: tuple[NDArray[np.float64], NDArray[np.float64]]) -> list[float]:
        """Wanted |scale| after each section: the level over the peak of the unscaled chain there."""
        t, u = drive
        tt = t - t[0]
        y, peaks = u, []
        for nn, dd in factors:
            y = transfer_output((nn, dd), tt, y)
            peaks.append(float(np.max(np.abs(y))))
        level = max(float(np.max(np.abs(u))), abs(gain) * peaks[-1])
        return [level / p if p > 0 else 1.0 for p in peaks]

    @staticmethod
    def _chain(
        factors: list[tuple[_Poly, _Poly]], spec: SynthesisSpec, gain: float, *, want: Sign,
        drive: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
    ) -> _Chain:
        wanted = CascadeTopology._levels(factors, gain, drive) if drive is not None else None
        stages: list[Stage] = [buffer("buf", "in", "buf")]
        notes: list[str] = []
        node = "buf"
        realized_lead = 1.0
        for i, (nn, dd) in enumerate(factors, start=1):
            dst = f"x{i}"
            if wanted is not None:
                c = wanted[i - 1] / abs(realized_lead)
            else:  # static: biquads as factored, a lag at unity DC gain, a lead-lag at z/p
                c = float(dd[-1] / nn[-1]) if dd.size == 2 and nn.size == 1 else 1.0
            if dd.size == 3:
                section = TowThomasBiquad().build(
                    spec, nn * c, dd, label=f"s{i}", src=node, dst=dst)
                notes += list(section.notes)
            else:
                section = LeadLag().build(spec, nn * c, dd, label=f"s{i}", src=node, dst=dst)
                if not section.in_range:
                    notes.append(f"section s{i} (lead-lag): no values inside the resistor range; "
                                 "closest used")
            new = section.stages
            rn, _ = chain_transfer(new, node, dst)
            realized_lead *= float(rn[0]) / float(nn[0])
            stages += new
            node = dst
        g = want * gain / realized_lead  # node f carries want * F
        if abs(g - 1.0) <= 1e-9:
            stages.append(buffer("sum", node, FILTER_NODE, purpose="buffer"))
        else:
            side = "inverting" if g < 0 else "non-inverting"
            stages.append(weighted_summer(spec, "sum", ((node, g),), FILTER_NODE,
                                          f"gain stage ({side}): the total gain and the sign"))
        build = FilterBuild(stages=tuple(stages), sign=want, notes=tuple(notes))
        if drive is None:
            return _Chain(build=build, peak=math.inf, noise=math.inf)
        sig = stage_signals(build.stages, "in", *drive)
        peak = max(float(np.max(np.abs(y))) for y in sig.values())
        noise = max((x for st in build.stages for e in st.elements if e.kind == "OPAMP"
                     if (x := noise_gain(st, e.role)) is not None), default=1.0)
        return _Chain(build=build, peak=peak, noise=noise)
