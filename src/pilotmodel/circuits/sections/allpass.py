"""All-pass sections of the rational delay, and the chain of them that a delay approximation needs.

``allpass1`` (R in->p, C p->0, Ri in->n, Rf n->out, Rf = Ri): (p - s)/(p + s), p = 1/(R C),
non-inverting (sign +1).  ``allpass2``: a multiple-feedback band-pass of centre gain 2 and an
inverting summer of the input and the band-pass, -(s^2 - a s + b)/(s^2 + a s + b): inverting
(sign -1).  A delay approximation P(s) = prod d_i(-s)/d_i(s) is built section by section,
slowest first; the chain's sign is the product of the sections' signs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...allpass import DelayApproximation
from ...errors import RealizabilityError
from ..designers import design_allpass1, design_mfb_bp
from ..spec import SynthesisSpec
from ..stages import Stage, StageKind
from ._elements import element, opamp, with_pairs
from ._factor import monic
from .bandpass import mfb_elements
from .base import SectionBuild, Sign

__all__ = ["AllPass1", "AllPass2", "DelayChain", "allpass_chain"]


def _is_allpass(n: NDArray[np.float64], d: NDArray[np.float64]) -> bool:
    mirror = d * (-1.0) ** np.arange(d.size - 1, -1, -1)
    return bool(n.size == d.size and np.allclose(n, mirror, rtol=1e-12, atol=0.0))


@dataclass(frozen=True, slots=True)
class AllPass1:
    """Section for ``(p - s)/(p + s)``, p > 0 (first-order all-pass, non-inverting).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> b = AllPass1().build(SynthesisSpec(), np.array([-1.0, 4.0]), np.array([1.0, 4.0]),
    ...                      label="ap1", src="f", dst="d1")
    >>> b.sign, b.stage.kind
    (1, 'allpass1')
    """

    what: str = "first-order all-pass"
    kind: ClassVar[StageKind] = "allpass1"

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
        n, d = monic(num, den, what=self.what)
        if d.size != 2 or not d[1] > 0 or not _is_allpass(n, d):
            raise RealizabilityError(
                f"{self.what}: needs (p - s)/(p + s) with p > 0, got {n.tolist()}/{d.tolist()}"
            )
        ch = design_allpass1(spec, p=float(d[1]))
        unit = spec.unit_resistor
        els = (
            element("R", ("in0", "p"), ch),
            element("C", ("p", "0"), ch),
            element("Ri", ("in0", "n"), value=unit),
            element("Rf", ("n", "out"), value=unit),
            opamp("U1", ("p", "n", "out")),
        )
        stage = Stage(
            label=label,
            kind=self.kind,
            inputs=(src,),
            outputs={"out": dst},
            elements=with_pairs(els, ch),
            purpose="1st-order all-pass (delay)",
        )
        return SectionBuild(stage=stage, sign=1, in_range=ch.in_range)


@dataclass(frozen=True, slots=True)
class AllPass2:
    """Section for ``(s^2 - a s + b)/(s^2 + a s + b)``, a, b > 0; the stage gives its negative.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> b = AllPass2().build(SynthesisSpec(), np.array([1.0, -9.0, 27.0]), np.array([1.0, 9.0, 27.0]),
    ...                      label="ap1", src="f", dst="d1")
    >>> b.sign, b.stage.n_opamps
    (-1, 2)
    """

    what: str = "second-order all-pass"
    kind: ClassVar[StageKind] = "allpass2"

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
        n, d = monic(num, den, what=self.what)
        if d.size != 3 or not (d[1] > 0 and d[2] > 0) or not _is_allpass(n, d):
            raise RealizabilityError(
                f"{self.what}: needs (s^2 - a s + b)/(s^2 + a s + b) with a, b > 0, "
                f"got {n.tolist()}/{d.tolist()}"
            )
        a, b = float(d[1]), float(d[2])
        ch = design_mfb_bp(spec, w2=b, bw=a, b=2.0 * a, what=self.what)
        unit = spec.unit_resistor
        els = [
            *mfb_elements(ch),
            element("Ra", ("in0", "s"), value=unit),
            element("Rb", ("bp", "s"), value=unit),
            element("Rf", ("s", "out"), value=unit),
            opamp("U2", ("0", "s", "out")),
        ]
        stage = Stage(
            label=label,
            kind=self.kind,
            inputs=(src,),
            outputs={"out": dst},
            elements=with_pairs(els, ch),
            purpose="2nd-order all-pass (delay): MFB band-pass, centre gain 2, + inverting summer",
        )
        return SectionBuild(stage=stage, sign=-1, in_range=ch.in_range)


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayChain:
    """The all-pass stages of a delay approximation, in series.

    Attributes
    ----------
    stages : tuple of Stage
        ``ap1``, ``ap2``, … driving ``d1``, ``d2``, …
    sign : {1, -1}
        The chain's output is ``sign * P(s)`` times its input.
    output : str
        The node the last section drives (the input node when there is no section).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.sections import allpass_chain
    >>> from pilotmodel.delay import pade_approximation
    >>> chain = allpass_chain(SynthesisSpec(), pade_approximation(0.66667, 3), "f")
    >>> [s.kind for s in chain.stages], chain.sign, chain.output      # one 1st- and one 2nd-order section
    (['allpass1', 'allpass2'], -1, 'd2')
    """

    stages: tuple[Stage, ...]
    sign: Sign
    output: str


def allpass_chain(spec: SynthesisSpec, delay: DelayApproximation, src: str) -> DelayChain:
    """Build the all-pass sections of ``delay`` reading node ``src``.

    Parameters
    ----------
    spec : SynthesisSpec
    delay : DelayApproximation
        Its ``sections`` (monic denominators of the 1st- and 2nd-order factors).
    src : str
        The node feeding the first section.

    Returns
    -------
    DelayChain

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.delay import pade_approximation
    >>> ch = allpass_chain(SynthesisSpec(), pade_approximation(0.66667, 3), "f")
    >>> [st.kind for st in ch.stages], ch.sign, ch.output
    (['allpass1', 'allpass2'], -1, 'd2')
    """
    stages: list[Stage] = []
    sign = 1
    node = src
    for i, sec in enumerate(delay.sections, start=1):
        d = np.asarray(sec, dtype=np.float64)
        n = d * (-1.0) ** np.arange(d.size - 1, -1, -1)
        section = AllPass1() if d.size == 2 else AllPass2(what=f"all-pass section {i}")
        built = section.build(spec, n, d, label=f"ap{i}", src=node, dst=f"d{i}")
        stages.append(built.stage)
        sign *= built.sign
        node = f"d{i}"
    return DelayChain(stages=tuple(stages), sign=1 if sign > 0 else -1, output=node)
