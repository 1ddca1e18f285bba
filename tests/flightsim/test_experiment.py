"""The pilot response test flown in JSBSim (c172p): the issue's tests, the loop's exactness,
reproducibility and the failure paths.  JSBSim runs here (installed by the Makefile)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.errors import ConvergenceError, ParameterError
from pilotmodel.flightsim import (
    CHANNELS,
    Aircraft,
    AltitudeEvent,
    ExperimentSpec,
    ParamDrift,
    available_aircraft,
    run_experiment,
    run_trial,
)
from pilotmodel.simulation import simulate
from tests.conftest import PAPER_PARAMS as PAPER

pytestmark = pytest.mark.jsbsim

QUIET = ExperimentSpec(remnant=0.0, duration_s=30.0)


def test_trimmed_aircraft_holds_altitude_without_pilot() -> None:
    """The issue: the trimmed aircraft holds altitude within 5 ft for 30 s with no pilot input."""
    with Aircraft("c172p", altitude_ft=3000.0, speed_kcas=100.0, dt=1 / 120) as ac:
        h0 = ac.read("h")
        assert abs(h0 - 3000.0) < 0.01 and abs(ac.trim.airspeed_kcas - 100.0) < 0.01
        dev = []
        for _ in range(30 * 120):
            ac.elevator_cmd.set_double_value(0.0)
            ac.fdm.run()
            dev.append(ac.read("h") - h0)
    assert np.max(np.abs(dev)) < 5.0


def test_no_pilot_trial_holds_altitude_until_the_drop() -> None:
    """Same through run_trial: before the drop (t < 5 s) the pilot sees ~0 and the aircraft stays put."""
    tr = run_trial(dataclasses.replace(QUIET, event_time_s=29.0), PAPER)
    dev = tr.recording.channels["altitude_dev_ft"]
    assert np.max(np.abs(dev[tr.recording.t < 29.0])) < 1.0


@pytest.mark.parametrize("remnant", [0.0, 0.05])
def test_paper_pilot_returns_within_10_ft_in_20_s(remnant: float) -> None:
    """The issue: the paper's pilot plus attitude damping is back within 10 ft within 20 s of the drop."""
    tr = run_trial(dataclasses.replace(QUIET, remnant=remnant), PAPER)
    rec = tr.recording
    dev = rec.channels["altitude_dev_ft"]
    assert -101.5 < dev.min() < -98.5                  # the 100 ft drop (remnant moves it ~1 ft)
    m = tr.metrics()
    assert m["return_time_s"] is not None and m["return_time_s"] < 20.0
    assert np.all(np.isfinite(rec.y)) and tr.n_clipped == 0


def test_recording_layout_and_signs() -> None:
    tr = run_trial(dataclasses.replace(QUIET, sensor_noise_ft=0.0), PAPER)
    rec = tr.recording
    assert tuple(rec.channels) == CHANNELS
    assert rec.n_samples == 1501 and rec.dt == pytest.approx(0.02)
    dev = rec.channels["altitude_dev_ft"]
    # input = (reference - altitude)/100 ft: positive below the reference, exactly -dev/100
    assert np.allclose(rec.u, -dev / 100.0, rtol=0, atol=1e-12)
    assert np.array_equal(rec.y, rec.channels["yoke"])
    after = (rec.t > 5.0) & (rec.t < 8.0)
    assert rec.y[after].max() > 0.5                   # below the reference: the pilot pulls
    assert rec.channels["pitch_deg"][after].max() > tr.trim.theta_deg + 1.0    # ... and the nose rises
    assert rec.channels["elevator_deg"][after].min() < tr.trim.elevator_deg - 2.0   # trailing edge up
    assert rec.channels["vertical_speed_fpm"][after].max() > 300.0
    assert rec.provenance.fmt == "jsbsim" and rec.provenance.pilot == "p01"


def test_online_pilot_equals_offline_exact_response() -> None:
    """What the pilot did in the loop is exactly F applied to the recorded input (sensor noise on,
    remnant off): the recording is consistent with the exact model to rounding (1e-9 of the peak)."""
    tr = run_trial(dataclasses.replace(QUIET, sensor_noise_ft=3.0), PAPER)
    rec = tr.recording
    ref = simulate(PAPER, rec.t, rec.u).y
    assert np.max(np.abs(rec.y - ref)) <= 1e-9 * np.max(np.abs(ref))
    # and the perceived input differs from the true deviation by the sensor noise only
    noise = -rec.u * 100.0 - rec.channels["altitude_dev_ft"]
    assert 2.5 < noise.std() < 3.5


def test_remnant_is_what_separates_yoke_from_model() -> None:
    tr = run_trial(dataclasses.replace(QUIET, remnant=0.05, remnant_cutoff_hz=1.0), PAPER)
    rec = tr.recording
    rem = rec.y - simulate(PAPER, rec.t, rec.u).y
    assert np.sqrt(np.mean(rem * rem)) == pytest.approx(tr.remnant_rms, rel=1e-6)
    assert 0.02 < rem.std() < 0.09                     # std 0.05 over 30 s of 1 Hz-filtered noise


