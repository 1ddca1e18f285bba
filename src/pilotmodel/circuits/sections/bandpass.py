"""The multiple-feedback (Delyiannis-Friend) band-pass (section ``mfb_bp``).

R1 in->x, R2 x->0, Ca x->out, Cb x->n, R3 n->out, + input grounded:
H = -(s/(R1 Ca)) / (s^2 + s (Ca+Cb)/(Ca Cb R3) + (1/R1 + 1/R2)/(Ca Cb R3)); inverting (sign -1).
Unequal capacitors Cb = m Ca reach centre gains above the equal-capacitor limit 2 Q^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError
from ..designers import _Choice, design_mfb_bp
from ..spec import SynthesisSpec
from ..stages import Element, Stage, StageKind
from ._elements import element, opamp, with_pairs
from ._factor import monic, second_order
from .base import SectionBuild

__all__ = ["MfbBandPass", "mfb_elements"]


def mfb_elements(ch: _Choice, *, out: str = "bp") -> list[Element]:
    """The band-pass's elements with its output node called ``out`` (R2 only when designed)."""
    els = [element("R1", ("in0", "x"), ch)]
    if "R2" in ch.values:
        els.append(element("R2", ("x", "0"), ch))
    return [
        *els,
        element("Ca", ("x", out), ch),
        element("Cb", ("x", "n"), ch),
        element("R3", ("n", out), ch),
        opamp("U1", ("0", "n", out)),
    ]


@dataclass(frozen=True, slots=True)
class MfbBandPass:
    """Section for ``b s / (s^2 + bw s + w2)``, b > 0; the stage gives ``-b s/(...)``.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> b = MfbBandPass().build(SynthesisSpec(), np.array([7.1587, 0.0]), np.array([1.0, 6.4286, 7.1429]),
    ...                         label="bp", src="buf", dst="bpn")
    >>> v = b.stage.values()
    >>> b.sign, v["Cb"] / v["Ca"] >= 5.44  # Cb = m Ca reaches the centre gain 1.11 at Q = 0.42
    (-1, True)
    """

    kind: ClassVar[StageKind] = "mfb_bp"

    def build(
        self,
        spec: SynthesisSpec,
        num: NDArray[np.float64],
        den: NDArray[np.float64],
        *,
        label: str,
        src: str,
        dst: str,
    ) -> SectionBuild:
        """Stage ``label`` (``src`` -> ``dst``) with standard parts; see :class:`Section`."""
        what = "MFB band-pass"
        n, d = monic(num, den, what=what)
        bw, w2 = second_order(d, what=what)
        if n.size != 2 or n[1] != 0.0 or not n[0] > 0:
            raise RealizabilityError(f"{what}: needs a numerator b s with b > 0, got {n.tolist()}")
        ch = design_mfb_bp(spec, w2=w2, bw=bw, b=float(n[0]), what=what)
        stage = Stage(
            label=label,
            kind=self.kind,
            inputs=(src,),
            outputs={"out": dst},
            elements=with_pairs(mfb_elements(ch, out="out"), ch),
            purpose="BP2: multiple-feedback band-pass (inverting), Cb = m Ca for the centre gain",
        )
        return SectionBuild(stage=stage, sign=-1, in_range=ch.in_range)
