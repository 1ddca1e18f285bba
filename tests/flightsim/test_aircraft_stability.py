"""Loop stability from JSBSim's own linearization, checked against JSBSim's nonlinear response."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from pilotmodel.flightsim import (
    Aircraft,
    ExperimentSpec,
    linearize,
    loop_plant,
    run_trial,
    stability,
    stability_boundary,
    stability_for,
)
from tests.conftest import PAPER_PARAMS as PAPER

pytestmark = pytest.mark.jsbsim



@pytest.fixture(scope="module")
def lin():  # type: ignore[no-untyped-def]
    return linearize()


def test_linearization_predicts_the_nonlinear_response(lin) -> None:  # type: ignore[no-untyped-def]
    """A small elevator pulse (0.02 for 1 s): JSBSim's linear model (longitudinal states) and the
    nonlinear JSBSim agree on pitch and altitude over 10 s within 10 % of the peak (the pulse is
    small, so the difference left is JSBSim's finite-difference and nonlinearity error)."""
    dt, n = 1 / 120, 1200
    plant = loop_plant(lin, pitch_gain_per_deg=0.0)
    names = plant.state_names
    keep = [lin.x_names.index(s) for s in names]
    be = lin.B[keep, lin.index("DeCmd", kind="u")]
    m = np.zeros((len(keep) + 1, len(keep) + 1))
    m[:-1, :-1] = plant.A
    m[:-1, -1] = be
    e = expm(m * dt)
    phi, gam = e[:-1, :-1], e[:-1, -1]
    x = np.zeros(len(keep))
    cmd = [0.02 if k < 120 else 0.0 for k in range(n)]
    th_lin, h_lin, th_nl, h_nl = [], [], [], []
    with Aircraft("c172p", altitude_ft=3000.0, speed_kcas=100.0, dt=dt) as ac:
        th0, h0 = ac.read("theta"), ac.read("h")
        for c in cmd:
            ac.elevator_cmd.set_double_value(c)
            ac.fdm.run()
            x = phi @ x + gam * c
            th_nl.append(ac.read("theta") - th0)
            h_nl.append(ac.read("h") - h0)
            th_lin.append(math.degrees(x[names.index("Theta")]))
            h_lin.append(x[names.index("Alt")])
    for lin_v, nl_v in ((th_lin, th_nl), (h_lin, h_nl)):
        a, b = np.asarray(lin_v), np.asarray(nl_v)
        assert np.max(np.abs(b)) > 0.5                # the pulse moved the aircraft (deg, ft)
        assert np.max(np.abs(a - b)) < 0.1 * np.max(np.abs(b))


def test_paper_pilot_margins(lin) -> None:  # type: ignore[no-untyped-def]
    r = stability(PAPER, linearization=lin)
    assert r.stable
    a = r.analysis
    assert a.gain_margin is not None and 1.5 < a.gain_margin < 10
    assert r.K_critical == pytest.approx(PAPER.K * a.gain_margin)
    assert r.tau_critical == pytest.approx(PAPER.tau + a.delay_margin_s)
    assert 0 < a.phase_margin_deg < 90
    assert np.all(r.aircraft_poles.real < 0.0) or np.any(np.abs(r.aircraft_poles) < 1e-3)  # + altitude mode
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False, default=str))
    assert d["stable"] is True and d["K_critical"] == pytest.approx(r.K_critical)
    text = r.summary()
    assert "critical K" in text and "critical tau" in text
    w = np.array([a.phase_crossover_rad_s])
    assert r.loop_response(w)[0].real == pytest.approx(-1.0 / a.gain_margin, rel=1e-6)


@pytest.mark.parametrize("which", ["K", "tau"])
def test_critical_values_agree_with_jsbsim_time_domain(lin, which: str) -> None:  # type: ignore[no-untyped-def]
    """10 % below the critical K (or tau) the nonlinear JSBSim loop's oscillation decays; 10 % above
    it grows.  Small drop (10 ft), no remnant, no yoke limit, so the loop stays near the trim."""
    r = stability(PAPER, linearization=lin)
    spec = ExperimentSpec(remnant=0.0, drop_ft=-10.0, duration_s=100.0, yoke_limit=100.0)
    env = {}
    for fac in (0.9, 1.1):
        if which == "K":
            p = PAPER.with_(K=r.K_critical * fac)
        else:
            p = PAPER.with_(tau=PAPER.tau + r.analysis.delay_margin_s * fac)
        dev = run_trial(spec, p).recording.channels["altitude_dev_ft"]
        t = np.arange(dev.size) / spec.rate_hz
        env[fac] = (np.abs(dev[(t > 20) & (t < 45)]).max(), np.abs(dev[t > 75]).max())
    assert env[0.9][1] < 0.8 * env[0.9][0]       # decaying below the critical value
    assert env[1.1][1] > 1.2 * env[1.1][0]       # growing above it


def test_without_attitude_loop_the_default_pilot_is_unstable(lin) -> None:  # type: ignore[no-untyped-def]
    """JSBSim c172p runs: yoke gain 0.05 without attitude damping is stable but lightly
    damped, 0.08 oscillates, >= 0.2 diverges.  As factors on the gain at yoke gain 0.2: the stability
    boundary lies between 0.25 and 0.5."""
    r = stability(PAPER, linearization=lin, pitch_gain_per_deg=0.0)
    assert not r.stable and r.K_critical is None and r.tau_critical is None
    lo, hi = r.analysis.stable_gain_range
    assert lo == 0.0 and 0.25 < hi < 0.5
    assert "stable for pilot gains" in r.summary()


def test_more_delay_less_margin_and_coefficient_form(lin) -> None:  # type: ignore[no-untyped-def]
    base = stability(PAPER, linearization=lin)
    tired = stability(PAPER.with_(tau=1.2), linearization=lin)
    assert tired.analysis.gain_margin < base.analysis.gain_margin
    assert tired.tau_critical == pytest.approx(base.tau_critical, rel=1e-6)   # |L| does not see tau
    coeffs = stability(PAPER.to_coeffs(), linearization=lin)
    assert coeffs.K_critical == pytest.approx(base.K_critical, rel=1e-9)


def test_stability_for_spec_uses_its_settings() -> None:
    spec = ExperimentSpec(pitch_gain_per_deg=0.02, yoke_gain=0.15)
    r = stability_for(spec, PAPER)
    assert (r.yoke_gain, r.pitch_gain_per_deg) == (0.15, 0.02)
    assert r.stable


def test_stability_boundary_passes_through_the_critical_points(lin) -> None:  # type: ignore[no-untyped-def]
    """K_critical(tau) at the pilot's own delay is stability()'s critical K; at tau_critical it is the
    pilot's own K (the loop is on the boundary there); it falls as the delay grows."""
    r = stability(PAPER, linearization=lin)
    b = stability_boundary(PAPER, [0.2, PAPER.tau, r.tau_critical, r.tau_critical + 1.0], linearization=lin)
    assert b.K_critical[1] == pytest.approx(r.K_critical, rel=1e-9)
    assert b.K_critical[2] == pytest.approx(PAPER.K, rel=1e-6)
    assert np.all(np.diff(b.K_critical) < 0)
    assert json.loads(json.dumps(b.to_dict()))["tau"][1] == PAPER.tau
