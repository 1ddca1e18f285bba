"""Trend detection through the whole chain: simulated recordings -> real fit -> study statistics.

A planted learning effect (τ falling 0.04 s per trial, as in the public studies data) is found for
exactly the pilots it was planted in, and a study with no planted trend reports none.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pilotmodel.studies.analysis import analyze
from pilotmodel.studies.batch_driver import run_batch
from pilotmodel.studies.store import read_results
from pilotmodel.studies.synthetic import make_study


@pytest.mark.parametrize("seed", [1])
def test_planted_learning_is_found_where_planted(tmp_path: Path, seed: int) -> None:
    make_study(tmp_path / "data", n_pilots=5, n_trials=6, seed=seed,
               trends={"p01": {"tau": -0.04}, "p02": {"tau": -0.04}})
    run_batch(tmp_path / "data", out=tmp_path / "r.csv", workers=2, handle_signals=False)
    st = analyze(read_results(tmp_path / "r.csv"))
    per_pilot = {(f.pilot, f.kind, f.param) for f in st.findings if f.pilot}
    assert per_pilot == {("p01", "learning", "tau"), ("p02", "learning", "tau")}
    for p in ("p01", "p02"):
        t = st.trend(p, "tau")
        assert t.slope_lo < -0.04 < t.slope_hi, (p, t.slope_lo, t.slope_hi)  # the interval holds the truth
    pop = next(x for x in st.population if x.param == "tau")
    assert pop.heterogeneity_p < 0.05  # two of five pilots learn: the slopes differ


@pytest.mark.parametrize("seed", [3])
def test_no_trend_is_reported_where_none_was_planted(tmp_path: Path, seed: int) -> None:
    make_study(tmp_path / "data", n_pilots=5, n_trials=6, seed=seed)
    run_batch(tmp_path / "data", out=tmp_path / "r.csv", workers=2, handle_signals=False)
    st = analyze(read_results(tmp_path / "r.csv"))
    assert st.findings == ()
    assert all(t.direction == "none" for t in st.trends if t.param in ("tau", "T1"))


def test_fit_options_reach_the_workers(tmp_path: Path) -> None:
    make_study(tmp_path / "data", n_pilots=1, n_trials=3, seed=5)
    out = tmp_path / "r.csv"
    r = subprocess.run([sys.executable, "-m", "pilotmodel.cli", "batch", str(tmp_path / "data"),
                        "--workers", "2", "--fix", "tau=0.5", "--out", str(out), "--json", "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["n_ok"] == 3
    for row in read_results(out).rows:
        assert row["tau"] == 0.5 and row["tau_std"] == 0.0


def test_study_cli_on_a_batch(tmp_path: Path) -> None:
    make_study(tmp_path / "data", n_pilots=3, n_trials=5, seed=6, trends={"p02": {"tau": -0.05}})
    run_batch(tmp_path / "data", out=tmp_path / "r.parquet", workers=2, handle_signals=False)
    r = subprocess.run([sys.executable, "-m", "pilotmodel.cli", "study", str(tmp_path / "r.parquet"),
                        "--out", str(tmp_path / "study"), "--json", "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert [(f["pilot"], f["kind"]) for f in data["findings"] if f["pilot"]] == [("p02", "learning")]
    assert (tmp_path / "study" / "study.html").read_text().count("<img") == 4
    bad = subprocess.run([sys.executable, "-m", "pilotmodel.cli", "study", str(tmp_path / "none.csv"),
                          "--out", str(tmp_path / "s2")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not found" in bad.stderr and len(bad.stderr.splitlines()) == 1
