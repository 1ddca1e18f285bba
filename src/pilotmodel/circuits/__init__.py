"""Analog realization of the pilot model: ARC op-amp synthesis with standard parts, SPICE decks,
ngspice verification, Monte Carlo, bill of materials and schematic (paper section V).

Main entry points: :func:`realize` (model -> :class:`Realization`) and
:func:`write_realization` (the ``--out`` folder).  Lower level: :func:`synthesize`
(-> :class:`Design`), :func:`design_deck`, :class:`NgspiceRunner` / :class:`FakeSpiceRunner`,
:func:`verify_spice`, :func:`monte_carlo`, the E-series helpers.
"""

from .analysis import BiasCheck, Realized, Sensitivity, bias_check, realized, sensitivity
from .eseries import SERIES, TOLERANCE, format_value, in_series, series_values, snap
from .files import BOM_COLUMNS, write_realization
from .montecarlo import MonteCarlo, draw_samples, monte_carlo
from .ngspice import FakeSpiceRunner, NgspiceRunner, SpiceRun, SpiceRunner, error_lines
from .opamps import MODEL_KINDS, OPAMPS, OpAmpSpec, get_opamp, opamp_subckt
from .realize import LaplaceCheck, Realization, default_input, realize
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
from .synthesis import TOPOLOGIES, Design, Part, SynthesisSpec, synthesize
from .verify import AcComparison, SpiceVerification, nrmse, verify_spice

__all__ = [
    "BOM_COLUMNS",
    "MODEL_KINDS",
    "OPAMPS",
    "SERIES",
    "TOLERANCE",
    "TOPOLOGIES",
    "AcComparison",
    "BiasCheck",
    "Deck",
    "Design",
    "Element",
    "FakeSpiceRunner",
    "LaplaceCheck",
    "MonteCarlo",
    "NgspiceRunner",
    "OpAmpSpec",
    "Part",
    "Realization",
    "Realized",
    "Sensitivity",
    "SpiceRun",
    "SpiceRunner",
    "SpiceVerification",
    "Stage",
    "SynthesisSpec",
    "TranSettings",
    "bias_check",
    "chain_transfer",
    "default_input",
    "design_deck",
    "draw_samples",
    "error_lines",
    "format_value",
    "get_opamp",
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
    "synthesize",
    "verify_spice",
    "write_realization",
]
