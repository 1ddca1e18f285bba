"""The one JSON serializer of the toolkit: plain JSON values from numpy, dataclasses and paths.

Every module that writes JSON (the CLI's ``--json``, ``results.json``, ``study.json``,
``summary.json``, model files) converts through :func:`to_jsonable` or writes through
:func:`dumps`, so a value is spelled the same way everywhere.

Conversions
-----------
* mappings (``dict``, ``MappingProxyType``, …) → ``dict`` with ``str`` keys;
* ``list``, ``tuple`` → ``list``; ``numpy.ndarray`` → nested lists;
* numpy scalars → the matching Python scalar (``np.bool_`` → ``bool``, ``np.float64`` → ``float``);
* an object with a ``to_dict()`` method → its ``to_dict()`` (the object's own JSON description);
  any other dataclass instance → a dict of its fields;
* ``pathlib.PurePath`` → ``str``; an ``enum.Enum`` member → its value;
* ``complex`` → ``{"re": x, "im": y}``;
* **non-finite floats** (NaN, +inf, -inf) → ``None`` (JSON ``null``; JSON has no such
  numbers), or a :class:`~pilotmodel.errors.DataError` with ``nonfinite="refuse"``.

Anything else (``str``, ``int``, ``bool``, ``None``, finite ``float``) is returned unchanged;
an object of another type is a ``TypeError`` naming the type.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any, Literal

from .errors import DataError

__all__ = ["NonFinite", "dumps", "to_jsonable"]

#: What :func:`to_jsonable` does with NaN and ±inf: ``"null"`` maps them to ``None``,
#: ``"refuse"`` raises :class:`~pilotmodel.errors.DataError`.
NonFinite = Literal["null", "refuse"]


def to_jsonable(obj: Any, *, nonfinite: NonFinite = "null") -> Any:
    """Plain JSON types (dict, list, str, int, float, bool, None) for ``obj``.

    Parameters
    ----------
    obj : object
        See the module docstring for the conversions.
    nonfinite : {"null", "refuse"}
        NaN and ±inf become ``None`` (default) or are refused.

    Returns
    -------
    object
        A value :func:`json.dumps` writes with ``allow_nan=False``.

    Raises
    ------
    DataError
        A non-finite float with ``nonfinite="refuse"`` (the message names where it is).
    TypeError
        An object with no JSON form.

    Examples
    --------
    >>> import numpy as np
    >>> to_jsonable({"K": np.float64(0.7), "n": np.int64(3), "ok": np.bool_(True),
    ...              "y": np.array([1.0, np.nan]), "pair": (1, 2)})
    {'K': 0.7, 'n': 3, 'ok': True, 'y': [1.0, None], 'pair': [1, 2]}
    """
    if nonfinite not in ("null", "refuse"):
        raise ValueError(f"nonfinite must be 'null' or 'refuse', got {nonfinite!r}")
    return _convert(obj, nonfinite, "value")


def _convert(obj: Any, nonfinite: NonFinite, where: str) -> Any:
    if hasattr(obj, "dtype") and callable(getattr(obj, "tolist", None)):
        # numpy arrays and scalars (np.float64 is a float subclass: made a plain float here)
        # recognised without importing numpy, so that this module stays light for the CLI
        obj = obj.tolist()
        if isinstance(obj, list):
            return _convert(obj, nonfinite, where)
    if obj is None or (isinstance(obj, str | bool | int) and not isinstance(obj, enum.Enum)):
        return obj
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        if nonfinite == "refuse":
            raise DataError(f"{where}: JSON has no non-finite numbers, got {obj!r}")
        return None
    if isinstance(obj, Mapping):
        return {str(k): _convert(v, nonfinite, f"{where}.{k}") for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_convert(v, nonfinite, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, complex):
        return {"re": _convert(obj.real, nonfinite, f"{where}.re"),
                "im": _convert(obj.imag, nonfinite, f"{where}.im")}
    if isinstance(obj, PurePath):
        return str(obj)
    if isinstance(obj, enum.Enum):
        return _convert(obj.value, nonfinite, where)
    to_dict = getattr(obj, "to_dict", None)
    if callable(to_dict):
        return _convert(to_dict(), nonfinite, where)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _convert(getattr(obj, f.name), nonfinite, f"{where}.{f.name}")
                for f in dataclasses.fields(obj)}
    raise TypeError(f"{where}: no JSON form for an object of type {type(obj).__name__}")


def dumps(obj: Any, *, indent: int | None = 2, nonfinite: NonFinite = "null") -> str:
    """``obj`` as JSON text, through :func:`to_jsonable` (no trailing newline).

    Parameters
    ----------
    obj : object
    indent : int or None
        As for :func:`json.dumps` (default 2; ``None``: one line).
    nonfinite : {"null", "refuse"}
        As for :func:`to_jsonable`.

    Examples
    --------
    >>> import numpy as np
    >>> dumps({"tau": np.float64(0.5), "bad": float("inf")}, indent=None)
    '{"tau": 0.5, "bad": null}'
    """
    return json.dumps(to_jsonable(obj, nonfinite=nonfinite), indent=indent, allow_nan=False)
