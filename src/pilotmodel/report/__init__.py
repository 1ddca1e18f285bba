"""Reports: a self-contained HTML page builder, the figures, and the report pipeline.

``pilotmodel.report.html`` (standard library only) builds pages;
``pilotmodel.report.plots`` draws the figures (matplotlib, the ``plot`` extra,
imported only when a figure is drawn).
"""

from .html import (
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

__all__ = [
    "Figure",
    "Metrics",
    "Note",
    "Num",
    "Page",
    "Paragraph",
    "Section",
    "Table",
    "format_number",
    "parse_number",
    "render_page",
]
