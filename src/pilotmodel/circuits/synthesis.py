"""Synthesis: the pilot model (and its rational delay) as op-amp stages with standard parts.

:func:`synthesize` is a short dispatcher: the topology named in the spec (one module each in
:mod:`pilotmodel.circuits.topologies`) builds the filter part F(s) from the circuit input to
node ``f``; the delay approximation's all-pass sections (:mod:`pilotmodel.circuits.sections`)
follow it; every stage says which sign it realizes, and an inverter closes the chain only
when the product of the signs is negative.  Nothing is tried and kept by its error.

Component values: for every stage the capacitors are picked from the capacitor series (all
pairs in [c_min, c_max], or one decade from a given ``capacitor``), the resistors are computed
from the stage equations and snapped to the resistor series, and the candidate whose
*snapped* values realize the stage's coefficients most closely, with every resistor in
[r_min, r_max], is kept (:mod:`pilotmodel.circuits.designers`).
"""

from __future__ import annotations

import math

import numpy as np

from ..allpass import DelayApproximation
from ..delay import choose_delay
from ..errors import ParameterError, RealizabilityError
from ..model import PilotCoeffs, TransferModel
from ..signals import Recording
from .design import Design, Part, number_parts
from .sections import allpass_chain, times
from .sections.summing import inverter
from .spec import TOPOLOGIES, SynthesisSpec
from .stages import Stage
from .target import RationalModel, as_coeffs, as_rational, natural_frequency
from .topologies import FILTER_NODE, get_topology

__all__ = [
    "TIME_SCALE_MARGIN",
    "TOPOLOGIES",
    "Design",
    "Part",
    "SynthesisSpec",
    "as_coeffs",
    "check_time_scale",
    "synthesize",
    "target_of",
]

#: How far beyond 1/(R C) of the allowed parts a filter's natural frequency may lie (either way):
#: unequal capacitor ratios and series resistors reach about this far, no further.
TIME_SCALE_MARGIN = 100.0


def check_time_scale(c: TransferModel, spec: SynthesisSpec) -> None:
    """Refuse a filter whose natural frequency the allowed parts cannot reach.

    The natural frequency (sqrt(A2); for any den the geometric mean of the pole magnitudes,
    and every pole's magnitude for the cascade) must lie within :data:`TIME_SCALE_MARGIN` times
    the band 1/(r_max c_max) .. 1/(r_min c_min) that the resistor range and the capacitors
    searched span.

    Raises
    ------
    RealizabilityError
        Naming the frequency and the band.

    Examples
    --------
    >>> check_time_scale(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381), SynthesisSpec())
    >>> check_time_scale(PilotCoeffs(A1=1e-6, A2=1e-12, A3=0.0, A4=1e-12), SynthesisSpec())
    Traceback (most recent call last):
    ...
    pilotmodel.errors.RealizabilityError: the filter's natural frequency sqrt(A2) = 1e-06 rad/s is outside ...
    """
    caps = spec.capacitor_candidates()
    lo = 1.0 / (spec.r_max * float(caps[-1])) / TIME_SCALE_MARGIN
    hi = TIME_SCALE_MARGIN / (spec.r_min * float(caps[0]))
    den = np.asarray(c.den, dtype=np.float64)
    ws = [natural_frequency(den)] + ([float(abs(p)) for p in np.roots(den)] if den.size > 3 else [])
    outside = [w for w in ws if not lo <= w <= hi]
    if outside:
        w0 = outside[0]
        what = "natural frequency sqrt(A2)" if den.size == 3 else "pole magnitude"
        raise RealizabilityError(
            f"the filter's {what} = {w0:.3g} rad/s is outside the {lo:.3g} .. {hi:.3g} "
            f"rad/s that resistors of {spec.r_min:g} .. {spec.r_max:g} ohm and capacitors of "
            f"{float(caps[0]):g} .. {float(caps[-1]):g} F reach "
            f"({TIME_SCALE_MARGIN:g} x beyond 1/(R C) either way)"
        )


