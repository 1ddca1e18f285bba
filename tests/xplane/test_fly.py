"""The model pilot flies the fake X-Plane (JSBSim) over UDP and brings the aircraft back from the drop."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest

from pilotmodel import simulate
from pilotmodel.errors import ParameterError
from pilotmodel.io import read_csv
from pilotmodel.model import get_structure
from pilotmodel.xplane import FakeXPlane, PilotController, SessionSpec, open_udp, parse_event, run_session
from pilotmodel.xplane.channels import OVERRIDE_PITCH, YOKE_PITCH
from pilotmodel.xplane.fly import _stepper
from tests.conftest import PAPER_PARAMS as PAPER

pytestmark = pytest.mark.jsbsim    # the fake X-Plane flies JSBSim


def _f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """20 s of the paper's test: drop 100 ft at 5 s, the paper's pilot on the yoke (gain 0.2), lockstep."""
    out = tmp_path_factory.mktemp("fly") / "rec"
    sock = open_udp(("127.0.0.1", 0))
    fake = FakeXPlane(send_to=sock.getsockname()[:2], duration_s=20.0, time_scale=None, lockstep=True,
                      lockstep_timeout_s=5.0, timeout_s=90.0).start()
    ctl = PilotController(PAPER, rate_hz=50.0, duration_s=25.0, yoke_gain=0.2)
    spec = SessionSpec(out_dir=out, xplane=fake.address, duration_s=19.0, wait_s=3.0,
                       events=(parse_event("drop=100ft@5s"),))
    try:
        summary = run_session(spec, sock, controller=ctl)
    finally:
        sock.close()
    run = fake.join(60)
    return {"out": out, "summary": summary, "run": run, "fake": fake, "ctl": ctl}


def test_the_aircraft_returns_from_the_drop(flight: dict[str, Any]) -> None:
    run = flight["run"]
    t, h = np.array(run.t), np.array(run.altitude_ft)
    dev = h - h[0]
    assert len(run.displacements) == 1 and run.displacements[0][1] == pytest.approx(-100.0, abs=0.01)
    t_drop = run.displacements[0][0]
    assert t_drop == pytest.approx(5.0, abs=0.021)          # lockstep: the write lands in its frame
    after = t > t_drop + 0.5
    back = t[after & (np.abs(dev) <= 10.0)]
    # JSBSim c172p runs (jsbsim 1.3.3): the paper's pilot with gain 0.2 and 0.01/deg damping is back in 5.9 s
    assert back.size and back[0] - t_drop < 20.0
    assert dev[t > t_drop].min() == pytest.approx(-100.0, abs=15.0)


def test_output_is_the_exact_model_response(flight: dict[str, Any]) -> None:
    """The yoke written is 0.2 x the exact response (pilotmodel.simulate) to the input recorded."""
    rec = read_csv(flight["out"] / "recording.csv")
    assert rec.n_samples == 951 and rec.dt == pytest.approx(0.02, rel=1e-6)
    y = simulate(PAPER, np.arange(rec.n_samples) * 0.02, rec.u).y
    assert np.max(np.abs(y)) > 0.5
    assert flight["ctl"].clipped == 0
    np.testing.assert_allclose(rec.y, 0.2 * y, rtol=0, atol=1e-6 * np.max(np.abs(y)))


def test_writes_reach_xplane(flight: dict[str, Any]) -> None:
    run, out = flight["run"], flight["out"]
    rows = read_csv(out / "recording.csv")
    # each DREF carries the output one step ahead; the fake applies it in the next frame and reports it
    # by DATA set 8 there (float32): the yoke X-Plane holds at each row is the output recorded there
    # (to 1e-4 of the range: the row times are X-Plane's float32 clock, off the grid by up to ~5e-5 of a
    # step, and the recorded output is interpolated at the row time)
    np.testing.assert_allclose(rows.channels["yoke"][1:], [_f32(v) for v in rows.y[1:]], rtol=0,
                               atol=1e-4 * np.max(np.abs(rows.y)))
    lag = np.abs(rows.channels["yoke"][2:] - rows.y[1:-1]).max()      # against a frame of lag: larger
    assert lag > 100 * 1e-4 * np.max(np.abs(rows.y))
    assert run.drefs[YOKE_PITCH] >= rows.n_samples
    assert run.drefs[OVERRIDE_PITCH] >= 2                    # taken at the start, released at the end
    assert flight["fake"].override is False and flight["fake"].yoke_cmd == 0.0
    assert not flight["summary"].marked


@pytest.mark.parametrize("tau", [0.2, 0.23456, 0.0, 0.004])
def test_any_structure_is_stepped_exactly(tau: float) -> None:
    """The stepper fly uses for any num/den/tau against the batch exact simulation, fractional and whole
    delays."""
    m = get_structure("precision").model(K=1.5, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=tau)
    t = np.arange(1500) * 0.01
    u = np.cumsum(np.random.default_rng(3).standard_normal(t.size)) * 0.05
    u[0] = 0.0
    s = _stepper(m, dt=0.01, n_samples=t.size)
    ahead = []
    y = []
    for k in range(t.size):
        y.append(s.push(u[k]))
        ahead.append(s.next_output())
    ref = simulate(m, t, u).y
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    # the output one step ahead, when the delay already fixes it, is the next output
    known = [(k, a) for k, a in enumerate(ahead[:-1]) if a is not None]
    assert (len(known) > 0) == (tau > 0.01)
    for k, a in known:
        assert a == pytest.approx(y[k + 1], abs=1e-12)


def test_any_structure_flies() -> None:
    coeffs = PAPER.to_coeffs()

    class Plain:     # any object with num/den/tau (den not monic)
        num = (3.0 * coeffs.A3, 3.0 * coeffs.A4)
        den, tau = (3.0, 3.0 * coeffs.A1, 3.0 * coeffs.A2), coeffs.tau

    outs = []
    for model in (PAPER, Plain()):
        c = PilotController(model, rate_hz=50.0, duration_s=5.0)
        outs.append([c.step(k / 50, 0.0 if k == 0 else 1.0, 0.0)[0] for k in range(200)])
    # OnlinePilot (the paper's structure) and LinearPilot agree
    np.testing.assert_allclose(outs[1], outs[0], rtol=1e-10, atol=1e-13)
    hi = get_structure("precision").model(K=1.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2)
    c = PilotController(hi, rate_hz=50.0, duration_s=5.0)
    y = [c.step(k / 50, 0.0 if k == 0 else 1.0, 0.0)[0] for k in range(250)]
    t = np.arange(250) / 50
    ref = simulate(hi, t, np.where(t > 0, 1.0, 0.0)).y
    assert y[10] == 0.0 and y[11] > 0.0
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9)
    with pytest.raises(ParameterError, match="has no num, den and tau"):
        PilotController(object())


def test_interpolates_between_rows_off_the_grid() -> None:
    """Rows at jittered times: the grid input is interpolated; a lost row changes nothing on a ramp."""
    a, b = PilotController(PAPER, rate_hz=50.0, duration_s=5.0), PilotController(PAPER, rate_hz=50.0,
                                                                                  duration_s=5.0)
    ya = [a.step(k / 50, k / 50, 0.0)[0] for k in range(150)]
    tb = [k / 50 + (0.007 if k % 3 == 1 else 0.0) for k in range(150) if k % 11 != 5]
    yb = {round(t, 6): b.step(t, t, 0.0)[0] for t in tb}
    # on the grid rows the output is the same to rounding (the input ramp is interpolated exactly)
    for k in range(150):
        t = round(k / 50, 6)
        if t in yb:
            assert yb[t] == pytest.approx(ya[k], abs=1e-12)


def test_the_flown_model_is_identified_back(flight: dict[str, Any]) -> None:
    """Identification from the UDP recording gives back the pilot that flew (times its yoke gain).

    The loop was noise-free and the yoke never clipped, so the exact fit recovers the parameters to
    the float32 resolution of X-Plane's altitude (~2e-4 ft at 3000 ft).
    """
    from pilotmodel import fit

    res = fit(read_csv(flight["out"] / "recording.csv"))
    p = res.params
    assert p.K == pytest.approx(0.2 * PAPER.K, rel=1e-3)
    assert (p.T1, p.T2, p.T3) == pytest.approx((PAPER.T1, PAPER.T2, PAPER.T3), rel=1e-3)
    assert p.tau == pytest.approx(PAPER.tau, abs=1e-3)
