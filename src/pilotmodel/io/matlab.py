"""MATLAB ``.mat`` recordings: v4-v7 through scipy, v7.3 (HDF5) through h5py (extra ``mat73``).

Variables are chosen by name (defaults ``time``, ``input``, ``output``); a dotted name
reaches into a struct (``data.yoke``, Simulink "Structure With Time": ``yout.time``), and a
trailing ``[k]`` picks column ``k`` (0-based) of a matrix (``yout.signals.values[1]``).
Other numeric vectors of the same length become channels.  The version is read from the
file's 128-byte header (MathWorks, *MAT-File Format*: version at bytes 124-125, 0x0200 = HDF5).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError, missing_dependency
from ..signals import Recording
from ._table import TIME_TOL, Columns, NanPolicy, ReadSpec, build_recording, spec_from_options
from .csv import _read_bytes

__all__ = ["mat_version", "read_mat"]

_COL = re.compile(r"^(?P<name>.+?)\[(?P<col>\d+)\]$")


def mat_version(where: str, raw: bytes) -> str:
    """Return "4", "5" or "7.3" from a MAT file's header (FileFormatError when it is none)."""
    if not raw:
        raise FileFormatError(f"{where}: empty file (0 bytes), expected a MATLAB .mat file")
    if raw[:4] == b"\x89HDF" or raw[:10] == b"MATLAB 7.3" or (len(raw) > 520 and raw[512:516] == b"\x89HDF"):
        return "7.3"
    if raw[:6] == b"MATLAB" and len(raw) >= 128:
        ver = raw[124:126]
        if ver in (b"\x00\x02", b"\x02\x00"):
            return "7.3"
        return "5"
    if len(raw) >= 20 and raw[:4] in (b"\x00\x00\x00\x00", b"\x00\x00\x03\xe8", b"\xe8\x03\x00\x00"):
        return "4"
    raise FileFormatError(f"{where}: not a MATLAB .mat file (no MAT-file header)")


def _load_v5(where: str, path: str) -> dict[str, Any]:
    import scipy.io

    try:
        data = scipy.io.loadmat(path, squeeze_me=True, simplify_cells=True)
    except NotImplementedError:
        raise FileFormatError(f"{where}: MAT v7.3 file could not be read as v5") from None
    except (ValueError, TypeError, OSError, EOFError) as exc:
        raise FileFormatError(f"{where}: not a readable MATLAB .mat file ({exc})") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _load_v73(where: str, path: str) -> dict[str, Any]:
    try:
        import h5py
    except ImportError:
        raise missing_dependency("h5py", "mat73") from None

    def conv(obj: Any) -> Any:
        if isinstance(obj, h5py.Group):
            return {k: conv(obj[k]) for k in obj if not k.startswith("#")}
        arr = obj[()]
        cls = obj.attrs.get("MATLAB_class", b"double")
        cls = cls.decode() if isinstance(cls, bytes) else str(cls)
        if cls == "char" or not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiub":
            return None
        return np.asarray(arr).T  # h5py gives MATLAB's column-major arrays transposed

    try:
        with h5py.File(path, "r") as fh:
            return {k: conv(fh[k]) for k in fh if not k.startswith("#")}
    except OSError as exc:
        raise FileFormatError(f"{where}: not a readable MAT v7.3 (HDF5) file ({exc})") from None


