"""The tidy results table of a batch: its layout, its rows, and reading it back.

One row per recording: who (file, pilot, session, trial), the fitted structure's parameters with
their standard deviations (``K_std``…) and 95 % interval bounds (``K_lo``, ``K_hi``…), the fit
metrics, the warnings, the wall time, and ``status`` (``ok`` or ``error``) with the reason in
``error``.  No other column name contains "error": the standard deviations are ``*_std``.

Which parameter columns a table has is its :class:`TableLayout`, fixed by the batch's
``--structure`` when the table is created (a CSV is appended to row by row, so its header cannot
grow):

* ``paper`` (the default): ``K, T1, T2, T3, tau`` — exactly the columns of the tables written
  before other structures existed (no ``structure`` column), so those stay valid and resumable;
* another structure (``gain-nm``, ``precision``…): a ``structure`` column after the identifiers,
  then that structure's parameters (:func:`pilotmodel.model.get_structure`, ``tau`` last);
* ``auto``: the ``structure`` column holds each row's chosen structure, and the parameter columns
  are the union of every structure's (:data:`AUTO_PARAMS`), empty where a row's structure lacks one.

The layout is read back from the header, so a table always says which ``--structure`` wrote it.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._display import html_block, html_table, one_line
from ..errors import FileFormatError, ParameterError
from ..model import PARAMETERS, STRUCTURE_NAMES, get_structure

__all__ = [
    "AUTO_PARAMS",
    "COLUMNS",
    "FIT_COLUMNS",
    "FLOAT_COLUMNS",
    "ID_COLUMNS",
    "INT_COLUMNS",
    "LAYOUT_CHOICES",
    "PARAMS",
    "STR_COLUMNS",
    "ResultsTable",
    "RowStatus",
    "StudyRow",
    "TableLayout",
    "csv_layout",
    "empty_row",
    "fit_layout",
    "format_csv_rows",
    "infer_layout",
    "layout_for",
    "layout_of_columns",
    "parse_csv_table",
    "read_csv_results",
]

#: The parameters of the default (``paper``) table, in the paper's order.
PARAMS: tuple[str, ...] = get_structure("paper").names


def _auto_params() -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for name in STRUCTURE_NAMES:
        seen.update(dict.fromkeys(n for n in get_structure(name).names if n != "tau"))
    return (*seen, "tau")


#: The parameter columns of an ``auto`` table: every structure's, in the structures' order, tau last.
AUTO_PARAMS: tuple[str, ...] = _auto_params()

#: What a table's layout may be: a structure name, or "auto" (each row its chosen structure).
LAYOUT_CHOICES: tuple[str, ...] = (*STRUCTURE_NAMES, "auto")

#: Status of a row: a fit, or a recording that could not be read or fitted ("" only in an empty row).
RowStatus = Literal["ok", "error", ""]

_NAN = math.nan

#: Identifier columns (every layout starts with them).
ID_COLUMNS: tuple[str, ...] = ("file", "pilot", "session", "trial")

#: The columns after the parameters, with their kinds (every layout ends with them).
_FIT_KINDS: tuple[tuple[str, str], ...] = (
    ("fit_percent", "float"), ("vaf", "float"), ("rmse", "float"), ("aic", "float"), ("bic", "float"),
    ("n_samples", "int"), ("n_recordings", "int"), ("rate_hz", "float"), ("duration_s", "float"),
    ("warnings", "str"), ("wall_time_s", "float"), ("status", "str"), ("error", "str"))

#: The fit's columns after the parameters (metrics, sizes, warnings, wall time, status, error).
FIT_COLUMNS: tuple[str, ...] = tuple(c for c, _ in _FIT_KINDS)

_SUFFIXES = ("", "_std", "_lo", "_hi")
_EMPTY = {"str": "", "int": 0, "float": _NAN}


@dataclass(frozen=True, kw_only=True, slots=True)
class TableLayout:
    """The columns of a results table, as the batch's ``--structure`` fixes them.

    Attributes
    ----------
    structure : str
        ``paper`` (default), another structure's name, or ``auto``.
    params : tuple of str
        The parameter columns: the structure's names, or for ``auto`` :data:`AUTO_PARAMS` (left
        empty, the default) or the columns an ``auto`` table read back holds (one written when
        the toolkit had other structures: every name must be in :data:`pilotmodel.model.PARAMETERS`).
    columns : tuple of str
        Every column in order (derived): identifiers, ``structure`` (not in a ``paper`` table),
        the parameters, their ``_std``, their ``_lo``, their ``_hi``, then :data:`FIT_COLUMNS`.
    kinds : mapping
        Column name -> "str", "float" or "int" (derived).

    Examples
    --------
    >>> lay = TableLayout(structure="gain-nm")
    >>> lay.params
    ('K', 'omega_nm', 'zeta_nm', 'tau')
    >>> lay.columns[:6]
    ('file', 'pilot', 'session', 'trial', 'structure', 'K')
    >>> TableLayout().columns == COLUMNS, "structure" in COLUMNS
    (True, False)
    >>> TableLayout(structure="auto", params=("K", "T1", "tau")).columns[4:8]
    ('structure', 'K', 'T1', 'tau')
    """

    structure: str = "paper"
    params: tuple[str, ...] = ()
    columns: tuple[str, ...] = field(init=False)
    kinds: Mapping[str, str] = field(init=False)

    def __post_init__(self) -> None:
        if self.structure not in LAYOUT_CHOICES:
            raise ParameterError(f"--structure {self.structure!r}: expected one of "
                                 f"{', '.join(LAYOUT_CHOICES)}")
        own = AUTO_PARAMS if self.structure == "auto" else get_structure(self.structure).names
        params = tuple(self.params) or own
        if params != own:
            unknown = [n for n in params if n not in PARAMETERS]
            if self.structure != "auto" or unknown or len(set(params)) != len(params):
                raise ParameterError(f"a --structure {self.structure} table has the parameter columns "
                                     f"{', '.join(own)}, got {', '.join(params)}")
        kinds: dict[str, str] = dict.fromkeys(ID_COLUMNS, "str")
        if self.structure != "paper":
            kinds["structure"] = "str"
        for suffix in _SUFFIXES:
            kinds.update({f"{p}{suffix}": "float" for p in params})
        kinds.update(_FIT_KINDS)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "columns", tuple(kinds))
        object.__setattr__(self, "kinds", MappingProxyType(kinds))

    @property
    def has_structure_column(self) -> bool:
        """Whether the rows name their structure (every layout but ``paper``'s)."""
        return self.structure != "paper"

    def row_structure(self, row: Mapping[str, Any]) -> str:
        """The structure of a row's estimates ("" for an error row of an ``auto`` table)."""
        if self.structure == "paper":
            return "paper"
        return str(row.get("structure", "") or ("" if self.structure == "auto" else self.structure))

    def empty(self) -> dict[str, Any]:
        """A row with every column 'not available' (NaN, 0 or ""), as a mutable dict."""
        return {c: _EMPTY[k] for c, k in self.kinds.items()}


_LAYOUTS: dict[str, TableLayout] = {name: TableLayout(structure=name) for name in LAYOUT_CHOICES}


def layout_for(structure: str | TableLayout) -> TableLayout:
    """The layout of a table written by ``batch --structure structure`` (a layout passes through).

    Raises
    ------
    ParameterError
        For a name that is neither a structure nor "auto".

    Examples
    --------
    >>> layout_for("auto").params[-1], len(layout_for("auto").params)
    ('tau', 13)
    """
    if isinstance(structure, TableLayout):
        return structure
    lay = _LAYOUTS.get(str(structure))
    return lay if lay is not None else TableLayout(structure=str(structure))


def layout_of_columns(columns: Sequence[str]) -> TableLayout | None:
    """The layout whose columns are exactly ``columns`` (a header read back), or None.

    Examples
    --------
    >>> layout_of_columns(layout_for("precision").columns).structure
    'precision'
    >>> layout_of_columns(["file", "K"]) is None
    True
    """
    cols = tuple(columns)
    for lay in _LAYOUTS.values():
        if lay.columns == cols:
            return lay
    # an auto table of other parameter columns (written when there were other structures)
    n_id, n_fit = len(ID_COLUMNS) + 1, len(FIT_COLUMNS)
    if (cols[:n_id] != (*ID_COLUMNS, "structure") or cols[len(cols) - n_fit:] != FIT_COLUMNS
            or (len(cols) - n_id - n_fit) % 4 or len(cols) - n_id - n_fit == 0):
        return None
    n = (len(cols) - n_id - n_fit) // 4
    params = cols[n_id:n_id + n]
    if any(name not in PARAMETERS for name in params):
        return None
    lay = TableLayout(structure="auto", params=params)
    return lay if lay.columns == cols else None


def infer_layout(rows: Sequence[Mapping[str, Any]]) -> TableLayout:
    """The layout of rows built in memory: from their ``structure`` values (none: ``paper``;
    several: ``auto``), or the one layout of rows that are :class:`StudyRow` objects.

    Examples
    --------
    >>> infer_layout([{"file": "a.csv", "K": 1.0}]).structure
    'paper'
    >>> infer_layout([{"structure": "gain-nm"}, {"structure": "paper"}]).structure
    'auto'
    """
    own = {r.layout.structure for r in rows if isinstance(r, StudyRow)}
    if len(own) == 1 and all(isinstance(r, StudyRow) for r in rows):
        return layout_for(own.pop())
    named = {str(r.get("structure") or "") for r in rows} - {""}
    if not named:
        return layout_for("paper")
    if len(named) == 1:
        (one,) = named
        return layout_for(one if one in STRUCTURE_NAMES else "auto")
    return layout_for("auto")


def _blank(value: Any) -> bool:
    return value is None or value == "" or (isinstance(value, float) and math.isnan(value))


def fit_layout(row: Mapping[str, Any], layout: TableLayout) -> dict[str, Any]:
    """``row`` as a row of ``layout``, or its error row when ``layout`` has no column for one of
    its values (a fit of a structure that an older ``auto`` table has no columns for): a value is
    never dropped silently.

    Examples
    --------
    >>> old = TableLayout(structure="auto", params=("K", "T1", "T2", "T3", "tau"))
    >>> row = empty_row("auto") | {"file": "a.csv", "structure": "gain-nm", "K": 2.0, "omega_nm": 9.0,
    ...                            "status": "ok"}
    >>> fit_layout(row, layout_for("auto"))["omega_nm"]
    9.0
    >>> bad = fit_layout(row, old)
    >>> bad["status"], bad["K"] != bad["K"], bad["error"][:63]
    ('error', True, "the table has no column for omega_nm of the fitted structure 'g")
    """
    lost = [c for c, v in row.items() if c not in layout.kinds and not _blank(v)]
    if not lost:
        return {c: row.get(c, v) for c, v in layout.empty().items()}
    out = layout.empty()
    for c in (*ID_COLUMNS, "n_recordings", "wall_time_s"):
        out[c] = row.get(c, out[c])
    shown = ", ".join(c for c in lost if not c.endswith(("_std", "_lo", "_hi"))) or ", ".join(lost)
    out.update(status="error", error=f"the table has no column for {shown} of the fitted structure "
                                     f"{row.get('structure', '')!r} (an auto table written with other "
                                     "structures' columns); fit into a new --out")
    return out


def _typed(kind: str, value: Any) -> Any:
    if kind == "str":
        return "" if value is None else str(value)
    if kind == "int":
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return 0
        return int(value)
    return _NAN if value is None else float(value)


@dataclass(frozen=True, kw_only=True, slots=True, eq=False)
class StudyRow(Mapping[str, Any]):
    """One row of the results table: who, the estimates, their uncertainty, the fit, the outcome.

    A row is a read-only mapping from column name to value (``row["K"]``), over the columns of its
    :class:`TableLayout`: the CSV and Parquet writers and readers are generated from the layout.

    Attributes
    ----------
    layout : TableLayout
        The table's columns (which ``--structure`` wrote it).
    cells : mapping
        Every column's value, typed (str, float or int; NaN, 0 or "" = not available):

        * ``file, pilot, session, trial`` (str): the recording (``joint:<pilot>`` for a pilot's
          joint fit) and who/when;
        * ``structure`` (str; not in a ``paper`` table): the structure of the estimates;
        * each parameter ``P`` of the layout with ``P_std`` (standard error) and ``P_lo``,
          ``P_hi`` (95 % interval), floats;
        * ``fit_percent, vaf, rmse, aic, bic`` (floats), ``n_samples, n_recordings`` (ints),
          ``rate_hz, duration_s`` (floats), ``warnings`` (the fit's warnings and the readers'
          notes, joined by `` | ``), ``wall_time_s``, ``status`` ("ok" or "error") and ``error``
          (why the row is an error row).

    Examples
    --------
    >>> row = StudyRow.from_mapping({"file": "a.csv", "pilot": "p1", "K": 1.5, "status": "ok"})
    >>> row["K"], row.status, row.structure, len(row) == len(COLUMNS)
    (1.5, 'ok', 'paper', True)
    >>> nm = StudyRow.from_mapping({"file": "b.csv", "structure": "gain-nm", "omega_nm": 9.5})
    >>> nm.layout.structure, nm["omega_nm"], nm.params
    ('gain-nm', 9.5, ('K', 'omega_nm', 'zeta_nm', 'tau'))
    """

    layout: TableLayout = field(default_factory=TableLayout)
    cells: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        given = self.cells
        full = {c: _typed(k, given.get(c)) if c in given else _EMPTY[k] for c, k in self.layout.kinds.items()}
        object.__setattr__(self, "cells", MappingProxyType(full))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], *, layout: TableLayout | str | None = None) -> StudyRow:
        """A row from a mapping of column values (unknown keys ignored, missing ones 'not available').

        ``layout`` None: the row's own (a StudyRow's), else from its ``structure`` value.
        """
        if layout is None:
            lay = values.layout if isinstance(values, StudyRow) else infer_layout([values])
        else:
            lay = layout_for(layout)
        if isinstance(values, StudyRow) and values.layout.structure == lay.structure:
            return values
        return cls(layout=lay, cells={k: v for k, v in values.items() if k in lay.kinds})

    @classmethod
    def of_fit(cls, *, layout: TableLayout, structure: str, file: str, pilot: str, session: str,
               trial: str, estimates: Mapping[str, float], std: Mapping[str, float],
               ci95: Mapping[str, tuple[float, float]], fit_percent: float, vaf: float, rmse: float,
               aic: float, bic: float, n_samples: int, n_recordings: int, rate_hz: float,
               duration_s: float, warnings: str, wall_time_s: float = _NAN) -> StudyRow:
        """The ``ok`` row of a fit of ``structure``: its estimates with their std and interval.

        Raises
        ------
        ParameterError
            When ``layout`` has no column for one of the estimates (a fit of another structure
            than the table holds).
        """
        extra = [p for p in estimates if p not in layout.params]
        if extra or (layout.structure not in ("auto", structure)):
            raise ParameterError(f"a fit of structure {structure!r} does not go in a table of "
                                 f"--structure {layout.structure} (columns for {', '.join(layout.params)})")
        cols: dict[str, Any] = {}
        for p, v in estimates.items():
            lo, hi = ci95.get(p, (_NAN, _NAN))
            cols.update({p: float(v), f"{p}_std": float(std.get(p, _NAN)), f"{p}_lo": float(lo),
                         f"{p}_hi": float(hi)})
        return cls(layout=layout, cells={
            "file": file, "pilot": pilot, "session": session, "trial": trial, "structure": structure,
            **cols, "fit_percent": fit_percent, "vaf": vaf, "rmse": rmse, "aic": aic, "bic": bic,
            "n_samples": n_samples, "n_recordings": n_recordings, "rate_hz": rate_hz,
            "duration_s": duration_s, "warnings": warnings, "wall_time_s": wall_time_s, "status": "ok"})

    @property
    def status(self) -> str:
        """``ok``, ``error`` ("" in an empty row)."""
        return str(self.cells["status"])

    @property
    def file(self) -> str:
        """The recording (``joint:<pilot>`` for a joint fit)."""
        return str(self.cells["file"])

    @property
    def structure(self) -> str:
        """The structure of the estimates (``paper`` in a ``paper`` table; "" for an error row of an
        ``auto`` table)."""
        return self.layout.row_structure(self.cells)

    @property
    def params(self) -> tuple[str, ...]:
        """The parameters this row's structure has ("" structure: none)."""
        s = self.structure
        return get_structure(s).names if s else ()

    def to_dict(self) -> dict[str, Any]:
        """A plain (mutable) dict of the columns, in order."""
        return dict(self.cells)

    def __getitem__(self, key: str) -> Any:
        return self.cells[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.layout.columns)

    def __len__(self) -> int:
        return len(self.layout.columns)


