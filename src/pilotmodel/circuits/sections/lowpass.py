"""The unity-gain Sallen-Key low-pass with the paper's input divider (section ``sk_lp``).

H = k / (C1 C2 R1p R2 s^2 + C2 (R1p + R2) s + 1), k = R1b/(R1a + R1b), R1p = R1a || R1b;
non-inverting (sign +1).  Real or complex poles: the capacitor pair sets Q (C1/C2 >= 4 Q^2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError
from ..designers import design_sk_lp
from ..spec import SynthesisSpec
from ..stages import Stage, StageKind
from ._elements import element, opamp, with_pairs
from ._factor import monic, second_order
from .base import SectionBuild

__all__ = ["SallenKeyLowPass"]


@dataclass(frozen=True, slots=True)
class SallenKeyLowPass:
    """Section for ``k w2 / (s^2 + bw s + w2)`` with 0 < k <= 1 (the divider sets k).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> b = SallenKeyLowPass().build(SynthesisSpec(), np.array([5.2381]), np.array([1.0, 6.4286, 7.1429]),
    ...                              label="lp", src="buf", dst="lp")
    >>> b.sign, sorted(b.stage.values())
    (1, ['C1', 'C2', 'R1a', 'R1b', 'R2'])
    """

    kind: ClassVar[StageKind] = "sk_lp"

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
        what = "Sallen-Key low-pass"
        n, d = monic(num, den, what=what)
        bw, w2 = second_order(d, what=what)
        if n.size != 1 or not n[0] > 0:
            raise RealizabilityError(f"{what}: needs a positive constant numerator, got {n.tolist()}")
        k = float(n[0]) / w2
        if abs(k - 1.0) <= 1e-12:
            k = 1.0
        if k > 1.0:
            raise RealizabilityError(f"{what}: unity-gain stage, DC gain must be <= 1, got {k:.6g}")
        ch = design_sk_lp(spec, w2=w2, bw=bw, k=k)
        els = [element("R1a", ("in0", "x"), ch)]
        if "R1b" in ch.values:
            els.append(element("R1b", ("x", "0"), ch))
        els += [
            element("R2", ("x", "p"), ch),
            element("C1", ("x", "out"), ch),
            element("C2", ("p", "0"), ch),
            opamp("U1", ("p", "out", "out")),
        ]
        stage = Stage(
            label=label,
            kind=self.kind,
            inputs=(src,),
            outputs={"out": dst},
            elements=with_pairs(els, ch),
            purpose="LP2: Sallen-Key low-pass, unity gain, R1a/R1b divider sets A4/A2",
        )
        return SectionBuild(stage=stage, sign=1, in_range=ch.in_range)
