"""The tidy results table of a batch: its columns, its rows, and reading it back.

One row per recording: who (file, pilot, session, trial), the five parameters with their standard
deviations (``K_std``…) and 95 % interval bounds (``K_lo``, ``K_hi``…), the fit metrics, the
warnings, the wall time, and ``status`` (``ok`` or ``error``) with the reason in ``error``.  No other
column name contains "error": the standard deviations are ``*_std``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._display import html_block, html_table, one_line
from ..errors import FileFormatError

__all__ = [
    "COLUMNS",
    "FLOAT_COLUMNS",
    "ID_COLUMNS",
    "INT_COLUMNS",
    "PARAMS",
    "ResultsTable",
    "empty_row",
    "format_csv_rows",
    "parse_csv_table",
    "read_csv_results",
]

#: The model parameters, in the paper's order.
PARAMS: tuple[str, ...] = ("K", "T1", "T2", "T3", "tau")

#: Identifier columns.
ID_COLUMNS: tuple[str, ...] = ("file", "pilot", "session", "trial")

_METRICS = ("fit_percent", "vaf", "rmse", "aic", "bic")

#: Columns holding floating-point numbers (empty cell / null = not available).
FLOAT_COLUMNS: tuple[str, ...] = (
    *PARAMS,
    *(f"{p}_std" for p in PARAMS),
    *(f"{p}_lo" for p in PARAMS),
    *(f"{p}_hi" for p in PARAMS),
    *_METRICS,
    "rate_hz",
    "duration_s",
    "wall_time_s",
)

#: Columns holding integers.
INT_COLUMNS: tuple[str, ...] = ("n_samples", "n_recordings")

#: Every column of the results table, in order.
COLUMNS: tuple[str, ...] = (
    *ID_COLUMNS,
    *FLOAT_COLUMNS[: 4 * len(PARAMS) + len(_METRICS)],
    "n_samples",
    "n_recordings",
    "rate_hz",
    "duration_s",
    "warnings",
    "wall_time_s",
    "status",
    "error",
)

_STR_COLUMNS = frozenset(("file", "pilot", "session", "trial", "warnings", "status", "error"))


def empty_row() -> dict[str, Any]:
    """A row with every column set to 'not available' (NaN, 0 or "")."""
    row: dict[str, Any] = {}
    for c in COLUMNS:
        if c in _STR_COLUMNS:
            row[c] = ""
        elif c in INT_COLUMNS:
            row[c] = 0
        else:
            row[c] = math.nan
    return row


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        x = float(value)
        return repr(x) if math.isfinite(x) else ""
    if isinstance(value, int | np.integer):
        return str(int(value))
    return " ".join(str(value).split())  # one line, no stray blanks


def format_csv_rows(rows: Sequence[Mapping[str, Any]], *, header: bool = False) -> str:
    """Return ``rows`` as CSV text (``\\n`` line ends), each row complete, floats at full precision."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in COLUMNS])
    return buf.getvalue()


def _convert(name: str, text: str) -> Any:
    if name in _STR_COLUMNS:
        return text
    if name in INT_COLUMNS:
        try:
            return int(text) if text else 0
        except ValueError:
            return int(float(text))
    try:
        return float(text) if text else math.nan
    except ValueError:
        return math.nan


def parse_csv_table(text: str, *, source: str) -> tuple[list[dict[str, Any]], int]:
    """Parse a results CSV; return the complete rows and the byte length of the complete part.

    A last line without its line end (a write cut short by a crash) is not returned: the caller
    truncates the file to the returned length before appending.

    Raises
    ------
    FileFormatError
        When the header is not the results header or a complete row has the wrong number of cells.
    """
    if not text:
        return [], 0
    end = text.rfind("\n") + 1
    complete = text[:end]
    lines = complete.splitlines()
    if not lines:
        return [], 0
    reader = csv.reader(lines)
    header = next(reader)
    if tuple(header) != COLUMNS:
        missing = [c for c in COLUMNS if c not in header]
        raise FileFormatError(
            f"{source} line 1: not a pilotmodel results table"
            + (f" (missing columns {', '.join(missing[:5])})" if missing else " (columns differ)")
            + "; choose another --out or move the file away"
        )
    rows: list[dict[str, Any]] = []
    for lineno, cells in enumerate(reader, start=2):
        if not cells:
            continue
        if len(cells) != len(COLUMNS):
            raise FileFormatError(
                f"{source} line {lineno}: {len(cells)} cells, the header has {len(COLUMNS)}"
            )
        rows.append({c: _convert(c, v) for c, v in zip(COLUMNS, cells, strict=True)})
    return rows, len(complete.encode("utf-8"))


