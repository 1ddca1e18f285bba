"""The tidy results table of a batch: its columns, its rows, and reading it back.

One row per recording: who (file, pilot, session, trial), the five parameters with their standard
deviations (``K_std``…) and 95 % interval bounds (``K_lo``, ``K_hi``…), the fit metrics, the
warnings, the wall time, and ``status`` (``ok`` or ``error``) with the reason in ``error``.  No other
column name contains "error": the standard deviations are ``*_std``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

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
    "STR_COLUMNS",
    "ResultsTable",
    "RowStatus",
    "StudyRow",
    "empty_row",
    "format_csv_rows",
    "parse_csv_table",
    "read_csv_results",
]

#: The model parameters, in the paper's order.
PARAMS: tuple[str, ...] = ("K", "T1", "T2", "T3", "tau")

#: Status of a row: a fit, or a recording that could not be read or fitted ("" only in an empty row).
RowStatus = Literal["ok", "error", ""]

_NAN = math.nan


@dataclass(frozen=True, kw_only=True, slots=True, eq=False)
class StudyRow(Mapping[str, Any]):
    """One row of the results table: who, the estimates, their uncertainty, the fit, the outcome.

    The table's columns (:data:`COLUMNS`), their order and their types are this class's fields:
    the CSV and Parquet writers and readers are generated from them.  A row is also a read-only
    mapping from column name to value (``row["K"]``), as the table's rows always were.

    Attributes
    ----------
    file, pilot, session, trial : str
        The recording (``joint:<pilot>`` for a pilot's joint fit) and who/when.
    K, T1, T2, T3, tau : float
        The estimates (NaN when not available).
    K_std ... tau_std : float
        Their standard errors.
    K_lo ... tau_hi : float
        Their 95 % interval bounds.
    fit_percent, vaf, rmse, aic, bic : float
        The fit's metrics, as the fit reports them.
    n_samples, n_recordings : int
    rate_hz, duration_s : float
    warnings : str
        The fit's warnings and the readers' notes, joined by `` | ``.
    wall_time_s : float
    status : {"ok", "error"}
    error : str
        Why the row is an error row.

    Examples
    --------
    >>> row = StudyRow(file="a.csv", pilot="p1", K=1.5, status="ok")
    >>> row["K"], row.status, len(row) == len(COLUMNS)
    (1.5, 'ok', True)
    """

    file: str = ""
    pilot: str = ""
    session: str = ""
    trial: str = ""
    K: float = _NAN
    T1: float = _NAN
    T2: float = _NAN
    T3: float = _NAN
    tau: float = _NAN
    K_std: float = _NAN
    T1_std: float = _NAN
    T2_std: float = _NAN
    T3_std: float = _NAN
    tau_std: float = _NAN
    K_lo: float = _NAN
    T1_lo: float = _NAN
    T2_lo: float = _NAN
    T3_lo: float = _NAN
    tau_lo: float = _NAN
    K_hi: float = _NAN
    T1_hi: float = _NAN
    T2_hi: float = _NAN
    T3_hi: float = _NAN
    tau_hi: float = _NAN
    fit_percent: float = _NAN
    vaf: float = _NAN
    rmse: float = _NAN
    aic: float = _NAN
    bic: float = _NAN
    n_samples: int = 0
    n_recordings: int = 0
    rate_hz: float = _NAN
    duration_s: float = _NAN
    warnings: str = ""
    wall_time_s: float = _NAN
    status: RowStatus = ""
    error: str = ""

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> StudyRow:
        """A row from a mapping of column values (unknown keys ignored, missing ones 'not available')."""
        return cls(**{k: v for k, v in values.items() if k in _KINDS})

    @classmethod
    def of_fit(cls, *, file: str, pilot: str, session: str, trial: str, estimates: Mapping[str, float],
               std: Mapping[str, float], ci95: Mapping[str, tuple[float, float]], fit_percent: float,
               vaf: float, rmse: float, aic: float, bic: float, n_samples: int, n_recordings: int,
               rate_hz: float, duration_s: float, warnings: str, wall_time_s: float = _NAN) -> StudyRow:
        """The ``ok`` row of a fit: the estimates of :data:`PARAMS` with their std and interval."""
        cols: dict[str, Any] = {}
        for p in PARAMS:
            lo, hi = ci95.get(p, (_NAN, _NAN))
            cols.update({p: float(estimates[p]), f"{p}_std": float(std.get(p, _NAN)), f"{p}_lo": float(lo),
                         f"{p}_hi": float(hi)})
        return cls.from_mapping({
            "file": file, "pilot": pilot, "session": session, "trial": trial, **cols,
            "fit_percent": fit_percent, "vaf": vaf, "rmse": rmse, "aic": aic, "bic": bic,
            "n_samples": n_samples, "n_recordings": n_recordings, "rate_hz": rate_hz,
            "duration_s": duration_s, "warnings": warnings, "wall_time_s": wall_time_s, "status": "ok"})

    def to_dict(self) -> dict[str, Any]:
        """A plain (mutable) dict of the columns, in order."""
        return {c: getattr(self, c) for c in COLUMNS}

    def __getitem__(self, key: str) -> Any:
        if key not in _KINDS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(COLUMNS)

    def __len__(self) -> int:
        return len(COLUMNS)


_TYPE_KIND = {"str": "str", "RowStatus": "str", "float": "float", "int": "int"}
#: Column name -> "str", "float" or "int", from the fields of :class:`StudyRow`.
_KINDS: dict[str, str] = {f.name: _TYPE_KIND[str(f.type)] for f in dataclasses.fields(StudyRow)}

#: Every column of the results table, in order (the fields of :class:`StudyRow`).
COLUMNS: tuple[str, ...] = tuple(_KINDS)

#: Identifier columns.
ID_COLUMNS: tuple[str, ...] = ("file", "pilot", "session", "trial")

#: Columns holding floating-point numbers (empty cell / null = not available).
FLOAT_COLUMNS: tuple[str, ...] = tuple(c for c, k in _KINDS.items() if k == "float")

#: Columns holding integers.
INT_COLUMNS: tuple[str, ...] = tuple(c for c, k in _KINDS.items() if k == "int")

#: Columns holding text.
STR_COLUMNS: tuple[str, ...] = tuple(c for c, k in _KINDS.items() if k == "str")

_STR_COLUMNS = frozenset(STR_COLUMNS)


def empty_row() -> dict[str, Any]:
    """A row with every column set to 'not available' (NaN, 0 or ""), as a mutable dict.

    Examples
    --------
    >>> row = empty_row()
    >>> row["file"], row["status"], row["K"] != row["K"]     # NaN: not available
    ('', '', True)
    """
    return StudyRow().to_dict()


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
    """Return ``rows`` as CSV text (``\\n`` line ends), each row complete, floats at full precision.

    Examples
    --------
    >>> text = format_csv_rows([empty_row() | {"file": "a.csv", "K": 0.1 + 0.2}], header=True)
    >>> text.splitlines()[0].split(",")[:5]
    ['file', 'pilot', 'session', 'trial', 'K']
    >>> text.splitlines()[1].split(",")[:5]
    ['a.csv', '', '', '', '0.30000000000000004']
    """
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

    Examples
    --------
    >>> text = format_csv_rows([empty_row() | {"file": "a.csv", "K": 0.5}], header=True)
    >>> rows, length = parse_csv_table(text + "b.csv,cut sh", source="r.csv")
    >>> [r["file"] for r in rows], rows[0]["K"], length == len(text)
    (['a.csv'], 0.5, True)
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
    rows : tuple of StudyRow
        One row per recording (mappings given are made rows; each is also a mapping keyed by
        :data:`COLUMNS`).

    Examples
    --------
    >>> row = empty_row() | {"file": "a.csv", "pilot": "p1", "K": 1.5, "status": "ok"}
    >>> tab = ResultsTable(rows=(row,))
    >>> tab.n_rows, tab.column("K").tolist(), tab.ok().n_rows
    (1, [1.5], 1)
    """

    rows: tuple[Mapping[str, Any], ...]  # made StudyRow objects in __post_init__
    path: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "rows", tuple(r if isinstance(r, StudyRow) else StudyRow.from_mapping(r)
                                               for r in self.rows))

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

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "r.csv"
    >>> _ = path.write_text(format_csv_rows([empty_row() | {"file": "a.csv", "status": "ok"}], header=True))
    >>> read_csv_results(path).files()
    ('a.csv',)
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
