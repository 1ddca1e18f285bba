"""The pilot model's forms, their decomposition and closed-form responses."""

from .forms import Decomposition, PilotCoeffs, PilotModel, PilotParams, model_from_dict
from .responses import impulse_response, step_response

__all__ = [
    "Decomposition",
    "PilotCoeffs",
    "PilotModel",
    "PilotParams",
    "impulse_response",
    "model_from_dict",
    "step_response",
]
