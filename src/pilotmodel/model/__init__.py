"""The pilot model's forms and structures, their decomposition and closed-form responses."""

from .forms import Decomposition, PilotCoeffs, PilotModel, PilotParams, model_from_dict
from .parameters import parameter_symbol
from .responses import impulse_response, step_response
from .structures import (
    PARAMETERS,
    STRUCTURE_NAMES,
    STRUCTURES,
    Parameter,
    Structure,
    StructureModel,
    TransferModel,
    as_structure_model,
    freqresp,
    get_structure,
    parameter_unit,
    structure_model,
    transfer_model_from_dict,
)

__all__ = [
    "PARAMETERS",
    "STRUCTURES",
    "STRUCTURE_NAMES",
    "Decomposition",
    "Parameter",
    "PilotCoeffs",
    "PilotModel",
    "PilotParams",
    "Structure",
    "StructureModel",
    "TransferModel",
    "as_structure_model",
    "freqresp",
    "get_structure",
    "impulse_response",
    "model_from_dict",
    "parameter_symbol",
    "parameter_unit",
    "step_response",
    "structure_model",
    "transfer_model_from_dict",
]
