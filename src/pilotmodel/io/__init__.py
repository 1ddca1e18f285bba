"""Reading and writing files: recordings (CSV, X-Plane Data.txt, MATLAB .mat) and model JSON."""

from ._table import MAX_LINE_BYTES, NAN_POLICIES, NanPolicy, ReadSpec
from .csv import read_csv, write_csv
from .matlab import read_mat
from .model_json import model_to_dict, read_model, read_transfer_model, write_model
from .recording import FORMATS, detect_format, read_recording
from .trial import StepOnset, find_step_onset, prepare_step_trial
from .xplane import XPLANE_NAMES, read_xplane, split_name, write_xplane

__all__ = [
    "FORMATS",
    "MAX_LINE_BYTES",
    "NAN_POLICIES",
    "XPLANE_NAMES",
    "NanPolicy",
    "ReadSpec",
    "StepOnset",
    "detect_format",
    "find_step_onset",
    "model_to_dict",
    "prepare_step_trial",
    "read_csv",
    "read_mat",
    "read_model",
    "read_recording",
    "read_transfer_model",
    "read_xplane",
    "split_name",
    "write_csv",
    "write_model",
    "write_xplane",
]
