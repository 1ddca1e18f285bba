"""Parquet results tables (the ``parquet`` extra: pyarrow), the one module that imports pyarrow.

A Parquet file cannot be appended to row by row, so a batch writing ``results.parquet`` keeps a
*journal*: the hidden CSV ``.results.parquet.journal.csv`` beside it, appended and fsynced one row
at a time exactly like a CSV results table.  When the batch ends (normally or on Ctrl-C) the Parquet
file is rewritten atomically from its old rows plus the journal, and the journal is removed.  After
a crash the journal survives: the next batch and :func:`read_parquet_results` merge it (a row of the
journal replaces the Parquet row of the same file).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .._files import atomic_write_bytes
from ..errors import FileFormatError, missing_dependency
from .table import (
    COLUMNS,
    ResultsTable,
    TableLayout,
    csv_layout,
    infer_layout,
    layout_for,
    layout_of_columns,
    parse_csv_table,
)

__all__ = ["journal_path", "merge_rows", "read_parquet_results", "read_parquet_rows", "write_parquet_rows"]


def _pyarrow() -> Any:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise missing_dependency("pyarrow", "parquet") from None
    return pa, pq


def journal_path(path: str | os.PathLike[str]) -> Path:
    """The append journal that goes with the Parquet table at ``path``.

    Examples
    --------
    >>> journal_path("out/results.parquet").as_posix()
    'out/.results.parquet.journal.csv'
    """
    p = Path(path)
    return p.with_name(f".{p.name}.journal.csv")


def merge_rows(base: Sequence[Mapping[str, Any]],
               later: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows of ``base`` then ``later``, one per ``file``: a later row replaces an earlier one.

    Examples
    --------
    >>> merged = merge_rows([{"file": "a.csv", "status": "error"}, {"file": "b.csv", "status": "ok"}],
    ...                     [{"file": "a.csv", "status": "ok"}])
    >>> [(r["file"], r["status"]) for r in merged]
    [('b.csv', 'ok'), ('a.csv', 'ok')]
    """
    out: dict[str, dict[str, Any]] = {}
    for r in (*base, *later):
        out.pop(str(r["file"]), None)
        out[str(r["file"])] = dict(r)
    return list(out.values())


def _schema(pa: Any, layout: TableLayout) -> Any:
    arrow = {"str": pa.string(), "int": pa.int64(), "float": pa.float64()}
    return pa.schema([pa.field(c, arrow[k]) for c, k in layout.kinds.items()])


def write_parquet_rows(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]], *,
                       layout: TableLayout | str | None = None) -> None:
    """Write ``rows`` as the Parquet table at ``path``, atomically (temporary file, then rename).

    ``layout`` gives the columns (default: from the rows, :func:`~pilotmodel.studies.table.infer_layout`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.table import empty_row
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.parquet"
    >>> write_parquet_rows(path, [empty_row() | {"file": "a.csv", "K": 0.5, "status": "ok"}])
    >>> read_parquet_results(path).column("K").tolist()
    [0.5]
    >>> write_parquet_rows(path, [{"file": "b.csv", "structure": "gain-nm", "omega_nm": 9.0}],
    ...                    layout="gain-nm")
    >>> tab = read_parquet_results(path)
    >>> tab.structure, tab.column("omega_nm").tolist()
    ('gain-nm', [9.0])
    """
    pa, pq = _pyarrow()
    lay = layout_for(layout) if layout is not None else infer_layout(rows)
    empty = lay.empty()
    data = {c: [r.get(c, empty[c]) for r in rows] for c in lay.columns}
    table = pa.Table.from_pydict(data, schema=_schema(pa, lay))
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


def _read_parquet_rows(p: Path) -> tuple[list[dict[str, Any]], TableLayout]:
    pa, pq = _pyarrow()
    try:
        table = pq.read_table(p)
    except (pa.ArrowInvalid, OSError) as exc:
        raise FileFormatError(f"{p}: not a readable Parquet file ({' '.join(str(exc).split())})") from None
    lay = layout_of_columns(table.column_names)
    if lay is None:
        missing = [c for c in COLUMNS if c not in table.column_names]
        why = f"missing columns {', '.join(missing[:5])}" if missing else "columns differ"
        raise FileFormatError(f"{p}: not a pilotmodel results table ({why}); choose another --out")
    cols = {c: table.column(c).to_pylist() for c in lay.columns}
    rows = []
    for i in range(table.num_rows):
        r = lay.empty()
        for c in lay.columns:
            v = cols[c][i]
            if v is not None:
                r[c] = v
        rows.append(r)
    return rows, lay


def read_parquet_rows(path: str | os.PathLike[str]
                      ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], TableLayout | None]:
    """Return (rows of the Parquet file, rows of its journal, the layout); the rows may be empty,
    the layout None when neither file has a header yet.

    Raises
    ------
    FileFormatError
        When the two files hold tables of different layouts (a journal left by a batch of another
        ``--structure``), or either is not a results table.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.parquet"
    >>> read_parquet_rows(path)                     # neither file yet
    ([], [], None)
    >>> write_parquet_rows(path, [{"file": "a.csv", "structure": "lead-nm", "TL": 0.4}], layout="lead-nm")
    >>> base, later, lay = read_parquet_rows(path)
    >>> base[0]["TL"], later, lay.structure
    (0.4, [], 'lead-nm')
    """
    p = Path(path)
    base: list[dict[str, Any]] = []
    lay: TableLayout | None = None
    if p.exists():
        base, lay = _read_parquet_rows(p)
    j = journal_path(p)
    later: list[dict[str, Any]] = []
    if j.exists():
        text = j.read_text(encoding="utf-8")
        jlay = csv_layout(text, source=str(j))
        if lay is not None and jlay is not None and jlay.structure != lay.structure:
            raise FileFormatError(f"{j}: the journal holds a --structure {jlay.structure} table, "
                                  f"{p.name} a --structure {lay.structure} one; move one of them away")
        later, _ = parse_csv_table(text, source=str(j))
        lay = lay or jlay
    return base, later, lay


def read_parquet_results(path: str | os.PathLike[str]) -> ResultsTable:
    """Read a Parquet results table, merging rows left in its journal by a crashed batch.

    Raises
    ------
    FileFormatError
        When neither the table nor its journal exists, or the file is not a results table.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.table import empty_row
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.parquet"
    >>> write_parquet_rows(path, [empty_row() | {"file": "a.csv", "status": "ok"}])
    >>> read_parquet_results(path).files()
    ('a.csv',)
    """
    p = Path(path)
    if not p.exists() and not journal_path(p).exists():
        raise FileFormatError(f"{p}: results table not found")
    base, later, lay = read_parquet_rows(p)
    return ResultsTable(rows=tuple(merge_rows(base, later)), path=str(p), layout=lay)
