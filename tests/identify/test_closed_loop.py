"""Closed-loop identification with the external signal: stage-1 pieces against oracles, the fits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from pilotmodel.errors import DataError
from pilotmodel.identify import FitSpec
from pilotmodel.identify.closed_loop import (
    external_columns,
    fit_closed_loop,
    fit_recordings,
    loop_input,
    loop_model,
    projected_input,
)
from pilotmodel.model import PilotParams, get_structure
from pilotmodel.signals import Recording

from .tracking import tracking_recording

PILOT = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
DT, N = 0.02, 3000
# a discrete "aircraft" from the yoke to the input (strictly proper, stable): w = P[y]
PB, PA = np.array([0.0, 2e-4, 1.9e-4]), np.array([1.0, -1.96, 0.9608])


def _loop(remnant: float, seed: int) -> tuple[Recording, np.ndarray]:
    """A linear closed loop: u = -0.01 event + P[y], y = F[u] + n (n AR(1), exact per sample)."""
    from pilotmodel.flightsim.tracking import LinearPilot
    rng = np.random.default_rng(seed)
    a = np.exp(-2 * np.pi * 1.6 * DT)
    n = lfilter([np.sqrt(1 - a * a) * remnant], [1, -a], rng.standard_normal(N))
    ev = np.where(np.arange(N) * DT >= 5.0, -100.0, 0.0)
    pilot = LinearPilot(PILOT, dt=DT, n_samples=N)
    u, y = np.zeros(N), np.zeros(N)
    for k in range(N):
        w = (PB[1:] @ y[k - 1::-1][:2] if k >= 2 else (PB[1] * y[0] if k == 1 else 0.0))
        w -= (PA[1:] @ (u - (-0.01 * ev))[k - 1::-1][:2] if k >= 2 else
              (PA[1] * (u[0] + 0.01 * ev[0]) if k == 1 else 0.0))
        u[k] = -0.01 * ev[k] + w
        y[k] = pilot.push(u[k]) + n[k]
    t = np.arange(N) * DT
    return Recording(t=t, u=u, y=y, channels={"event_ft": ev}), n


def test_external_columns_found_and_named():
    t = np.arange(5.0)
    r = Recording(t=t, u=t, y=t, channels={"target": t, "disturbance": t})
    assert external_columns(r) == ("target", "disturbance")
    assert external_columns(r, "target") == ("target",)
    assert external_columns(Recording(t=t, u=t, y=t)) == ()
    with pytest.raises(DataError, match="no external-signal column 'ft'"):
        external_columns(r, "ft")


def test_projection_keeps_exactly_the_forcing_bins():
    t = np.arange(4096) * 0.01
    T = 40.96
    f = np.sin(2 * np.pi * 5 * t / T) + 0.3 * np.cos(2 * np.pi * 17 * t / T)
    other = 0.2 * np.sin(2 * np.pi * 9 * t / T) + 0.05 * np.random.default_rng(0).standard_normal(t.size)
    u = 0.7 * f + other + 0.4
    U = np.fft.rfft(u)
    expected = np.fft.irfft(np.where(np.isin(np.arange(U.size), [0, 5, 17]), U, 0.0), t.size)
    got = projected_input(Recording(t=t, u=u, y=u, channels={"ft": f}), ["ft"])
    assert np.max(np.abs(got - expected)) < 1e-12
    with pytest.raises(DataError, match="not a multisine"):
        projected_input(Recording(t=t, u=u, y=u, channels={"ft": np.where(t > 3, 1.0, 0.0)}), ["ft"])


def test_loop_model_recovers_the_plant_and_the_jump():
    rec, _ = _loop(0.05, 1)
    lm = loop_model(rec, "event_ft")
    assert lm.c == pytest.approx(-0.01, rel=1e-4)     # the jump, less the smooth part's step
    assert lm.rel_error < 1e-3
    # same impulse response as the true plant
    imp = np.zeros(200)
    imp[0] = 1.0
    ref = lfilter(PB, PA, imp)
    assert np.max(np.abs(lfilter(lm.b, lm.a, imp) - ref)) < 1e-3 * np.max(np.abs(ref))


def test_loop_input_is_the_noise_free_loop():
    rec, _ = _loop(0.05, 2)
    clean, _ = _loop(0.0, 2)
    lm = loop_model(rec, "event_ft")
    u_hat = loop_input(rec, "event_ft", lm, PILOT)
    assert np.max(np.abs(u_hat - clean.u)) < 1e-3 * np.max(np.abs(clean.u))


def test_pem_on_the_linear_loop_recovers_the_pilot():
    rec, _ = _loop(0.05, 3)
    res = fit_closed_loop(rec, method="pem")
    assert "closed-loop PEM" in res.method and res.spec.noise == "ar"
    truth = PILOT.to_dict()
    for k in ("K", "tau"):
        lo, hi = res.ci95[k]
        assert lo <= truth[k] <= hi
    assert res.params.K == pytest.approx(PILOT.K, rel=0.05)
    assert res.params.tau == pytest.approx(PILOT.tau, abs=0.03)


def test_projection_two_stage_on_a_tracking_loop():
    m = get_structure("precision").model(K=3.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2)
    rec, _ = tracking_recording(m, remnant=0.2, seed=4)
    res = fit_closed_loop(rec, FitSpec(structure="precision"), method="projection")
    assert "projection" in res.method
    assert res.values["K"] == pytest.approx(3.0, rel=0.1)
    assert res.values["tau"] == pytest.approx(0.2, abs=0.02)
    assert res.values["omega_nm"] == pytest.approx(12.0, rel=0.1)


def test_refusals_and_the_cli_dispatch():
    t = np.arange(0, 30, 0.05)
    u = np.where(t > 2, 1.0, 0.0)
    r = Recording(t=t, u=u, y=0.5 * u, channels={"event_ft": np.zeros(t.size)})
    with pytest.raises(DataError, match="never changes"):
        fit_closed_loop(r)
    with pytest.raises(DataError, match="no external-signal column"):
        fit_closed_loop(Recording(t=t, u=u, y=0.5 * u))
    with pytest.raises(DataError, match="external-signal column 'nope'"):
        fit_recordings(r, external_col="nope")
    plain = fit_recordings(Recording(t=t, u=u, y=0.5 * u + 0.01 * np.sin(3 * t)))
    assert "closed-loop" not in plain.method


def test_cli_fit_uses_the_external_signal_of_experiment_recordings(tmp_path):
    import json
    import subprocess
    import sys
    pytest.importorskip("jsbsim")
    out = tmp_path / "exp"
    run = [sys.executable, "-m", "pilotmodel"]
    done = subprocess.run([*run, "experiment", "--trials", "1", "--duration", "30", "--out", str(out),
                           "--quiet"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    csv = str(out / "p01_trial01.csv")
    auto = json.loads(subprocess.run([*run, "fit", csv, "--json"], capture_output=True, text=True,
                                     timeout=300).stdout)
    assert auto["method"].startswith("closed-loop ML")
    assert abs(auto["K"] - 0.7333) < 0.05 * 0.7333 and abs(auto["tau"] - 0.66667) < 0.03
    direct = json.loads(subprocess.run([*run, "fit", csv, "--json", "--direct"], capture_output=True,
                                       text=True, timeout=300).stdout)
    assert "closed-loop" not in direct["method"]
