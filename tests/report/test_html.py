"""The HTML page builder: escaping, self-containment, the number formatter and its inverse."""

from __future__ import annotations

import base64
import math
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pilotmodel.errors import ParameterError
from pilotmodel.report.html import (
    Figure,
    Metrics,
    Note,
    Num,
    Page,
    Paragraph,
    Section,
    Table,
    format_number,
    parse_number,
    render_page,
)

PNG = base64.b64decode(
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg=="
)


@given(st.floats(allow_nan=False, allow_infinity=False, width=64), st.integers(1, 15))
def test_parse_inverts_format(x: float, digits: int) -> None:
    # The page shows x rounded to `digits` significant digits: reading it back gives exactly that rounding.
    assert parse_number(format_number(x, digits)) == float(f"{x:.{digits}g}")


def test_format_number_special_values() -> None:
    assert format_number(None) == "—"
    assert format_number(math.nan) == "—"
    assert format_number(math.inf) == "—"
    assert parse_number("—") is None
    assert format_number(-0.5) == "−0.5"  # typographic minus
    assert format_number(2001) == "2001"  # integers exactly, whatever the digits
    assert format_number(10005, 3) == "10005" and parse_number("10005") == 10005
    with pytest.raises(ParameterError, match="digits"):
        format_number(1.0, 0)


def _page(text: str = "plain") -> Page:
    return Page(title="T <&> title", subtitle=text, meta=(("k", "v<"),), sections=(
        Section(title="One", anchor="one", lead="lead", blocks=(
            Paragraph(parts=("K = ", Num(value=0.73333, key="model.K", unit="s"), " <b>not bold</b>")),
            Metrics(items=(("fit", Num(value=93.2, key="fit.fit_percent", unit="%")),)),
            Table(columns=("a", "b"), rows=(("x", Num(value=-1.5, key="r[0].b")),)),
            Note(parts=("careful",), kind="warning"),
            Figure(name="fig_1", data=PNG, caption=("a caption",)),
            Section(title="Sub", anchor="sub", blocks=(
                Figure(name="fig-2", data=b"<svg xmlns='http://www.w3.org/2000/svg'></svg>",
                       mime="image/svg+xml"),)),
        )),
    ))


def test_page_is_self_contained_and_escaped() -> None:
    text = render_page(_page("<script>alert(1)</script>"))
    assert "<script" not in text.lower()
    assert "&lt;script&gt;" in text
    assert "&lt;b&gt;not bold&lt;/b&gt;" in text
    # every image is inline; nothing names a network address outside the data: URIs
    srcs = re.findall(r'<img[^>]*src="([^"]+)"', text)
    assert len(srcs) == 2 and all(s.startswith("data:") for s in srcs)
    assert base64.b64decode(srcs[0].split(",", 1)[1]) == PNG
    stripped = re.sub(r'src="data:[^"]+"', "", text)
    assert not re.search(r"https?:|//[a-z]|@import|url\(", stripped, flags=re.I)
    assert "<link" not in text and "<iframe" not in text


def test_numbers_carry_their_keys_and_figures_are_numbered() -> None:
    text = render_page(_page())
    spans = re.findall(r'<span class="num" data-key="([^"]+)" data-digits="(\d+)">([^<]+)</span>', text)
    assert spans == [("model.K", "4", "0.7333"), ("fit.fit_percent", "4", "93.2"), ("r[0].b", "4", "−1.5")]
    assert "<b>Figure 1.</b> a caption" in text and "<b>Figure 2.</b>" in text
    assert [f.name for f in _page().figures()] == ["fig_1", "fig-2"]


def test_bad_blocks_are_refused() -> None:
    with pytest.raises(ParameterError, match="row 0 has 1 cells"):
        Table(columns=("a", "b"), rows=(("x",),))
    with pytest.raises(ParameterError, match="figure name"):
        Figure(name="../x", data=PNG)
    with pytest.raises(ParameterError, match="no image data"):
        Figure(name="x", data=b"")
    with pytest.raises(ParameterError, match="mime"):
        Figure(name="x", data=PNG, mime="text/html")
    with pytest.raises(ParameterError, match="anchor"):
        Section(title="x", anchor="Bad Anchor")
    with pytest.raises(ParameterError, match="kind"):
        Note(parts=("x",), kind="loud")


def test_row_headers_are_labels() -> None:
    t = Table(columns=("figure", "value"), rows=(("p95 error", Num(value=1.5, key="x")),), row_headers=True)
    html = t.render()
    assert '<th scope="row">p95 error</th><td class="n">' in html
