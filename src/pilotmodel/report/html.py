"""A self-contained HTML page builder for reports (standard library only).

A page is a tree of frozen value objects: :class:`Page` holds :class:`Section`
objects, which hold blocks — :class:`Paragraph`, :class:`Table`, :class:`Figure`,
:class:`Metrics`, :class:`Note` and nested :class:`Section`.  Text is escaped;
figures are inlined as ``data:`` URIs (PNG or SVG); the stylesheet is inlined;
nothing is ever fetched from the network, and the page holds no script.

Numbers shown on a page are :class:`Num` values: each carries the dotted
path of the value in the report's ``results.json`` (``data-key``) and is
written by :func:`format_number` alone, so a test can read every number back
with :func:`parse_number` and compare it with the JSON it came from.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from ..errors import ParameterError

__all__ = [
    "Block",
    "Figure",
    "Inline",
    "Metrics",
    "Note",
    "NoteKind",
    "Num",
    "Page",
    "Paragraph",
    "Section",
    "Table",
    "format_number",
    "parse_number",
    "render_page",
]

#: Kinds of :class:`Note`.
NoteKind = Literal["info", "warning", "ok"]

#: The typographic minus sign used for negative numbers (U+2212).
MINUS = "\u2212"


def format_number(value: float | int | None, digits: int = 4) -> str:
    """Format a number for a report: ``digits`` significant digits, typographic minus.

    This is the *only* formatter of numbers on a report page; :func:`parse_number`
    is its inverse.  ``None`` and non-finite values print as an em dash.

    Parameters
    ----------
    value : float, int or None
        The number.
    digits : int
        Significant digits (1-15).

    Returns
    -------
    str

    Examples
    --------
    >>> format_number(0.73333333), format_number(-1234567.0, 3), format_number(None)
    ('0.7333', '−1.23e+06', '—')
    >>> format_number(12)
    '12'
    """
    if isinstance(digits, bool) or not 1 <= int(digits) <= 15:
        raise ParameterError(f"digits must be an integer from 1 to 15, got {digits!r}")
    if value is None or isinstance(value, bool):
        return "\u2014"
    x = float(value)
    if not math.isfinite(x):
        return "\u2014"
    if isinstance(value, int) and abs(value) < 10 ** 15:
        text = str(value)
    else:
        text = f"{x:.{int(digits)}g}"
    return text.replace("-", MINUS)


def parse_number(text: str) -> float | None:
    """Read back a number written by :func:`format_number` (``None`` for the dash).

    Examples
    --------
    >>> parse_number("−1.23e+06"), parse_number("—")
    (-1230000.0, None)
    """
    s = text.strip().replace(MINUS, "-")
    if s == "\u2014":
        return None
    return float(s)


@dataclass(frozen=True, kw_only=True, slots=True)
class Num:
    """A number shown on the page, tied to its place in ``results.json``.

    Attributes
    ----------
    value : float, int or None
        The number (exactly as stored in results.json).
    key : str
        Dotted path of the value in results.json, e.g. ``"fit.params.K.value"``;
        list items as ``[i]``, e.g. ``"trials[0].K"``.  "" for a number not in
        the JSON (avoid).
    digits : int
        Significant digits shown.
    unit : str
        Unit printed after the number (outside the number's span).

    Examples
    --------
    >>> n = Num(value=-0.73333, key="fit.params.K.value", digits=3, unit="s")
    >>> n.render()
    '<span class="num" data-key="fit.params.K.value" data-digits="3">−0.733</span>\\u2009s'
    >>> parse_number("−0.733")
    -0.733
    """

    value: float | int | None
    key: str
    digits: int = 4
    unit: str = ""

    def render(self) -> str:
        """HTML of the number: ``<span class="num" data-key=…>…</span>`` and the unit."""
        text = format_number(self.value, self.digits)
        key = f' data-key="{html.escape(self.key)}"' if self.key else ""
        unit = f"\u2009{html.escape(self.unit)}" if self.unit else ""
        return f'<span class="num"{key} data-digits="{self.digits}">{html.escape(text)}</span>{unit}'


#: Inline content: plain text (escaped) or a number.
Inline = str | Num


def _inline(parts: Inline | Sequence[Inline]) -> str:
    if isinstance(parts, str | Num):
        parts = (parts,)
    out = []
    for p in parts:
        out.append(p.render() if isinstance(p, Num) else html.escape(str(p)))
    return "".join(out)


@dataclass(frozen=True, kw_only=True, slots=True)
class Paragraph:
    """A paragraph of text and numbers.

    Examples
    --------
    >>> p = Paragraph(parts=("fit ", Num(value=99.01, key="fit.fit_percent"), " % of the output"))
    >>> p.render()
    '<p>fit <span class="num" data-key="fit.fit_percent" data-digits="4">99.01</span> % of the output</p>'
    """

    parts: tuple[Inline, ...]

    def render(self) -> str:
        return f"<p>{_inline(self.parts)}</p>"


@dataclass(frozen=True, kw_only=True, slots=True)
class Note:
    """A highlighted remark: ``kind`` is "info", "warning" or "ok".

    Examples
    --------
    >>> Note(parts=("T1 and T2 <close>",), kind="warning").render()
    '<div class="note warning">T1 and T2 &lt;close&gt;</div>'
    >>> Note(parts=("x",), kind="error")
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: Note kind must be 'info', 'warning' or 'ok', got 'error'
    """

    parts: tuple[Inline, ...]
    kind: NoteKind = "info"

    def __post_init__(self) -> None:
        if self.kind not in ("info", "warning", "ok"):
            raise ParameterError(f"Note kind must be 'info', 'warning' or 'ok', got {self.kind!r}")

    def render(self) -> str:
        return f'<div class="note {self.kind}">{_inline(self.parts)}</div>'


@dataclass(frozen=True, kw_only=True, slots=True)
class Metrics:
    """A row of headline figures (label over a big number), e.g. fit percent and VAF.

    Examples
    --------
    >>> m = Metrics(items=(("fit", Num(value=99.0, key="fit.fit_percent", unit="%")),
    ...                    ("VAF", Num(value=99.9, key="fit.vaf", unit="%"))))
    >>> m.render().count('<div class="metric">')
    2
    """

    items: tuple[tuple[str, Num], ...]

    def render(self) -> str:
        cards = "".join(
            f'<div class="metric"><div class="label">{html.escape(label)}</div>'
            f'<div class="value">{num.render()}</div></div>'
            for label, num in self.items
        )
        return f'<div class="metrics">{cards}</div>'


@dataclass(frozen=True, kw_only=True, slots=True)
class Table:
    """A table: a header row and body rows of inline content.

    Attributes
    ----------
    columns : tuple of str
        Header cells.
    rows : tuple of tuples
        Body rows; each cell is a str, a :class:`Num` or a tuple of those.
    caption : str
        Shown above the table.
    row_headers : bool
        The first cell of each row is a label (``<th scope="row">``), not data.

    Examples
    --------
    >>> t = Table(columns=("parameter", "estimate"), rows=(("K", Num(value=0.7333, key="fit.K")),),
    ...           row_headers=True)
    >>> '<th scope="row">K</th><td class="n"><span class="num" data-key="fit.K"' in t.render()
    True
    >>> Table(columns=("a", "b"), rows=(("only one",),))
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: table row 0 has 1 cells but the table has 2 columns
    """

    columns: tuple[str, ...]
    rows: tuple[tuple[Inline | tuple[Inline, ...], ...], ...]
    caption: str = ""
    row_headers: bool = False

    def __post_init__(self) -> None:
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ParameterError(
                    f"table row {i} has {len(row)} cells but the table has {len(self.columns)} columns"
                )

    def render(self) -> str:
        cap = f"<caption>{html.escape(self.caption)}</caption>" if self.caption else ""
        numeric = [any(_is_numeric(row[j]) for row in self.rows) for j in range(len(self.columns))]
        head = "".join(f'<th class="n">{html.escape(c)}</th>' if numeric[j] else f"<th>{html.escape(c)}</th>"
                       for j, c in enumerate(self.columns))
        def cell(j: int, c: Inline | tuple[Inline, ...]) -> str:
            if j == 0 and self.row_headers:
                return f'<th scope="row">{_inline(c)}</th>'
            return f'<td class="n">{_inline(c)}</td>' if _is_numeric(c) else f"<td>{_inline(c)}</td>"

        body = "".join("<tr>" + "".join(cell(j, c) for j, c in enumerate(row)) + "</tr>" for row in self.rows)
        return (f'<div class="table-wrap"><table>{cap}<thead><tr>{head}</tr></thead>'
                f"<tbody>{body}</tbody></table></div>")


def _is_numeric(cell: Inline | tuple[Inline, ...]) -> bool:
    if isinstance(cell, Num):
        return True
    return isinstance(cell, tuple) and any(isinstance(c, Num) for c in cell)


@dataclass(frozen=True, kw_only=True, slots=True)
class Figure:
    """A figure inlined as a ``data:`` URI.

    Attributes
    ----------
    name : str
        Short file-like name (``"fit"``); the PNG copy is written as ``<name>.png``.
    data : bytes
        The image bytes.
    mime : str
        ``"image/png"`` or ``"image/svg+xml"``.
    caption : tuple of inline
        Caption under the figure (text and numbers).
    alt : str
        Alternative text.
    wide : bool
        Let the figure use the page's full width.

    Examples
    --------
    >>> svg = b'<svg width="10" height="10"/>'
    >>> fig = Figure(name="step", data=svg, mime="image/svg+xml", alt="step response")
    >>> fig.data_uri()[:26]
    'data:image/svg+xml;base64,'
    >>> fig.render(1).startswith('<figure class="figure wide" id="fig-step"><img src="data:image/svg+xml')
    True
    """

    name: str
    data: bytes
    mime: str = "image/png"
    caption: tuple[Inline, ...] = ()
    alt: str = ""
    wide: bool = True

    def __post_init__(self) -> None:
        if self.mime not in ("image/png", "image/svg+xml"):
            raise ParameterError(f"figure mime must be image/png or image/svg+xml, got {self.mime!r}")
        if not self.data:
            raise ParameterError(f"figure {self.name!r} has no image data")
        if not re.fullmatch(r"[A-Za-z0-9_\-]+", self.name):
            raise ParameterError(f"figure name must be letters, digits, '_' or '-', got {self.name!r}")

    def data_uri(self) -> str:
        """The image as a ``data:`` URI."""
        return f"data:{self.mime};base64,{base64.b64encode(self.data).decode('ascii')}"

    def render(self, number: int | None = None) -> str:
        cls = "figure wide" if self.wide else "figure"
        label = f"<b>Figure {number}.</b> " if number is not None else ""
        cap = f"<figcaption>{label}{_inline(self.caption)}</figcaption>" if self.caption or label else ""
        alt = html.escape(self.alt or self.name)
        return (f'<figure class="{cls}" id="fig-{self.name}"><img src="{self.data_uri()}" alt="{alt}">'
                f"{cap}</figure>")


@dataclass(frozen=True, kw_only=True, slots=True)
class Section:
    """A titled section; ``anchor`` is its id (used by the table of contents).

    Examples
    --------
    >>> s = Section(title="Fit", anchor="fit", blocks=(Paragraph(parts=("text",)),))
    >>> s.render()
    '<section id="fit"><h2>Fit</h2><p>text</p></section>'
    """

    title: str
    anchor: str
    blocks: tuple[Block, ...] = ()
    lead: str = ""

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[a-z][a-z0-9\-]*", self.anchor):
            raise ParameterError(f"section anchor must be lower-case letters, digits and '-', "
                                 f"got {self.anchor!r}")

    def render(self, level: int = 2, counter: list[int] | None = None) -> str:
        """HTML of the section; ``counter`` (a one-item list) numbers the figures across sections."""
        h = min(level, 6)
        count = counter if counter is not None else [0]
        lead = f'<p class="lead">{html.escape(self.lead)}</p>' if self.lead else ""
        parts = []
        for b in self.blocks:
            if isinstance(b, Section):
                parts.append(b.render(level + 1, count))
            elif isinstance(b, Figure):
                count[0] += 1
                parts.append(b.render(count[0]))
            else:
                parts.append(b.render())
        inner = "".join(parts)
        return (f'<section id="{self.anchor}"><h{h}>{html.escape(self.title)}</h{h}>{lead}{inner}'
                f"</section>")


Block = Paragraph | Note | Metrics | Table | Figure | Section


@dataclass(frozen=True, kw_only=True, slots=True)
class Page:
    """A whole report page.

    Attributes
    ----------
    title : str
        Page title (also the ``<title>``).
    subtitle : str
        Line under the title.
    sections : tuple of Section
        The body, in order; a table of contents is made from their titles.
    meta : tuple of (str, str)
        Small key/value facts shown in the header (tool version, date, inputs).
    footer : str
        Text at the bottom of the page.

    Examples
    --------
    >>> fig = Figure(name="fit", data=b"(png bytes)")
    >>> page = Page(title="Pilot A", sections=(Section(title="Fit", anchor="fit", blocks=(fig,)),))
    >>> [f.name for f in page.figures()]
    ['fit']
    >>> "<title>Pilot A</title>" in render_page(page)
    True
    """

    title: str
    subtitle: str = ""
    sections: tuple[Section, ...] = ()
    meta: tuple[tuple[str, str], ...] = field(default_factory=tuple)
    footer: str = ""

    def figures(self) -> tuple[Figure, ...]:
        """Every figure on the page, in order (nested sections included)."""
        found: list[Figure] = []

        def walk(blocks: Sequence[Block]) -> None:
            for b in blocks:
                if isinstance(b, Figure):
                    found.append(b)
                elif isinstance(b, Section):
                    walk(b.blocks)

        walk(self.sections)
        return tuple(found)


def render_page(page: Page) -> str:
    """Render a :class:`Page` to one self-contained HTML document.

    The document has an inline stylesheet (screen and print), a table of
    contents, no script, and every image inlined as a ``data:`` URI.

    Examples
    --------
    >>> page = Page(title="Demo", sections=(
    ...     Section(title="Numbers", anchor="numbers",
    ...             blocks=(Paragraph(parts=("K = ", Num(value=0.7333, key="model.K"))),)),))
    >>> text = render_page(page)
    >>> '<span class="num" data-key="model.K" data-digits="4">0.7333</span>' in text
    True
    >>> "<script" in text or "http" in text.split("<body", 1)[1]
    False
    """
    toc = "".join(f'<li><a href="#{s.anchor}">{html.escape(s.title)}</a></li>' for s in page.sections)
    meta = "".join(f"<div><dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd></div>" for k, v in page.meta)
    sub = f'<p class="subtitle">{html.escape(page.subtitle)}</p>' if page.subtitle else ""
    counter = [0]
    body = "".join(s.render(2, counter) for s in page.sections)
    foot = f"<footer>{html.escape(page.footer)}</footer>" if page.footer else ""
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(page.title)}</title><style>{_CSS}</style></head>"
        f'<body><header class="top"><h1>{html.escape(page.title)}</h1>{sub}'
        f'{f"<dl class=meta>{meta}</dl>" if meta else ""}</header>'
        f'<nav class="toc"><ol>{toc}</ol></nav><main>{body}</main>{foot}</body></html>\n'
    )


_CSS = """
:root{--ink:#1d2430;--muted:#5b6577;--line:#d9dee7;--accent:#1f5fa8;--bg:#f6f8fb;--card:#fff;
--warn:#a15c00;--warnbg:#fff6e6;--ok:#1c7a43;--okbg:#eaf7ef;--infobg:#eef4fc}
*{box-sizing:border-box}
html{font-size:15px}
body{margin:0;background:var(--bg);color:var(--ink);
font-family:"Segoe UI",Roboto,"Helvetica Neue",Arial,"Liberation Sans",sans-serif;line-height:1.5}
header.top{background:linear-gradient(135deg,#163f73,#1f5fa8 60%,#2b78c9);color:#fff;padding:28px 40px 22px}
header.top h1{margin:0 0 4px;font-size:1.9rem;font-weight:600;letter-spacing:.2px}
header.top .subtitle{margin:0 0 12px;opacity:.9;font-size:1.05rem}
dl.meta{display:flex;flex-wrap:wrap;gap:6px 28px;margin:0;font-size:.85rem}
dl.meta div{display:flex;gap:6px}dl.meta dt{opacity:.75}dl.meta dd{margin:0;font-weight:600}
nav.toc{background:#fff;border-bottom:1px solid var(--line);padding:8px 40px;position:sticky;top:0;z-index:2}
nav.toc ol{list-style:none;display:flex;flex-wrap:wrap;gap:4px 18px;margin:0;padding:0;font-size:.9rem;
counter-reset:toc}
nav.toc li{counter-increment:toc}nav.toc li::before{content:counter(toc) ". ";color:var(--muted)}
nav.toc a{color:var(--accent);text-decoration:none}nav.toc a:hover{text-decoration:underline}
main{max-width:1120px;margin:0 auto;padding:10px 28px 40px}
section{background:var(--card);border:1px solid var(--line);border-radius:10px;padding:18px 26px 20px;
margin:20px 0;box-shadow:0 1px 2px rgba(20,30,50,.05)}
section section{border:none;box-shadow:none;padding:4px 0 0;margin:14px 0 0;border-top:1px dashed var(--line);
border-radius:0}
h2{margin:0 0 6px;font-size:1.35rem;color:#163f73}h3{margin:6px 0;font-size:1.1rem;color:#163f73}
h4{margin:6px 0;font-size:1rem}
p.lead{color:var(--muted);margin:0 0 12px}
p{margin:8px 0}
.num{font-variant-numeric:tabular-nums;white-space:nowrap}
.metrics{display:flex;flex-wrap:wrap;gap:12px;margin:12px 0}
.metric{flex:1 1 140px;background:var(--bg);border:1px solid var(--line);border-radius:8px;padding:10px 14px}
.metric .label{font-size:.8rem;color:var(--muted);letter-spacing:.3px}
.metric .value{font-size:1.45rem;font-weight:600;color:#163f73}
.note{border-radius:8px;padding:9px 14px;margin:10px 0;font-size:.95rem;border-left:4px solid}
.note.info{background:var(--infobg);border-color:var(--accent)}
.note.warning{background:var(--warnbg);border-color:var(--warn)}
.note.ok{background:var(--okbg);border-color:var(--ok)}
.table-wrap{overflow-x:auto;margin:10px 0}
table{border-collapse:collapse;width:100%;font-size:.92rem}
caption{text-align:left;color:var(--muted);font-size:.85rem;padding-bottom:4px}
th,td{padding:6px 10px;border-bottom:1px solid var(--line);text-align:left;vertical-align:top}
thead th{background:var(--bg);font-weight:600;border-bottom:2px solid var(--line)}
tbody th{font-weight:500;text-align:left}
td.n,th.n{text-align:right}
tbody tr:nth-child(even){background:#fafbfd}
figure{margin:14px 0;text-align:center}
figure img{max-width:100%;height:auto;border:1px solid var(--line);border-radius:6px;background:#fff}
figcaption{color:var(--muted);font-size:.88rem;margin-top:6px;text-align:left}
footer{text-align:center;color:var(--muted);font-size:.82rem;padding:10px 0 30px}
@media print{
 html{font-size:11pt}body{background:#fff}
 header.top{background:none;color:#000;padding:0 0 8px;border-bottom:2px solid #000}
 nav.toc{display:none}main{max-width:none;padding:0}
 section{border:none;box-shadow:none;padding:0;margin:14px 0;break-inside:auto}
 figure,table,.metrics{break-inside:avoid}
 h2,h3{break-after:avoid}
}
""".strip().replace("\n", "")