@dataclass(frozen=True, kw_only=True, slots=True)
class ResultsTable:
    """A results table read back: its rows, with typed access to columns.

    Attributes
    ----------
    path : str
        Where it was read from ("" when built in memory).
    rows : tuple of mappings
        One mapping per row, keyed by :data:`COLUMNS`.

    Examples
    --------
    >>> row = empty_row() | {"file": "a.csv", "pilot": "p1", "K": 1.5, "status": "ok"}
    >>> tab = ResultsTable(rows=(row,))
    >>> tab.n_rows, tab.column("K").tolist(), tab.ok().n_rows
    (1, [1.5], 1)
    """

    rows: tuple[Mapping[str, Any], ...]
    path: str = ""

    def __post_init__(self) -> None:
        fixed = []
        for r in self.rows:
            full = empty_row()
            full.update({k: v for k, v in r.items() if k in full})
            fixed.append(MappingProxyType(full))
        object.__setattr__(self, "rows", tuple(fixed))

    @property
    def n_rows(self) -> int:
        """Number of rows."""
        return len(self.rows)

    def column(self, name: str) -> NDArray[Any]:
        """Return a column as an array (float64 for numbers, object for text)."""
        if name not in COLUMNS:
            raise KeyError(f"no column {name!r}; the columns are {', '.join(COLUMNS)}")
        vals = [r[name] for r in self.rows]
        if name in _STR_COLUMNS:
            return np.array(vals, dtype=object)
        return np.array(vals, dtype=np.float64)

    def ok(self) -> ResultsTable:
        """The rows with status ``ok``."""
        return ResultsTable(rows=tuple(r for r in self.rows if r["status"] == "ok"), path=self.path)

    def errors(self) -> ResultsTable:
        """The error rows."""
        return ResultsTable(rows=tuple(r for r in self.rows if r["status"] != "ok"), path=self.path)

    def files(self) -> tuple[str, ...]:
        """The ``file`` of every row."""
        return tuple(str(r["file"]) for r in self.rows)

    def __repr__(self) -> str:
        n_ok = sum(r["status"] == "ok" for r in self.rows)
        return one_line("ResultsTable", [("n_rows", self.n_rows), ("ok", n_ok), ("error", self.n_rows - n_ok),
                                         ("path", self.path or "(memory)")])

    def _repr_html_(self, max_rows: int = 20) -> str:
        """The first ``max_rows`` rows (identifiers, estimates, fit, status) as HTML (Jupyter's display)."""
        cols = ("pilot", "session", "trial", *PARAMS, "fit_percent", "status")
        rows = [[r[c] for c in cols] for r in self.rows[:max_rows]]
        more = (f"{self.n_rows - max_rows} more rows",) if self.n_rows > max_rows else ()
        return html_block(f"ResultsTable: {self.n_rows} rows{' from ' + self.path if self.path else ''}",
                          html_table(rows, header=cols, digits=4), notes=more)


def read_csv_results(path: str | os.PathLike[str]) -> ResultsTable:
    """Read a results CSV written by the batch; an incomplete last line (a cut write) is ignored.

    Raises
    ------
    FileFormatError
        When the file is missing, empty or not a results table.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileFormatError(f"{p}: results table not found") from None
    except UnicodeDecodeError:
        raise FileFormatError(f"{p}: not a text (CSV) results table") from None
    if not text.strip():
        raise FileFormatError(f"{p}: results table is empty")
    rows, _ = parse_csv_table(text, source=str(p))
    return ResultsTable(rows=tuple(rows), path=str(p))
