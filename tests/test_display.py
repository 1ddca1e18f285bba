"""The notebook displays: _display's tables, and the _repr_html_ / __repr__ of the value objects."""

from __future__ import annotations

import html.parser
import math

import numpy as np
import pytest

import pilotmodel as pm
from pilotmodel import _display
from pilotmodel.circuits import SynthesisSpec
from tests.conftest import PAPER_PARAMS as PAPER


class _Cells(html.parser.HTMLParser):
    """Collects the text of every <td>/<th> and the tag structure (to check it is well formed)."""

    def __init__(self) -> None:
        super().__init__()
        self.cells: list[str] = []
        self.stack: list[str] = []
        self._in_cell = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        assert tag not in ("script", "style"), tag
        self.stack.append(tag)
        if tag in ("td", "th"):
            self._in_cell = True
            self.cells.append("")

    def handle_endtag(self, tag: str) -> None:
        assert self.stack and self.stack[-1] == tag, (self.stack, tag)
        self.stack.pop()
        self._in_cell = False

    def handle_data(self, data: str) -> None:
        if self._in_cell:
            self.cells[-1] += data


def cells(page: str) -> list[str]:
    parser = _Cells()
    parser.feed(page)
    parser.close()
    assert parser.stack == [], f"unclosed tags {parser.stack}"
    return parser.cells


def cell_after(page: str, label: str) -> str:
    found = cells(page)
    return found[found.index(label) + 1]


# -- _display ---------------------------------------------------------------------------------
def test_fmt_numbers_arrays_and_specials() -> None:
    assert _display.fmt(1.0 / 3.0) == "0.33333"
    assert _display.fmt(1.0 / 3.0, digits=3) == "0.333"
    assert _display.fmt(np.float32(2.5)) == "2.5"
    assert _display.fmt(np.int64(7)) == "7"
    assert _display.fmt(math.inf) == "inf"
    assert _display.fmt(np.bool_(False)) == "no"
    assert _display.fmt(np.array([3.0, np.nan, -1.0])) == "array of 3 in [-1, 3]"
    assert _display.fmt(np.zeros((2, 4))) == "array of 2x4 in [0, 0]"
    assert _display.fmt(np.array([])) == "empty array (0,)"
    assert _display.fmt((0.5, 1.25)) == "0.5, 1.25"


def test_html_table_escapes_every_cell_and_header() -> None:
    page = _display.html_table([("<script>alert(1)</script>", "a & b")], header=("x<y", '"q"'),
                               caption="c>d")
    assert "<script>" not in page
    assert cells(page) == ["x<y", '"q"', "<script>alert(1)</script>", "a & b"]
    assert "&lt;script&gt;" in page and "&amp;" in page and "<caption>c&gt;d</caption>" in page


def test_html_block_escapes_title_and_notes() -> None:
    page = _display.html_block("a<b", "<table></table>", notes=["x & <y>"])
    assert page == ('<div class="pilotmodel"><strong>a&lt;b</strong><table></table>'
                    "<ul><li>x &amp; &lt;y&gt;</li></ul></div>")


def test_text_table_aligns_columns() -> None:
    text = _display.text_table([("K", 0.7333, ""), ("tau", 0.66667, "s")], header=("name", "value", "unit"))
    lines = text.splitlines()
    assert lines == ["name  value    unit", "K     0.7333", "tau   0.66667  s"]
    assert _display.text_table([]) == ""


def test_one_line() -> None:
    assert _display.one_line("X", [("a", 1.23456789), ("", "free text")]) == "X(a=1.2346, free text)"


# -- model forms ---------------------------------------------------------------------------------
def test_params_and_coeffs_html_show_values_and_units() -> None:
    page = PAPER._repr_html_()
    assert cells(page)[:4] == ["parameter", "value", "unit", "meaning"]
    assert float(cell_after(page, "K")) == pytest.approx(0.7333, rel=1e-12)
    assert float(cell_after(page, "tau")) == pytest.approx(0.66667, rel=1e-12)
    assert cells(page)[cells(page).index("T1") + 2] == "s"
    coeffs = PAPER.to_coeffs()._repr_html_()
    # A1 = (T1 + T2)/(T1 T2) = 0.9/0.14 (paper eq. 2), shown to 5 significant digits.
    assert float(cell_after(coeffs, "A1")) == pytest.approx(0.9 / 0.14, rel=1e-4)
    assert cells(coeffs)[cells(coeffs).index("A2") + 2] == "1/s^2"
    # The terminal repr stays the dataclass one: exact and eval-able.
    assert eval(repr(PAPER), {"PilotParams": pm.PilotParams}) == PAPER


def test_decomposition_html() -> None:
    page = PAPER.decomposition()._repr_html_()
    # omega0 = sqrt(A2) = sqrt(1/0.14); Q = omega0/A1 (paper eq. 8).
    assert float(cell_after(page, "omega0")) == pytest.approx(math.sqrt(1 / 0.14), rel=1e-4)
    assert float(cell_after(page, "Q")) == pytest.approx(math.sqrt(1 / 0.14) / (0.9 / 0.14), rel=1e-4)
    assert float(cell_after(page, "lowpass_dc_gain")) == pytest.approx(0.7333, rel=1e-4)