def test_seeded_runs_are_bit_identical_and_trials_independent() -> None:
    spec = ExperimentSpec(n_trials=2, duration_s=15.0, sensor_noise_ft=1.0, seed=11)
    a = run_experiment(spec, PAPER)
    b = run_experiment(spec, PAPER)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        for key in ("t", "u", "y"):
            assert np.array_equal(getattr(ta.recording, key), getattr(tb.recording, key))
        for ch in CHANNELS:
            assert np.array_equal(ta.recording.channels[ch], tb.recording.channels[ch])
    # a trial run on its own equals the same trial inside the campaign
    alone = run_trial(spec, PAPER, trial_index=2)
    assert np.array_equal(alone.recording.y, a.trials[1].recording.y)
    other = run_trial(dataclasses.replace(spec, seed=12), PAPER, trial_index=2)
    assert not np.array_equal(other.recording.y, alone.recording.y)
    assert not np.array_equal(a.trials[0].recording.y, a.trials[1].recording.y)


def test_campaign_pilots_drift_truth_and_progress() -> None:
    spec = ExperimentSpec(n_trials=3, n_pilots=2, duration_s=12.0, drift=ParamDrift(tau_s=-0.05), seed=3)
    seen: list[tuple[int, int]] = []
    exp = run_experiment(spec, PAPER, progress=lambda d, n, message="": seen.append((d, n)))
    assert seen == [(i, 6) for i in range(1, 7)]
    assert [t.name for t in exp.trials] == [f"p0{p}_trial0{i}" for p in (1, 2) for i in (1, 2, 3)]
    truth = exp.truth()
    assert truth["input_scale_ft"] == 100.0 and truth["pilot"] == PAPER.to_dict()
    t1, t3 = truth["trials"]["p01_trial01"], truth["trials"]["p01_trial03"]
    assert t1["tau"] == PAPER.tau and t3["tau"] == pytest.approx(PAPER.tau - 0.1)
    assert t1["K"] == PAPER.K and truth["trials"]["p02_trial01"]["K"] != PAPER.K
    assert truth["settings"]["drift"]["tau_s"] == -0.05
    for tr in exp.trials:                           # each trial's truth is what it flew
        assert truth["trials"][tr.name]["T3"] == tr.params.T3


def test_further_events_and_positive_drop() -> None:
    spec = dataclasses.replace(QUIET, drop_ft=60.0,
                               further_events=(AltitudeEvent(time_s=18.0, delta_ft=-40.0),))
    tr = run_trial(spec, PAPER)
    dev = tr.recording.channels["altitude_dev_ft"]
    t = tr.recording.t
    assert dev[t == 5.0][0] == pytest.approx(60.0, abs=0.5)
    assert dev[(t > 5) & (t < 8)].max() < 61.0         # raised: the pilot pushes it back down
    jump = dev[np.flatnonzero(np.isclose(t, 18.0))[0]] - dev[np.flatnonzero(np.isclose(t, 17.98))[0]]
    assert jump == pytest.approx(-40.0, abs=1.0)
    assert [(e.time_s, e.delta_ft) for e in tr.events] == [(5.0, 60.0), (18.0, -40.0)]


def test_yoke_limit_clips_and_is_counted() -> None:
    tr = run_trial(dataclasses.replace(QUIET, yoke_limit=0.6), PAPER)
    assert tr.n_clipped > 0
    assert np.max(np.abs(tr.recording.y)) == pytest.approx(0.6)


def test_unknown_aircraft() -> None:
    assert "c172p" in available_aircraft() and "c152" not in available_aircraft()
    with pytest.raises(ParameterError, match=r"'c152'.*not one of"):
        run_trial(dataclasses.replace(QUIET, aircraft="c152"), PAPER)
    with pytest.raises(ParameterError, match="not one of"):
        run_trial(dataclasses.replace(QUIET, aircraft="../c172p"), PAPER)


def test_trim_failure_is_reported_with_jsbsims_reason(capfd: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ConvergenceError, match=r"trim failed for aircraft 'pa28'.*udot"):
        run_trial(dataclasses.replace(QUIET, aircraft="pa28"), PAPER)
    out, _ = capfd.readouterr()
    assert out == ""                                  # JSBSim's messages do not leak to stdout


def test_diverging_loop_is_stopped() -> None:
    """Without the attitude loop a yoke gain of 0.8 diverges (JSBSim c172p runs: >= 0.2 diverges)."""
    spec = ExperimentSpec(remnant=0.0, duration_s=90.0, pitch_gain_per_deg=0.0, yoke_gain=0.8)
    with pytest.raises(ConvergenceError, match="diverged"):
        run_trial(spec, PAPER)
    with pytest.raises(ConvergenceError, match="ground"):
        run_trial(dataclasses.replace(spec, abort_deviation_ft=None), PAPER)