_PAPER = _LAYOUTS["paper"]

#: Every column of the default (``paper``) table, in order; other layouts: :class:`TableLayout`.
COLUMNS: tuple[str, ...] = _PAPER.columns

#: Columns of the ``paper`` table holding floating-point numbers (empty cell / null = not available).
FLOAT_COLUMNS: tuple[str, ...] = tuple(c for c, k in _PAPER.kinds.items() if k == "float")

#: Columns holding integers (the same in every layout).
INT_COLUMNS: tuple[str, ...] = tuple(c for c, k in _PAPER.kinds.items() if k == "int")

#: Columns of the ``paper`` table holding text (other layouts add ``structure``).
STR_COLUMNS: tuple[str, ...] = tuple(c for c, k in _PAPER.kinds.items() if k == "str")


def empty_row(layout: TableLayout | str | None = None) -> dict[str, Any]:
    """A row with every column set to 'not available' (NaN, 0 or ""), as a mutable dict.

    ``layout`` (default ``paper``) names the table's columns.

    Examples
    --------
    >>> row = empty_row()
    >>> row["file"], row["status"], row["K"] != row["K"]     # NaN: not available
    ('', '', True)
    >>> empty_row("gain-nm")["structure"], "T1" in empty_row("gain-nm")
    ('', False)
    """
    return layout_for(layout or "paper").empty()


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        x = float(value)
        return repr(x) if math.isfinite(x) else ""
    if isinstance(value, int | np.integer):
        return str(int(value))
    return " ".join(str(value).split())  # one line, no stray blanks


