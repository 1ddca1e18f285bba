"""The first-order section of a cascade: a lag or a lead-lag in one inverting amplifier (``leadlag``).

Input impedance R1 (|| C1 for a lead-lag), feedback R2 || C2:
H = -(R2/R1) (1 + s R1 C1)/(1 + s R2 C2) = -(C1/C2) (s + z)/(s + p), z = 1/(R1 C1), p = 1/(R2 C2);
without C1 (a lag) H = -(1/(R1 C2)) / (s + p).  Inverting (sign -1).  The gain: the factor's
DC gain |num(0)/den(0)| is the target, met to the snapping for a lag (R1 = R2 / gain) and to the
capacitor lattice for a lead-lag (its gain R2/R1 = (C1/C2) z/p moves with the capacitor ratio;
the zero and the pole come first); the cascade measures what the part values give and sets the
rest downstream.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError
from ..designers import _pick, _rel
from ..spec import SynthesisSpec
from ..stages import Stage, StageKind
from ._elements import element, opamp, with_pairs
from ._factor import monic
from .base import SectionBuild

__all__ = ["LeadLag"]


@dataclass(frozen=True, slots=True)
class LeadLag:
    """Section for ``(s + z)/(s + p)`` (z > 0) or ``1/(s + p)``, p > 0; the stage gives ``-g`` times it.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> b = LeadLag().build(SynthesisSpec(), np.array([1.0, 2.0]), np.array([1.0, 10.0]),
    ...                     label="s1", src="buf", dst="x1")
    >>> b.sign, sorted(b.stage.values())
    (-1, ['C1', 'C2', 'R1', 'R2'])
    """

    kind: ClassVar[StageKind] = "leadlag"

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
        what = "first-order lead-lag"
        n, d = monic(num, den, what=what)
        if d.size != 2 or not d[1] > 0:
            raise RealizabilityError(
                f"{what}: needs a stable first-order denominator s + p, got {d.tolist()}"
            )
        p = float(d[1])
        caps = spec.capacitor_candidates()
        if n.size == 2:
            if not (n[0] > 0 and n[1] > 0):
                raise RealizabilityError(
                    f"{what}: needs a left-half-plane zero, s + z with z > 0, got {n.tolist()}"
                )
            z = float(n[1] / n[0])
            c1, c2 = np.meshgrid(caps, caps, indexing="ij")

            dc = abs(float(n[1])) / p  # the wanted DC gain R2/R1

            def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
                zz = 1.0 / (v["R1"] * v["C1"])
                pp = 1.0 / (v["R2"] * v["C2"])
                # the gain is soft (the cascade measures it and sets the rest downstream): near dc
                gain = np.abs(np.log(v["R2"] / v["R1"] / dc))
                return np.maximum.reduce([_rel(zz, z), _rel(pp, p), 1e-3 * gain])

            ideal = {"R1": 1.0 / (z * c1), "R2": 1.0 / (p * c2)}
            ch = _pick(spec, {"C1": c1, "C2": c2}, ideal, realized, what)
            els = [
                element("R1", ("in0", "n"), ch),
                element("C1", ("in0", "n"), ch),
                element("R2", ("n", "out"), ch),
                element("C2", ("n", "out"), ch),
                opamp("U1", ("0", "n", "out")),
            ]
            purpose = "first-order lead-lag (inverting): R1 || C1 in, R2 || C2 feedback"
        elif n.size == 1:

            def realized_lag(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
                return _rel(1.0 / (v["R2"] * v["C2"]), p)

            r2 = 1.0 / (p * caps)
            dc_lag = abs(float(n[0])) / p  # the wanted DC gain R2/R1
            ch = _pick(spec, {"C2": caps}, {"R1": r2 / dc_lag, "R2": r2}, realized_lag, what)
            els = [
                element("R1", ("in0", "n"), ch),
                element("R2", ("n", "out"), ch),
                element("C2", ("n", "out"), ch),
                opamp("U1", ("0", "n", "out")),
            ]
            purpose = "first-order lag (inverting): R1 in, R2 || C2 feedback"
        else:
            raise RealizabilityError(f"{what}: numerator degree must be <= 1, got {n.size - 1}")
        stage = Stage(
            label=label,
            kind=self.kind,
            inputs=(src,),
            outputs={"out": dst},
            elements=with_pairs(els, ch),
            purpose=purpose,
        )
        return SectionBuild(stage=stage, sign=-1, in_range=ch.in_range)
