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
from .table import COLUMNS, INT_COLUMNS, ResultsTable, empty_row, parse_csv_table

__all__ = ["journal_path", "merge_rows", "read_parquet_results", "write_parquet_rows"]

_STR = ("file", "pilot", "session", "trial", "warnings", "status", "error")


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


def _schema(pa: Any) -> Any:
    fields = []
    for c in COLUMNS:
        if c in _STR:
            fields.append(pa.field(c, pa.string()))
        elif c in INT_COLUMNS:
            fields.append(pa.field(c, pa.int64()))
        else:
            fields.append(pa.field(c, pa.float64()))
    return pa.schema(fields)


def write_parquet_rows(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``rows`` as the Parquet table at ``path``, atomically (temporary file, then rename).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.table import empty_row
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.parquet"
    >>> write_parquet_rows(path, [empty_row() | {"file": "a.csv", "K": 0.5, "status": "ok"}])
    >>> read_parquet_results(path).column("K").tolist()
    [0.5]
    """
    pa, pq = _pyarrow()
    schema = _schema(pa)
    data = {c: [r.get(c, empty_row()[c]) for r in rows] for c in COLUMNS}
    table = pa.Table.from_pydict(data, schema=schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


def _read_parquet_rows(p: Path) -> list[dict[str, Any]]:
    pa, pq = _pyarrow()
    try:
        table = pq.read_table(p)
    except (pa.ArrowInvalid, OSError) as exc:
        raise FileFormatError(f"{p}: not a readable Parquet file ({' '.join(str(exc).split())})") from None
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise FileFormatError(f"{p}: not a pilotmodel results table (missing columns "
                              f"{', '.join(missing[:5])}); choose another --out")
    cols = {c: table.column(c).to_pylist() for c in COLUMNS}
    rows = []
    for i in range(table.num_rows):
        r = empty_row()
        for c in COLUMNS:
            v = cols[c][i]
            if v is not None:
                r[c] = v
        rows.append(r)
    return rows


def read_parquet_rows(path: str | os.PathLike[str]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Return (rows of the Parquet file, rows of its journal); either may be empty."""
    p = Path(path)
    base = _read_parquet_rows(p) if p.exists() else []
    j = journal_path(p)
    later: list[dict[str, Any]] = []
    if j.exists():
        later, _ = parse_csv_table(j.read_text(encoding="utf-8"), source=str(j))
    return base, later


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
    base, later = read_parquet_rows(p)
    return ResultsTable(rows=tuple(merge_rows(base, later)), path=str(p))
