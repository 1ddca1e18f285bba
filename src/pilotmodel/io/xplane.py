"""X-Plane ``Data.txt`` (disk data output, X-Plane 9 to 12): reader and writer.

Format (as X-Plane writes it, checked on an X-Plane 9 file): ``|``-separated cells, right-aligned in
15-character fields with 5 decimals, every line ending with ``|``, CRLF line ends, often
a leading empty line; header cells ``name,unit`` padded with ``_`` (split on the *last*
comma; names may repeat and are made unique with ``#2``...); ``-nan`` cells; the header
may be written again (a new block starts at every non-numeric row) and rule rows of
dashes may appear.  Columns are found by header name, never by position.

Defaults for the pilot test: time ``_real,_time`` (else ``_totl,_time``, ``missn,_time``),
input ``__alt,ftmsl`` turned into the deviation from the pre-step level (ft), output
``_elev,yoke1`` (yoke pitch ratio).
"""

from __future__ import annotations

import io as _io
import os
from collections.abc import Mapping
from dataclasses import replace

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
    read_text,
)
from .csv import _read_bytes
from .trial import find_step_onset

__all__ = ["XPLANE_NAMES", "read_xplane", "split_name", "write_xplane"]

#: Project channel name -> X-Plane Data.txt header cell (XP9-11 names).
XPLANE_NAMES: Mapping[str, str] = {
    "altitude_ft": "__alt,ftmsl",
    "yoke": "_elev,yoke1",
    "elevator_deg": "_elev,_surf",
    "pitch_deg": "pitch,__deg",
    "airspeed_kt": "_Vind,_kias",
    "vertical_speed_fpm": "__VVI,__fpm",
    "alpha_deg": "alpha,__deg",
    "q_rad_s": "____Q,rad/s",
    "throttle": "thro1,_part",
}
_FROM_XPLANE = {v: k for k, v in XPLANE_NAMES.items()}
_TIME_KEYS = ("_real,_time", "_totl,_time", "missn,_time")
_ALT_UNITS = ("ftmsl", "ftagl", "ind")


def split_name(cell: str) -> tuple[str, str]:
    """Split a header cell into (name, unit) on the last comma, without ``_`` padding.

    Examples
    --------
    >>> split_name("__alt,ftmsl"), split_name("thrst,_1,lb")
    (('alt', 'ftmsl'), ('thrst 1', 'lb'))
    """
    name, _, unit = cell.rpartition(",")
    return " ".join(name.replace(",", " ").replace("_", " ").split()), unit.strip("_").strip()


def _cells(line: str) -> list[str]:
    cells = [c.strip() for c in line.split("|")]
    if cells and cells[-1] == "":
        cells = cells[:-1]
    return cells


