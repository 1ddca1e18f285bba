"""The report checker finds what a bad page does wrong (so the demo and report tests can fail)."""

from __future__ import annotations

import base64

from pilotmodel.report.check import check_report, read_page
from pilotmodel.report.html import Figure, Metrics, Num, Page, Paragraph, Section, Table, render_page

PNG = base64.b64decode(
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg=="
)
RESULTS = {"model": {"K": 0.73331, "tau": 0.66667}, "recordings": [{"name": "trial_01.csv"}],
           "fit": {"fit_percent": 93.21}}


def _page(*blocks: object) -> str:
    base = (Paragraph(parts=("K = ", Num(value=0.73331, key="model.K"))),
            Metrics(items=(("fit", Num(value=93.21, key="fit.fit_percent", unit="%")),)),
            Table(columns=("recording", "τ (s)"),
                  rows=(("trial_01.csv", Num(value=0.66667, key="model.tau")),)),
            Figure(name="f", data=PNG))
    return render_page(Page(title="t", sections=(Section(title="s", anchor="s", blocks=(*base, *blocks)),)))


def test_a_good_page_has_no_problems() -> None:
    html = _page()
    assert check_report(html, RESULTS) == []
    facts = read_page(html)
    assert [k for k, _, _ in facts.numbers] == ["model.K", "fit.fit_percent", "model.tau"]
    assert facts.section_ids == ["s"] and len(facts.images) == 1


def test_numbers_that_disagree_with_the_results_are_found() -> None:
    bad = {**RESULTS, "model": {"K": 0.75, "tau": 0.66667}}
    assert check_report(_page(), bad) == ["model.K shows '0.7333' but results.json holds 0.75 ('0.75')"]
    missing = {k: v for k, v in RESULTS.items() if k != "fit"}
    assert any("fit.fit_percent: shown on the page" in p for p in check_report(_page(), missing))


def test_numbers_outside_the_results_are_found() -> None:
    html = _page(Table(columns=("a",), rows=(("42.5",),)))
    assert check_report(html, RESULTS) == [
        "a table cell or headline shows '42.5', which is not from results.json"]
    untied = _page(Paragraph(parts=(Num(value=1.0, key=""),)))
    assert any("tied to no results.json key" in p for p in check_report(untied, RESULTS))


def test_external_resources_and_scripts_are_found() -> None:
    html = _page().replace("</body>", '<script src="https://x.example/a.js"></script>'
                                      '<img src="http://x.example/a.png"></body>')
    html = html.replace("<style>", "<style>@import url(https://x.example/a.css);")
    problems = check_report(html, RESULTS)
    assert "the page holds 1 script element(s)" in problems
    assert any("loads <script src=https://x.example/a.js>" in p for p in problems)
    assert any("an image is not inline" in p for p in problems)
    assert any("CSS url()" in p for p in problems)


def test_numbers_standing_alone_in_prose_are_found() -> None:
    html = _page(Paragraph(parts=("with 8 op-amps and ", Num(value=0.66667, key="model.tau"),
                                  " s, as in the paper's Fig. 12 and eq. (5), 95 % intervals; T1, 2ω0",)))
    problems = check_report(html, RESULTS)
    # only the op-amp count is flagged: the number span, figure and equation references, "95 %" and names pass
    assert len(problems) == 1 and problems[0].endswith("shows the number '8' outside results.json")
