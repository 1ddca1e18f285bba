"""MATLAB ``.mat`` recordings: v4-v7 through scipy, v7.3 (HDF5) through h5py (extra ``mat73``).

Variables are chosen by name (defaults ``time``, ``input``, ``output``); a dotted name
reaches into a struct (``data.yoke``, Simulink "Structure With Time": ``yout.time``, a lab's
``identification.e``), and a trailing ``[k]`` picks column ``k`` (0-based) of a matrix
(``yout.signals.values[1]``).  Without a time variable named, ``time`` and ``t`` are tried (in
the struct of the input first).  Labs keep repeated runs as samples x runs matrices: such a
variable is read as one recording per run (:func:`read_mat_runs`; ``run=k`` picks one).
Other numeric vectors of the same length (for instance the forcing signals ``ft``, ``fd``)
become channels, the run's column of a samples x runs matrix included.  The version is read from the
file's 128-byte header (MathWorks, *MAT-File Format*: version at bytes 124-125, 0x0200 = HDF5).
"""

from __future__ import annotations

import os
import re
import warnings
import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError, missing_dependency
from ..signals import Recording
from ._table import Columns, ReadSpec, as_read_spec, build_recording
from .csv import _read_bytes

__all__ = ["TIME_NAMES", "mat_runs", "mat_version", "read_mat", "read_mat_runs"]

#: Names tried for the time vector when none is given.
TIME_NAMES = ("time", "t", "Time", "T", "tout")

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
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = scipy.io.loadmat(path, squeeze_me=True, simplify_cells=True)
    except NotImplementedError:
        raise FileFormatError(f"{where}: MAT v7.3 file could not be read as v5") from None
    except (ValueError, TypeError, OSError, EOFError, zlib.error, IndexError, KeyError,
            AttributeError, UnicodeDecodeError, OverflowError, MemoryError) as exc:
        msg = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise FileFormatError(f"{where}: not a readable MATLAB .mat file ({msg})") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _load_v73(where: str, path: str) -> dict[str, Any]:
    try:
        import h5py
    except ImportError:
        raise missing_dependency("h5py", "mat73") from None

    def conv(obj: Any, depth: int = 0) -> Any:
        if depth > 32:
            raise FileFormatError(f"{where}: groups nested deeper than 32 levels (a link loop?) at "
                                  f"{obj.name!r}")
        if isinstance(obj, h5py.Group):
            out = {}
            for k in obj:
                if k.startswith("#"):
                    continue
                link = obj.get(k, getlink=True)
                if isinstance(link, h5py.ExternalLink):
                    raise FileFormatError(f"{where}: {obj.name.rstrip('/')}/{k} is an external link to "
                                          f"{link.filename!r}: refused (a recording must be one file)")
                if isinstance(link, h5py.SoftLink):
                    raise FileFormatError(f"{where}: {obj.name.rstrip('/')}/{k} is a soft link to "
                                          f"{link.path!r}: refused (links can loop)")
                out[k] = conv(obj[k], depth + 1)
            return out
        arr = obj[()]
        cls = obj.attrs.get("MATLAB_class", b"double")
        cls = cls.decode() if isinstance(cls, bytes) else str(cls)
        if cls == "char" or not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiub":
            return None
        return np.asarray(arr).T  # h5py gives MATLAB's column-major arrays transposed

    try:
        with h5py.File(path, "r") as fh:
            out = conv(fh)
            return out if isinstance(out, dict) else {}
    except (OSError, KeyError, RuntimeError, ValueError, RecursionError) as exc:
        msg = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise FileFormatError(f"{where}: not a readable MAT v7.3 (HDF5) file ({msg})") from None


def _node(where: str, tree: Mapping[str, Any], name: str) -> tuple[Any, int | None]:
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
    return node, col


def _numeric(where: str, name: str, node: Any) -> NDArray[np.float64]:
    if isinstance(node, Mapping):
        raise FileFormatError(f"{where}: variable {name!r} is a struct (fields: "
                              f"{', '.join(map(str, list(node)[:20]))}); name a field with a dot, "
                              f"e.g. {name}.{next(iter(node), 'x')}")
    raw = np.asarray(node)
    if np.iscomplexobj(raw):
        raise FileFormatError(f"{where}: variable {name!r} is complex, expected real numbers")
    try:
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(f"{where}: variable {name!r} is not numeric ({type(node).__name__})") from None


def _runs_of(arr: NDArray[np.float64]) -> int:
    """Runs in a samples x runs matrix (1 for a vector)."""
    a = np.squeeze(arr)
    if a.ndim != 2:
        return 1
    return int(min(a.shape))


def _lookup(where: str, tree: Mapping[str, Any], name: str, run: int | None = None) -> NDArray[np.float64]:
    node, col = _node(where, tree, name)
    arr = _numeric(where, name, node)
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
    if arr.ndim == 2:
        mat = arr if arr.shape[0] >= arr.shape[1] else arr.T    # samples x runs
        if run is None:
            raise FileFormatError(f"{where}: variable {name!r} has shape {arr.shape}: {mat.shape[1]} runs of "
                                  f"{mat.shape[0]} samples; pick one with --run K (0-based) or read them "
                                  "all (fit reads every run of a .mat file jointly by default)")
        if not 0 <= run < mat.shape[1]:
            raise FileFormatError(f"{where}: --run {run} out of range: variable {name!r} has "
                                  f"{mat.shape[1]} runs (0..{mat.shape[1] - 1})")
        arr = mat[:, run]
    if arr.ndim != 1:
        raise FileFormatError(f"{where}: variable {name!r} has shape {arr.shape}, expected a vector "
                              "or a samples x runs matrix")
    return arr


