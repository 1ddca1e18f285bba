"""CSV recordings: a header row, then one row per sample.

Any column names (chosen by the time/input/output options; defaults ``time``,
``input``, ``output``); comma, semicolon or tab separators, detected from the
header; ``#`` comment lines and blank lines are skipped; empty cells and
``nan``/``-nan``/``NA`` read as missing values, which the NaN policy then
refuses, drops or interpolates.  Every other numeric column becomes a
channel of the Recording.  :func:`write_csv` writes ``time,input,output``
then every channel, with full precision (``repr``), so a round trip is
bit-exact.
"""

from __future__ import annotations

import csv as _csv
import io as _io
import os

import numpy as np
from numpy.typing import NDArray

from .._files import atomic_write
from ..errors import FileFormatError, ParameterError
from ..signals import Recording
from ._table import (
    MAX_LINE_BYTES,
    Columns,
    ReadSpec,
    as_read_spec,
    build_recording,
    parse_number,
    read_file_bytes,
    read_text,
)

__all__ = ["read_csv", "write_csv"]

_MISSING = {"", "nan", "-nan", "+nan", "na", "n/a", "null", "none", "nan(ind)", "-nan(ind)"}
_DELIMS = {",": "comma", ";": "semicolon", "\t": "tab"}


def _read_bytes(path: str | os.PathLike[str], *, max_line: int | None = None) -> tuple[str, bytes]:
    """Read a file whole (see :func:`pilotmodel.io._table.read_file_bytes`)."""
    return read_file_bytes(path, max_line=max_line)


def _to_float(cell: str, decimal: str) -> float:
    s = cell.strip()
    if s.lower() in _MISSING:
        return float("nan")
    if decimal == ",":
        s = s.replace(",", ".")
    return parse_number(s)


def _parse_fast(where: str, body: list[str], body_idx: list[int], names: list[str], delimiter: str,
                decimal: str) -> Columns | None:
    """The common case at C speed: every cell a plain number and every row complete.

    numpy's text reader takes the body lines; it accepts a subset of what the careful parser
    takes (ASCII float syntax, no digit-group underscores, no quotes) and converts with the same
    routine as Python's ``float``, so where it succeeds the values are the same bit for bit.
    Anything else — a quoted or empty cell, a short or long row, a text cell, a NaN (whose sign
    the careful parser drops) — returns None, and the careful cell-by-cell parser then reads the
    file with its rules and its located messages.
    """
    if not body:
        return None
    if decimal == ",":
        body = [ln.replace(",", ".") for ln in body]
    try:
        table = np.loadtxt(body, dtype=np.float64, delimiter=delimiter, comments=None, ndmin=2)
    except ValueError:
        return None
    if table.shape != (len(body), len(names)) or np.isnan(table).any():
        return None
    data = {name: np.ascontiguousarray(table[:, j]) for j, name in enumerate(names)}
    return Columns(where=where, data=data, rows=np.asarray(body_idx, dtype=np.int64) + 1,
                   row_word="line", notes=(), text={})


