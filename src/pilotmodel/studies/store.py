"""Append-safe, resumable results stores (CSV, and Parquet through a journal).

Safety rules, relied on by the batch:

* rows are appended whole: each batch of rows is one ``write`` on a file opened ``O_APPEND``,
  followed by ``fsync``, with SIGINT and SIGTERM blocked meanwhile, so neither a crash nor Ctrl-C
  leaves half a row or loses a row already reported as written;
* a last line cut short by a hard kill (``SIGKILL``, power loss) is cut off when the store is opened
  again;
* a new table is created with its header atomically (never an empty or header-less file);
* rewriting (dropping rows) goes through a temporary file and a rename;
* a table holds the fits of one ``--structure`` (its :class:`~pilotmodel.studies.table.TableLayout`,
  read back from its header): opening it for a batch of another ``--structure`` is refused before
  anything is written, never mixed.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._files import atomic_write_text
from ..errors import FileFormatError, ParameterError
from .parquet import journal_path, merge_rows, read_parquet_results, read_parquet_rows, write_parquet_rows
from .table import (
    ResultsTable,
    TableLayout,
    csv_layout,
    format_csv_rows,
    layout_for,
    parse_csv_table,
    read_csv_results,
)

__all__ = ["CsvStore", "ParquetStore", "ResultsStore", "check_layout", "existing_layout", "open_store",
           "output_format", "read_results"]


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    sigs = {signal.SIGINT, signal.SIGTERM}
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - non-POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def output_format(path: str | os.PathLike[str], fmt: str | None = None) -> str:
    """Return "csv" or "parquet": ``fmt`` when given, else from the extension of ``path``.

    Examples
    --------
    >>> output_format("results.csv"), output_format("results.parquet"), output_format("r.txt", "csv")
    ('csv', 'parquet', 'csv')
    """
    if fmt is not None:
        if fmt not in ("csv", "parquet"):
            raise ParameterError(f"--format must be csv or parquet, got {fmt!r}")
        return fmt
    ext = Path(path).suffix.lower()
    if ext == ".csv":
        return "csv"
    if ext == ".parquet":
        return "parquet"
    raise ParameterError(
        f"--out {os.fspath(path)!r}: cannot tell the format from the extension {ext or '(none)'!r}; "
        "use .csv or .parquet, or give --format"
    )


def check_layout(path: str | os.PathLike[str], have: TableLayout, want: TableLayout | None) -> None:
    """Refuse to append fits of ``want``'s structure to a table written with ``have``'s.

    Raises
    ------
    ParameterError
        One line naming the file, the rule and both ``--structure`` values.

    Examples
    --------
    >>> check_layout("r.csv", layout_for("paper"), layout_for("paper"))
    >>> try:
    ...     check_layout("r.csv", layout_for("paper"), layout_for("gain-nm"))
    ... except ParameterError as exc:
    ...     print(str(exc).split(";")[0])
    --out r.csv: the table was written with --structure paper, this batch asks for --structure gain-nm
    """
    if want is None or have.structure == want.structure:
        return
    raise ParameterError(
        f"--out {os.fspath(path)}: the table was written with --structure {have.structure}, this batch "
        f"asks for --structure {want.structure}; one results table holds the fits of one --structure "
        f"(their columns differ): resume it with --structure {have.structure}, or give another --out")


class CsvStore:
    """A CSV results table opened for appending.

    ``layout`` is the table's columns (the batch's ``--structure``): a new table gets them; an
    existing one keeps its own, and one of another layout is refused (:func:`check_layout`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.table import empty_row
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.csv"
    >>> with CsvStore(path) as store:
    ...     store.append([empty_row() | {"file": "a.csv", "status": "ok"}])
    >>> with CsvStore(path) as store:
    ...     [r["file"] for r in store.rows]
    ['a.csv']
    """

    def __init__(self, path: str | os.PathLike[str], *, layout: TableLayout | str | None = None) -> None:
        self.path = Path(path)
        self.rows: list[dict[str, Any]] = []
        self._fd: int | None = None
        want = layout_for(layout) if layout is not None else None
        self.layout: TableLayout = want or layout_for("paper")
        self._open(want)

    def _open(self, want: TableLayout | None) -> None:
        p = self.path
        if p.exists() and p.stat().st_size > 0:
            try:
                text = p.read_bytes().decode("utf-8")
            except UnicodeDecodeError:
                raise FileFormatError(f"{p}: exists and is not a results table (not UTF-8 text); "
                                      "choose another --out") from None
            have = csv_layout(text, source=str(p))
            if have is not None:
                check_layout(p, have, want)
                self.layout = have
            rows, good = parse_csv_table(text, source=str(p))
            if good == 0:
                atomic_write_text(p, format_csv_rows([], header=True, layout=self.layout))
            elif good < len(text.encode("utf-8")):
                with _signals_blocked():
                    os.truncate(p, good)  # drop a last line cut short by a hard kill
            self.rows = rows
        else:
            p.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(p, format_csv_rows([], header=True, layout=self.layout))
        self._fd = os.open(p, os.O_WRONLY | os.O_APPEND)

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Append ``rows`` durably (one write, then fsync) before returning."""
        if not rows:
            return
        if self._fd is None:
            raise ValueError(f"{self.path}: store is closed")
        data = format_csv_rows(rows, layout=self.layout).encode("utf-8")
        with _signals_blocked():
            view = memoryview(data)
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
            os.fsync(self._fd)
        self.rows.extend(dict(r) for r in rows)

    def rewrite(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Replace the whole table by ``rows`` (atomically)."""
        self.close()
        atomic_write_text(self.path, format_csv_rows(rows, header=True, layout=self.layout))
        self.rows = [dict(r) for r in rows]
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def close(self) -> None:
        """Close the file (every appended row is already on disk)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> CsvStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ParquetStore:
    """A Parquet results table with a CSV append journal (see :mod:`pilotmodel.studies.parquet`).

    ``layout`` as for :class:`CsvStore`: the Parquet file's and the journal's columns must be it.
    """

    def __init__(self, path: str | os.PathLike[str], *, layout: TableLayout | str | None = None) -> None:
        self.path = Path(path)
        want = layout_for(layout) if layout is not None else None
        base, later, have = read_parquet_rows(self.path)  # raises when pyarrow is missing
        if have is not None:
            check_layout(self.path, have, want)
        self.layout: TableLayout = have or want or layout_for("paper")
        self._base = base
        self._journal = CsvStore(journal_path(self.path), layout=self.layout)
        self.rows: list[dict[str, Any]] = merge_rows(base, later)

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Append ``rows`` durably to the journal."""
        self._journal.append(rows)
        self.rows = merge_rows(self.rows, rows)

    def rewrite(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Replace the whole table by ``rows`` (atomically) and empty the journal."""
        write_parquet_rows(self.path, rows, layout=self.layout)
        self._base = [dict(r) for r in rows]
        self._journal.rewrite([])
        self.rows = list(self._base)

    def close(self) -> None:
        """Write the Parquet file from its rows and the journal (atomically), then drop the journal."""
        if self._journal._fd is None:
            return
        self._journal.close()
        write_parquet_rows(self.path, self.rows, layout=self.layout)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self._journal.path)

    def __enter__(self) -> ParquetStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


ResultsStore = CsvStore | ParquetStore


def open_store(path: str | os.PathLike[str], *, fmt: str | None = None,
               layout: TableLayout | str | None = None) -> ResultsStore:
    """Open (or create) the results table at ``path`` for appending; ``fmt`` "csv" or "parquet".

    ``layout`` (a :class:`~pilotmodel.studies.table.TableLayout` or a ``--structure`` value): the
    columns of a new table; an existing table of another layout is refused (:func:`check_layout`).
    None takes an existing table's, or ``paper``'s for a new one.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.table import empty_row
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.csv"
    >>> with open_store(path) as store:
    ...     store.append([empty_row() | {"file": "a.csv", "K": 0.5, "status": "ok"}])
    >>> read_results(path).files()
    ('a.csv',)
    """
    kind = output_format(path, fmt)
    if Path(path).is_dir():
        raise ParameterError(f"--out {os.fspath(path)!r} is a folder; give a .csv or .parquet file")
    return CsvStore(path, layout=layout) if kind == "csv" else ParquetStore(path, layout=layout)


def existing_layout(path: str | os.PathLike[str], *, fmt: str | None = None) -> TableLayout | None:
    """The layout of the results table at ``path`` (None when there is none yet, or no header).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "r.csv"
    >>> existing_layout(path) is None
    True
    >>> with open_store(path, layout="precision"):
    ...     pass
    >>> existing_layout(path).structure
    'precision'
    """
    p = Path(path)
    if output_format(p, fmt) == "parquet":
        if not p.exists() and not journal_path(p).exists():
            return None
        return read_parquet_rows(p)[2]
    if not p.is_file() or p.stat().st_size == 0:
        return None
    with p.open("rb") as fh:
        first = fh.readline()
    try:
        return csv_layout(first.decode("utf-8"), source=str(p))
    except UnicodeDecodeError:
        raise FileFormatError(f"{p}: exists and is not a results table (not UTF-8 text); "
                              "choose another --out") from None


def read_results(path: str | os.PathLike[str], *, fmt: str | None = None) -> ResultsTable:
    """Read a results table written by the batch (CSV, or Parquet with its journal).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.table import empty_row
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "r.csv"
    >>> with open_store(path) as s:
    ...     s.append([empty_row() | {"file": "a.csv", "K": 0.5, "status": "ok"}])
    >>> read_results(path).column("K").tolist()
    [0.5]
    """
    if output_format(path, fmt) == "parquet":
        return read_parquet_results(path)
    return read_csv_results(path)


