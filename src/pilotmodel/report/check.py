"""Check a written report: numbers against results.json, figures inline, nothing from the network.

:func:`check_report` reads a page back with the standard library's HTML
parser and returns the problems it finds (an empty list for a good page):

- every number span (``<span class="num" data-key=…>``) shows exactly
  :func:`~pilotmodel.report.html.format_number` of the value at its key in the
  results tree;
- no table cell (header cells are labels) or headline figure shows a number outside such a span, except
  text that is itself a string of the results tree (a file name, a part value)
  or a parameter's name;
- no paragraph, note or caption shows a number standing alone outside such a
  span (references to the paper's figures and equations are labels);
- every ``<img>`` is a non-empty ``data:`` URI; no script, stylesheet, frame or
  CSS ``url()`` is loaded from anywhere.
"""

from __future__ import annotations

import base64
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from html.parser import HTMLParser
from typing import Any

from .html import format_number, parse_number

__all__ = ["PageFacts", "check_report", "lookup", "read_page"]

_PATH = re.compile(r"([^.\[\]]+)|\[(\d+)\]")
_DIGIT = re.compile(r"\d")
#: A number standing alone in prose (not part of a name like T1, 2ω0, A3/A1 or trial_01.csv).
_NAKED = re.compile(r"(?<![\w.\-−/])[\-−]?\d+(?:\.\d+)?(?:e[+\-−]?\d+)?(?![\w/])")
#: References that are labels, not data: the paper's figures and equations, "95 %" intervals.
_REFERENCE = re.compile(r"(Fig\.|eq\.|Figure)\s*\(?$")
_LABEL = re.compile(r"^(K|T1|T2|T3|τ|tau|A[1-4])\b")


def lookup(results: Mapping[str, Any], key: str) -> Any:
    """Return the value at a dotted path of a results tree.

    Paths are written ``a.b.c`` with list items as ``[i]``, e.g.
    ``"fit.params.K.value"`` or ``"trials.rows[2].tau.value"``.

    Raises
    ------
    KeyError
        When the path does not exist (a programming error in a report builder).

    Examples
    --------
    >>> lookup({"fit": {"rows": [{"K": 1.5}]}}, "fit.rows[0].K")
    1.5
    """
    node: Any = results
    for name, index in _PATH.findall(key):
        if name:
            if not isinstance(node, Mapping) or name not in node:
                raise KeyError(f"results have no {key!r} (missing {name!r})")
            node = node[name]
        else:
            if not isinstance(node, list | tuple) or int(index) >= len(node):
                raise KeyError(f"results have no {key!r} (no item {index})")
            node = node[int(index)]
    return node



@dataclass(kw_only=True, slots=True)
class PageFacts:
    """What :func:`read_page` found on a page.

    Examples
    --------
    >>> from pilotmodel.report.html import Num, Page, Paragraph, Section, render_page
    >>> page = render_page(Page(title="T", sections=(Section(title="Fit", anchor="fit",
    ...     blocks=(Paragraph(parts=("K = ", Num(value=0.7333, key="fit.K"))),)),)))
    >>> facts = read_page(page)
    >>> isinstance(facts, PageFacts), facts.section_ids, facts.external
    (True, ['fit'], [])
    """

    numbers: list[tuple[str, int, str]] = field(default_factory=list)
    loose_texts: list[str] = field(default_factory=list)
    prose_texts: list[str] = field(default_factory=list)
    images: list[str] = field(default_factory=list)
    section_ids: list[str] = field(default_factory=list)
    external: list[str] = field(default_factory=list)
    scripts: int = 0
    svgs: int = 0


