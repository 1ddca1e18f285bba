"""Every topology side by side for one model: op-amp and part counts, sensitivity, deviation."""

from __future__ import annotations

from dataclasses import dataclass

from ..model import PilotCoeffs
from .analysis import realized, sensitivity
from .design import Design
from .spec import SECOND_ORDER_TOPOLOGIES, SynthesisSpec, TopologyName
from .synthesis import synthesize
from .target import RationalModel

__all__ = ["TopologyComparison", "TopologyFigures", "compare_topologies"]


@dataclass(frozen=True, kw_only=True, slots=True)
class TopologyFigures:
    """One topology's figures for a model.

    Attributes
    ----------
    topology : {"paper", "state-variable"}
    n_opamps, n_passives : int
    max_sensitivity : float
        Largest normalized sensitivity of the filter part to one passive part.
    max_sensitivity_part : str
        That part's reference.
    predicted_spread : float
        sqrt(sum (S tol)^2), the predicted relative response spread.
    response_deviation : float
        max |H_realized - H_target| / max |H_target| with the snapped values.
    shared_poles : bool
        True when LP and BP share one denominator by construction (state-variable).

    Examples
    --------
    >>> f = TopologyFigures(topology="paper", n_opamps=6, n_passives=21, max_sensitivity=1.0,
    ...                     max_sensitivity_part="R12", predicted_spread=0.04, response_deviation=0.001,
    ...                     shared_poles=False)
    >>> sorted(f.to_dict())[:3]
    ['max_sensitivity', 'max_sensitivity_part', 'n_opamps']
    """

    topology: TopologyName
    n_opamps: int
    n_passives: int
    max_sensitivity: float
    max_sensitivity_part: str
    predicted_spread: float
    response_deviation: float
    shared_poles: bool

    def to_dict(self) -> dict[str, object]:
        """JSON-ready figures (without the topology's name, the key they sit under)."""
        return {
            "n_opamps": self.n_opamps,
            "n_passives": self.n_passives,
            "max_sensitivity": self.max_sensitivity,
            "max_sensitivity_part": self.max_sensitivity_part,
            "predicted_spread": self.predicted_spread,
            "response_deviation": self.response_deviation,
            "shared_poles": self.shared_poles,
        }


@dataclass(frozen=True, kw_only=True, slots=True)
class TopologyComparison:
    """The figures of every topology, in :data:`~pilotmodel.circuits.TOPOLOGIES` order.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> spec = SynthesisSpec(delay_order=2)
    >>> cmp = compare_topologies(m, spec, synthesize(m, spec))
    >>> [(f.topology, f.n_opamps) for f in cmp.rows]
    [('paper', 6), ('state-variable', 8)]
    >>> cmp["state-variable"].shared_poles, sorted(cmp.to_dict())
    (True, ['paper', 'state-variable'])
    """

    rows: tuple[TopologyFigures, ...]

    def __getitem__(self, topology: str) -> TopologyFigures:
        for row in self.rows:
            if row.topology == topology:
                return row
        raise KeyError(topology)

    def to_dict(self) -> dict[str, dict[str, object]]:
        """Topology name -> its figures (the ``comparison`` block of summary.json)."""
        return {row.topology: row.to_dict() for row in self.rows}


def compare_topologies(
    model: PilotCoeffs | RationalModel, spec: SynthesisSpec, design: Design
) -> TopologyComparison:
    """Synthesize ``model`` in every topology of its form (reusing ``design`` for its own), same delay.

    A second-order model is compared in the paper and state-variable topologies; a model only
    the cascade builds has the cascade alone.

    Parameters
    ----------
    model : PilotCoeffs or RationalModel
    spec : SynthesisSpec
        Its topology is replaced by each one in turn.
    design : Design
        The design already made (its delay is reused).

    Returns
    -------
    TopologyComparison
        (example in :class:`TopologyComparison`)

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> cmp = compare_topologies(p.to_coeffs(), SynthesisSpec(delay_order=2), design)
    >>> [(row.topology, row.n_opamps) for row in cmp.rows][:2]
    [('paper', 6), ('state-variable', 8)]
    """
    rows = []
    for topo in SECOND_ORDER_TOPOLOGIES if isinstance(model, PilotCoeffs) else ("cascade",):
        dd = design if topo == design.topology else synthesize(model, spec.with_options(topology=topo),
                                                               delay=design.delay)
        s = sensitivity(dd)
        r = realized(dd)
        rows.append(
            TopologyFigures(
                topology=topo,
                n_opamps=dd.n_opamps,
                n_passives=sum(p.kind != "OPAMP" for p in dd.parts),
                max_sensitivity=s.max_value,
                max_sensitivity_part=s.max_part,
                predicted_spread=s.spread,
                response_deviation=r.response_deviation,
                shared_poles=topo == "state-variable",
            )
        )
    return TopologyComparison(rows=tuple(rows))