def format_csv_rows(rows: Sequence[Mapping[str, Any]], *, header: bool = False,
                    layout: TableLayout | str | None = None) -> str:
    """Return ``rows`` as CSV text (``\\n`` line ends), each row complete, floats at full precision.

    ``layout`` (default ``paper``) gives the columns; a row's keys outside it are not written.

    Examples
    --------
    >>> text = format_csv_rows([empty_row() | {"file": "a.csv", "K": 0.1 + 0.2}], header=True)
    >>> text.splitlines()[0].split(",")[:5]
    ['file', 'pilot', 'session', 'trial', 'K']
    >>> text.splitlines()[1].split(",")[:5]
    ['a.csv', '', '', '', '0.30000000000000004']
    >>> format_csv_rows([], header=True, layout="gain-nm").split(",")[4:6]
    ['structure', 'K']
    """
    cols = layout_for(layout or "paper").columns
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return buf.getvalue()


def _convert(kind: str, text: str) -> Any:
    if kind == "str":
        return text
    if kind == "int":
        try:
            return int(text) if text else 0
        except ValueError:
            return int(float(text))
    try:
        return float(text) if text else math.nan
    except ValueError:
        return math.nan


def _not_a_table(source: str, header: Sequence[str]) -> FileFormatError:
    missing = [c for c in COLUMNS if c not in header]
    return FileFormatError(
        f"{source} line 1: not a pilotmodel results table"
        + (f" (missing columns {', '.join(missing[:5])})" if missing else " (columns differ)")
        + "; choose another --out or move the file away")