def _time_name(where: str, tree: Mapping[str, Any], input_col: str) -> str:
    """The time variable: ``time``/``t``/... in the input's struct first, then at the top."""
    m = _COL.match(input_col)
    base = (m.group("name") if m else input_col).split(".")[:-1]
    for prefix in (base, []):
        node: Any = tree
        for part in prefix:
            node = node.get(part) if isinstance(node, Mapping) else None
        if isinstance(node, Mapping):
            for cand in TIME_NAMES:
                if cand in node and not isinstance(node[cand], Mapping):
                    return ".".join([*prefix, cand])
    raise FileFormatError(f"{where}: no time vector (tried {', '.join(TIME_NAMES)}; variables: "
                          f"{', '.join(map(str, sorted(tree)[:20])) or 'none'}); name it with --time-col")


def _vectors(tree: Mapping[str, Any], n: int, run: int | None, prefix: str = ""
             ) -> dict[str, NDArray[np.float64]]:
    """Numeric vectors of ``n`` samples (and the run's column of n x runs matrices) by dotted name."""
    out: dict[str, NDArray[np.float64]] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_vectors(v, n, run, key + "."))
            continue
        raw = np.asarray(v) if not isinstance(v, (str, bytes)) else np.zeros(0)
        if np.iscomplexobj(raw) or raw.dtype.kind not in "fiub":
            continue
        arr = np.squeeze(raw.astype(float))
        if arr.ndim == 2 and run is not None:
            mat = arr if arr.shape[0] >= arr.shape[1] else arr.T
            if mat.shape[0] == n and run < mat.shape[1]:
                out[key] = mat[:, run]
            continue
        if arr.ndim == 1 and arr.size == n:
            out[key] = arr
    return out


def _load(path: str | os.PathLike[str]) -> tuple[str, str, dict[str, Any]]:
    where, raw = _read_bytes(path)
    version = mat_version(where, raw)
    tree = _load_v73(where, str(path)) if version == "7.3" else _load_v5(where, str(path))
    return where, version, tree


def mat_runs(path: str | os.PathLike[str], *, input_col: str | None = None) -> int:
    """How many runs the input variable of a .mat file holds (samples x runs; 1 for a vector)."""
    where, _, tree = _load(path)
    node, _ = _node(where, tree, input_col or "input")
    return _runs_of(_numeric(where, input_col or "input", node))


def read_mat_runs(path: str | os.PathLike[str], spec: ReadSpec | None = None) -> list[Recording]:
    """Every run of a .mat file whose signals are samples x runs matrices, one Recording each
    (a file of vectors gives one); ``spec`` as in :func:`read_mat`."""
    spec = as_read_spec(spec)
    where, _, tree = _load(path)
    ic = spec.input_col or "input"
    node, _ = _node(where, tree, ic)
    n_runs = _runs_of(_numeric(where, ic, node))
    if n_runs == 1:
        return [read_mat(path, spec)]
    return [read_mat(path, spec, run=k) for k in range(n_runs)]


def read_mat(path: str | os.PathLike[str], spec: ReadSpec | None = None, *,
             run: int | None = None) -> Recording:
    """Read a MATLAB ``.mat`` recording (v4-v7 with scipy, v7.3 with h5py).

    Parameters
    ----------
    path : str or path-like
    spec : ReadSpec, optional
        The read options as in :func:`pilotmodel.io.read_csv` (None: the defaults).  Its columns
        are variable names (defaults: the first of :data:`TIME_NAMES` found, in the input's
        struct first; ``input``; ``output``); ``a.b`` reaches into a struct, ``name[k]`` takes
        column ``k`` of a matrix.
    run : int, optional
        The run (0-based column) to read where the variables are samples x runs matrices; such a
        file without ``run`` is refused (read every run with :func:`read_mat_runs`).

    Raises
    ------
    FileFormatError
        Not a MAT file, a variable missing (the message lists those present), not numeric,
        complex, or of a different length than the time vector; a damaged file; a v7.3 file
        with soft or external links.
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
    spec = as_read_spec(spec)
    where, version, tree = _load(path)
    ic, oc = spec.input_col or "input", spec.output_col or "output"
    tc = spec.time_col or _time_name(where, tree, ic)
    chosen = {tc: _lookup(where, tree, tc, run), ic: _lookup(where, tree, ic, run),
              oc: _lookup(where, tree, oc, run)}
    n = chosen[tc].size
    for name, arr in chosen.items():
        if arr.size != n:
            raise FileFormatError(f"{where}: variable {name!r} has {arr.size} samples, the time "
                                  f"vector {tc!r} has {n}")
    data: dict[str, NDArray[np.float64]] = dict(chosen)
    for k, v in _vectors(tree, n, run).items():
        if k not in data:
            data[k] = v
        short = k.rsplit(".", 1)[-1]
        if short not in data and short in ("ft", "fd"):
            data[short] = v     # forcing signals by their usual names, wherever they sit
    notes = [f"MAT v{version}"] + ([f"run {run}"] if run is not None else [])
    cols = Columns(where=where, data=data, rows=np.arange(1, n + 1, dtype=np.int64), row_word="sample",
                   notes=tuple(notes))
    return build_recording(cols, spec.with_columns(time_col=tc, input_col=ic, output_col=oc), fmt="mat")
