"""A reduced `pilotmodel demo` end to end: real JSBSim, real fit, real ngspice, the page checked and rendered.

Marked jsbsim and ngspice: both are installed by the Makefile, so this runs (not skips) in CI.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from pilotmodel.report.browser import screenshot
from pilotmodel.report.check import check_report, read_page
from tests.conftest import PAPER_DICT as TRUTH

pytestmark = [pytest.mark.jsbsim, pytest.mark.ngspice, pytest.mark.slow]

#: Identification tolerances of the project (relative for K..T3, seconds for tau).
TOL = {"K": 0.10, "T1": 0.15, "T2": 0.25, "T3": 0.15, "tau": 0.03}
#: Sanity bounds of the quick demo (3 trials of 30 s at the flight simulator's default remnant, fitted
#: in closed loop): one short protocol does not pin the lag pair within TOL on every seed (T1 +18 % on
#: seed 1, +15 % on seed 2, +2 % on seed 3), so the test checks what an honest estimate promises, the
#: truth inside the reported 95 % intervals, with these bounds on the error and on the intervals' width
#: (relative to the truth; tau in s).  The direct fit of the same recordings fails the first check
#: (its T1 and T2 intervals exclude the truth on seed 1).
SANITY = {"K": 0.05, "T1": 0.30, "T2": 0.30, "T3": 0.25, "tau": 0.015}
WIDTH = {"K": 0.10, "T1": 0.80, "T2": 0.50, "T3": 0.50, "tau": 0.03}
SECTIONS = ["summary", "recording", "fit", "parameters", "model-selection", "state-space", "bode", "circuit",
            "trials"]


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, str]:
    from tests.conftest import run_cli

    out = tmp_path_factory.mktemp("demo") / "out"
    r = run_cli(["demo", "--out", out, "--quick"], timeout=600)
    assert r.rc == 0, r.err[-2000:]
    return out, r.out, r.err


def test_demo_prints_where_the_report_is_and_the_recovery(demo: tuple[Path, str, str]) -> None:
    out, stdout, stderr = demo
    assert f"report: {(out / 'report.html').resolve()}" in stdout
    assert "within the identification tolerances (K 10 %, T1 15 %" in stdout
    assert "the truth is inside every 95 % interval" in stdout
    assert "run time:" in stdout
    # the progress display names every stage of the chain
    for stage in ("flight tests", "fitting the model", "state-space", "circuit: synthesizing",
                  "circuit: ngspice transient", "circuit: Monte Carlo", "writing the report"):
        assert stage in stderr


def test_the_truth_is_inside_the_reported_intervals(demo: tuple[Path, str, str]) -> None:
    out, _, _ = demo
    results = json.loads((out / "results.json").read_text())
    assert results["truth"] == pytest.approx(TRUTH)
    assert results["demo"]["remnant"] == 0.05          # the flight simulator's default
    assert results["fit"]["method"] == "closed-loop ML with a closed-loop bootstrap"
    within = True
    for k, bound in SANITY.items():
        est = results["model"][k]
        lo, hi = results["fit"]["params"][k]["ci95"]
        assert lo <= TRUTH[k] <= hi, (k, lo, hi)
        scale = 1.0 if k == "tau" else TRUTH[k]
        assert abs(est - TRUTH[k]) / scale <= bound, (k, est)
        assert (hi - lo) / scale <= WIDTH[k], (k, lo, hi)
        within &= abs(est - TRUTH[k]) / scale <= TOL[k]
    assert results["recovery_within_tolerance"] is within
    assert results["pipeline"] == ["recordings", "identification", "per-trial fits", "model selection",
                                   "state-space verification", "ARC synthesis", "ngspice verification"]
    # the circuit meets the analog realization's target against the same rational delay (1 % of range)
    assert results["circuit"]["spice_nrmse_vs_rational_percent"] <= 1.0
    assert results["state_space"]["relative_max_diff"] < 1e-9


def test_report_page_sections_figures_and_numbers(demo: tuple[Path, str, str]) -> None:
    out, _, _ = demo
    html = (out / "report.html").read_text(encoding="utf-8")
    results = json.loads((out / "results.json").read_text())
    assert check_report(html, results) == []
    facts = read_page(html)
    assert facts.section_ids == SECTIONS
    assert len(facts.images) >= 8 and facts.scripts == 0 and facts.external == []
    assert "SPICE" in html and "ngspice" in html
    for png in sorted((out / "figures").glob("*.png")):
        img = imread(png)
        # non-empty: a real plot has ink on a white canvas (a blank figure has a pixel std of 0)
        assert img.shape[0] > 200 and float(np.std(img[..., :3])) > 0.05, png.name
    for name in ("circuit.cir", "bom.csv", "summary.json", "schematic.svg"):
        assert (out / "circuit" / name).stat().st_size > 0
    for name in ("trial_01.csv", "trial_02.csv", "trial_03.csv", "truth.json"):
        assert (out / "recordings" / name).stat().st_size > 0


def test_report_has_the_model_selection_table_and_names_the_paper_s_signals(demo: tuple[Path, str, str],
                                                                            ) -> None:
    out, _, _ = demo
    results = json.loads((out / "results.json").read_text())
    sel = results["model_selection"]
    # the paper's two forms, fitted to the first two trials and validated on the third
    assert [r["structure"] for r in sel["rows"]] == ["paper", "coeffs"]
    assert sel["identification"] == ["trial_01.csv", "trial_02.csv"] and sel["validation"] == ["trial_03.csv"]
    assert all(r["vaf_validation"] > 90.0 for r in sel["rows"])
    # step trials: no multisine forcing, so no measured frequency response, and the page says why
    assert sel["frf"] is None and "No measured points" in (out / "report.html").read_text(encoding="utf-8")
    # the paper's protocol keeps the paper's names
    names = {(r["input_name"], r["output_name"]) for r in results["recordings"]}
    assert names == {("altitude deviation", "yoke")}


@pytest.mark.chromium
def test_report_renders_in_headless_chromium_without_console_errors(demo: tuple[Path, str, str],
                                                                   tmp_path: Path) -> None:
    out, _, _ = demo
    shot = screenshot(out / "report.html", tmp_path / "report.png", width=1280, height=3000)
    assert shot.console == ()
    img = imread(shot.png)
    assert img.shape[:2] == (3000, 1280) and float(np.std(img[..., :3])) > 0.05
