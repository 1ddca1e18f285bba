"""Turn parsed columns into a validated :class:`~pilotmodel.signals.Recording`.

Shared by the CSV, X-Plane and MATLAB readers: column choice, the NaN policy,
time-stamp checks (increasing, no duplicates, uniform within a tolerance or
resampled on request) and the provenance notes that report what was done.
Every refusal is a :class:`~pilotmodel.errors.DataError` or
:class:`~pilotmodel.errors.FileFormatError` naming the file, the line (or
variable) and the column, the rule, and the value received.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from .._validate import as_float
from ..errors import DataError, FileFormatError, ParameterError
from ..signals import Provenance, Recording

__all__ = [
    "MAX_LINE_BYTES",
    "NAN_POLICIES",
    "ColumnAliases",
    "Columns",
    "NanPolicy",
    "ReadSpec",
    "as_read_spec",
    "build_recording",
    "check_binary",
    "parse_number",
    "read_file_bytes",
    "read_text",
]

#: What to do with a missing value (empty, NaN) in a chosen column.
NanPolicy = Literal["refuse", "drop", "interpolate"]
NAN_POLICIES: tuple[str, ...] = get_args(NanPolicy)

#: The longest line a text recording may hold (1 MiB).  A recording's row is a few hundred bytes
#: (an X-Plane row with 100 columns is 1.5 kB); a longer line is a file that is not a recording,
#: refused while reading, before it costs memory.
MAX_LINE_BYTES = 1 << 20

#: Default tolerance on time-stamp jitter, as a fraction of the sampling step.  Stamps within it
#: are snapped to the uniform grid (and the snap is noted); beyond it the file is refused unless
#: resampling is asked for.  2 % covers files written with 5 decimals at 30 Hz (X-Plane's format:
#: rounding 1.7e-4 of the step) and the 9-digit stamps of typical CSV exports.
TIME_TOL = 0.02

InputTransform = Callable[[NDArray[np.float64], NDArray[np.float64], list[str]], NDArray[np.float64]]


@dataclass(frozen=True, kw_only=True, slots=True)
class ReadSpec:
    """How to read a recording, shared by every reader (CSV, X-Plane, MAT).

    Attributes
    ----------
    time_col, input_col, output_col : str or None
        The columns (variables, header cells) to use; None: the format's default.
    nan_policy : {"refuse", "drop", "interpolate"}
        Missing values in the chosen columns: refuse (default), drop the rows, or interpolate
        linearly; what was done goes into ``provenance.notes``.
    resample : bool
        Refuse (False) or resample linearly (True) stamps that deviate from a uniform grid by more
        than ``time_tol`` of the step.
    time_tol : float
        Allowed jitter of the stamps, a fraction of the step in [0, 0.5).
    pilot, session, trial : str
        Identifiers stored in the provenance.
    input_unit, output_unit : str
        Units to record ("" keeps the format's own, if any).

    Examples
    --------
    >>> spec = ReadSpec(input_col="e", output_col="u", nan_policy="drop")
    >>> spec.with_columns(output_col="yoke").output_col, spec.nan_policy
    ('yoke', 'drop')
    >>> ReadSpec(nan_policy="ignore")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: nan_policy must be one of (...), got 'ignore'
    """

    time_col: str | None = None
    input_col: str | None = None
    output_col: str | None = None
    nan_policy: NanPolicy = "refuse"
    resample: bool = False
    time_tol: float = TIME_TOL
    pilot: str = ""
    session: str = ""
    trial: str = ""
    input_unit: str = ""
    output_unit: str = ""

    def __post_init__(self) -> None:
        if self.nan_policy not in NAN_POLICIES:
            raise ParameterError(f"nan_policy must be one of {NAN_POLICIES}, got {self.nan_policy!r}")
        tol = as_float("time_tol", self.time_tol)
        if not 0.0 <= tol < 0.5:
            raise ParameterError(f"time_tol must be in [0, 0.5) of the step, got {tol!r}")
        object.__setattr__(self, "time_tol", tol)
        object.__setattr__(self, "resample", bool(self.resample))
        for name in ("time_col", "input_col", "output_col"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, str):
                raise ParameterError(f"{name} must be a column name (str) or None, got {v!r}")

    def with_columns(self, *, time_col: str | None = None, input_col: str | None = None,
                     output_col: str | None = None) -> ReadSpec:
        """Return a copy with the given columns set (None keeps the current one)."""
        return replace(self, time_col=time_col or self.time_col, input_col=input_col or self.input_col,
                       output_col=output_col or self.output_col)


@dataclass(frozen=True, kw_only=True, slots=True)
class ColumnAliases:
    """Other names a format accepts for its time, input and output columns, tried in order."""

    time: Sequence[str] = ()
    input: Sequence[str] = ()
    output: Sequence[str] = ()


def as_read_spec(spec: ReadSpec | None) -> ReadSpec:
    """The reader's :class:`ReadSpec`: ``spec`` itself, or the defaults for None.

    Examples
    --------
    >>> as_read_spec(None) == ReadSpec()
    True
    >>> as_read_spec({"input_col": "e"})
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: spec must be a ReadSpec (pilotmodel.io.ReadSpec), got dict
    """
    if spec is None:
        return ReadSpec()
    if not isinstance(spec, ReadSpec):
        raise ParameterError(f"spec must be a ReadSpec (pilotmodel.io.ReadSpec), got {type(spec).__name__}")
    return spec


def parse_number(cell: str) -> float:
    """Parse one numeric cell: Python's float syntax less digit-group underscores (``1_0``).

    Raises ValueError for anything else (the readers turn it into a located FileFormatError).

    Examples
    --------
    >>> parse_number(" 1.5e3 "), parse_number("-nan") != parse_number("-nan")
    (1500.0, True)
    >>> parse_number("1_0")
    Traceback (most recent call last):
    ...
    ValueError: not a number: '1_0'
    """
    if "_" in cell:
        raise ValueError(f"not a number: {cell!r}")
    return float(cell)


def read_file_bytes(path: str | os.PathLike[str], *, max_line: int | None = None) -> tuple[str, bytes]:
    """Read a file whole; return ``(name for messages, bytes)``.

    With ``max_line`` the file is read in 1 MiB chunks and refused (FileFormatError) at the
    first line longer than ``max_line`` bytes, before the rest is read: memory stays bounded
    by the file's size plus one chunk, whatever the file holds.
    """
    p = Path(path)
    where = str(p)
    try:
        if max_line is None:
            return where, p.read_bytes()
        chunks: list[bytes] = []
        line_no, run = 1, 0  # current line and its length so far
        with open(p, "rb") as fh:
            while chunk := fh.read(1 << 20):
                chunks.append(chunk)
                parts = chunk.replace(b"\r", b"\n").split(b"\n")
                lens = [run + len(parts[0]), *map(len, parts[1:])]
                if max(lens) > max_line:  # the last part may be a line still running: too long already
                    k = next(i for i, n in enumerate(lens) if n > max_line)
                    raise FileFormatError(
                        f"{where} line {line_no + k}: longer than {max_line:,} bytes, the most a "
                        "recording's line may hold (not a recording file?)"
                    )
                line_no += len(parts) - 1
                run = lens[-1]
        return where, b"".join(chunks)
    except FileNotFoundError:
        raise FileFormatError(f"{where}: no such file") from None
    except IsADirectoryError:
        raise FileFormatError(f"{where}: is a folder, expected a recording file") from None


@dataclass(frozen=True, kw_only=True, slots=True)
class Columns:
    """Parsed numeric columns of one file, before validation.

    Attributes
    ----------
    where : str
        The file, for messages.
    data : mapping of str to ndarray
        Column key -> values (NaN where a cell was empty or not finite).
    rows : ndarray of int
        The file line number (1-based) of each row, for messages; for a MAT
        file the sample index.
    row_word : str
        "line" (text files) or "sample" (MAT files), for messages.
    """

    where: str
    data: Mapping[str, NDArray[np.float64]]
    rows: NDArray[np.int64]
    row_word: str = "line"
    notes: tuple[str, ...] = field(default=())
    text: Mapping[str, tuple[str, int]] = field(default_factory=dict)
    """Text (non-numeric) columns: name -> (first text cell, its line); refused if chosen."""

    def locate(self, i: int) -> str:
        """Return e.g. ``'data.csv line 12'`` for row index ``i``."""
        return f"{self.where} {self.row_word} {int(self.rows[i])}"


def check_binary(where: str, raw: bytes) -> None:
    """Refuse an empty or binary file given as text (FileFormatError)."""
    if not raw.strip():
        raise FileFormatError(f"{where}: empty file ({len(raw)} bytes), expected a header row and data")
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise FileFormatError(f"{where}: binary file (NUL byte at offset {nul}), expected text")


def read_text(where: str, raw: bytes) -> str:
    """Decode a text file (UTF-8, with or without BOM; Latin-1 as a fallback for stray bytes)."""
    check_binary(where, raw)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bad = sum(1 for b in raw[:4096] if b < 9 or (13 < b < 32))
        if bad:
            raise FileFormatError(
                f"{where}: binary file (control byte at offset {exc.start}), expected text"
            ) from None
        text = raw.decode("latin-1")
    return text


def _resolve(cols: Columns, want: str, role: str, aliases: Sequence[str] = ()) -> str:
    """Find the column key for ``want`` (exact, then case/space/underscore-insensitive)."""
    keys = list(cols.data)

    def norm(s: str) -> str:
        return "".join(ch for ch in s.lower() if ch not in " _\t\"'")

    for name, (cell, line) in cols.text.items():
        if norm(name) == norm(want):
            raise FileFormatError(
                f"{cols.where} {cols.row_word} {line}: column {name!r} is not a number ({cell[:30]!r})"
            )
    for cand in (want, *aliases):
        if cand in cols.data:
            return _unique(cols, cand, role)
    for cand in (want, *aliases):
        hits = [k for k in keys if norm(k) == norm(cand) and not _is_repeat(k, keys)]
        if len(hits) == 1:
            return _unique(cols, hits[0], role)
        if len(hits) > 1:
            raise FileFormatError(
                f"{cols.where}: {role} column {want!r} is ambiguous: it matches "
                f"{', '.join(repr(h) for h in hits[:6])} (ignoring case, spaces and underscores); "
                "name one exactly"
            )
    shown = ", ".join(repr(k) for k in keys[:20]) + (" ..." if len(keys) > 20 else "")
    raise FileFormatError(
        f"{cols.where}: no {role} column {want!r} (choose one with the {role}-column option); "
        f"columns found: {shown}"
    )


def _is_repeat(key: str, keys: Sequence[str]) -> bool:
    """True for ``name#2``, ``name#3``... when ``name`` is a column too (a repeated header cell)."""
    base, _, num = key.rpartition("#")
    return bool(base) and num.isdigit() and base in keys


def _unique(cols: Columns, key: str, role: str) -> str:
    """Return ``key`` unless the header repeats it with different values (FileFormatError).

    Readers name a repeated header cell ``name#2``, ``name#3``...; a repeat holding the very
    same values is harmless and only noted.
    """
    if _is_repeat(key, list(cols.data)):
        return key  # a repeat chosen by its reader name: what is meant is clear
    base = key
    twins = [k for k in cols.data if k != base and k.startswith(base + "#") and k[len(base) + 1:].isdigit()]
    if not twins:
        return key
    group = [base, *twins] if base in cols.data else twins
    first = cols.data[group[0]]
    differ = [k for k in group[1:] if not np.array_equal(cols.data[k], first, equal_nan=True)]
    if differ:
        raise FileFormatError(
            f"{cols.where}: the header names the {role} column {base!r} {len(group)} times and the "
            f"columns hold different values: which one is meant is ambiguous; rename them in the "
            f"file or choose one by its reader name ({', '.join(repr(k) for k in group[:6])})"
        )
    return key


def _apply_nan_policy(cols: Columns, arrays: dict[str, NDArray[np.float64]], names: dict[str, str],
                      policy: str, notes: list[str]) -> tuple[dict[str, NDArray[np.float64]],
                                                             NDArray[np.int64]]:
    """Apply the NaN policy to t/u/y; return the arrays and the kept row indices."""
    n = next(iter(arrays.values())).size
    bad_any = np.zeros(n, dtype=bool)
    for arr in arrays.values():
        bad_any |= ~np.isfinite(arr)
    idx = np.arange(n)
    if not bad_any.any():
        return arrays, idx
    first = int(np.flatnonzero(bad_any)[0])
    role0 = next(r for r, a in arrays.items() if not np.isfinite(a[first]))
    if policy == "refuse":
        total = int(bad_any.sum())
        raise DataError(
            f"{cols.locate(first)}: column {names[role0]!r} holds no number (NaN or empty) and "
            f"nan_policy is 'refuse' ({total} such row(s) in all); ask to drop or interpolate them"
        )
    counts = {names[r]: int((~np.isfinite(a)).sum()) for r, a in arrays.items() if (~np.isfinite(a)).any()}
    what = ", ".join(f"{c} in {k!r}" for k, c in counts.items())
    if policy == "drop":
        keep = ~bad_any
        notes.append(f"nan_policy=drop: dropped {int(bad_any.sum())} row(s) with NaN ({what}); "
                     f"first at {cols.locate(first)}")
        return {r: a[keep] for r, a in arrays.items()}, idx[keep]
    # interpolate: linear in the row index for t (stamps), in time for u and y; edges trimmed.
    good_rows = ~bad_any
    lo, hi = int(np.argmax(good_rows)), n - 1 - int(np.argmax(good_rows[::-1]))
    if not good_rows.any() or hi - lo < 1:
        raise DataError(f"{cols.where}: fewer than 2 rows without NaN; nothing to interpolate from")
    out: dict[str, NDArray[np.float64]] = {}
    t = arrays["t"].copy()
    tb = ~np.isfinite(t)
    if tb.any():
        t[tb] = np.interp(idx[tb], idx[~tb], t[~tb])
    out["t"] = t
    for role, arr in arrays.items():
        if role == "t":
            continue
        a = arr.copy()
        b = ~np.isfinite(a)
        if b.any():
            a[b] = np.interp(t[b], t[~b], a[~b])
        out[role] = a
    trimmed = lo + (n - 1 - hi)
    notes.append(f"nan_policy=interpolate: filled {what} linearly; first at {cols.locate(first)}"
                 + (f"; trimmed {trimmed} edge row(s) that could not be interpolated" if trimmed else ""))
    sl = slice(lo, hi + 1)
    return {r: a[sl] for r, a in out.items()}, idx[sl]


def _check_time(cols: Columns, t: NDArray[np.float64], rows: NDArray[np.int64], name: str,
                resample: bool, time_tol: float, notes: list[str]) -> NDArray[np.float64] | None:
    """Check the stamps; return a uniform grid to resample on, or None when ``t`` is fine as is.

    Snaps ``t`` in place to the uniform grid when its jitter is within ``time_tol``.
    """
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        kind = "duplicate time stamp" if d[i] == 0 else "time goes backwards"
        raise DataError(
            f"{cols.locate(rows[i + 1])}: {kind} in column {name!r}: {t[i + 1]!r} after {t[i]!r} "
            "(time must increase strictly)"
        )
    dt = float((t[-1] - t[0]) / (t.size - 1))
    grid = t[0] + dt * np.arange(t.size)
    dev = np.abs(t - grid)
    worst = int(np.argmax(dev))
    if dev[worst] <= 1e-6 * dt:  # uniform as Recording defines it: keep the stamps bit for bit
        return None
    if dev[worst] <= time_tol * dt:
        t[:] = grid
        notes.append(f"time stamps snapped to a uniform {dt:.9g} s grid (largest jitter "
                     f"{dev[worst]:.3g} s = {100 * dev[worst] / dt:.3g} % of the step)")
        return None
    step = float(np.median(d))
    jump = int(np.argmax(np.abs(d - step)))
    if not resample:
        raise DataError(
            f"{cols.locate(rows[jump + 1])}: non-uniform sampling in column {name!r}: step "
            f"{d[jump]:.6g} s where the median step is {step:.6g} s (stamps deviate from a uniform grid "
            f"by up to {dev[worst]:.3g} s, tolerance {time_tol:.3g} of the step); ask to resample"
        )
    m = int(np.floor((t[-1] - t[0]) / step + 1e-9)) + 1
    new = t[0] + step * np.arange(m)
    notes.append(
        f"resampled to a uniform {step:.9g} s grid by linear interpolation ({t.size} -> {m} samples); "
        f"largest deviation of the original stamps from a uniform grid {dev[worst]:.3g} s "
        f"({100 * dev[worst] / step:.3g} % of the step), largest step {d.max():.6g} s"
    )
    return new


def build_recording(cols: Columns, spec: ReadSpec, *, fmt: str, default_time: str = "time",
                    default_input: str = "input", default_output: str | None = "output",
                    aliases: ColumnAliases = ColumnAliases(),
                    channel_names: Mapping[str, str] | None = None,
                    input_transform: InputTransform | None = None) -> Recording:
    """Validate parsed columns and return the Recording (see the module docstring).

    The columns are ``spec``'s, else the format's defaults; ``default_output=None`` with no
    output column in ``spec`` makes an input-only recording (y = 0, noted).  Every column not
    used as t, u or y becomes a channel (renamed through ``channel_names`` when given).
    ``input_transform``, when given, is a callable ``(t, u, notes) -> u`` applied after the
    checks (the X-Plane reader uses it to turn altitude into a deviation).
    """
    if not isinstance(spec, ReadSpec):
        raise ParameterError(f"spec must be a ReadSpec, got {type(spec).__name__}")
    time_col = spec.time_col or default_time
    input_col = spec.input_col or default_input
    output_col = spec.output_col or default_output
    if not cols.data:
        raise FileFormatError(f"{cols.where}: no columns found")
    n = next(iter(cols.data.values())).size
    if n == 0:
        raise FileFormatError(f"{cols.where}: header but no data rows")
    tk = _resolve(cols, time_col, "time", aliases.time)
    uk = _resolve(cols, input_col, "input", aliases.input)
    yk = _resolve(cols, output_col, "output", aliases.output) if output_col is not None else None
    for role, key in (("input", uk), ("output", yk)):
        if key is not None and key == tk:
            raise FileFormatError(f"{cols.where}: the {role} column {key!r} is also the time column")
    notes: list[str] = list(cols.notes)
    for role, key in (("time", tk), ("input", uk), ("output", yk)):
        repeats = [k for k in cols.data if key is not None and k.rpartition("#")[0] == key
                   and _is_repeat(k, list(cols.data))]
        if repeats:
            notes.append(f"the header repeats the {role} column {key!r} ({', '.join(map(repr, repeats))}) "
                         "with identical values; the first is used")
    names = {"t": tk, "u": uk}
    arrays = {"t": np.array(cols.data[tk], dtype=float), "u": np.array(cols.data[uk], dtype=float)}
    if yk is not None:
        names["y"] = yk
        arrays["y"] = np.array(cols.data[yk], dtype=float)
    arrays, kept = _apply_nan_policy(cols, arrays, names, spec.nan_policy, notes)
    t = arrays["t"]
    if t.size < 2:
        raise DataError(f"{cols.where}: {t.size} usable sample(s); a recording needs at least 2")
    new_t = _check_time(cols, t, kept, tk, spec.resample, spec.time_tol, notes)
    u = arrays["u"]
    y = arrays["y"] if yk is not None else np.zeros_like(u)
    if yk is None:
        notes.append("no output column: input-only recording (y = 0)")
    # a transformed input (altitude -> deviation) also stays available raw, as a channel
    used = {tk} | (set() if input_transform is not None else {uk}) | ({yk} if yk else set())
    chans: dict[str, NDArray[np.float64]] = {}
    rename = dict(channel_names or {})
    for key, arr in cols.data.items():
        if key in used:
            continue
        name = rename.get(key, key)
        if name in chans or name in ("time", "input", "output"):
            name = key
        chans[name] = np.asarray(arr, dtype=float)[kept]
    if new_t is not None:
        u = np.interp(new_t, t, u)
        y = np.interp(new_t, t, y)
        chans = {k: np.interp(new_t, t, v) for k, v in chans.items()}
        t = new_t
    if input_transform is not None:
        u = input_transform(t, u, notes)
    # the signals' names as the file calls them (a transformed input, X-Plane's altitude made a
    # deviation, is no longer the column it was read from: left unnamed; the output never is)
    return Recording(
        t=t, u=u, y=y, input_unit=spec.input_unit, output_unit=spec.output_unit, channels=chans,
        input_name=uk if input_transform is None else "",
        output_name=yk or "",
        provenance=Provenance(file=cols.where, pilot=spec.pilot, session=spec.session,
                              trial=spec.trial, fmt=fmt, notes=tuple(notes)),
    )
