"""The Tow-Thomas biquad section: any ``(n2 s^2 + n1 s + n0)/(s^2 + A1 s + A2)``, complex zeros included.

A Tow-Thomas biquad (lossy integrator, integrator, inverter; R5 = R6) gives from one pair of
integrators bp = -|A3| s / D, lp = |A4| / D and lpn = -lp, D = s^2 + A1 s + A2; a summer
joins them.  A second-order numerator is split as

    N/D = n2 + (A3 s + A4)/D,  A3 = n1 - n2 A1,  A4 = n0 - n2 A2,

so the summer also takes the section's input with gain ``sigma n2`` (feed-forward): out =
``sigma N/D``.  Signs, derived from the outputs' signs: the band-pass term reaches the summer
through its inverting input only when sigma = sign(A3), which fixes sigma; of lp and lpn the
summer reads the one that makes the constant term inverting too; the input term is inverting
when sigma n2 < 0, else it goes through the summer's + input (one op-amp either way).  With
A3 = 0 the sign is free: the section realizes ``want``.  Complex zeros (n1^2 < 4 n2 n0), real
zeros, a zero pair at the origin (a high-pass) or a notch (n1 = 0) are all this one form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import RealizabilityError
from ...model import PilotCoeffs
from ..designers import _Choice, design_tow_thomas
from ..spec import SynthesisSpec
from ..stages import Stage, StageKind
from ._elements import element, opamp, with_pairs
from ._factor import monic, second_order
from .base import SectionBuild, Sign, sign_of
from .summing import summer, weighted_summer

__all__ = ["TowThomasBiquad", "biquad_section", "tow_thomas_stage"]


def tow_thomas_stage(ch: _Choice, spec: SynthesisSpec, *, label: str, src: str, prefix: str) -> Stage:
    """Tow-Thomas stage ``label`` reading ``src``, driving ``{prefix}bpn``, ``{prefix}lp``, ``{prefix}lpn``.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.designers import design_tow_thomas
    >>> ch = design_tow_thomas(SynthesisSpec(), c=PilotCoeffs(A1=2.0, A2=9.0, A3=1.0, A4=9.0))
    >>> st = tow_thomas_stage(ch, SynthesisSpec(), label="s1", src="x", prefix="s1_")
    >>> dict(st.outputs), st.n_opamps
    ({'bp': 's1_bpn', 'lp': 's1_lp', 'lpn': 's1_lpn'}, 3)
    """
    u = spec.unit_resistor
    return Stage(
        label=label,
        kind="tow_thomas",
        inputs=(src,),
        outputs={"bp": f"{prefix}bpn", "lp": f"{prefix}lp", "lpn": f"{prefix}lpn"},
        elements=with_pairs(
            (
                element("R1", ("in0", "n1"), ch),
                element("R2", ("n1", "bp"), ch),
                element("C1", ("n1", "bp"), ch),
                element("R4", ("lpn", "n1"), ch),
                opamp("U1", ("0", "n1", "bp")),
                element("R3", ("bp", "n2"), ch),
                element("C2", ("n2", "lp"), ch),
                opamp("U2", ("0", "n2", "lp")),
                element("R5", ("lp", "n3"), value=u),
                element("R6", ("n3", "lpn"), value=u),
                opamp("U3", ("0", "n3", "lpn")),
            ),
            ch,
        ),
        purpose="Tow-Thomas state-variable biquad: BP and LP share one denominator",
    )


def biquad_section(
    c: PilotCoeffs,
    spec: SynthesisSpec,
    *,
    want: Sign,
    src: str,
    dst: str,
    label: str = "tt",
    summer_label: str = "sum",
    prefix: str = "",
) -> tuple[tuple[Stage, Stage], Sign, tuple[str, ...]]:
    """Tow-Thomas biquad ``label`` reading ``src`` and its summer ``summer_label`` driving ``dst``.

    Realizes ``±(A3 s + A4)/(s^2 + A1 s + A2)`` of ``c`` (its tau is ignored); the biquad's
    outputs are the nodes ``{prefix}bpn``, ``{prefix}lp`` and ``{prefix}lpn``.

    Returns
    -------
    stages : (Stage, Stage)
        The biquad and the summer.
    sign : {1, -1}
        ``dst`` carries ``sign * (A3 s + A4)/(...)`` times ``src``.
    notes : tuple of str

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> (tt, sm), sign, notes = biquad_section(PilotCoeffs(A1=2.0, A2=9.0, A3=0.0, A4=9.0), SynthesisSpec(),
    ...                                        want=-1, src="x", dst="y", label="s1", summer_label="s1sum",
    ...                                        prefix="s1_")
    >>> tt.outputs, sm.inputs, sign
    ({'bp': 's1_bpn', 'lp': 's1_lp', 'lpn': 's1_lpn'}, ('s1_lp',), -1)
    """
    notes: list[str] = []
    ch = design_tow_thomas(spec, c=c)
    if not ch.in_range:
        notes.append("Tow-Thomas biquad: no values inside the resistor range; closest used")
    tt = tow_thomas_stage(ch, spec, label=label, src=src, prefix=prefix)
    bpn, lp, lpn = f"{prefix}bpn", f"{prefix}lp", f"{prefix}lpn"
    sign: Sign
    if c.A3 != 0.0 and c.A4 != 0.0:
        sign = sign_of(c.A3)
        inputs: tuple[str, ...] = (bpn, lpn if sign_of(c.A3) == sign_of(c.A4) else lp)
    elif c.A3 != 0.0:
        sign, inputs = sign_of(c.A3), (bpn,)
    else:
        sign = want
        inputs = (lpn,) if sign_of(c.A4) == want else (lp,)
    sm = summer(spec, summer_label, inputs, 1.0, dst, "inverting summer of BP and LP outputs")
    return (tt, sm), sign, tuple(notes)


@dataclass(frozen=True, slots=True)
class TowThomasBiquad:
    """Section for ``(n2 s^2 + n1 s + n0)/(s^2 + A1 s + A2)``: a Tow-Thomas biquad and its summer.

    ``want`` is the sign realized where the form leaves it free (A3 = n1 - n2 A1 = 0).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.stages import chain_transfer
    >>> num, den = np.array([1.0, 0.4, 16.0]), np.array([1.0, 1.0, 9.0])   # complex zeros at 4 rad/s
    >>> b = TowThomasBiquad().build(SynthesisSpec(), num, den, label="s1", src="x", dst="y")
    >>> [st.kind for st in b.stages], b.sign
    (['tow_thomas', 'summer'], -1)
    >>> n, d = chain_transfer(b.stages, "x", "y")
    >>> np.allclose(-n / d[0], num, rtol=1e-3), np.allclose(d / d[0], den, rtol=1e-3)  # -N/D: sign derived
    (True, True)
    """

    want: Sign = 1
    kind: ClassVar[StageKind] = "tow_thomas"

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
        """Stages ``label`` (the biquad) and ``{label}sum`` (``src`` -> ``dst``); see :class:`Section`."""
        what = "Tow-Thomas biquad"
        n, d = monic(num, den, what=what)
        a1, a2 = second_order(d, what=what)
        if n.size > 3:
            raise RealizabilityError(f"{what}: numerator degree must be <= 2, got {n.size - 1}")
        n2, n1, n0 = (float(x) for x in np.concatenate([np.zeros(3 - n.size), n]))
        prefix = f"{label}_"
        if n2 == 0.0:
            (tt, sm), sign, notes = biquad_section(
                PilotCoeffs(A1=a1, A2=a2, A3=n1, A4=n0), spec, want=self.want, src=src, dst=dst, label=label,
                summer_label=f"{label}sum", prefix=prefix)
            return SectionBuild(stage=tt, more=(sm,), sign=sign, in_range=not notes, notes=notes)
        scale = max(abs(n1), abs(n0), abs(n2) * a1, abs(n2) * a2)
        a3, a4 = n1 - n2 * a1, n0 - n2 * a2
        a3 = 0.0 if abs(a3) <= 1e-12 * scale else a3
        a4 = 0.0 if abs(a4) <= 1e-12 * scale else a4
        if a3 == 0.0 and a4 == 0.0:
            raise RealizabilityError(
                f"{what}: the numerator {n.tolist()} is {n2:g} times the denominator: a constant, no section")
        ch = design_tow_thomas(spec, c=PilotCoeffs(A1=a1, A2=a2, A3=a3, A4=a4))
        remarks: tuple[str, ...] = ()
        if not ch.in_range:
            remarks = ("Tow-Thomas biquad: no values inside the resistor range; closest used",)
        tt = tow_thomas_stage(ch, spec, label=label, src=src, prefix=prefix)
        sigma: Sign = sign_of(a3) if a3 != 0.0 else self.want
        terms: list[tuple[str, float]] = []
        if a3 != 0.0:
            terms.append((f"{prefix}bpn", -1.0))  # -(-|A3| s/D) = sigma A3 s/D
        if a4 != 0.0:  # lp = |A4|/D, lpn = -|A4|/D: the one that gives sigma A4/D through a gain of -1
            terms.append((f"{prefix}lp" if sigma * sign_of(a4) < 0 else f"{prefix}lpn", -1.0))
        terms.append((src, sigma * n2))  # the feed-forward: sigma n2 (s^2 + A1 s + A2)/D
        sm = weighted_summer(spec, f"{label}sum", tuple(terms), dst,
                             "summer of BP, LP and the input (feed-forward: a second-order numerator)")
        return SectionBuild(stage=tt, more=(sm,), sign=sigma, in_range=ch.in_range, notes=remarks)
