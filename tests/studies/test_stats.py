"""Population statistics against oracles (scipy.stats, least squares) and on planted tables.

These tests build results tables directly (no fit), so each statistic is checked on its own;
``test_trends_real.py`` runs the whole chain on simulated recordings.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats as sps

from pilotmodel.errors import DataError, ParameterError
from pilotmodel.report.check import check_report
from pilotmodel.studies.analysis import analyze
from pilotmodel.studies.page import write_study
from pilotmodel.studies.table import PARAMS, ResultsTable, empty_row
from pilotmodel.studies.trend_tests import holm, ols_trend

BASE = {"K": 1.0, "T1": 1.0, "T2": 0.15, "T3": 2.0, "tau": 0.45}


def _table(rng: np.random.Generator, *, n_pilots: int = 5, n_trials: int = 6, tau_slope: dict[int, float]
           | None = None, sd: float = 0.01, sessions: int = 1) -> ResultsTable:
    rows = []
    tau_slope = tau_slope or {}
    for p in range(n_pilots):
        offset = {k: v * (1 + 0.2 * rng.standard_normal()) for k, v in BASE.items()}
        for s in range(1, sessions + 1):
            for t in range(1, n_trials + 1):
                order = (s - 1) * n_trials + t
                r = empty_row() | {"file": f"/d/p{p}_s{s}_t{t}.csv", "pilot": f"p{p}", "session": str(s),
                                   "trial": str(t), "status": "ok", "fit_percent": 90 + rng.standard_normal()}
                for k in PARAMS:
                    v = offset[k] + sd * abs(offset[k]) * rng.standard_normal()
                    if k == "tau":
                        v += tau_slope.get(p, 0.0) * (order - 1)
                    r[k] = v
                    r[f"{k}_std"] = sd * abs(offset[k])
                    r[f"{k}_lo"], r[f"{k}_hi"] = v - 2 * r[f"{k}_std"], v + 2 * r[f"{k}_std"]
                rows.append(r)
    return ResultsTable(rows=tuple(rows), path="results.csv")


def test_holm_matches_the_step_down_definition() -> None:
    p = np.array([0.01, 0.04, 0.03, 0.005, math.nan])
    # sorted: 0.005*4=0.02, 0.01*3=0.03, 0.03*2=0.06, 0.04*1=0.04 -> running max 0.06
    assert np.allclose(holm(p)[:4], [0.03, 0.06, 0.06, 0.02]) and math.isnan(holm(p)[4])


def test_ols_trend_matches_scipy_linregress() -> None:
    rng = np.random.default_rng(3)
    x = np.arange(1, 9, dtype=float)
    y = 0.5 - 0.03 * x + 0.01 * rng.standard_normal(8)
    ref = sps.linregress(x, y)
    got = ols_trend(x, y)
    assert got["slope"] == pytest.approx(ref.slope, rel=1e-12)
    assert got["slope_se"] == pytest.approx(ref.stderr, rel=1e-10)
    assert got["p_value"] == pytest.approx(ref.pvalue, rel=1e-8)
    half = sps.t.ppf(0.975, 6) * ref.stderr
    assert got["slope_lo"] == pytest.approx(ref.slope - half, rel=1e-10)


def test_variance_components_match_one_way_anova() -> None:
    tab = _table(np.random.default_rng(5), n_pilots=4, n_trials=5)
    st = analyze(tab)
    groups: dict[str, list[float]] = {}
    for r in tab.rows:
        groups.setdefault(r["pilot"], []).append(r["T1"])
    f_ref = sps.f_oneway(*groups.values())
    vc = next(v for v in st.variance if v.param == "T1")
    assert vc.f_stat == pytest.approx(f_ref.statistic, rel=1e-10)
    assert vc.p_value == pytest.approx(f_ref.pvalue, rel=1e-8)
    msw = np.mean([np.var(g, ddof=1) for g in groups.values()])  # balanced: pooled variance
    assert vc.within_var == pytest.approx(msw, rel=1e-10)
    msb = 5 * np.var([np.mean(g) for g in groups.values()], ddof=1)
    assert vc.between_var == pytest.approx((msb - msw) / 5, rel=1e-10)  # n0 = 5 when balanced
    assert vc.icc == pytest.approx(vc.between_var / (vc.between_var + vc.within_var))
    assert vc.icc > 0.9  # pilots differ by 20 %, trials by 1 %


def test_common_slope_matches_least_squares_with_pilot_intercepts() -> None:
    tab = _table(np.random.default_rng(8), n_pilots=3, n_trials=6, tau_slope={0: -0.03, 1: -0.01})
    st = analyze(tab)
    pilots = sorted({r["pilot"] for r in tab.rows})
    X = np.array([[float(r["trial"])] + [1.0 * (r["pilot"] == p) for p in pilots] for r in tab.rows])
    y = np.array([r["tau"] for r in tab.rows])
    beta, res, *_ = np.linalg.lstsq(X, y, rcond=None)
    df = len(y) - X.shape[1]
    cov = res[0] / df * np.linalg.inv(X.T @ X)
    pt = next(p for p in st.population if p.param == "tau")
    assert pt.common_slope == pytest.approx(beta[0], rel=1e-10)
    assert pt.common_se == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-8)
    assert pt.common_df == df
    assert pt.heterogeneity_p < 0.01  # the planted slopes differ between pilots


def test_planted_learning_is_found_and_only_there() -> None:
    tab = _table(np.random.default_rng(11), tau_slope={0: -0.04, 1: -0.04})
    st = analyze(tab)
    found = {(f.pilot, f.kind, f.param) for f in st.findings}
    assert found == {("p0", "learning", "tau"), ("p1", "learning", "tau")}
    t0 = st.trend("p0", "tau")
    assert t0.slope_lo < -0.04 < t0.slope_hi and t0.direction == "falling" and t0.x == "trial"


def test_fatigue_is_a_rising_tau() -> None:
    st = analyze(_table(np.random.default_rng(12), tau_slope={2: 0.03}))
    assert [(f.pilot, f.kind) for f in st.findings] == [("p2", "fatigue")]


def test_false_trend_rate_is_held_at_alpha_by_holm() -> None:
    rng = np.random.default_rng(2026)
    n, hits = 300, 0
    for _ in range(n):
        st = analyze(_table(rng, n_pilots=5, n_trials=6), params=("tau",))
        hits += any(t.direction != "none" for t in st.trends)
    # family-wise rate over 5 pilots must be <= alpha = 0.05; 3 binomial SDs of margin at n = 300
    assert hits / n <= 0.05 + 3 * math.sqrt(0.05 * 0.95 / n)
    assert hits / n >= 0.005  # and the test is not dead (a check that cannot fail would be a defect)


def test_sessions_make_the_trend_axis_the_order() -> None:
    tab = _table(np.random.default_rng(5), n_pilots=3, n_trials=3, sessions=2, tau_slope={1: -0.03})
    st = analyze(tab)
    assert st.x == "order" and st.trend("p1", "tau").n == 6
    assert [f.pilot for f in st.findings] == ["p1"]
    assert analyze(tab, by="session").x == "session"


def test_outlier_is_flagged_and_nothing_else() -> None:
    tab = _table(np.random.default_rng(6))
    rows = [dict(r) for r in tab.rows]
    rows[7]["T2"] = rows[7]["T2"] * 1.8
    st = analyze(ResultsTable(rows=tuple(rows)))
    assert [(o.file, o.quantity) for o in st.outliers] == [(rows[7]["file"], "T2")]
    assert st.outliers[0].z > 3.5


def test_errors_are_counted_and_all_errors_refused() -> None:
    tab = _table(np.random.default_rng(1), n_pilots=2, n_trials=3)
    bad = empty_row() | {"file": "x.csv", "status": "error", "error": "FileFormatError: x.csv: empty"}
    st = analyze(ResultsTable(rows=(*tab.rows, bad)))
    assert (st.n_rows, st.n_ok, st.n_error) == (7, 6, 1)
    with pytest.raises(DataError, match="no successful fit"):
        analyze(ResultsTable(rows=(bad,)))
    with pytest.raises(ParameterError, match="alpha"):
        analyze(tab, alpha=1.5)
    with pytest.raises(ParameterError, match="--by"):
        analyze(tab, by="day")


def test_study_page_numbers_match_the_json_and_the_page_is_self_contained(tmp_path: Path) -> None:
    tab = _table(np.random.default_rng(9), tau_slope={0: -0.04})
    bad = empty_row() | {"file": "/d/p9_trial1.csv", "pilot": "p9", "status": "error",
                         "error": "FileFormatError: p9_trial1.csv line 3: column 'output' is not a number"}
    out = write_study(ResultsTable(rows=(*tab.rows, bad), path=str(tmp_path / "results.csv")), tmp_path / "s")
    html = Path(out.html).read_text()
    data: dict[str, Any] = json.loads(Path(out.json).read_text())
    assert check_report(html, data) == []
    assert html.count("<img") == 4 and "p9_trial1.csv" in html and "learning" in html
    assert data["findings"][0]["pilot"] == "p0" and data["n_error"] == 1
    assert Path(out.trends_csv).read_text().splitlines()[0].startswith("pilot,param,x,n,slope")
    assert all(Path(f).read_bytes()[:4] == b"\x89PNG" for f in out.figures)


def test_robust_trend_columns_resist_one_odd_trial() -> None:
    tab = _table(np.random.default_rng(21), n_pilots=2, n_trials=8, tau_slope={0: -0.03})
    rows = [dict(r) for r in tab.rows]
    last = max(i for i, r in enumerate(rows) if r["pilot"] == "p1")
    rows[last]["tau"] += 0.3  # one odd last trial of a pilot with no trend
    st = analyze(ResultsTable(rows=tuple(rows)), params=("tau",))
    t0, t1 = st.trend("p0", "tau"), st.trend("p1", "tau")
    x = np.arange(1, 9, dtype=float)
    y0 = np.array([r["tau"] for r in rows if r["pilot"] == "p0"])
    assert t0.theil_sen_slope == pytest.approx(sps.theilslopes(y0, x).slope, rel=1e-12)
    assert t0.kendall_p == pytest.approx(sps.kendalltau(x, y0).pvalue, rel=1e-12) and t0.kendall_p < 0.01
    # least squares is pulled by the odd trial; the median of the pairwise slopes is not
    assert t1.slope > 0.02 and abs(t1.theil_sen_slope) < 0.25 * t1.slope
