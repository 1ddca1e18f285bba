"""Tables for notebooks and terminals: the ``_repr_html_`` and ``__repr__`` helpers.

The value objects (model forms, recordings, fit results, circuit realizations, study results)
describe themselves as small tables: in Jupyter through ``_repr_html_`` (an HTML fragment,
every piece of text escaped, no scripts or styles beyond a class name), in a terminal through
``__repr__`` (one line).  The classes choose their rows; this module renders them, so that all
of them look alike and escape alike.

Examples
--------
>>> print(text_table([("K", 0.7333), ("tau", 0.66667)], header=("name", "value")))
name  value
K     0.7333
tau   0.66667
>>> page = html_table([("a<b", 1.5)], header=("x", "y"))
>>> page.startswith('<table class="pilotmodel"><thead><tr><th>x</th><th>y</th></tr></thead>')
True
>>> page[page.index("<tbody>"):]
'<tbody><tr><td>a&lt;b</td><td>1.5</td></tr></tbody></table>'
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Mapping, Sequence
from numbers import Integral, Real
from typing import Any

import numpy as np

__all__ = ["fmt", "html_block", "html_table", "interval_text", "one_line", "text_table"]

Cell = Any
Row = Sequence[Cell]


def fmt(value: Cell, digits: int = 5) -> str:
    """One cell as text: numbers with ``digits`` significant digits, arrays by shape and range.

    Parameters
    ----------
    value : object
        A number, a string, None, a complex number, an array or anything with ``str``.
    digits : int
        Significant digits of floating-point numbers.

    Examples
    --------
    >>> fmt(0.733333333), fmt(12), fmt(None), fmt(float("nan")), fmt(True)
    ('0.73333', '12', '', 'nan', 'yes')
    >>> fmt(np.linspace(0.0, 1.0, 11))
    'array of 11 in [0, 1]'
    >>> fmt(complex(-1.5, 2.0))
    '-1.5+2j'
    """
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    if isinstance(value, Integral):
        return str(int(value))
    if isinstance(value, Real):
        x = float(value)
        return str(x) if not math.isfinite(x) else f"{x:.{digits}g}"
    if isinstance(value, complex | np.complexfloating):
        z = complex(value)
        if z.imag == 0.0:
            return fmt(z.real, digits)
        return f"{z.real:.{digits}g}{z.imag:+.{digits}g}j"
    if isinstance(value, np.ndarray):
        if value.size == 0:
            return f"empty array {value.shape}"
        shape = str(value.size) if value.ndim == 1 else "x".join(map(str, value.shape))
        if np.issubdtype(value.dtype, np.floating) or np.issubdtype(value.dtype, np.integer):
            finite = value[np.isfinite(value)] if np.issubdtype(value.dtype, np.floating) else value
            if finite.size:
                lo, hi = float(np.min(finite)), float(np.max(finite))
                return f"array of {shape} in [{lo:.{digits}g}, {hi:.{digits}g}]"
        return f"array of {shape}"
    if isinstance(value, tuple | list) and all(isinstance(v, Real | str) for v in value):
        return ", ".join(fmt(v, digits) for v in value)
    return str(value)


def _cells(rows: Iterable[Row], digits: int) -> list[list[str]]:
    return [[fmt(c, digits) for c in row] for row in rows]


def text_table(rows: Iterable[Row], *, header: Row | None = None, digits: int = 5,
               indent: str = "") -> str:
    """Rows as left-aligned text columns separated by two spaces.

    Parameters
    ----------
    rows : iterable of sequences
        The cells, formatted with :func:`fmt`.
    header : sequence, optional
        Column titles.
    digits : int
        Significant digits of numbers.
    indent : str
        Put before every line.

    Examples
    --------
    >>> print(text_table([("fit", 99.012, "%")], indent="  "))
      fit  99.012  %
    """
    body = _cells(rows, digits)
    lines = ([[fmt(h) for h in header]] if header is not None else []) + body
    if not lines:
        return ""
    width = max(len(r) for r in lines)
    lines = [r + [""] * (width - len(r)) for r in lines]
    sizes = [max(len(r[i]) for r in lines) for i in range(width)]
    out = []
    for r in lines:
        text = "  ".join(c.ljust(sizes[i]) for i, c in enumerate(r)).rstrip()
        out.append(indent + text)
    return "\n".join(out)


def html_table(rows: Iterable[Row], *, header: Row | None = None, digits: int = 5,
               caption: str = "") -> str:
    """Rows as an HTML ``<table class="pilotmodel">``, every cell escaped.

    Parameters
    ----------
    rows : iterable of sequences
        The cells, formatted with :func:`fmt` and escaped with :func:`html.escape`.
    header : sequence, optional
        Column titles (``<thead>``).
    digits : int
        Significant digits of numbers.
    caption : str
        A ``<caption>`` (escaped); none when empty.

    Examples
    --------
    >>> html_table([(1, 2)], caption="<b>")[26:]
    '<caption>&lt;b&gt;</caption><tbody><tr><td>1</td><td>2</td></tr></tbody></table>'
    """
    e = html.escape
    parts = ['<table class="pilotmodel">']
    if caption:
        parts.append(f"<caption>{e(caption)}</caption>")
    if header is not None:
        parts.append("<thead><tr>" + "".join(f"<th>{e(fmt(h))}</th>" for h in header) + "</tr></thead>")
    parts.append("<tbody>")
    for row in _cells(rows, digits):
        parts.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>")
    parts.append("</tbody></table>")
    return "".join(parts)


def html_block(title: str, *tables: str, notes: Sequence[str] = ()) -> str:
    """A titled ``<div>``: the title (escaped), ready-made tables, and notes as an escaped list.

    Parameters
    ----------
    title : str
        Shown in bold above the tables.
    *tables : str
        HTML from :func:`html_table` (inserted as they are).
    notes : sequence of str
        Warnings or remarks, each escaped, as a bulleted list.

    Examples
    --------
    >>> html_block("Fit", "<table></table>", notes=["T1 ~ T2 & more"])
    '<div class="pilotmodel"><strong>Fit</strong><table></table><ul><li>T1 ~ T2 &amp; more</li></ul></div>'
    """
    e = html.escape
    out = f'<div class="pilotmodel"><strong>{e(title)}</strong>' + "".join(tables)
    if notes:
        out += "<ul>" + "".join(f"<li>{e(n)}</li>" for n in notes) + "</ul>"
    return out + "</div>"


def interval_text(lo: float, hi: float, digits: int = 4) -> str:
    """An interval as text, ``[lo, hi]`` with ``digits`` significant digits; an end the data do not
    close (infinite) reads "unbounded", so that no text output carries "inf".

    Examples
    --------
    >>> interval_text(0.5, 1.25), interval_text(0.0, math.inf), interval_text(-math.inf, math.inf, 3)
    ('[0.5, 1.25]', '[0, unbounded]', '[unbounded, unbounded]')
    """
    def end(x: float) -> str:
        return f"{x:.{digits}g}" if math.isfinite(x) else "unbounded"

    return f"[{end(lo)}, {end(hi)}]"


def one_line(name: str, fields: Mapping[str, Cell] | Iterable[tuple[str, Cell]], *,
             digits: int = 5) -> str:
    """A one-line ``__repr__``: ``Name(key=value, ...)`` with numbers shortened.

    Parameters
    ----------
    name : str
        The class name.
    fields : mapping or iterable of (str, value)
        What to show, in order; a key that is "" shows the value alone.
    digits : int
        Significant digits of numbers.

    Examples
    --------
    >>> one_line("FitResult", {"K": 0.733712, "fit %": 99.0123, "": "1 recording"})
    'FitResult(K=0.73371, fit %=99.012, 1 recording)'
    """
    items = fields.items() if isinstance(fields, Mapping) else fields
    text = ", ".join(fmt(v, digits) if not k else f"{k}={fmt(v, digits)}" for k, v in items)
    return f"{name}({text})"
