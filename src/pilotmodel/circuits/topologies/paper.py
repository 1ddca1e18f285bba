"""The paper's topology (section V): Sallen-Key low-pass and multiple-feedback band-pass in parallel.

Input buffer; LP2 = |A4|/G / D(s) from a unity-gain Sallen-Key low-pass (its R1a/R1b divider
sets the gain); BP2 = -|A3|/G s / D(s) from an inverting multiple-feedback band-pass with
Cb = m Ca; a stage of gain G = max(1, |K|), K = A4/A2, joins them.  With
sigma_lp = sign(A4) and sigma_bp = -sign(A3) (the band-pass inverts):

    F = G (sigma_lp LP + sigma_bp BP)

* sigma_lp = -sigma_bp: a difference amplifier G (x - y) gives +-F; its orientation
  (which branch on the + input) is chosen to give the wanted sign;
* sigma_lp = sigma_bp: an inverting summer -G (LP + BP) gives -sigma_lp F;
* one branch only (A3 = 0 or A4 = 0), F = sigma G x: a follower (sign sigma) when G = 1 and
  sigma is the wanted sign, else an inverting gain stage (sign -sigma).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ...model import TransferModel
from ...signals import Recording
from ..sections import MfbBandPass, SallenKeyLowPass, Sign, sign_of, times
from ..sections.summing import buffer, diff_amp, summer
from ..spec import SynthesisSpec, TopologyName
from ..stages import Stage
from ..target import as_coeffs
from .base import FILTER_NODE, FilterBuild

__all__ = ["PaperTopology"]


@dataclass(frozen=True, slots=True)
class PaperTopology:
    """Sallen-Key LP2 in parallel with MFB BP2, joined by a difference amplifier or summer.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.model import PilotCoeffs
    >>> b = PaperTopology().build(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381),
    ...                           SynthesisSpec(), want=-1)
    >>> [(st.label, st.kind) for st in b.stages], b.sign
    ([('buf', 'buffer'), ('lp', 'sk_lp'), ('bp', 'mfb_bp'), ('sum', 'diff_amp')], -1)
    >>> b.stages[-1].inputs  # BP2 on the + input: -F, as wanted
    ('bpn', 'lp')
    """

    name: ClassVar[TopologyName] = "paper"

    def build(
        self, target: TransferModel, spec: SynthesisSpec, *, want: Sign, drive: Recording | None = None
    ) -> FilterBuild:
        """See :class:`~pilotmodel.circuits.topologies.Topology` (``target`` of the second-order form)."""
        c = as_coeffs(target)
        K = c.A4 / c.A2
        G = max(1.0, abs(K))
        den = np.array([1.0, c.A1, c.A2])
        stages: list[Stage] = [buffer("buf", "in", "buf")]
        notes: list[str] = []
        branches: list[tuple[str, Sign]] = []  # (node, sigma): F_branch = sigma * G * node
        if c.A4 != 0.0:
            lp = SallenKeyLowPass().build(spec, np.array([abs(K) / G * c.A2]), den, label="lp",
                                          src="buf", dst="lp")
            if not lp.in_range:
                notes.append("Sallen-Key low-pass: no values inside the resistor range; closest used")
            stages.append(lp.stage)
            branches.append(("lp", times(sign_of(c.A4), lp.sign)))
        if c.A3 != 0.0:
            bp = MfbBandPass().build(spec, np.array([abs(c.A3) / G, 0.0]), den, label="bp",
                                     src="buf", dst="bpn")
            if not bp.in_range:
                notes.append("MFB band-pass: no values inside the resistor range; closest used")
            stages.append(bp.stage)
            branches.append(("bpn", times(sign_of(c.A3), bp.sign)))
        sign: Sign
        if len(branches) == 2:
            (x, sx), (y, sy) = branches
            if sx == -sy:
                plus, minus = (x, y) if sx == want else (y, x)
                stages.append(diff_amp(spec, plus, minus, G, FILTER_NODE))
                sign = want
            else:
                stages.append(summer(spec, "sum", (x, y), G, FILTER_NODE, "inverting summer of LP2 and BP2"))
                sign = times(-1, sx)
        else:
            ((x, sx),) = branches
            if G == 1.0 and sx == want:
                stages.append(buffer("sum", x, FILTER_NODE, purpose="buffer"))
                sign = sx
            else:
                stages.append(summer(spec, "sum", (x,), G, FILTER_NODE, "inverting gain stage"))
                sign = times(-1, sx)
        return FilterBuild(stages=tuple(stages), sign=sign, notes=tuple(notes))
