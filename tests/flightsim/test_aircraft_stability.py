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
from pilotmodel.flightsim.tracking import LinearPilot
from pilotmodel.model import get_structure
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


# -- pilots of the other structures (num/den e^(-tau s)) ------------------------------------------

PRECISION = get_structure("precision").model(K=0.7, TL=1.3, TI=0.7, omega_nm=10.0, zeta_nm=0.3, tau=0.3)


def _loop_envelope(plant, pilot, *, seconds: float = 80.0, dt: float = 0.01) -> tuple[float, float]:
    """The linear loop flown in the time domain, independently of the frequency-domain analysis:
    the plant (zero-order hold, ``expm``) and the pilot stepped exactly (LinearPilot), from a
    small initial state; the output's peak over 10-30 s and over the last 20 s."""
    n = plant.A.shape[0]
    M = expm(np.block([[plant.A, plant.b[:, None]], [np.zeros((1, n + 1))]]) * dt)
    Phi, G = M[:n, :n], M[:n, n]
    steps = int(seconds / dt)
    p = LinearPilot(pilot, dt=dt, n_samples=steps)
    x = 1e-3 * np.ones(n)
    yoke, out = 0.0, np.empty(steps)
    for k in range(steps):
        u = float(plant.c @ x + plant.d * yoke)
        out[k] = u
        yoke = p.push(u)
        x = Phi @ x + G * yoke
    t = np.arange(steps) * dt
    return float(np.abs(out[(t > 10) & (t < 30)]).max()), float(np.abs(out[t > seconds - 20]).max())


def test_any_structure_margins_hold_in_the_time_domain(lin) -> None:  # type: ignore[no-untyped-def]
    """A precision-model pilot: the gain margin puts L(j w180) at -1/GM and the delay margin
    turns L(j wc) to -180 deg (through the model's own frequency response), and 10 % below the
    critical gain the linear loop flown in the time domain decays, 10 % above it grows."""
    r = stability(PRECISION, linearization=lin)
    a = r.analysis
    assert r.stable and a.gain_margin is not None and a.delay_margin_s is not None
    L = r.loop_response(np.array([a.phase_crossover_rad_s]))[0]
    assert a.gain_margin * L == pytest.approx(-1.0, abs=1e-9)
    Lc = r.loop_response(np.array([a.gain_crossover_rad_s]))[0]
    assert abs(Lc) == pytest.approx(1.0, abs=1e-9)
    assert np.degrees(np.angle(Lc * np.exp(-1j * a.gain_crossover_rad_s * a.delay_margin_s))) == \
        pytest.approx(-180.0, abs=1e-6)
    assert r.K_critical == pytest.approx(PRECISION["K"] * a.gain_margin)
    for fac, grows in ((0.9, False), (1.1, True)):
        early, late = _loop_envelope(r.plant, PRECISION.with_(K=r.K_critical * fac))
        assert (late > 1.2 * early) if grows else (late < 0.8 * early)
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False, default=str))
    assert d["pilot"]["structure"] == "precision" and d["pilot"]["den"] == PRECISION.den.tolist()
    b = stability_boundary(PRECISION, [0.1, PRECISION.tau, r.tau_critical], linearization=lin)
    assert b.K_critical[1] == pytest.approx(r.K_critical, rel=1e-9)
    assert b.K_critical[2] == pytest.approx(PRECISION["K"], rel=1e-6)


def test_paper_structure_model_gives_the_paper_form_margins(lin) -> None:  # type: ignore[no-untyped-def]
    a = stability(PAPER, linearization=lin)
    b = stability(get_structure("paper").model(PAPER.to_dict()), linearization=lin)
    assert b.K_critical == pytest.approx(a.K_critical, rel=1e-12)
    assert b.tau_critical == pytest.approx(a.tau_critical, rel=1e-12)
    assert b.analysis.phase_margin_deg == pytest.approx(a.analysis.phase_margin_deg, rel=1e-12)


def test_a_pilot_outside_the_analysis_range_is_refused_in_one_line(lin) -> None:  # type: ignore[no-untyped-def]
    from pilotmodel.errors import ParameterError

    slow = PRECISION.with_(TI=1e7)          # a lag of 1e7 s: the pole at 1e-7 rad/s
    with pytest.raises(ParameterError, match=r"pole at 1e-07 rad/s \(time constant 1e\+07 s\)"):
        stability(slow, linearization=lin)
    with pytest.raises(ParameterError, match="K = 0: the pilot closes no loop"):
        stability(PRECISION.with_(K=0.0), linearization=lin)
