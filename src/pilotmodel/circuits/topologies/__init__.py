"""Circuit topologies for the filter part F(s): one module each, behind the :class:`Topology` protocol.

========================== ===========================================================
``"paper"``                :class:`PaperTopology`: Sallen-Key LP2 and MFB BP2 in
                           parallel, a difference amplifier or summer (paper section V)
``"state-variable"``       :class:`StateVariableTopology`: one Tow-Thomas biquad, a summer
``"cascade"``              :class:`CascadeTopology`: any stable num/den as biquads and a
                           first-order lead-lag in series, a gain stage
========================== ===========================================================

:func:`get_topology` maps a name to its topology; a new topology is a module with a class
that has ``name`` and ``build`` and one line in :data:`TOPOLOGY_CLASSES`.

Examples
--------
>>> get_topology("state-variable").name
'state-variable'
"""

from __future__ import annotations

from ...errors import ParameterError
from ..spec import TOPOLOGIES, TopologyName
from .base import FILTER_NODE, FilterBuild, Topology
from .cascade import CascadeTopology
from .paper import PaperTopology
from .state_variable import StateVariableTopology

__all__ = [
    "FILTER_NODE",
    "TOPOLOGY_CLASSES",
    "CascadeTopology",
    "FilterBuild",
    "PaperTopology",
    "StateVariableTopology",
    "Topology",
    "get_topology",
]

#: Name -> topology.
TOPOLOGY_CLASSES: dict[TopologyName, Topology] = {
    "paper": PaperTopology(),
    "state-variable": StateVariableTopology(),
    "cascade": CascadeTopology(),
}


def get_topology(name: TopologyName) -> Topology:
    """The topology called ``name`` (one of :data:`~pilotmodel.circuits.TOPOLOGIES`).

    Raises
    ------
    ParameterError
        An unknown name.

    Examples
    --------
    >>> get_topology("paper")
    PaperTopology()
    """
    try:
        return TOPOLOGY_CLASSES[name]
    except KeyError:
        raise ParameterError(f"topology must be one of {', '.join(TOPOLOGIES)}, got {name!r}") from None
