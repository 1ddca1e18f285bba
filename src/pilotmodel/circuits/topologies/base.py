"""The :class:`Topology` protocol and what a topology build returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

from ...model import TransferModel
from ...signals import Recording
from ..sections.base import Sign
from ..spec import SynthesisSpec, TopologyName
from ..stages import Stage

__all__ = ["FILTER_NODE", "FilterBuild", "Topology"]

#: The node a topology's filter part drives (the delay's all-pass chain reads it).
FILTER_NODE = "f"


@dataclass(frozen=True, kw_only=True, slots=True)
class FilterBuild:
    """The filter part F(s) of a design, from the circuit input ``in`` to :data:`FILTER_NODE`.

    Attributes
    ----------
    stages : tuple of Stage
        In signal order; the last one drives ``f``.
    sign : {1, -1}
        Node ``f`` carries ``sign * F(s)`` times the input (ideal op-amps).
    notes : tuple of str
        Remarks (a section whose values left the resistor range).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> from pilotmodel.circuits.topologies import get_topology
    >>> build = get_topology("paper").build(p.to_coeffs(), SynthesisSpec(), want=1)
    >>> isinstance(build, FilterBuild), build.sign, [s.label for s in build.stages]
    (True, 1, ['buf', 'lp', 'bp', 'sum'])
    """

    stages: tuple[Stage, ...]
    sign: Sign
    notes: tuple[str, ...] = ()


class Topology(Protocol):
    """One circuit topology for the filter part F(s) = num(s)/den(s) of a model.

    A topology derives its stages' signs and gains from the coefficients: it realizes
    ``want * F`` at node ``f`` where the structure allows that choice for free (the
    orientation of a difference amplifier, which low-pass output a summer reads), and says
    in :attr:`FilterBuild.sign` which sign it realized; the dispatcher
    (:func:`pilotmodel.circuits.synthesize`) adds an inverter only when the product of the
    filter's and the delay chain's signs is negative.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> from pilotmodel.circuits.topologies import get_topology
    >>> from pilotmodel.model import PilotCoeffs
    >>> topology: Topology = get_topology("state-variable")
    >>> built = topology.build(PilotCoeffs(A1=2.0, A2=9.0, A3=-3.0, A4=6.0), SynthesisSpec(), want=1)
    >>> built.sign  # -(bp + lp) gives sign(A3) F: the dispatcher adds the inverter
    -1
    """

    #: The name users give (``SynthesisSpec.topology``).
    name: ClassVar[TopologyName]

    def build(
        self, target: TransferModel, spec: SynthesisSpec, *, want: Sign, drive: Recording | None = None
    ) -> FilterBuild:
        """The stages realizing ``±F(s)`` of ``target`` (its num/den; tau is the delay chain's) from
        ``in`` to ``f``.

        ``drive`` is the input the circuit will see: a topology with a choice of section order
        or gain distribution makes it by the levels on that input (the cascade); the others
        ignore it.

        Raises
        ------
        RealizabilityError
            No part values realize a section.
        """
        ...
