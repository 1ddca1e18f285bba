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

from ...model import PilotCoeffs, TransferModel
from ..designers import design_tow_thomas
from ..sections import Sign, sign_of
from ..sections._elements import element, opamp, with_pairs
from ..sections.summing import buffer, summer
from ..spec import SynthesisSpec, TopologyName
from ..stages import Stage
from ..target import as_coeffs
from .base import FILTER_NODE, FilterBuild

__all__ = ["StateVariableTopology", "biquad_section"]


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
    u = spec.unit_resistor
    bpn, lp, lpn = f"{prefix}bpn", f"{prefix}lp", f"{prefix}lpn"
    tt = Stage(
        label=label,
        kind="tow_thomas",
        inputs=(src,),
        outputs={"bp": bpn, "lp": lp, "lpn": lpn},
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

    def build(self, target: TransferModel, spec: SynthesisSpec, *, want: Sign) -> FilterBuild:
        """See :class:`~pilotmodel.circuits.topologies.Topology` (``target`` of the second-order form)."""
        c = as_coeffs(target)
        (tt, sm), sign, notes = biquad_section(c, spec, want=want, src="buf", dst=FILTER_NODE)
        return FilterBuild(stages=(buffer("buf", "in", "buf"), tt, sm), sign=sign, notes=notes)