def csv_layout(text: str, *, source: str) -> TableLayout | None:
    """The layout named by the header of a results CSV (None when it has no complete line yet).

    Raises
    ------
    FileFormatError
        When the first line is not the header of any layout.

    Examples
    --------
    >>> csv_layout(format_csv_rows([], header=True, layout="lead-nm"), source="r.csv").structure
    'lead-nm'
    """
    end = text.find("\n")
    if end < 0:
        return None
    header = next(csv.reader([text[:end]]), [])
    lay = layout_of_columns(header)
    if lay is None:
        raise _not_a_table(source, header)
    return lay


def parse_csv_table(text: str, *, source: str) -> tuple[list[dict[str, Any]], int]:
    """Parse a results CSV; return the complete rows and the byte length of the complete part.

    The header says the table's layout (:func:`csv_layout`); each row is a dict of its columns.
    A last line without its line end (a write cut short by a crash) is not returned: the caller
    truncates the file to the returned length before appending.

    Raises
    ------
    FileFormatError
        When the header is not a results header or a complete row has the wrong number of cells.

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
    lay = csv_layout(complete, source=source)
    assert lay is not None  # a complete first line
    cols, kinds = lay.columns, lay.kinds
    reader = csv.reader(lines)
    next(reader)
    rows: list[dict[str, Any]] = []
    for lineno, cells in enumerate(reader, start=2):
        if not cells:
            continue
        if len(cells) != len(cols):
            raise FileFormatError(
                f"{source} line {lineno}: {len(cells)} cells, the header has {len(cols)}"
            )
        rows.append({c: _convert(kinds[c], v) for c, v in zip(cols, cells, strict=True)})
    return rows, len(complete.encode("utf-8"))


@dataclass(frozen=True, kw_only=True, slots=True)
class ResultsTable:
    """A results table read back: its rows, with typed access to columns.

    Attributes
    ----------
    rows : tuple of StudyRow
        One row per recording (mappings given are made rows of the table's layout; each is also a
        mapping keyed by the layout's columns).
    path : str
        Where it was read from ("" when built in memory).
    layout : TableLayout or None
        The columns (which ``--structure`` wrote the table); None: from the rows
        (:func:`infer_layout`: their ``structure`` values, ``paper`` when they name none).

    Examples
    --------
    >>> row = empty_row() | {"file": "a.csv", "pilot": "p1", "K": 1.5, "status": "ok"}
    >>> tab = ResultsTable(rows=(row,))
    >>> tab.n_rows, tab.column("K").tolist(), tab.ok().n_rows, tab.structures()
    (1, [1.5], 1, ('paper',))
    >>> nm = {"file": "b.csv", "structure": "gain-nm", "omega_nm": 9.0, "status": "ok"}
    >>> mixed = ResultsTable(rows=(row | {"structure": "paper"}, nm))
    >>> mixed.layout.structure, mixed.structures(), mixed.of_structure("gain-nm").params
    ('auto', ('gain-nm', 'paper'), ('K', 'omega_nm', 'zeta_nm', 'tau'))
    """

    rows: tuple[Mapping[str, Any], ...]  # made StudyRow objects in __post_init__
    path: str = ""
    layout: TableLayout | None = None  # made the rows' layout in __post_init__

    def __post_init__(self) -> None:
        rows = tuple(self.rows)
        lay = layout_for(self.layout) if self.layout is not None else infer_layout(rows)
        object.__setattr__(self, "layout", lay)
        object.__setattr__(self, "rows", tuple(StudyRow.from_mapping(r, layout=lay) for r in rows))

    @property
    def structure(self) -> str:
        """The ``--structure`` the table was written with (a structure name, or ``auto``)."""
        assert self.layout is not None
        return self.layout.structure

    @property
    def params(self) -> tuple[str, ...]:
        """The parameter columns (for ``auto``: every structure's)."""
        assert self.layout is not None
        return self.layout.params

    @property
    def columns(self) -> tuple[str, ...]:
        """Every column, in order."""
        assert self.layout is not None
        return self.layout.columns

    @property
    def n_rows(self) -> int:
        """Number of rows."""
        return len(self.rows)

    def column(self, name: str) -> NDArray[Any]:
        """Return a column as an array (float64 for numbers, object for text)."""
        assert self.layout is not None
        kind = self.layout.kinds.get(name)
        if kind is None:
            raise KeyError(f"no column {name!r}; the columns are {', '.join(self.columns)}")
        vals = [r[name] for r in self.rows]
        if kind == "str":
            return np.array(vals, dtype=object)
        return np.array(vals, dtype=np.float64)

    def ok(self) -> ResultsTable:
        """The rows with status ``ok``."""
        return ResultsTable(rows=tuple(r for r in self.rows if r["status"] == "ok"), path=self.path,
                            layout=self.layout)

    def errors(self) -> ResultsTable:
        """The error rows."""
        return ResultsTable(rows=tuple(r for r in self.rows if r["status"] != "ok"), path=self.path,
                            layout=self.layout)

    def files(self) -> tuple[str, ...]:
        """The ``file`` of every row."""
        return tuple(str(r["file"]) for r in self.rows)

    def structures(self) -> tuple[str, ...]:
        """The structures of the ``ok`` rows, sorted (one for a table of one ``--structure``)."""
        return tuple(sorted({r.structure for r in self.rows  # type: ignore[attr-defined]
                             if r["status"] == "ok"} - {""}))

    def of_structure(self, structure: str) -> ResultsTable:
        """The ``ok`` rows fitted with ``structure`` and every error row, as a table of that
        structure's columns (an ``auto`` table split by structure)."""
        lay = layout_for(structure)
        if lay.structure == "auto":
            raise ParameterError("of_structure takes a structure name, got 'auto'")
        if lay.structure == self.structure:
            return self
        keep = tuple(r for r in self.rows
                     if r["status"] != "ok" or r.structure == lay.structure)  # type: ignore[attr-defined]
        return ResultsTable(rows=keep, path=self.path, layout=lay)

    def __repr__(self) -> str:
        n_ok = sum(r["status"] == "ok" for r in self.rows)
        return one_line("ResultsTable", [("n_rows", self.n_rows), ("ok", n_ok), ("error", self.n_rows - n_ok),
                                         *([("structure", self.structure)] if self.structure != "paper"
                                           else []),
                                         ("path", self.path or "(memory)")])

    def _repr_html_(self, max_rows: int = 20) -> str:
        """The first ``max_rows`` rows (identifiers, estimates, fit, status) as HTML (Jupyter's display)."""
        lead = ("structure",) if self.structure != "paper" else ()
        cols = ("pilot", "session", "trial", *lead, *self.params, "fit_percent", "status")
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
    lay = csv_layout(text, source=str(p))
    rows, _ = parse_csv_table(text, source=str(p))
    return ResultsTable(rows=tuple(rows), path=str(p), layout=lay)