def parse_xplane_text(where: str, text: str) -> Columns:
    """Parse Data.txt text into numeric columns (rows of every block with the same columns)."""
    if "|" not in text:
        raise FileFormatError(f"{where}: no '|' separators, not an X-Plane Data.txt file")
    keys: list[str] | None = None
    first_keys: list[str] | None = None
    header_line = 0
    data_rows: list[list[float]] = []
    row_lines: list[int] = []
    notes: list[str] = []
    blocks = 0
    for ln_no, line in enumerate(text.splitlines(), start=1):
        cells = _cells(line)
        if not any(cells) or all(c and set(c) <= {"-", "="} for c in cells):
            continue
        try:
            vals = [parse_number(c) for c in cells]
        except ValueError:
            vals = None
        if vals is None:
            # a header row (or a broken data row: judged by whether it looks like names)
            numeric = sum(1 for c in cells if _is_number(c))
            if keys is not None and numeric >= max(1, len(cells) // 2):
                bad = next(c for c in cells if not _is_number(c))
                j = cells.index(bad)
                col = keys[j] if j < len(keys) else f"cell {j + 1}"
                raise FileFormatError(f"{where} line {ln_no}: column {col!r} is not a number ({bad[:30]!r})")
            seen: dict[str, int] = {}
            new: list[str] = []
            for c in cells:
                seen[c] = seen.get(c, 0) + 1
                new.append(c if seen[c] == 1 else f"{c}#{seen[c]}")
            blocks += 1
            if first_keys is None:
                first_keys = new
            elif new != first_keys:
                raise FileFormatError(
                    f"{where} line {ln_no}: the header changes (data selection changed in X-Plane): "
                    f"{len(new)} columns where line {header_line} had {len(first_keys)}; "
                    "split the file at this line"
                )
            keys, header_line = new, ln_no
            continue
        if keys is None:
            raise FileFormatError(f"{where} line {ln_no}: data before any header row")
        if len(vals) != len(keys):
            raise FileFormatError(
                f"{where} line {ln_no}: {len(vals)} cell(s), expected {len(keys)} as in the header of "
                f"line {header_line}"
            )
        data_rows.append(vals)
        row_lines.append(ln_no)
    if first_keys is None:
        raise FileFormatError(f"{where}: no header row found, not an X-Plane Data.txt file")
    if blocks > 1:
        notes.append(f"{blocks} header blocks joined")
    arr = np.array(data_rows, dtype=float).reshape(len(data_rows), len(first_keys))
    data = {k: arr[:, j] for j, k in enumerate(first_keys)}
    return Columns(where=where, data=data, rows=np.array(row_lines, dtype=np.int64), notes=tuple(notes))


def _is_number(c: str) -> bool:
    try:
        parse_number(c)
    except ValueError:
        return False
    return True


def _channel_names(keys: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for k in keys:
        base, _, rep = k.partition("#")
        if base in _FROM_XPLANE and not rep:
            out[k] = _FROM_XPLANE[base]
        else:
            name, unit = split_name(base)
            nice = "_".join((name + " " + unit).split()).replace("/", "_")
            out[k] = nice + (f"_{rep}" if rep else "")
    return out


def read_xplane(path: str | os.PathLike[str], spec: ReadSpec | None = None, *,
                input_deviation: bool | None = None) -> Recording:
    """Read an X-Plane ``Data.txt`` recording.

    Parameters
    ----------
    path : str or path-like
    spec : ReadSpec, optional
        The read options (None: the defaults).  Its columns are header cells (``_real,_time``,
        ``__alt,ftmsl``, ``_elev,yoke1`` by default), matched exactly, then ignoring case and
        ``_`` padding (``"alt,ftmsl"`` works); its units, when set, replace the ones derived
        from the header.
    input_deviation : bool, optional
        Subtract the pre-step level from the input (altitude -> deviation, ft).  Default: True
        when the input column is an altitude (unit ftmsl, ftagl or ind).

    Returns
    -------
    Recording
        ``u`` in ft of deviation (for an altitude input), ``y`` the yoke ratio; every other
        column as a channel (``altitude_ft``, ``elevator_deg``, ... for the known names).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from pilotmodel.signals import Recording
    >>> t = np.arange(200) / 20
    >>> u = np.where(t >= 2, -100.0, 0.0)
    >>> rec = Recording(t=t, u=u, y=np.where(t >= 2.5, 0.3, 0.0), input_unit="ft")
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "Data.txt"
    >>> write_xplane(p, rec)
    >>> back = read_xplane(p)
    >>> float(back.u[0]), float(back.u[-1]), float(back.y[-1])
    (0.0, -100.0, 0.3)
    """
    spec = as_read_spec(spec)
    where, raw = _read_bytes(path, max_line=MAX_LINE_BYTES)
    text = read_text(where, raw)
    del raw
    cols = parse_xplane_text(where, text)
    keys = list(cols.data)
    tc = spec.time_col or next((k for k in _TIME_KEYS if k in cols.data), _TIME_KEYS[0])
    ic = spec.input_col or "__alt,ftmsl"
    oc = spec.output_col or "_elev,yoke1"
    squash = ic.replace("_", "").lower()
    in_key = next((k for k in keys if k == ic or k.replace("_", "").lower() == squash), ic)
    unit = split_name(in_key.partition("#")[0])[1]
    deviation = input_deviation if input_deviation is not None else unit in _ALT_UNITS
    names = _channel_names(keys)

    def to_deviation(t: NDArray[np.float64], u: NDArray[np.float64], notes: list[str]) -> NDArray[np.float64]:
        if not deviation:
            return u
        onset = find_step_onset(t, u)
        if onset is None:
            level = float(u[0])
            notes.append(f"input {in_key!r}: no step found; deviation taken from the first sample "
                         f"({level:.6g} {unit})")
        else:
            level = float(np.median(u[: max(onset.index, 1)]))
            notes.append(f"input {in_key!r}: deviation from the pre-step level {level:.6g} {unit} "
                         f"(step onset at t = {onset.time:.6g} s)")
        return u - level

    in_unit = ("ft" if unit in _ALT_UNITS else unit) if deviation else unit
    out_unit = split_name(oc)[1] if "," in oc else ""
    full = spec.with_columns(time_col=tc, input_col=ic, output_col=oc)
    full = replace(full, input_unit=spec.input_unit or in_unit,
                   output_unit=spec.output_unit or out_unit or "ratio")
    rec = build_recording(cols, full, fmt="xplane", channel_names=names, input_transform=to_deviation)
    # the signals' names: an altitude made a deviation is the paper's stimulus; the default output the yoke
    return rec.replace(input_name="altitude deviation" if deviation else in_key,
                       output_name="yoke" if spec.output_col is None else oc)


def _cell(x: float, width: int, decimals: int) -> str:
    if not np.isfinite(x):
        s = "-nan" if np.isnan(x) else ("inf" if x > 0 else "-inf")
    else:
        s = f"{x:.{decimals}f}"
        if len(s) > width - 1:
            s = f"{x:.{max(width - 8, 1)}e}"
    return s.rjust(width - 1) + " |"


def write_xplane(path: str | os.PathLike[str], recording: Recording, *, altitude_ref_ft: float = 3000.0,
                 decimals: int = 5, width: int = 15, crlf: bool = True, repeat_header_every: int = 0,
                 extra_names: Mapping[str, str] | None = None) -> None:
    """Write a recording in X-Plane ``Data.txt`` style (atomically).

    Columns: ``_real,_time`` and ``_totl,_time`` (the recording's time), then the known channels
    under their X-Plane names (:data:`XPLANE_NAMES`; channels without a name are left out unless
    ``extra_names`` names them).  The output goes to ``_elev,yoke1`` unless a ``yoke`` channel
    exists; the altitude ``__alt,ftmsl`` comes from an ``altitude_ft`` channel, else from
    ``altitude_ref_ft + u`` (u in ft).

    Parameters
    ----------
    path : str or path-like
    recording : Recording
    altitude_ref_ft : float
        Reference altitude when the recording has no ``altitude_ft`` channel.
    decimals, width : int
        Cell format: right-aligned in ``width`` characters (15) with ``decimals`` (5), as X-Plane.
    crlf : bool
        CRLF line ends (X-Plane on Windows), with a leading empty line.
    repeat_header_every : int
        Write the header again every that many rows (0: once), as X-Plane does on a selection change.
    extra_names : mapping, optional
        More channel -> header-cell names, e.g. ``{"altitude_dev_ft": "altdv,___ft"}``.
    """
    if decimals < 0 or width < 8:
        raise ParameterError(f"decimals must be >= 0 and width >= 8, got {decimals}, {width}")
    names = dict(XPLANE_NAMES)
    names.update(extra_names or {})
    cols: list[tuple[str, NDArray[np.float64]]] = [("_real,_time", recording.t), ("_totl,_time", recording.t)]
    chans = dict(recording.channels)
    if "altitude_ft" not in chans:
        chans["altitude_ft"] = altitude_ref_ft + recording.u
    if "yoke" not in chans:
        chans["yoke"] = recording.y
    order = list(XPLANE_NAMES) + [k for k in (extra_names or {}) if k not in XPLANE_NAMES]
    for key in order:
        if key in chans:
            cols.append((names[key], np.asarray(chans[key], dtype=float)))
    for head, _ in cols:
        if "|" in head or "," not in head:
            raise ParameterError(f"X-Plane header cell {head!r} must be 'name,unit' without '|'")
    nl = "\r\n" if crlf else "\n"
    header = "".join(h.rjust(width - 1) + " |" for h, _ in cols) + nl
    buf = _io.StringIO()
    if crlf:
        buf.write(nl)
    buf.write(header)
    mat = np.column_stack([c for _, c in cols])
    for i, row in enumerate(mat):
        if repeat_header_every and i and i % repeat_header_every == 0:
            buf.write(header)
        buf.write("".join(_cell(float(x), width, decimals) for x in row) + nl)
    with atomic_write(path, newline="") as fh:
        fh.write(buf.getvalue())
