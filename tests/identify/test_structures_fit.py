"""Every structure: recovery on closed-loop multisine tracking data, auto, the measured frequency
response, fits to it, compare; scale equivariance and numeric extremes; pickling."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import Phase, assume, given, settings
from hypothesis import strategies as st

import pilotmodel as pm
from pilotmodel.errors import DataError, ParameterError
from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify._assemble import snap_delay
from pilotmodel.identify.compare import compare, validation_vaf
from pilotmodel.identify.frf import FRF, fit_frf, measure_frf, median_error_db
from pilotmodel.model import get_structure

from .conftest import PAPER, make_recording
from .tracking import tracking_recording

TRUTH = {
    "gain-nm": {"K": 2.0, "omega_nm": 10.0, "zeta_nm": 0.3, "tau": 0.22},
    "lead-nm": {"K": 1.2, "TL": 0.4, "omega_nm": 12.0, "zeta_nm": 0.25, "tau": 0.2},
    "precision": {"K": 3.0, "TL": 0.5, "TI": 1.5, "omega_nm": 11.0, "zeta_nm": 0.2, "tau": 0.25},
}
#: 81.92 s at 50 Hz (4096 samples) keeps the tests quick; the benchmark uses 100 Hz.
FAST = {"n": 4096, "dt": 0.02}


def model(name: str) -> pm.model.StructureModel:
    return get_structure(name).model(TRUTH[name])


@pytest.mark.parametrize("name", sorted(TRUTH))
def test_recovery_on_closed_loop_tracking(name: str) -> None:
    """Closed loop with 20 % remnant (fed back through the controlled element): every parameter
    within 4 standard errors and 15 % of the truth; intervals hold the truth or nearly."""
    rec, _ = tracking_recording(model(name), remnant=0.2, seed=3, **FAST)
    res = fit(rec, structure=name)
    assert res.structure == name and res.names == get_structure(name).names
    for k, v in TRUTH[name].items():
        est, sd = res.values[k], res.std[k]
        assert sd > 0
        assert abs(est - v) <= max(4 * sd, 1e-3), (k, est, v, sd)
        assert abs(est - v) <= 0.15 * abs(v), (k, est, v)
    d = res.to_dict()
    for key in ("K", "tau", "std", "ci95", "fit_percent", "vaf", "rmse", "aic", "bic", "n_samples",
                "warnings", "structure", "params", "num", "den"):
        assert key in d
    np.testing.assert_allclose(d["num"], model(name).num, rtol=0.25)


def test_auto_picks_the_true_structure_and_reports_the_table() -> None:
    rec, _ = tracking_recording(model("precision"), remnant=0.15, seed=5, **FAST)
    res = fit(rec, FitSpec(structure="auto"))
    assert res.structure == "precision"
    rows = {r["structure"]: r for r in res.comparison}
    assert set(rows) == {"paper", "coeffs", "precision", "gain-nm", "lead-nm"}
    assert rows["precision"]["chosen"] and min(r["bic"] for r in rows.values()) == res.bic
    assert "comparison" in res.to_dict() and "chosen by the lowest BIC" in " ".join(res.warnings)


def test_default_vaf_not_below_plain_output_error_least_squares() -> None:
    """The default estimator is output error: a structural mismatch (the paper's lags on a
    resonant pilot) with coloured remnant must not cost VAF against plain output error."""
    rec, _ = tracking_recording(model("precision"), remnant=0.3, seed=2, **FAST)
    default = fit(rec)
    white = fit(rec, FitSpec(noise="white"))      # plain output-error least squares
    assert default.vaf >= white.vaf - 1e-6


def test_paper_on_a_resonant_pilot_names_the_preferred_structure() -> None:
    rec, _ = tracking_recording(model("gain-nm"), remnant=0.1, seed=1, **FAST)
    res = fit(rec)
    text = " ".join(res.warnings)
    if "T1 = T2" in text or "tau on its bound" in text:
        assert "--structure" in text and ("gain-nm" in text or "lead-nm" in text or "precision" in text)


# -- equivariance and extremes ------------------------------------------------------------------

@settings(max_examples=4, deadline=None, phases=[Phase.explicit, Phase.generate])
@given(a=st.integers(-150, 150), b=st.integers(-150, 150), fa=st.floats(1.0, 2.0), fb=st.floats(1.0, 2.0))
def test_fit_is_scale_equivariant(a: int, b: int, fa: float, fb: float) -> None:
    assume(-155 <= b - a <= 145)   # the fit refuses outputs/inputs beyond [1e-160, 1e150] (tested apart)
    rec = make_recording(PAPER, kind="double", fs=30, duration=25, snr_db=30, seed=11)
    base = fit(rec)
    cu, cy = fa * 10.0 ** a, fb * 10.0 ** b
    res = fit(rec.replace(u=rec.u * cu, y=rec.y * cy))
    assert res.params.K == pytest.approx(base.params.K * cy / cu, rel=1e-6)
    for k in ("T1", "T2", "T3", "tau"):
        assert getattr(res.params, k) == pytest.approx(getattr(base.params, k), rel=1e-6, abs=1e-9)
        assert res.std[k] == pytest.approx(base.std[k], rel=1e-4)
    assert res.vaf == pytest.approx(base.vaf, abs=1e-6)


@pytest.mark.parametrize(("cu", "cy"), [(1.0, 1e150), (1e155, 1.0), (1e-300, 1e-300), (1.0, 1e-9)])
def test_extreme_scales_give_the_right_answer(cu: float, cy: float) -> None:
    rec = make_recording(PAPER, kind="double", fs=30, duration=25, snr_db=30, seed=11)
    base = fit(rec)
    res = fit(rec.replace(u=rec.u * cu, y=rec.y * cy))
    assert math.isfinite(res.fit_percent) and res.fit_percent == pytest.approx(base.fit_percent, abs=1e-6)
    assert res.params.T1 == pytest.approx(base.params.T1, rel=1e-6)
    assert res.params.K == pytest.approx(base.params.K * cy / cu, rel=1e-6)
    assert all(s > 0 for k, s in res.std.items())


def test_absurd_bounds_and_seed_refused() -> None:
    with pytest.raises(ParameterError, match="12 decades"):
        FitSpec(bounds={"T1": (1e-300, 1e300)})
    with pytest.raises(ParameterError, match="seed must be >= 0"):
        FitSpec(seed=-1, bootstrap=5)
    with pytest.raises(ParameterError, match="unknown parameter 'T1' for structure 'gain-nm'"):
        FitSpec(structure="gain-nm", fixed={"T1": 1.0})
    with pytest.raises(ParameterError, match="structure must be one of"):
        FitSpec(structure="nope")


def test_delay_at_its_bound_is_that_bound() -> None:
    assert snap_delay(4.9e-40, (0.0, 1.5)) == 0.0 and snap_delay(1.5 - 1e-12, (0.0, 1.5)) == 1.5
    assert snap_delay(0.2, (0.0, 1.5)) == 0.2
    rec = make_recording(PAPER.with_(tau=0.0), kind="double", fs=30, duration=25, snr_db=40, seed=4)
    res = fit(rec)
    assert res.params.tau == 0.0 or res.params.tau > 1e-9


def test_fit_result_pickles_and_deep_copies() -> None:
    rec, _ = tracking_recording(model("gain-nm"), remnant=0.2, seed=0, **FAST)
    for res in (fit(make_recording(PAPER, fs=30, duration=25, seed=2)), fit(rec, structure="gain-nm")):
        back = pickle.loads(pickle.dumps(res))
        assert back.values == res.values and back.bic == res.bic and dict(back.std) == dict(res.std)
        assert copy.deepcopy(res).to_dict()["params"] == res.to_dict()["params"]


# -- the measured frequency response -------------------------------------------------------------

def test_measured_frf_is_within_its_stated_std() -> None:
    """Over 12 closed-loop runs with 30 % remnant, |H_hat - H|^2 / var averages about 1 and the
    95 % circle holds the truth in about 95 % of the points."""
    z = []
    for seed in range(12):
        rec, h = tracking_recording(model("precision"), remnant=0.3, seed=seed, **FAST)
        f = measure_frf(rec, forcing="ft")
        assert f.bins.size == 10 and f.n_runs == 1
        z.append(np.abs(f.H - h) ** 2 / f.var)
    zz = np.concatenate(z)
    assert 0.6 <= zz.mean() <= 1.6
    assert 0.88 <= np.mean(zz <= -math.log(0.05)) <= 1.0   # chi2_2/2 exceeds -ln 0.05 with p = 0.05


def test_frf_averages_runs_and_finds_lines_without_a_forcing_column() -> None:
    recs = [tracking_recording(model("lead-nm"), remnant=0.2, seed=s, **FAST)[0] for s in range(3)]
    one = measure_frf(recs[0], forcing="ft")
    three = measure_frf(recs, forcing="ft")
    assert three.n_runs == 3 and np.median(three.var) < 0.6 * np.median(one.var)
    lines = measure_frf(recs, input_name="e", output_name="u")
    assert set(lines.bins.tolist()) <= set(three.bins.tolist()) and lines.bins.size >= 6
    d = lines.to_dict()
    for key in ("omega", "mag_db", "phase_deg", "re", "im", "mag_db_std", "phase_deg_std", "n_runs"):
        assert key in d
    assert d["input"] == "e" and "u/e" in lines.summary()
    with pytest.raises(DataError, match="no forcing channel"):
        measure_frf(recs[0], forcing="fd")


def test_frequency_domain_fit_recovers_the_pilot() -> None:
    recs = [tracking_recording(model("precision"), remnant=0.2, seed=s, **FAST)[0] for s in range(4)]
    f = measure_frf(recs, forcing="ft")
    res = fit_frf(f, structure="precision")
    for k, v in TRUTH["precision"].items():
        lo, hi = res.ci95[k]
        assert lo - 0.5 * (hi - lo) <= v <= hi + 0.5 * (hi - lo), (k, res.values[k], (lo, hi))
    assert res.median_db < 1.5 and res.to_dict()["domain"] == "frequency"
    exact = FRF(omega=f.omega, H=model("precision").freqresp(f.omega), var=f.var, n_runs=1, bins=f.bins)
    assert median_error_db(exact, model("precision")) == 0.0


def test_compare_tabulates_every_structure_and_chooses() -> None:
    rec, _ = tracking_recording(model("precision"), remnant=0.15, seed=8, **FAST)
    val, _ = tracking_recording(model("precision"), remnant=0.15, seed=9, **FAST)
    c = compare(rec, validate=[val], structures=["paper", "precision", "gain-nm"])
    assert [r.structure for r in c.rows] == ["paper", "precision", "gain-nm"]
    assert c.chosen == "precision" and "lowest BIC" in c.reason
    best = c.best
    assert all(r.vaf_validation is not None and r.median_db is not None for r in c.rows)
    row = next(r for r in c.rows if r.structure == "precision")
    assert row.vaf_validation == pytest.approx(validation_vaf(best.params, [val]), rel=1e-12)
    assert row.median_db < min(r.median_db for r in c.rows if r.structure != "precision")
    assert "chosen: precision" in c.summary() and c.to_dict()["chosen"] == "precision"
