"""Read and write a pilot model as JSON, so one command's output is the next one's input.

The file holds ``{"K":…, "T1":…, "T2":…, "T3":…, "tau":…}`` or
``{"A1":…, "A2":…, "A3":…, "A4":…, "tau":…}``; other keys (a fit's
``std``, ``ci95``…) are ignored on reading.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .._files import atomic_write_text
from ..errors import FileFormatError
from ..model import PilotCoeffs, PilotModel, PilotParams, model_from_dict

__all__ = ["read_model", "write_model"]


def read_model(path: str | os.PathLike[str]) -> PilotModel:
    """Read a model JSON file.

    Raises
    ------
    FileFormatError
        When the file is missing, not JSON, or lacks both key sets.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise FileFormatError(f"{p}: is a folder, expected a model JSON file") from None
    except UnicodeDecodeError:
        raise FileFormatError(f"{p}: not a text file (expected a model JSON file)") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{p} line {exc.lineno}: not valid JSON ({exc.msg})") from None
    try:
        return model_from_dict(data, where=str(p))
    except ValueError as exc:
        raise FileFormatError(str(exc)) from None


def write_model(path: str | os.PathLike[str], model: PilotModel) -> None:
    """Write a model as JSON (atomically); PilotParams also carry their coefficients."""
    data: dict[str, object] = dict(model.to_dict())
    if isinstance(model, PilotParams):
        data["coefficients"] = model.to_coeffs().to_dict()
    elif isinstance(model, PilotCoeffs) and model.has_real_poles:
        try:
            data["params"] = model.to_params().to_dict()
        except ValueError:
            pass
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