def parse_csv_text(where: str, text: str, *, delimiter: str | None = None,
                   decimal: str = ".") -> Columns:
    """Parse CSV text into numeric columns (see the module docstring for the rules)."""
    if decimal not in (".", ","):
        raise ParameterError(f"decimal must be '.' or ',', got {decimal!r}")
    lines = text.splitlines()
    hdr_i = next((i for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")), None)
    if hdr_i is None:
        raise FileFormatError(f"{where}: no header row (only blank or comment lines)")
    header_line = lines[hdr_i]
    if delimiter is None:
        counts = {d: header_line.count(d) for d in _DELIMS}
        delimiter = max(counts, key=lambda d: counts[d])
        if counts[delimiter] == 0:
            delimiter = ","
    elif delimiter not in _DELIMS:
        raise ParameterError(f"delimiter must be one of ',', ';', tab; got {delimiter!r}")
    if decimal == "," and delimiter == ",":
        raise ParameterError("decimal ',' needs a semicolon or tab separator, the file uses commas")
    try:
        header = next(_csv.reader([header_line], delimiter=delimiter))
    except _csv.Error as exc:
        raise FileFormatError(f"{where} line {hdr_i + 1}: not readable as a CSV header ({exc})") from None
    names: list[str] = []
    seen: dict[str, int] = {}
    for j, h in enumerate(header):
        h = h.strip().strip('"').strip()
        if not h:
            h = f"column {j + 1}"
        seen[h] = seen.get(h, 0) + 1
        names.append(h if seen[h] == 1 else f"{h}#{seen[h]}")
    ncol = len(names)
    while ncol > 1 and names[-1].startswith("column ") and header[-1].strip() == "":
        names.pop()  # a trailing separator on the header line
        ncol -= 1
    try:
        float(names[0].replace(",", "."))
        numeric_header = True
    except ValueError:
        numeric_header = False
    if numeric_header:
        raise FileFormatError(
            f"{where} line {hdr_i + 1}: the first row holds numbers ({header_line[:40]!r}), "
            "expected a header row naming the columns"
        )
    rest = lines[hdr_i + 1:]
    stripped = list(map(str.strip, rest))
    if "" not in stripped and "#" not in "".join(stripped):  # no blank or comment line (C-speed scans)
        body_idx = list(range(hdr_i + 1, len(lines)))
        body_lines = rest
    else:
        body_idx = [i for i in range(hdr_i + 1, len(lines))
                    if lines[i].strip() and not lines[i].lstrip().startswith("#")]
        body_lines = [lines[i] for i in body_idx]
    del stripped
    fast = _parse_fast(where, body_lines, body_idx, names, delimiter, decimal)
    if fast is not None:
        return fast
    # One reader per line: a stray quote must not swallow the following lines into one
    # field (a CSV row is one line here; quoted newlines are not a recording's format).
    try:
        body = [next(_csv.reader([lines[i]], delimiter=delimiter), []) for i in body_idx]
    except _csv.Error as exc:
        raise FileFormatError(f"{where}: not readable as CSV ({exc})") from None
    cells: list[list[str]] = []
    for row, i in zip(body, body_idx, strict=True):
        if len(row) > ncol and all(not c.strip() for c in row[ncol:]):
            row = row[:ncol]
        if len(row) != ncol:
            raise FileFormatError(
                f"{where} line {i + 1}: {len(row)} cell(s), expected {ncol} as in the header "
                f"({delimiter!r}-separated: {', '.join(names[:6])}{'...' if ncol > 6 else ''})"
            )
        cells.append(row)
    data: dict[str, NDArray[np.float64]] = {}
    text_cols: dict[str, tuple[str, int]] = {}
    notes: list[str] = []
    rows = np.array([i + 1 for i in body_idx], dtype=np.int64)
    for j, name in enumerate(names):
        col = [r[j] for r in cells]
        out = np.empty(len(col))
        text_col = False
        for k, c in enumerate(col):
            try:
                out[k] = _to_float(c, decimal)
            except ValueError:
                first_real = next((m for m, cc in enumerate(col) if cc.strip().lower() not in _MISSING), k)
                if k == first_real and j > 0:
                    text_col = True  # a text column (labels...): not a channel; judged below if used
                    break
                raise FileFormatError(
                    f"{where} line {rows[k]}: column {name!r} is not a number ({c.strip()[:30]!r})"
                ) from None
        if text_col:
            k0 = next(m for m, cc in enumerate(col) if cc.strip().lower() not in _MISSING)
            text_cols[name] = (col[k0].strip(), int(rows[k0]))
            notes.append(f"column {name!r} is text, not read")
            continue
        data[name] = out
    return Columns(where=where, data=data, rows=rows, row_word="line", notes=tuple(notes),
                   text=text_cols)


def read_csv(path: str | os.PathLike[str], spec: ReadSpec | None = None, *, delimiter: str | None = None,
             decimal: str = ".", require_output: bool = True) -> Recording:
    """Read a CSV recording.

    The read options shared by every reader (columns, NaN policy, resampling, identifiers,
    units) come as one :class:`~pilotmodel.io.ReadSpec`; the keywords are the CSV file's own
    layout and whether this call needs an output column.  Cells are Python float syntax without
    digit-group underscores (``1_0`` is refused, not read as 10); a column name the header
    repeats is refused when the repeats hold different values; a line longer than
    :data:`~pilotmodel.io._table.MAX_LINE_BYTES` is refused while reading.

    Parameters
    ----------
    path : str or path-like
        The file.
    spec : ReadSpec, optional
        Columns (defaults ``time``, ``input``, ``output``; matched exactly, then ignoring case,
        spaces and underscores), NaN policy (drops and interpolations are reported in
        ``provenance.notes``), resampling and the stamps' tolerance, identifiers and units;
        None for the defaults.
    delimiter : str, optional
        ``","``, ``";"`` or tab; detected from the header when None.
    decimal : {".", ","}
        Decimal mark (a comma needs a semicolon or tab separator).
    require_output : bool
        False accepts a file without the output column (y = 0), e.g. an input for simulation.

    Returns
    -------
    Recording

    Raises
    ------
    FileFormatError
        Missing, empty or binary file; missing column; a cell that is not a number (the message
        names the line and column).
    DataError
        NaN refused, time not increasing, duplicate stamps, non-uniform sampling.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.csv"
    >>> _ = p.write_text("time;input;output\\n0;0;0\\n0.1;1;0.5\\n0.2;1;0.7\\n")
    >>> rec = read_csv(p)
    >>> rec.n_samples, rec.dt, rec.y.tolist()
    (3, 0.1, [0.0, 0.5, 0.7])
    >>> rec = read_csv(p, ReadSpec(output_col="input", pilot="p01"))
    >>> rec.y.tolist(), rec.provenance.pilot
    ([0.0, 1.0, 1.0], 'p01')
    """
    spec = as_read_spec(spec)
    where, raw = _read_bytes(path, max_line=MAX_LINE_BYTES)
    text = read_text(where, raw)
    del raw
    cols = parse_csv_text(where, text, delimiter=delimiter, decimal=decimal)
    default_output: str | None = "output"
    if not require_output and spec.output_col is None \
            and not any(k.lower() == "output" for k in cols.data):
        default_output = None
    return build_recording(cols, spec, fmt="csv", default_output=default_output)


def write_csv(path: str | os.PathLike[str], recording: Recording) -> None:
    """Write a recording as CSV (atomically): ``time,input,output`` then every channel.

    Values are written with ``repr`` (shortest exact form), so reading the file back gives the
    same arrays bit for bit; NaN in a channel is written as ``nan``.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from pilotmodel.signals import Recording
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.csv"
    >>> rec = Recording(t=np.arange(3) / 3, u=[0.0, 1 / 3, 2.0], y=[0.0, 0.1, np.pi])
    >>> write_csv(p, rec)
    >>> back = read_csv(p)
    >>> bool(np.array_equal(back.y, rec.y) and np.array_equal(back.t, rec.t))
    True
    """
    names = ["time", "input", "output", *recording.channels]
    for name in names[3:]:
        if any(ch in name for ch in ",\"\n\r"):
            raise ParameterError(
                f"channel name {name!r} cannot be written to CSV (contains , \" or a newline)")
    if len(set(names)) != len(names):
        raise ParameterError(f"channel names clash with time/input/output: {names[3:]}")
    cols = [recording.t, recording.u, recording.y, *recording.channels.values()]
    buf = _io.StringIO()
    buf.write(",".join(names) + "\n")
    mat = np.column_stack(cols).tolist()
    buf.writelines(",".join(map(repr, row)) + "\n" for row in mat)
    with atomic_write(path, newline="") as fh:
        fh.write(buf.getvalue())
