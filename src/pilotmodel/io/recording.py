"""One entry point for every recording format: :func:`read_recording`."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import FileFormatError, ParameterError
from ..signals import Recording
from ._table import ReadSpec, as_read_spec
from .csv import read_csv
from .matlab import read_mat
from .xplane import read_xplane

__all__ = ["FORMATS", "detect_format", "read_recording"]

FORMATS = ("csv", "xplane", "mat")


def detect_format(path: str | os.PathLike[str]) -> str:
    """Guess a recording's format: ``.mat`` (or a MAT header) -> "mat"; a text file whose first
    non-blank line is ``|``-separated -> "xplane"; anything else -> "csv"."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:  # the head is enough: never read a whole (perhaps huge) file here
            raw = fh.read(4096)
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise FileFormatError(f"{p}: is a folder, expected a recording file") from None
    if p.suffix.lower() == ".mat" or raw[:6] == b"MATLAB" or raw[:4] == b"\x89HDF":
        return "mat"
    head = raw[:4096].decode("utf-8", errors="replace")
    first = next((ln for ln in head.splitlines() if ln.strip()), "")
    if first.count("|") >= 2 and first.rstrip().endswith("|"):
        return "xplane"
    return "csv"


def read_recording(path: str | os.PathLike[str], spec: ReadSpec | None = None, *,
                   fmt: str | None = None) -> Recording:
    """Read a recording in any supported format.

    Parameters
    ----------
    path : str or path-like
    spec : ReadSpec, optional
        The read options (columns — or variables, header cells: each format has its defaults —,
        NaN policy, resampling, identifiers, units), passed to the format's reader; None for
        the defaults.
    fmt : {"csv", "xplane", "mat"}, optional
        None: by extension and content (see :func:`detect_format`).

    Returns
    -------
    Recording

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.csv"
    >>> _ = p.write_text("t,alt_dev,yoke\\n0,0,0\\n0.5,-1,0\\n1.0,-1,0.2\\n")
    >>> rec = read_recording(p, ReadSpec(time_col="t", input_col="alt_dev", output_col="yoke", pilot="p01"))
    >>> rec.provenance.fmt, rec.provenance.pilot, rec.n_samples
    ('csv', 'p01', 3)
    """
    if fmt is None:
        fmt = detect_format(path)
    if fmt not in FORMATS:
        raise ParameterError(f"fmt must be one of {FORMATS}, got {fmt!r}")
    spec = as_read_spec(spec)
    if fmt == "mat":
        return read_mat(path, spec)
    if fmt == "xplane":
        return read_xplane(path, spec)
    return read_csv(path, spec)
