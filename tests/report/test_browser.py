"""Headless Chromium renders a report page to a PNG and reports console messages."""

from __future__ import annotations

from pathlib import Path

import pytest

from pilotmodel.errors import ExternalToolError
from pilotmodel.report.browser import screenshot
from pilotmodel.report.html import Page, Paragraph, Section, render_page


@pytest.mark.chromium
def test_a_clean_page_renders_without_console_messages(tmp_path: Path) -> None:
    page = tmp_path / "p.html"
    page.write_text(render_page(Page(title="t", sections=(
        Section(title="s", anchor="s", blocks=(Paragraph(parts=("hello",)),)),))), encoding="utf-8")
    shot = screenshot(page, tmp_path / "p.png", width=800, height=600)
    assert shot.png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert shot.console == ()


@pytest.mark.chromium
def test_console_errors_are_reported(tmp_path: Path) -> None:
    # the check must be able to fail: a page with a script error shows up in the console lines
    page = tmp_path / "bad.html"
    page.write_text("<html><body><script>console.error('boom'); nosuchfunction();</script></body></html>",
                    encoding="utf-8")
    shot = screenshot(page, tmp_path / "bad.png", width=400, height=300)
    assert any("boom" in line for line in shot.console)
    assert any("nosuchfunction" in line for line in shot.console)


def test_missing_page_and_missing_browser(tmp_path: Path) -> None:
    with pytest.raises(ExternalToolError, match="no such page"):
        screenshot(tmp_path / "none.html", tmp_path / "x.png")
    (tmp_path / "p.html").write_text("<p>x</p>", encoding="utf-8")
    with pytest.raises(ExternalToolError, match="cannot start"):
        screenshot(tmp_path / "p.html", tmp_path / "x.png", executable=str(tmp_path / "no-browser"))