def test_no_stray_files_and_clean_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capfd: pytest.CaptureFixture[str]) -> None:
    """c172x defines an <output> writing JSBout172B.csv; nothing may land in the working folder."""
    monkeypatch.chdir(tmp_path)
    run_trial(ExperimentSpec(aircraft="c172x", remnant=0.0, duration_s=3.0, event_time_s=1.0), PAPER)
    run_trial(dataclasses.replace(QUIET, duration_s=3.0, event_time_s=1.0), PAPER)
    assert os.listdir(tmp_path) == []
    out, _ = capfd.readouterr()
    assert out == ""


@pytest.mark.parametrize(("aircraft", "alt", "kcas"), [("c172r", 3000.0, 100.0), ("c182", 3000.0, 100.0),
                                                       ("c172p", 6000.0, 90.0)])
def test_other_aircraft_and_trim_conditions(aircraft: str, alt: float, kcas: float) -> None:
    spec = ExperimentSpec(aircraft=aircraft, altitude_ft=alt, speed_kcas=kcas, remnant=0.0, duration_s=15.0)
    tr = run_trial(spec, PAPER)
    assert abs(tr.trim.altitude_ft - alt) < 0.01 and abs(tr.trim.airspeed_kcas - kcas) < 0.01
    assert abs(tr.trim.vertical_speed_fpm) < 1.0
    assert tr.metrics()["return_time_s"] is not None


def test_metrics() -> None:
    tr = run_trial(ExperimentSpec(remnant=0.0, duration_s=60.0), PAPER)
    m = tr.metrics()
    assert m["peak_dev_ft"] == pytest.approx(-100.0, abs=0.5) and m["peak_time_s"] == 5.0
    assert 3.0 < m["return_time_s"] < 10.0                 # JSBSim c172p run: 5.9 s
    dev = tr.recording.channels["altitude_dev_ft"]
    s = m["settled_time_s"]
    assert s is None or np.all(np.abs(dev[tr.recording.t >= 5.0 + s]) <= 10.0)
    assert m["min_airspeed_kt"] < 100.0                   # the climb trades speed for height
    assert m["max_abs_yoke"] == pytest.approx(np.max(np.abs(tr.recording.y)))


def test_missing_jsbsim_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from pilotmodel.errors import MissingDependencyError
    monkeypatch.setitem(sys.modules, "jsbsim", None)      # makes `import jsbsim` fail
    with pytest.raises(MissingDependencyError, match=r"pilotmodel\[flightsim\]"):
        run_trial(QUIET, PAPER)


# -- pilots of the other structures fly the paper's drop too ---------------------------------------

def test_a_precision_model_pilot_flies_the_drop_exactly() -> None:
    """A pilot with a neuromuscular resonance in the paper's drop: what it did in the loop is exactly
    its model applied to the recorded input (1e-9 of the peak), it brings the aircraft back, and the
    fit of its structure recovers it from the noise-free trial."""
    from pilotmodel.identify import FitSpec, fit
    from pilotmodel.model import get_structure

    m = get_structure("precision").model(K=0.7, TL=1.3, TI=0.7, omega_nm=10.0, zeta_nm=0.3, tau=0.4)
    tr = run_trial(dataclasses.replace(QUIET, sensor_noise_ft=3.0, duration_s=40.0), m)
    rec = tr.recording
    ref = simulate(m, rec.t, rec.u).y
    assert np.max(np.abs(rec.y - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert tr.metrics()["return_time_s"] is not None and tr.truth()["structure"] == "precision"
    assert "precision K=0.7 TL=1.3" in " ".join(rec.provenance.notes)
    # the loop starts at rest with zero input before the first sample (the sensor's noise is then
    # a step at t0): with that start the fit recovers the pilot to the refinement's tolerance
    got = fit(rec, FitSpec(structure="precision", noise="white", initial="rest", offsets=False)).values
    for k, v in m.values.items():
        assert got[k] == pytest.approx(v, rel=1e-4), k


def test_other_structures_spread_and_drift_in_their_own_parameters() -> None:
    from pilotmodel.model import get_structure

    m = get_structure("gain-nm").model(K=0.5, omega_nm=9.0, zeta_nm=0.4, tau=0.4)
    spec = ExperimentSpec(n_trials=2, n_pilots=2, duration_s=12.0, remnant=0.0, seed=5,
                          drift=ParamDrift(K_rel=0.1, tau_s=0.02))
    exp = run_experiment(spec, m)
    truth = exp.truth()
    assert truth["pilot"]["structure"] == "gain-nm" and "(gain-nm)" in truth["model"]
    p1t2, p2t1 = truth["trials"]["p01_trial02"], truth["trials"]["p02_trial01"]
    assert p1t2["K"] == pytest.approx(0.55) and p1t2["tau"] == pytest.approx(0.42)
    assert p1t2["omega_nm"] == 9.0                              # only K and tau drift
    assert all(p2t1[k] != m[k] for k in m.structure.names)     # pilot 2 drawn around pilot 1
    with pytest.raises(ParameterError, match="drift T1_rel: the paper structure's lags"):
        run_experiment(dataclasses.replace(spec, drift=ParamDrift(T1_rel=0.1)), m)
