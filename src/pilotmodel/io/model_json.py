"""Read and write a pilot model as JSON, so one command's output is the next one's input.

A file written here holds ``structure``, the structure's named parameters, ``params`` (the same
named values), ``num`` and ``den`` (highest power of s first) and ``tau``, so other tools can
read any structure.  Files of earlier versions — ``{"K":…, "T1":…, "T2":…, "T3":…, "tau":…}``
or ``{"A1":…, "A2":…, "A3":…, "A4":…, "tau":…}`` without ``structure`` — still read; other keys
(a fit's ``std``, ``ci95``…) are ignored on reading.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Union

from .._files import atomic_write_text
from ..errors import FileFormatError, ParameterError
from ..model import PilotCoeffs, PilotModel, PilotParams, StructureModel, as_structure_model
from ..model.structures import transfer_model_from_dict

__all__ = ["AnyModel", "model_to_dict", "read_model", "read_transfer_model", "write_model"]

AnyModel = Union[PilotParams, PilotCoeffs, StructureModel]


def _load(path: str | os.PathLike[str]) -> tuple[Path, Any]:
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
    except (RecursionError, ValueError, OverflowError) as exc:
        raise FileFormatError(f"{p}: not a readable model JSON file ({str(exc).splitlines()[0][:120]})"
                              ) from None
    return p, data


def read_transfer_model(path: str | os.PathLike[str]) -> AnyModel:
    """Read a model JSON file of any structure.

    Returns PilotParams (``paper`` and old K/T files), PilotCoeffs (``coeffs`` and old A files)
    or a :class:`~pilotmodel.model.StructureModel` (the other structures).

    Raises
    ------
    FileFormatError
        When the file is missing, not JSON, or does not describe a model.
    """
    p, data = _load(path)
    try:
        model: AnyModel = transfer_model_from_dict(data, where=str(p))
        return model
    except ValueError as exc:
        raise FileFormatError(str(exc)) from None


def read_model(path: str | os.PathLike[str]) -> PilotModel:
    """Read a model JSON file of the ``paper`` or ``coeffs`` structure (PilotParams/PilotCoeffs).

    A file of another structure is refused with a one-line error; read it with
    :func:`read_transfer_model`.

    Raises
    ------
    FileFormatError
        When the file is missing, not JSON, or lacks both key sets.
    """
    model = read_transfer_model(path)
    if isinstance(model, StructureModel):
        raise FileFormatError(f"{path}: a {model.name!r} model (no K, T1, T2, T3 or A1..A4 form); "
                              "this command needs the 'paper' or 'coeffs' structure")
    return model


def model_to_dict(model: AnyModel) -> dict[str, Any]:
    """The JSON form of any model: ``structure``, named parameters, ``params``, ``num``, ``den``,
    ``tau``; PilotParams also carry ``coefficients``, PilotCoeffs with real poles ``params_tc``.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> d = model_to_dict(PilotParams(K=1.0, T1=1.0, T2=0.5, T3=0.2, tau=0.1))
    >>> d["structure"], d["K"], d["den"]
    ('paper', 1.0, [0.5, 1.5, 1.0])
    """
    try:
        sm = as_structure_model(model)
    except ParameterError as exc:
        raise ParameterError(f"model: {exc}") from None
    data = sm.to_dict()
    if isinstance(model, PilotParams):
        data["coefficients"] = model.to_coeffs().to_dict()
    elif isinstance(model, PilotCoeffs) and model.has_real_poles:
        try:
            data["time_constants"] = model.to_params().to_dict()
        except ValueError:
            pass
    return data


def write_model(path: str | os.PathLike[str], model: AnyModel) -> None:
    """Write a model as JSON (atomically), any structure (see :func:`model_to_dict`)."""
    from .._json import dumps
    atomic_write_text(path, dumps(model_to_dict(model)) + "\n")