def target_of(model: TransferModel, spec: SynthesisSpec) -> PilotCoeffs | RationalModel:
    """The model as the topology of ``spec`` builds it: PilotCoeffs for the paper and
    state-variable topologies, a :class:`~pilotmodel.circuits.target.RationalModel` for the cascade.

    Raises
    ------
    RealizabilityError
        A zero model, or one the topology cannot build.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> [type(target_of(p, SynthesisSpec(topology=t))).__name__ for t in ("paper", "cascade")]
    ['PilotCoeffs', 'RationalModel']
    """
    if spec.topology == "cascade":
        r = as_rational(model)
        if not np.any(r.num):
            raise RealizabilityError("num = 0: the model is identically zero, nothing to realize")
        if r.num.size > r.den.size:
            raise RealizabilityError(
                f"the model must be proper (numerator degree <= denominator degree), got {r.num.size - 1} > "
                f"{r.den.size - 1}"
            )
        return r
    c = as_coeffs(model)
    if c.A3 == 0.0 and c.A4 == 0.0:
        raise RealizabilityError("A3 = A4 = 0: the model is identically zero, nothing to realize")
    if not all(math.isfinite(x) for x in (c.A1, c.A2, c.A3, c.A4, c.tau)):
        raise ParameterError("the model's coefficients and tau must be finite")
    return c


def _rename_output(stage: Stage, old: str, new: str) -> Stage:
    return Stage(
        label=stage.label,
        kind=stage.kind,
        inputs=stage.inputs,
        outputs={k: (new if v == old else v) for k, v in stage.outputs.items()},
        elements=stage.elements,
        purpose=stage.purpose,
    )


def synthesize(
    model: TransferModel,
    spec: SynthesisSpec | None = None,
    *,
    delay: DelayApproximation | None = None,
    drive: Recording | None = None,
) -> Design:
    """Synthesize the op-amp circuit of ``model`` with standard part values.

    Parameters
    ----------
    model : PilotParams, PilotCoeffs or any TransferModel
        (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s), real or complex poles, A1, A2 > 0 for the
        paper and state-variable topologies (see :func:`as_coeffs`); any stable proper num/den
        for the cascade (real or complex zeros).
    spec : SynthesisSpec, optional
        Topology, E-series, ranges, delay order/kind (default ``SynthesisSpec()``).
    delay : DelayApproximation, optional
        The rational delay to build; default chosen by
        :func:`pilotmodel.delay.choose_delay` from ``spec.delay_order`` / ``spec.delay_error``.
    drive : Recording, optional
        The input the circuit will see: the cascade chooses its section order and gains by the
        levels on it (:class:`~pilotmodel.circuits.topologies.CascadeTopology`); without, a
        static scaling.  :func:`~pilotmodel.circuits.realize` passes its input.

    Returns
    -------
    Design

    Raises
    ------
    RealizabilityError
        When the model is zero (A3 = A4 = 0), not of the form above, or no part values exist.

    Notes
    -----
    The circuit output is ``sign_F * sign_P * F(s) P(s)``, where the topology's filter part
    carries ``sign_F * F`` and the all-pass chain ``sign_P * P`` (each second-order all-pass
    stage inverts); the topology is asked for ``sign_F = sign_P`` and, where its structure
    cannot give that sign, a unity inverter is appended.

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> d = synthesize(m, SynthesisSpec(delay_order=2))
    >>> d.n_opamps, [st.label for st in d.stages]
    (6, ['buf', 'lp', 'bp', 'sum', 'ap1'])
    """
    spec = spec or SynthesisSpec()
    c = target_of(model, spec)
    check_time_scale(c, spec)
    if delay is None:
        delay = choose_delay(
            c, order=spec.delay_order, target=spec.delay_error, kind=spec.delay_kind
        ).approximation
    chain = allpass_chain(spec, delay, FILTER_NODE)
    filt = get_topology(spec.topology).build(c, spec, want=chain.sign, drive=drive)
    stages = [*filt.stages, *chain.stages]
    last = chain.output
    if times(filt.sign, chain.sign) < 0:
        stages.append(inverter(spec, last, "out"))
    else:
        stages[-1] = _rename_output(stages[-1], last, "out")
    driven = {n for st in stages for n in st.outputs.values()}
    parts, refs = number_parts(stages, spec)
    return Design(
        topology=spec.topology,
        target=c,
        delay=delay,
        stages=tuple(stages),
        parts=parts,
        spec=spec,
        notes=filt.notes,
        filter_node=FILTER_NODE if FILTER_NODE in driven else "out",
        _refs=refs,
    )