class _Reader(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.facts = PageFacts()
        self._num: tuple[str, int] | None = None
        self._num_text: list[str] = []
        self._cell_depth = 0
        self._cell_text: list[str] = []
        self._in_style = False
        self._in_main = False
        self._prose_depth = 0
        self._prose_text: list[str] = []
        self._in_bold = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if tag == "span" and "num" in a.get("class", "").split():
            self._num = (a.get("data-key", ""), int(a.get("data-digits", "4") or 4))
            self._num_text = []
        elif tag == "td" or (tag == "div" and a.get("class") == "value"):
            self._cell_depth += 1
            if self._cell_depth == 1:
                self._cell_text = []
        elif tag == "img":
            self.facts.images.append(a.get("src", ""))
        elif tag == "svg":
            self.facts.svgs += 1
        elif tag == "section":
            self.facts.section_ids.append(a.get("id", ""))
        elif tag == "script":
            self.facts.scripts += 1
        elif tag == "style":
            self._in_style = True
        elif tag == "main":
            self._in_main = True
        elif tag == "b":
            self._in_bold += 1
        if self._in_main and (tag in ("p", "figcaption") or (tag == "div" and "note" in a.get("class", ""))):
            self._prose_depth += 1
            if self._prose_depth == 1:
                self._prose_text = []
        for attr in ("src", "href"):
            ref = a.get(attr, "")
            if ref and not ref.startswith(("data:", "#")):
                self.facts.external.append(f"<{tag} {attr}={ref[:60]}>")

    def handle_endtag(self, tag: str) -> None:
        if tag == "span" and self._num is not None:
            key, digits = self._num
            self.facts.numbers.append((key, digits, "".join(self._num_text)))
            self._num = None
        elif tag in ("td", "div") and self._cell_depth:
            self._cell_depth -= 1
            if self._cell_depth == 0:
                text = "".join(self._cell_text).strip()
                if text:
                    self.facts.loose_texts.append(text)
        elif tag == "style":
            self._in_style = False
        elif tag == "main":
            self._in_main = False
        elif tag == "b" and self._in_bold:
            self._in_bold -= 1
        if tag in ("p", "figcaption", "div") and self._prose_depth and not self._cell_depth:
            self._prose_depth -= 1
            if self._prose_depth == 0:
                self.facts.prose_texts.append("".join(self._prose_text))

    def handle_data(self, data: str) -> None:
        if self._in_style:
            if re.search(r"url\(|@import", data, flags=re.I):
                self.facts.external.append("CSS url()/@import")
            return
        if self._num is not None:
            self._num_text.append(data)
            if self._prose_depth:
                self._prose_text.append(" <number> ")
        elif self._cell_depth:
            self._cell_text.append(data)
        elif self._prose_depth and not self._in_bold:
            self._prose_text.append(data)


def read_page(html_text: str) -> PageFacts:
    """The numbers, loose cell texts, images and sections of a report page.

    Examples
    --------
    >>> from pilotmodel.report.html import Num, Page, Paragraph, Section, render_page
    >>> page = render_page(Page(title="T", sections=(Section(title="Fit", anchor="fit",
    ...     blocks=(Paragraph(parts=("K = ", Num(value=0.7333, key="fit.K"))),)),)))
    >>> read_page(page).numbers
    [('fit.K', 4, '0.7333')]
    """
    reader = _Reader()
    reader.feed(html_text)
    reader.close()
    return reader.facts


def _strings(tree: Any) -> set[str]:
    out: set[str] = set()
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, str):
            out.add(node)
            out.add(node.replace("\\", "/").rsplit("/", 1)[-1])
        elif isinstance(node, Mapping):
            stack.extend(node.values())
        elif isinstance(node, list | tuple):
            stack.extend(node)
    return out


def check_report(html_text: str, results: Mapping[str, Any]) -> list[str]:
    """Problems of a report page against its results tree (empty when none).

    Examples
    --------
    >>> from pilotmodel.report.html import Num, Page, Paragraph, Section, render_page
    >>> page = Page(title="t", sections=(Section(title="s", anchor="s", blocks=(
    ...     Paragraph(parts=(Num(value=0.73331, key="model.K"),)),)),))
    >>> check_report(render_page(page), {"model": {"K": 0.73331}})
    []
    >>> check_report(render_page(page), {"model": {"K": 0.8}})
    ["model.K shows '0.7333' but results.json holds 0.8 ('0.8')"]
    """
    facts = read_page(html_text)
    problems: list[str] = []
    for key, digits, text in facts.numbers:
        if not key:
            problems.append(f"a number on the page ({text!r}) is tied to no results.json key")
            continue
        try:
            value = lookup(results, key)
        except KeyError:
            problems.append(f"{key}: shown on the page ({text!r}) but not in results.json")
            continue
        if isinstance(value, bool) or not (value is None or isinstance(value, int | float)):
            problems.append(f"{key}: results.json holds {value!r}, not a number")
            continue
        expected = format_number(value, digits)
        if text != expected:
            problems.append(f"{key} shows {text!r} but results.json holds {value!r} ({expected!r})")
            continue
        back = parse_number(text)
        shown = float(value) if isinstance(value, int) else float(f"{float(value or 0):.{digits}g}")
        if value is not None and back is not None and back != shown:
            problems.append(f"{key}: {text!r} does not read back as {value!r}")
    strings = _strings(results)
    for text in facts.loose_texts:
        if _DIGIT.search(text) and text not in strings and not _LABEL.match(text):
            problems.append(f"a table cell or headline shows {text!r}, which is not from results.json")
    for text in facts.prose_texts:
        for m in _NAKED.finditer(text):
            before = text[:m.start()].rstrip()
            after = text[m.end():m.end() + 3]
            if _REFERENCE.search(before) or (m.group(0) == "95" and after.startswith((" %", "th"))):
                continue
            if before.endswith("(") and after.startswith(")"):
                continue  # an equation number, "(5)"
            problems.append(f"the text {text.strip()[:80]!r} shows the number {m.group(0)!r} outside "
                            "results.json")
    if facts.scripts:
        problems.append(f"the page holds {facts.scripts} script element(s)")
    problems.extend(f"the page loads {ref}" for ref in facts.external)
    for src in facts.images:
        if not src.startswith("data:"):
            problems.append(f"an image is not inline: {src[:60]}")
            continue
        head, _, payload = src.partition(",")
        if ";base64" in head and not base64.b64decode(payload, validate=True):
            problems.append("an inline image is empty")
    return problems
