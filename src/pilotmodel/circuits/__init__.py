"""Analog realization of the pilot model: ARC op-amp synthesis with standard parts, SPICE decks,
ngspice verification, Monte Carlo, bill of materials and schematic of every part (paper section V).

Main entry points: :func:`realize` (model -> :class:`Realization`, options as
:class:`SynthesisSpec`, :class:`VerificationSpec`, :class:`MonteCarloSpec` and an
:class:`OpAmpModel`) and :func:`write_realization` (the ``--out`` folder).  Lower level:
:func:`synthesize` (-> :class:`Design`; one module per topology in
:mod:`pilotmodel.circuits.topologies`, one per section kind in
:mod:`pilotmodel.circuits.sections`), :func:`design_deck`, :class:`NgspiceRunner` /
:class:`FakeSpiceRunner`, :func:`verify_spice`, :func:`monte_carlo`, the E-series helpers.
"""

from .analysis import BiasCheck, Realized, Sensitivity, bias_check, realized, sensitivity
from .comparison import TopologyComparison, TopologyFigures, compare_topologies
from .design import Design, Part
from .eseries import SERIES, TOLERANCE, format_value, in_series, series_values, snap
from .files import BOM_COLUMNS, write_realization
from .montecarlo import MonteCarlo, draw_samples, monte_carlo
from .ngspice import FakeSpiceRunner, NgspiceRunner, SpiceRun, SpiceRunner, error_lines
from .opamps import MODEL_KINDS, OPAMPS, ModelKind, OpAmpModel, OpAmpSpec, get_opamp, opamp_subckt
from .realize import (
    MAX_TRANSIENT_POINTS,
    Decks,
    DesignAnalysis,
    LaplaceCheck,
    Realization,
    SpiceChecks,
    Stimulus,
    default_input,
    realize,
)
from .spec import (
    DELAY_KINDS,
    MAX_DELAY_ORDER,
    TOPOLOGIES,
    DelayKind,
    MonteCarloSpec,
    SynthesisSpec,
    TopologyName,
    VerificationSpec,
)
from .spice import (
    Deck,
    TranSettings,
    design_deck,
    laplace_deck,
    ltspice_netlist,
    sanitize_name,
    sanitize_title,
)
from .stages import Element, Stage, chain_transfer, stage_transfer
from .swing import OpAmpLevel, SwingCheck, swing_check
from .synthesis import as_coeffs, synthesize
from .target import RationalModel
from .topologies import Topology, get_topology
from .verify import AcComparison, SpiceVerification, nrmse, verify_spice

__all__ = [
    "BOM_COLUMNS",
    "DELAY_KINDS",
    "MAX_DELAY_ORDER",
    "MAX_TRANSIENT_POINTS",
    "MODEL_KINDS",
    "OPAMPS",
    "SERIES",
    "TOLERANCE",
    "TOPOLOGIES",
    "AcComparison",
    "BiasCheck",
    "Deck",
    "Decks",
    "DelayKind",
    "Design",
    "DesignAnalysis",
    "Element",
    "FakeSpiceRunner",
    "LaplaceCheck",
    "ModelKind",
    "MonteCarlo",
    "MonteCarloSpec",
    "NgspiceRunner",
    "OpAmpLevel",
    "OpAmpModel",
    "OpAmpSpec",
    "Part",
    "RationalModel",
    "Realization",
    "Realized",
    "Sensitivity",
    "SpiceChecks",
    "SpiceRun",
    "SpiceRunner",
    "SpiceVerification",
    "Stage",
    "Stimulus",
    "SwingCheck",
    "SynthesisSpec",
    "Topology",
    "TopologyComparison",
    "TopologyFigures",
    "TopologyName",
    "TranSettings",
    "VerificationSpec",
    "as_coeffs",
    "bias_check",
    "chain_transfer",
    "compare_topologies",
    "default_input",
    "design_deck",
    "draw_samples",
    "error_lines",
    "format_value",
    "get_opamp",
    "get_topology",
    "in_series",
    "laplace_deck",
    "ltspice_netlist",
    "monte_carlo",
    "nrmse",
    "opamp_subckt",
    "realize",
    "realized",
    "sanitize_name",
    "sanitize_title",
    "sensitivity",
    "series_values",
    "snap",
    "stage_transfer",
    "swing_check",
    "synthesize",
    "verify_spice",
    "write_realization",
]