def _lookup(where: str, tree: Mapping[str, Any], name: str) -> NDArray[np.float64]:
    m = _COL.match(name)
    col = int(m.group("col")) if m else None
    path = (m.group("name") if m else name).split(".")
    node: Any = tree
    for i, part in enumerate(path):
        if not isinstance(node, Mapping) or part not in node:
            here = ".".join(path[:i]) or "the file"
            avail = sorted(node) if isinstance(node, Mapping) else []
            raise FileFormatError(
                f"{where}: no variable {'.'.join(path[: i + 1])!r} in {here} (variables: "
                f"{', '.join(map(str, avail[:20])) or 'none'})"
            )
        node = node[part]
    try:
        arr = np.asarray(node, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(f"{where}: variable {name!r} is not numeric ({type(node).__name__})") from None
    if np.iscomplexobj(node):
        raise FileFormatError(f"{where}: variable {name!r} is complex, expected real numbers")
    if col is not None:
        if arr.ndim != 2:
            raise FileFormatError(f"{where}: variable {name!r}: [k] needs a matrix, got shape {arr.shape}")
        if arr.shape[0] < arr.shape[1]:
            arr = arr.T
        if col >= arr.shape[1]:
            raise FileFormatError(f"{where}: variable {name!r}: column {col} out of range "
                                  f"(matrix has {arr.shape[1]} columns)")
        arr = arr[:, col]
    arr = np.squeeze(arr)
    if arr.ndim != 1:
        raise FileFormatError(f"{where}: variable {name!r} has shape {arr.shape}, expected a vector")
    return arr


def _vectors(tree: Mapping[str, Any], prefix: str = "") -> dict[str, NDArray[np.float64]]:
    out: dict[str, NDArray[np.float64]] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_vectors(v, key + "."))
            continue
        try:
            arr = np.squeeze(np.asarray(v, dtype=float))
        except (TypeError, ValueError):
            continue
        if arr.ndim == 1 and not np.iscomplexobj(v):
            out[key] = arr
    return out


def read_mat(path: str | os.PathLike[str], spec: ReadSpec | None = None, *, time_col: str | None = None,
             input_col: str | None = None, output_col: str | None = None,
             nan_policy: NanPolicy = "refuse", resample: bool = False,
             pilot: str = "", session: str = "", trial: str = "", time_tol: float = TIME_TOL,
             input_unit: str = "", output_unit: str = "") -> Recording:
    """Read a MATLAB ``.mat`` recording (v4-v7 with scipy, v7.3 with h5py).

    Parameters
    ----------
    path : str or path-like
    time_col, input_col, output_col : str, optional
        Variable names (defaults ``time``, ``input``, ``output``); ``a.b`` reaches into a struct,
        ``name[k]`` takes column ``k`` of a matrix.
    spec, nan_policy, resample, pilot, session, trial, time_tol, input_unit, output_unit
        As in :func:`pilotmodel.io.read_csv` (the options as one ReadSpec, or as keywords).

    Raises
    ------
    FileFormatError
        Not a MAT file, a variable missing (the message lists those present), not numeric, or of
        a different length than the time vector.
    MissingDependencyError
        A v7.3 file without h5py installed (``pip install 'pilotmodel[mat73]'``).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, scipy.io
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.mat"
    >>> scipy.io.savemat(p, {"time": np.arange(4) * 0.5, "input": [0, 1, 1, 1], "output": [0, 0, 1, 2]})
    >>> rec = read_mat(p)
    >>> rec.dt, rec.y.tolist()
    (0.5, [0.0, 0.0, 1.0, 2.0])
    """
    spec = spec_from_options(spec, time_col=time_col, input_col=input_col, output_col=output_col,
                             nan_policy=nan_policy, resample=resample, time_tol=time_tol, pilot=pilot,
                             session=session, trial=trial, input_unit=input_unit,
                             output_unit=output_unit)
    where, raw = _read_bytes(path)
    version = mat_version(where, raw)
    tree = _load_v73(where, str(path)) if version == "7.3" else _load_v5(where, str(path))
    tc, ic, oc = spec.time_col or "time", spec.input_col or "input", spec.output_col or "output"
    chosen = {tc: _lookup(where, tree, tc), ic: _lookup(where, tree, ic), oc: _lookup(where, tree, oc)}
    n = chosen[tc].size
    for name, arr in chosen.items():
        if arr.size != n:
            raise FileFormatError(f"{where}: variable {name!r} has {arr.size} samples, the time "
                                  f"vector {tc!r} has {n}")
    data: dict[str, NDArray[np.float64]] = dict(chosen)
    for k, v in _vectors(tree).items():
        if k not in data and v.size == n:
            data[k] = v
    cols = Columns(where=where, data=data, rows=np.arange(1, n + 1, dtype=np.int64), row_word="sample",
                   notes=(f"MAT v{version}",))
    return build_recording(cols, spec.with_columns(time_col=tc, input_col=ic, output_col=oc), fmt="mat")
