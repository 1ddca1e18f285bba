"""Reading and writing files: recordings (CSV, X-Plane Data.txt, MATLAB .mat) and model JSON."""

from .model_json import read_model, write_model

__all__ = ["read_model", "write_model"]