# -- recording -------------------------------------------------------------------------------------
def test_recording_repr_and_html() -> None:
    t = np.arange(101) * 0.02
    rec = pm.Recording(t=t, u=np.sin(t), y=2.0 * np.cos(t), input_unit="ft", output_unit="in",
                       channels={"pitch_deg": t * 0.0},
                       provenance=pm.Provenance(file="a<b>.csv", pilot="p1", fmt="csv",
                                                notes=("dropped 2 NaN",)))
    assert repr(rec) == "Recording(n_samples=101, dt=0.02, duration=2, channels=1, file=a<b>.csv)"
    page = rec._repr_html_()
    assert cell_after(page, "samples") == "101"
    assert float(cell_after(page, "rate")) == pytest.approx(50.0, rel=1e-9)
    assert cell_after(page, "output y") == "array of 101 in [-0.83229, 2]"  # 2 cos(2) = -0.83229
    assert cells(page)[cells(page).index("input u") + 2] == "ft"
    assert "channel pitch_deg" in cells(page) and cell_after(page, "file") == "a<b>.csv"
    assert "a&lt;b&gt;.csv" in page and "<li>dropped 2 NaN</li>" in page


# -- fit result -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fitted() -> pm.FitResult:
    t = np.arange(0.0, 30.0, 0.02)
    u = np.where(t > 2, -1.0, 0.0) + 0.3 * np.sin(0.7 * t) * (t > 2)
    y = pm.simulate(PAPER, t, u).y + 0.001 * np.random.default_rng(0).standard_normal(t.size)
    return pm.fit(pm.Recording(t=t, u=u, y=y))


def test_fit_result_html_matches_the_estimates(fitted: pm.FitResult) -> None:
    page = fitted._repr_html_()
    found = cells(page)
    assert found[:5] == ["parameter", "estimate", "std", "95 % interval", "unit"]
    for name in ("K", "T1", "T2", "T3", "tau"):
        shown = float(cell_after(page, name))
        assert shown == pytest.approx(getattr(fitted.params, name), rel=1e-4)  # 5 significant digits
        assert shown == pytest.approx(getattr(PAPER, name), rel=0.02)        # and near the truth
        lo, hi = (float(x) for x in found[found.index(name) + 3].strip("[]").split(","))
        assert lo < shown < hi
    assert float(cell_after(page, "fit (NRMSE)")) == pytest.approx(fitted.fit_percent, rel=1e-4)
    assert float(cell_after(page, "samples")) == fitted.n_samples


def test_fit_result_repr_is_one_short_line(fitted: pm.FitResult) -> None:
    text = repr(fitted)
    assert "\n" not in text and len(text) < 260
    assert text.startswith(f"FitResult(K={fitted.params.K:.5g} ± ")
    assert f"n_samples={fitted.n_samples}" in text and "1 recording(s)" in text


# -- circuit realization ---------------------------------------------------------------------------------
@pytest.mark.ngspice
def test_realization_html_has_figures_and_bom() -> None:
    rz = pm.realize_circuit(PAPER, SynthesisSpec(delay_order=2))
    assert rz.checks.spice is not None
    page = rz._repr_html_()
    assert cell_after(page, "topology") == rz.design.topology
    assert cell_after(page, "parts") == str(len(rz.design.parts))
    assert cell_after(page, "delay").startswith("pade order 2")
    shown = cell_after(page, "ngspice NRMSE vs rational")
    assert float(shown.rstrip("%")) == pytest.approx(100 * rz.checks.spice.nrmse_vs_rational, abs=6e-4)
    bom = rz.bom_rows()
    assert len(bom) == len(rz.design.parts)
    assert cell_after(page, bom[1]["reference"]) == bom[1]["value"]
    assert repr(rz).startswith(f"Realization(topology={rz.design.topology}, op-amps={rz.design.n_opamps} x ")


# -- studies -----------------------------------------------------------------------------------------
def test_results_table_and_stats_html() -> None:
    from pilotmodel.studies import ResultsTable, analyze

    rows = []
    for pilot, base in (("p1", 0.60), ("p2", 0.40)):
        for trial in range(1, 5):
            rows.append({"file": f"{pilot}_{trial}.csv", "pilot": pilot, "trial": str(trial), "status": "ok",
                         "K": 1.0, "T1": 0.7, "T2": 0.2, "T3": 1.3,
                         "tau": base - 0.01 * trial + 0.001 * trial**2,
                         "tau_std": 0.01, "K_std": 0.01, "T1_std": 0.01, "T2_std": 0.01, "T3_std": 0.01,
                         "fit_percent": 90.0 + trial})
    table = ResultsTable(rows=tuple(rows))
    assert repr(table) == "ResultsTable(n_rows=8, ok=8, error=0, path=(memory))"
    page = table._repr_html_(max_rows=3)
    found = cells(page)
    assert found[:4] == ["pilot", "session", "trial", "K"] and found.count("ok") == 3
    assert "5 more rows" in page
    stats = analyze(table)
    spage = stats._repr_html_()
    found = cells(spage)
    i = found.index("p1")
    assert found[i + 1] == "4"                                          # trials
    assert float(found[i + 2]) == pytest.approx(92.5, rel=1e-3)          # mean fit %
    mean_tau = np.mean([r["tau"] for r in rows[:4]])
    assert float(found[i + 7]) == pytest.approx(mean_tau, rel=1e-3)      # mean tau
    assert repr(stats).startswith("StudyStats(pilots=2, n_ok=8, n_error=0")


def test_batch_result_html() -> None:
    from pilotmodel.studies import BatchResult

    res = BatchResult(path="out/r.csv", joint_path="", n_files=3, n_skipped=1, n_fitted=2, n_ok=2, n_error=1,
                      error_files=("bad<1>.csv",), n_joint=0, interrupted=False, reason="", wall_s=1.25,
                      backend="inline", workers=1)
    page = res._repr_html_()
    assert cell_after(page, "n_ok") == "2" and cell_after(page, "wall_s") == "1.25"
    assert cell_after(page, "interrupted") == "no"
    assert "<li>error: bad&lt;1&gt;.csv</li>" in page
