"""Write a recording row by row as it arrives, so that a recorder killed at any moment
leaves files readable up to their last whole row.

Two files grow side by side: a CSV with the project's columns (``time,input,output``
then the channels, values in ``repr`` so the float32 values X-Plane sent are kept bit
for bit) and an X-Plane ``Data.txt`` (``|``-separated, 15-character cells with 5
decimals, CRLF, a leading empty line, as X-Plane writes it).  Rows are collected for
at most ``flush_s`` seconds and then appended with **one** ``write()`` per file of
whole rows only, so a kill (even SIGKILL) never cuts a row: the kernel completes a
write to a regular file it has begun.  The files are synced to disk every
``sync_s`` seconds against power loss.  ``pilotmodel.io.read_csv`` and
``read_xplane`` read both files at any point of the recording.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from ..errors import ParameterError

__all__ = ["CSV_NAME", "TXT_NAME", "LiveWriter", "check_out_dir", "txt_cell"]

#: File names inside the output folder (Data.txt is the name X-Plane gives its disk output).
CSV_NAME = "recording.csv"
TXT_NAME = "Data.txt"


def check_out_dir(out_dir: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
    """Create ``out_dir`` if needed and check that a recording can be written there.

    Raises
    ------
    ParameterError
        ``out_dir`` is a file, cannot be created or written, or already holds a
        recording (unless ``overwrite``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> check_out_dir(d / "new") == d / "new"
    True
    >>> _ = (d / "new" / "Data.txt").write_text("")
    >>> check_out_dir(d / "new")                      # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: --out ...: already holds Data.txt; choose a new folder (or --overwrite)
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".pilotmodel-probe-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    if not overwrite:
        held = [n for n in (CSV_NAME, TXT_NAME, "summary.json") if (out / n).exists()]
        if held:
            raise ParameterError(f"--out {out}: already holds {', '.join(held)}; choose a new folder "
                                 "(or --overwrite)")
    return out


def txt_cell(x: float, width: int = 15, decimals: int = 5) -> str:
    """One Data.txt cell: right-aligned in ``width - 1`` characters, then `` |``.

    Examples
    --------
    >>> txt_cell(2900.0), txt_cell(float("nan"))
    ('    2900.00000 |', '          -nan |')
    """
    if not math.isfinite(x):
        s = "-nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    else:
        s = f"{x:.{decimals}f}"
        if len(s) > width - 1:
            s = f"{x:.{max(width - 8, 1)}e}"
    return s.rjust(width - 1) + " |"


class LiveWriter:
    """Append whole rows to ``recording.csv`` and ``Data.txt`` in ``out_dir``.

    Parameters
    ----------
    out_dir : path-like
        A folder checked by :func:`check_out_dir`.
    csv_columns : sequence of str
        CSV header (``time, input, output`` first).
    txt_cells : sequence of str
        Data.txt header cells (``name,unit``).
    overwrite : bool
        Replace existing files.
    flush_s, sync_s : float
        Longest time rows wait in memory; interval between ``fsync`` calls.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> w = LiveWriter(d, csv_columns=["time", "input", "output"], txt_cells=["_real,_time", "_elev,yoke1"])
    >>> w.add([0.0, 0.0, 0.25], [10.0, 0.25]); w.close()
    >>> (d / "recording.csv").read_text()
    'time,input,output\\n0.0,0.0,0.25\\n'
    """

    def __init__(self, out_dir: str | os.PathLike[str], *, csv_columns: Sequence[str],
                 txt_cells: Sequence[str], overwrite: bool = False, flush_s: float = 0.1,
                 sync_s: float = 1.0) -> None:
        for c in csv_columns:
            if not c or any(ch in c for ch in ",\"\n\r"):
                raise ParameterError(f"CSV column name {c!r} is empty or holds , \" or a newline")
        for c in txt_cells:
            if "|" in c or "," not in c:
                raise ParameterError(f"Data.txt cell {c!r} must be 'name,unit' without '|'")
        self.out = Path(out_dir)
        self.csv_path = self.out / CSV_NAME
        self.txt_path = self.out / TXT_NAME
        self._ncsv, self._ntxt = len(csv_columns), len(txt_cells)
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_TRUNC if overwrite else os.O_EXCL)
        try:
            self._fcsv = os.open(self.csv_path, flags, 0o666)
        except OSError as exc:
            raise ParameterError(f"--out {self.out}: cannot create {CSV_NAME} "
                                 f"({exc.strerror or exc})") from None
        try:
            self._ftxt = os.open(self.txt_path, flags, 0o666)
        except OSError as exc:
            os.close(self._fcsv)
            raise ParameterError(f"--out {self.out}: cannot create {TXT_NAME} "
                                 f"({exc.strerror or exc})") from None
        self.rows = 0
        self._csv: list[str] = []
        self._txt: list[str] = []
        self._flush_s, self._sync_s = float(flush_s), float(sync_s)
        self._last_flush = self._last_sync = time.monotonic()
        self._closed = False
        self._write(self._fcsv, ",".join(csv_columns) + "\n")
        self._write(self._ftxt, "\r\n" + "".join(c.rjust(14) + " |" for c in txt_cells) + "\r\n")

    @staticmethod
    def _write(fd: int, text: str) -> None:
        data = memoryview(text.encode("ascii"))
        while data:
            n = os.write(fd, data)
            data = data[n:]

    def add(self, csv_values: Sequence[float], txt_values: Sequence[float]) -> None:
        """Queue one row (flushed within ``flush_s``)."""
        if len(csv_values) != self._ncsv or len(txt_values) != self._ntxt:
            raise ParameterError(f"row of {len(csv_values)}/{len(txt_values)} values for {self._ncsv}/"
                                 f"{self._ntxt} columns")
        self._csv.append(",".join(map(repr, map(float, csv_values))) + "\n")
        self._txt.append("".join(txt_cell(float(v)) for v in txt_values) + "\r\n")
        self.rows += 1
        now = time.monotonic()
        if now - self._last_flush >= self._flush_s:
            self.flush(now)

    def flush(self, now: float | None = None) -> None:
        """Append the queued rows: one write of whole rows per file."""
        now = time.monotonic() if now is None else now
        if self._csv:
            self._write(self._fcsv, "".join(self._csv))
            self._write(self._ftxt, "".join(self._txt))
            self._csv.clear()
            self._txt.clear()
        self._last_flush = now
        if now - self._last_sync >= self._sync_s:
            os.fsync(self._fcsv)
            os.fsync(self._ftxt)
            self._last_sync = now

    def close(self) -> None:
        """Flush, sync and close; with no row written, remove both files (nothing half-made is left)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
            os.fsync(self._fcsv)
            os.fsync(self._ftxt)
        finally:
            os.close(self._fcsv)
            os.close(self._ftxt)
            if self.rows == 0:
                for p in (self.csv_path, self.txt_path):
                    with contextlib.suppress(OSError):
                        p.unlink()
