"""Identification: recovery of known parameters, offsets, initial state, joint fits, options, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pilotmodel.errors import DataError, ParameterError
from pilotmodel.identify import FitSpec, fit, fit_local, fit_trials
from pilotmodel.model import PilotParams

from .conftest import PAPER, TOL, errors, make_recording

CASES = [  # (params, input kind, fs, duration, snr) — realistic ranges of pilot tests
    (PAPER, "step", 30.0, 40.0, 30.0),
    (PilotParams(K=-1.8, T1=0.9, T2=0.08, T3=1.6, tau=0.35), "double", 50.0, 45.0, 20.0),
    (PilotParams(K=2.4, T1=1.5, T2=0.25, T3=0.6, tau=1.2), "multisine", 100.0, 30.0, 40.0),
    (PilotParams(K=0.4, T1=0.45, T2=0.12, T3=2.2, tau=0.15), "double", 30.0, 60.0, 20.0),
]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("seed", [1, 2])
def test_recovery_within_issue_tolerances(case: int, seed: int) -> None:
    truth, kind, fs, dur, snr = CASES[case]
    rec = make_recording(truth, kind=kind, fs=fs, duration=dur, snr_db=snr, seed=seed)
    res = fit(rec)
    err = errors(res.params, truth)
    assert all(abs(err[k]) <= TOL[k] for k in TOL), err
    assert res.params.T1 >= res.params.T2
    # the global search found the least-squares optimum: a refinement started at the truth is no better
    local = fit_local(rec, truth)
    assert res.cost <= local.cost * (1 + 1e-6)


def test_offsets_and_initial_state_are_estimated_and_reported() -> None:
    rec = make_recording(PAPER, kind="double", fs=50, duration=40, snr_db=30, seed=5, y_offset=0.35,
                         u_offset=-0.2, skip=5.0)
    assert abs(rec.y[0] - 0.35) > 0.05  # does not start at rest
    res = fit(rec)
    err = errors(res.params, PAPER)
    assert all(abs(err[k]) <= TOL[k] for k in TOL), err
    r = res.recordings[0]
    assert r.input_offset == pytest.approx(rec.u[0])
    # y = y_off + F[u - u0] + free response; at t0 the model output is y_off + free(t0)
    assert r.output_offset + r.initial_output == pytest.approx(res.y_model[0][0], abs=1e-9)
    assert abs(res.y_model[0][0] - rec.y[0]) < 0.1
    # assuming rest without offsets is badly wrong on such a record
    bad = fit(rec, FitSpec(offsets=False, initial="rest"))
    assert np.sum(bad.residuals[0] ** 2) > 3 * np.sum(res.residuals[0] ** 2)
    assert any(bad.noise["leftover_ar_order"])  # the misfit looks like coloured noise to the AR model


def test_rest_with_offsets_estimates_both_offsets() -> None:
    rec = make_recording(PAPER, kind="step", fs=50, duration=40, snr_db=40, seed=3)
    shifted = rec.replace(u=rec.u + 0.5, y=rec.y + 0.25)
    res = fit(shifted, FitSpec(initial="rest"))
    r = res.recordings[0]
    # at rest with input 0.5 and output 0.25 before the record: u_off = 0.5 and y_off = 0.25
    assert r.input_offset == pytest.approx(0.5, abs=0.02)
    assert r.output_offset == pytest.approx(0.25, abs=0.02)
    err = errors(res.params, PAPER)
    assert all(abs(err[k]) <= TOL[k] for k in TOL), err


def test_joint_fit_of_several_recordings_shares_parameters() -> None:
    truth = PilotParams(K=1.1, T1=0.8, T2=0.15, T3=1.2, tau=0.5)
    recs = [make_recording(truth, kind="step", fs=fs, duration=30, snr_db=15, seed=s, y_offset=off)
            for s, fs, off in ((11, 30.0, 0.1), (12, 50.0, -0.2), (13, 100.0, 0.0))]
    joint = fit(recs)
    assert len(joint.recordings) == 3 and joint.n_samples == sum(r.n_samples for r in recs)
    err = errors(joint.params, truth)
    assert all(abs(err[k]) <= TOL[k] for k in TOL), err
    assert [round(r.output_offset, 1) for r in joint.recordings] == [0.1, -0.2, 0.0]
    singles = fit_trials(recs)
    assert len(singles) == 3
    # pooling three trials shrinks the uncertainty below that of any single trial
    assert joint.std["tau"] < min(s.std["tau"] for s in singles)


def test_fixed_parameter_and_bounds() -> None:
    rec = make_recording(PAPER, kind="double", fs=50, duration=40, snr_db=30, seed=7)
    res = fit(rec, FitSpec(fixed={"tau": 0.66667}))
    assert res.params.tau == 0.66667 and res.std["tau"] == 0.0
    assert res.ci95["tau"] == (0.66667, 0.66667)
    assert abs(errors(res.params, PAPER)["T1"]) < TOL["T1"]
    # a bound that excludes the truth: the estimate sits on it, and the result says so
    capped = fit(rec, FitSpec(bounds={"tau": (0.0, 0.4)}))
    assert capped.params.tau == pytest.approx(0.4, abs=1e-6)
    assert any("tau" in w and "upper bound" in w for w in capped.warnings)


def test_identifiability_warnings() -> None:
    truth = PilotParams(K=1.0, T1=0.31, T2=0.3, T3=1.0, tau=0.4)
    rec = make_recording(truth, kind="step", fs=30, duration=20, snr_db=10, seed=2)
    res = fit(rec)
    text = " ".join(res.warnings)
    assert "hard to tell apart" in text or "wider than the estimate" in text


def test_coloured_noise_intervals_are_wider_and_honest() -> None:
    """First-order-lag remnant (tc 0.5 s): the AR sandwich intervals must cover the truth about
    95 % of the time, where white-noise intervals are too narrow.  12 short fits; the z-scores'
    RMS must lie in [0.6, 1.5] (60 correlated z-scores: an RMS of 1 has an sd of roughly 0.1-0.2)."""
    truth = PilotParams(K=0.9, T1=0.8, T2=0.15, T3=1.3, tau=0.45)
    z_ar, z_white, z_sw = [], [], []
    for seed in range(12):
        rec = make_recording(truth, kind="double", fs=30, duration=30, snr_db=20, seed=100 + seed,
                             colored_tc=0.5)
        ar = fit(rec, FitSpec(noise="ar"))
        white = fit(rec, FitSpec(noise="white"))
        sw = fit(rec)  # the default: output error, sandwich intervals
        z_ar.append([(getattr(ar.params, k) - getattr(truth, k)) / ar.std[k] for k in TOL])
        z_white.append([(getattr(white.params, k) - getattr(truth, k)) / white.std[k] for k in TOL])
        z_sw.append([(getattr(sw.params, k) - getattr(truth, k)) / sw.std[k] for k in TOL])
        assert ar.noise["ar_order"][0] >= 1 and sw.noise["covariance"] == "sandwich"
        assert sw.vaf >= ar.vaf - 0.01  # output error: its VAF is not below the AR fit's
    rms_ar = np.sqrt(np.mean(np.square(z_ar)))
    rms_white = np.sqrt(np.mean(np.square(z_white)))
    rms_sw = np.sqrt(np.mean(np.square(z_sw)))
    assert 0.6 <= rms_ar <= 1.5 and 0.6 <= rms_sw <= 1.5
    assert rms_white > 1.5 * rms_ar


def test_bootstrap_intervals() -> None:
    rec = make_recording(PAPER, kind="double", fs=30, duration=30, snr_db=25, seed=9)
    calls: list[int] = []
    res = fit(rec, FitSpec(bootstrap=25, seed=1), progress=lambda d, n, message="": calls.append(d))
    assert calls[-1] == 25 and res.bootstrap is not None and res.bootstrap["draws"] >= 20
    for k in TOL:
        lo, hi = res.ci95[k]
        assert lo <= getattr(res.params, k) <= hi
        jac = res.bootstrap["jacobian_std"][k]
        assert 0.4 * jac <= res.std[k] <= 2.5 * jac


def test_result_views_and_json_contract() -> None:
    rec = make_recording(PAPER, kind="step", fs=30, duration=30, snr_db=30, seed=4, name="trial.csv")
    res = fit(rec)
    d = res.to_dict()
    for key in ("K", "T1", "T2", "T3", "tau", "std", "ci95", "fit_percent", "vaf", "rmse", "aic", "bic",
                "n_samples", "warnings"):
        assert key in d
    assert set(d["std"]) == set(d["ci95"]) == {"K", "T1", "T2", "T3", "tau"}
    for k, (lo, hi) in d["ci95"].items():
        assert lo <= d[k] <= hi and d["std"][k] >= 0
    assert d["n_samples"] == rec.n_samples and isinstance(d["warnings"], list)
    assert json.loads(json.dumps(d))["K"] == d["K"]  # plain JSON types, no numpy scalars
    assert 0 < res.fit_percent <= 100 and 0 < res.vaf <= 100
    assert res.rmse == pytest.approx(float(np.sqrt(np.mean(res.residuals[0] ** 2))))
    assert res.bic > res.aic  # k ln N > 2k for N > e^2
    ci90 = res.conf_int(0.10)
    assert ci90["K"][1] - ci90["K"][0] < res.ci95["K"][1] - res.ci95["K"][0]
    assert "K" in res.summary() and "trial.csv" in res.summary()
    assert res.summary_html().startswith("<div") and "<table>" in res.summary_html()
    assert np.allclose(res.y_model[0] + res.residuals[0], rec.y)
    with pytest.raises(ParameterError):
        res.conf_int(1.5)


def test_bad_inputs() -> None:
    rec = make_recording(PAPER, kind="step", fs=30, duration=30, seed=1, name="r.csv")
    with pytest.raises(DataError, match=r"r\.csv: 10 samples are too few"):
        fit(rec.window(0, 9.5 / 30))
    with pytest.raises(DataError, match="input is constant"):
        fit(rec.replace(u=np.ones(rec.n_samples)))
    with pytest.raises(DataError, match="output is constant"):
        fit(rec.replace(y=np.zeros(rec.n_samples)))
    with pytest.raises(ParameterError):
        fit([])


@pytest.mark.parametrize(
    "kwargs",
    [{"bounds": {"T1": (1.0, 0.5)}}, {"bounds": {"T9": (0, 1)}}, {"bounds": {"T2": (0.0, 1.0)}},
     {"fixed": {"tau": -1}}, {"fixed": {"K": 0}}, {"initial": "zero"}, {"bootstrap": -1},
     {"noise": "pink"}, {"grid_per_decade": 1}, {"fixed": {"T3": math.nan}}],
)
def test_spec_validation(kwargs: dict) -> None:
    with pytest.raises(ParameterError):
        FitSpec(**kwargs)


def test_paper_fit_warns_for_an_interval_the_data_do_not_close():
    """An open-loop benchmark pilot (paper, 50 % remnant, seed 2033's open case 2: the lead T3
    0.121 s nearly cancels the lag T2 0.111 s): the intervals of T1 and T3 run to the 10 s bound,
    and the paper fit says so in the words every structure's fit uses."""
    from pilotmodel.model import get_structure

    from .tracking import tracking_recording

    truth = {"K": 2.3987236086013484, "T1": 0.42534106845165665, "T2": 0.11098358169571546,
             "T3": 0.12112898449933367, "tau": 0.19060693268372395}
    rec, _ = tracking_recording(get_structure("paper").model(truth), remnant=0.5, seed=281650119,
                                open_loop=True)
    res = fit(rec, FitSpec())
    opens = [k for k in ("T1", "T2", "T3") if res.ci95[k][1] >= 10.0]     # the lags' bound: 10 s
    assert {"T1", "T3"} <= set(opens), res.ci95
    for k in opens:
        assert any(f"interval of {k} [" in w and "reaches its upper bound (10)" in w for w in res.warnings), k
    for k in res.names:
        assert res.ci95[k][0] <= truth[k] <= res.ci95[k][1], (k, res.ci95[k], truth[k])
