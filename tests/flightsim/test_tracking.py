"""The compensatory tracking task: forcing design, exact pilot stepping, recordings, truth, CLI."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from pilotmodel.flightsim.multisine import interleaved_bins, multisine, shaping_gain
from pilotmodel.flightsim.tracking import (
    TRACKING_CHANNELS,
    LinearPilot,
    TrackingSpec,
    default_tracking_pilot,
    run_tracking,
)
from pilotmodel.io import read_csv
from pilotmodel.model import get_structure
from pilotmodel.simulation import simulate

pytest.importorskip("jsbsim")

SHORT = {"window_s": 20.48, "run_in_s": 6.0}


@pytest.fixture(scope="module")
def pitch_run():
    return run_tracking(TrackingSpec(**SHORT, n_trials=1, seed=7, remnant_fraction=0.1))


def test_bins_disjoint_interleaved_integer():
    ft, fd = interleaved_bins(8192, 0.01)
    assert ft.size == fd.size == 10
    assert not set(ft) & set(fd)
    merged = np.sort(np.concatenate([ft, fd]))
    assert np.array_equal(merged[0::2], ft) and np.array_equal(merged[1::2], fd)   # alternate
    w = 2 * np.pi * merged / 81.92
    assert w[0] == pytest.approx(0.38, rel=0.05) and w[-1] == pytest.approx(17.5, rel=0.05)


def test_multisine_lines_only_on_its_bins():
    ft, _ = interleaved_bins(2048, 0.01)
    m = multisine(ft, n_samples=2048, dt=0.01, rms=1.0, rng=np.random.default_rng(3))
    x = m(np.arange(2048) * 0.01)
    X = np.abs(np.fft.rfft(x)) / 1024
    assert np.allclose(X[ft], m.amplitude, rtol=1e-9)              # one bin each: whole periods
    others = np.delete(X, ft)
    assert others.max() < 1e-9 * X.max()                           # no leakage
    assert x.std() == pytest.approx(1.0, rel=1e-9)
    # low-pass shaped amplitudes, as designed
    assert np.allclose(m.amplitude / m.amplitude[0], shaping_gain(m.omega) / shaping_gain(m.omega[:1]))
    assert m.crest_factor(0.01) < 2.2


@pytest.mark.parametrize("tau", [0.22, 0.2, 0.013, 0.0])
def test_linear_pilot_matches_simulate(tau):
    m = get_structure("precision").model(K=0.4, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=tau)
    rng = np.random.default_rng(1)
    t = np.arange(800) * 0.01
    u = np.concatenate([[0.0], np.cumsum(rng.standard_normal(799)) * 0.1])
    p = LinearPilot(m, dt=0.01, n_samples=800)
    y = []
    for v in u:
        ahead = p.next_output()
        y.append(p.push(v))
        if ahead is not None:
            assert ahead == pytest.approx(y[-1], abs=1e-14)
    ref = simulate(m, t, u).y
    assert np.max(np.abs(np.array(y) - ref)) < 1e-10 * np.max(np.abs(ref))


def test_recording_columns_truth_and_loop(pitch_run):
    exp = pitch_run
    tr = exp.trials[0]
    rec = tr.recording
    assert tuple(rec.channels) == TRACKING_CHANNELS
    assert rec.n_samples == 2048 and rec.dt == pytest.approx(0.01)
    # the input is the error: target - pitch attitude from trim
    th0 = tr.trim.theta_deg
    assert np.allclose(rec.u, rec.channels["target"] - (rec.channels["pitch_deg"] - th0), atol=1e-12)
    assert np.array_equal(rec.y, rec.channels["yoke"])
    # the recorded target and disturbance: lines only on the design's bins (steady after the run-in)
    kt, kd = exp.spec.bins
    for col, bins in (("target", kt), ("disturbance", kd)):
        X = np.abs(np.fft.rfft(rec.channels[col]))
        assert np.delete(X, bins).max() < 1e-9 * X.max()
    assert tr.remnant_fraction == pytest.approx(0.1, abs=0.04)
    truth = exp.truth()
    assert truth["structure"] == "precision"
    assert truth["params"] == {k: pytest.approx(v) for k, v in default_tracking_pilot("pitch").values.items()}
    assert truth["trials"]["track01"]["target"]["bins"] == kt.tolist()
    assert truth["external"] == ["target", "disturbance"]


def test_frf_recovers_the_pilot_at_the_forcing_frequencies(pitch_run):
    from pilotmodel.identify.frf import measure_frf
    rec = pitch_run.trials[0].recording
    f = measure_frf(rec, forcing="target")
    H = pitch_run.pilot.freqresp(f.omega)
    err_db = 20 * np.log10(np.abs(f.H / H))
    assert np.median(np.abs(err_db)) < 1.0
    assert np.median(np.abs(np.degrees(np.angle(f.H / H)))) < 8.0


def test_deterministic_by_seed():
    spec = TrackingSpec(window_s=10.24, run_in_s=2.0, n_sines=5, w_lo=1.0, w_hi=10.0, seed=3,
                        remnant_fraction=0.2)
    a = run_tracking(spec).trials[0].recording
    b = run_tracking(spec).trials[0].recording
    c = run_tracking(dataclasses.replace(spec, seed=4)).trials[0].recording
    assert np.array_equal(a.y, b.y) and np.array_equal(a.channels["target"], b.channels["target"])
    assert not np.array_equal(a.y, c.y)


def test_cli_tracking_writes_recordings_and_truth(tmp_path):
    out = tmp_path / "trk"
    cmd = [sys.executable, "-m", "pilotmodel", "experiment", "--task", "tracking", "--track", "altitude",
           "--window", "10.24", "--run-in", "4", "--sines", "5", "--trials", "1",
           "--remnant-fraction", "0.15", "--seed", "5", "--out", str(out), "--json", "--quiet"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["trials"][0]["remnant_fraction"] == pytest.approx(0.15, abs=0.05)
    rec = read_csv(out / "track01.csv")
    assert rec.n_samples == 1024
    assert set(TRACKING_CHANNELS) <= set(rec.channels)
    truth = json.loads((out / "truth.json").read_text())
    assert truth["track"] == "altitude" and truth["structure"] == "precision"
    assert truth["params"]["TL"] == 2.0 and truth["tau"] == 0.22
    bad = subprocess.run([*cmd[:-4], "--remnant-fraction", "1.5", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "remnant_fraction" in bad.stderr and "Traceback" not in bad.stderr
