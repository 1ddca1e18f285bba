"""The state-variable topology: one Tow-Thomas biquad, an inverting summer of its outputs.

The biquad gives bp = -|A3| s / D, lp = |A4| / D and lpn = -lp from one pair of integrators,
so both terms share their poles by construction (R5 = R6; with A3 = 0 the band-pass gain is
A1 and its output unused).  The unity summer gives -(bp + x), x one of lp, lpn:

* A3 != 0: -bp = sign(A3) A3 s / D fixes the sign to sign(A3); x = lpn when A3 and A4 have
  the same sign, else lp;
* A3 = 0: -lpn = sign(A4) F, -lp = -sign(A4) F: x is chosen to give the wanted sign;
* A4 = 0: the summer reads bp alone (sign sign(A3)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ...model import TransferModel
from ...signals import Recording
from ..sections import Sign
from ..sections.biquad import biquad_section
from ..sections.summing import buffer
from ..spec import SynthesisSpec, TopologyName
from ..target import as_coeffs
from .base import FILTER_NODE, FilterBuild

__all__ = ["StateVariableTopology"]


@dataclass(frozen=True, slots=True)
class StateVariableTopology:
    """Tow-Thomas biquad (band-pass and low-pass from one denominator) and a summer.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.model import PilotCoeffs
    >>> b = StateVariableTopology().build(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381),
    ...                                   SynthesisSpec(), want=1)
    >>> [st.kind for st in b.stages], b.stages[-1].inputs, b.sign
    (['buffer', 'tow_thomas', 'summer'], ('bpn', 'lpn'), 1)
    """

    name: ClassVar[TopologyName] = "state-variable"

    def build(
        self, target: TransferModel, spec: SynthesisSpec, *, want: Sign, drive: Recording | None = None
    ) -> FilterBuild:
        """See :class:`~pilotmodel.circuits.topologies.Topology` (``target`` of the second-order form)."""
        c = as_coeffs(target)
        (tt, sm), sign, notes = biquad_section(c, spec, want=want, src="buf", dst=FILTER_NODE)
        return FilterBuild(stages=(buffer("buf", "in", "buf"), tt, sm), sign=sign, notes=notes)
