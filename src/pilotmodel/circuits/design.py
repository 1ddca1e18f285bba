"""The synthesized circuit as a value: its stages, their numbered parts and the target they realize.

:class:`Design` is what :func:`pilotmodel.circuits.synthesize` returns and what every later
step reads (the SPICE decks, the analysis, the Monte Carlo, the schematic, the bill of
materials).  :func:`number_parts` gives every element of the stages its bill-of-materials
reference (``R1``, ``C3``, ``U2``, counted in stage order) and its circuit nodes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..allpass import DelayApproximation
from ..errors import ParameterError
from ..model import PilotCoeffs
from .spec import SynthesisSpec, TopologyName
from .stages import ElementKind, Rational, Stage, chain_transfer
from .target import RationalModel

__all__ = ["Design", "Part", "number_parts"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Part:
    """One part of the circuit with its bill-of-materials reference.

    Attributes
    ----------
    ref : str
        ``R1``, ``C3``, ``U2``.
    kind : {"R", "C", "OPAMP"}
    stage, role : str
        The stage it sits in and its name there (``"lp"``, ``"R1a"``).
    nodes : tuple of str
        Circuit nodes (two for R and C; ``(inp, inn, out)`` for an op-amp).
    value : float
        The standard value (Ω, F); 0 for op-amps.
    ideal : float
        The exact value the design equations asked for.
    series : str
        E-series of the value ("" for op-amps).
    tolerance : float
        Fraction (0.01 = 1 %).
    dielectric : str
        Capacitor dielectric for the bill of materials.

    Examples
    --------
    >>> p = Part(ref="R1", kind="R", stage="lp", role="R2", nodes=("lp_x", "lp_p"), value=1e6,
    ...          ideal=1.0004e6, series="E96", tolerance=0.01, dielectric="")
    >>> p.ref, p.value
    ('R1', 1000000.0)
    """

    ref: str
    kind: ElementKind
    stage: str
    role: str
    nodes: tuple[str, ...]
    value: float
    ideal: float
    series: str
    tolerance: float
    dielectric: str


@dataclass(frozen=True, kw_only=True, slots=True)
class Design:
    """A synthesized circuit: the stages, their parts and the target they realize.

    Attributes
    ----------
    topology : {"paper", "state-variable", "cascade"}
    target : PilotCoeffs or RationalModel
        The model F(s) e^(-s tau) realized (the delay by ``delay``): PilotCoeffs for the
        paper and state-variable topologies, any num/den for the cascade.
    delay : DelayApproximation
        The rational delay built as all-pass sections.
    stages : tuple of Stage
        In signal order, from ``input_node`` to ``output_node``.
    parts : tuple of Part
        Every element with its reference and circuit nodes.
    spec : SynthesisSpec
    notes : tuple of str
        Remarks of the synthesis (a stage whose values left the resistor range).
    filter_node : str
        The node carrying the filter part F(s) (before the delay; ``"out"`` without one).

    Use :meth:`transfer` for the realized transfer function (ideal op-amps).

    Examples
    --------
    >>> from pilotmodel.circuits import synthesize
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> d.n_opamps, d.filter_node, d.parts[0].ref, d.parts[1].ref
    (6, 'f', 'U1', 'R1')
    >>> num, den = d.transfer()
    >>> len(den) - 1  # 2 + 2 (the two biquads) + 2 (the all-pass)
    6
    """

    topology: TopologyName
    target: PilotCoeffs | RationalModel
    delay: DelayApproximation
    stages: tuple[Stage, ...]
    parts: tuple[Part, ...]
    spec: SynthesisSpec
    notes: tuple[str, ...] = ()
    filter_node: str = "f"
    input_node: str = "in"
    output_node: str = "out"
    _refs: Mapping[tuple[str, str], str] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_opamps(self) -> int:
        """Number of op-amps."""
        return sum(st.n_opamps for st in self.stages)

    def stage(self, label: str) -> Stage:
        """The stage called ``label``."""
        for st in self.stages:
            if st.label == label:
                return st
        raise ParameterError(f"no stage {label!r} in the design")

    def transfer(self, values: Mapping[str, float] | None = None, *, upto: str | None = None) -> Rational:
        """Realized transfer function from the input to ``upto`` (default the output).

        Parameters
        ----------
        values : Mapping[str, float], optional
            Part references (``"R3"``) -> values overriding the chosen ones (Monte Carlo,
            sensitivity).
        upto : str, optional
            A circuit node (default ``output_node``).

        Returns
        -------
        num, den : ndarray
            Descending coefficients, ``den`` monic.
        """
        per_stage: dict[str, dict[str, float]] = {}
        if values:
            index = {p.ref: p for p in self.parts}
            for ref, v in values.items():
                if ref not in index:
                    raise ParameterError(f"no part {ref!r} in the design")
                p = index[ref]
                per_stage.setdefault(p.stage, {})[p.role] = float(v)
        return chain_transfer(self.stages, self.input_node, upto or self.output_node, per_stage)

    def target_transfer(self) -> Rational:
        """F(s) P(s) of the target with its rational delay (descending coefficients)."""
        c = self.target
        return (
            np.asarray(np.polymul(c.num, self.delay.num), dtype=np.float64),
            np.asarray(np.polymul(c.den, self.delay.den), dtype=np.float64),
        )


def number_parts(
    stages: Sequence[Stage], spec: SynthesisSpec
) -> tuple[tuple[Part, ...], dict[tuple[str, str], str]]:
    """Every element of ``stages`` as a numbered :class:`Part` (``R1``, ``C1``, ``U1``, … in order).

    Parameters
    ----------
    stages : sequence of Stage
    spec : SynthesisSpec
        Series, tolerances and dielectric of the parts.

    Returns
    -------
    parts : tuple of Part
    refs : dict
        (stage label, role) -> reference.
    """
    counters = {"R": 0, "C": 0, "OPAMP": 0}
    parts: list[Part] = []
    refs: dict[tuple[str, str], str] = {}
    for st in stages:
        for e in st.elements:
            counters[e.kind] += 1
            prefix = "U" if e.kind == "OPAMP" else e.kind
            ref = f"{prefix}{counters[e.kind]}"
            refs[(st.label, e.role)] = ref
            nodes = tuple(st.global_node(n) for n in e.nodes)
            if e.kind == "R":
                series, tol, diel, value, ideal = spec.series, spec.resistor_tolerance, "", e.value, e.ideal
            elif e.kind == "C":
                series, tol, diel = spec.cap_series, spec.capacitor_tolerance, spec.dielectric
                value, ideal = e.value, e.ideal
            else:
                series, tol, diel, value, ideal = "", 0.0, "", 0.0, 0.0
            parts.append(
                Part(
                    ref=ref,
                    kind=e.kind,
                    stage=st.label,
                    role=e.role,
                    nodes=nodes,
                    value=value,
                    ideal=ideal,
                    series=series,
                    tolerance=tol,
                    dielectric=diel,
                )
            )
    return tuple(parts), refs
