"""Speed of the pilot-in-the-loop JSBSim trial, against its floor and a common peer.

Target: a 120 s trial at 120 Hz with the pilot in the loop in under 0.5 s of wall time.

Measured in the same run, best of ``--repeat`` (default 3):

* ``run_trial``: the product (JSBSim c172p load + trim, remnant, recording, 7 channels).
* bare JSBSim: load + trim + the same number of ``fdm.run()`` calls, no property access, no
  pilot: the floor no Python loop can beat.
* same loop, peer pilot: the usual recipe (Tustin discretization of the
  rational part + a FIFO delay of ``round(tau/dt)`` samples), stepped in the same loop as
  pilotmodel's exact online pilot, with its accuracy against the exact response of the same
  recorded input (``pilotmodel.simulate``).

Run: ``.venv/bin/python benchmarks/flightsim_speed.py [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np
from scipy.signal import cont2discrete

from pilotmodel._blas import limit_blas_threads
from pilotmodel.flightsim import Aircraft, ExperimentSpec, OnlinePilot, run_trial
from pilotmodel.model import PilotParams
from pilotmodel.simulation import simulate

PAPER = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)


class TustinFifo:
    """The peer: bilinear (Tustin) discretization of F0(s) and an integer-sample delay line."""

    def __init__(self, model: PilotParams, dt: float) -> None:
        c = model.to_coeffs()
        A = np.array([[0.0, 1.0], [-c.A2, -c.A1]])
        B = np.array([[0.0], [1.0]])
        C = np.array([[c.A4, c.A3]])
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, np.zeros((1, 1))), dt, method="bilinear")
        self.Ad, self.Bd, self.Cd, self.Dd = Ad, Bd[:, 0], Cd[0], float(Dd[0, 0])
        self.x = np.zeros(2)
        n = round(c.tau / dt)
        self.fifo: collections.deque[float] = collections.deque([0.0] * n, maxlen=n + 1)

    def push(self, u: float) -> float:
        y = float(self.Cd @ self.x + self.Dd * u)
        self.x = self.Ad @ self.x + self.Bd * u
        self.fifo.append(y)
        return self.fifo.popleft() if len(self.fifo) > 1 else y


def loop(pilot_kind: str, rate_hz: float, duration_s: float,
         sub: int) -> tuple[float, np.ndarray, np.ndarray]:
    """The test loop (drop at 5 s, attitude loop 0.01/deg, yoke gain 0.2) with a chosen pilot;
    JSBSim runs ``sub`` steps per pilot sample, the yoke held over them."""
    t0 = time.perf_counter()
    n = round(duration_s * rate_hz) + 1
    dt = 1.0 / rate_hz
    with Aircraft("c172p", altitude_ft=3000.0, speed_kcas=100.0, dt=dt / sub) as ac:
        pilot = OnlinePilot(PAPER, dt=dt, n_samples=n) if pilot_kind == "exact" else TustinFifo(PAPER, dt)
        get_h = ac.nodes["h"].get_double_value
        get_th = ac.nodes["theta"].get_double_value
        set_cmd = ac.elevator_cmd.set_double_value
        run = ac.fdm.run
        h_ref, th0 = ac.trim.altitude_ft, ac.trim.theta_deg
        u_rec, y_rec = np.empty(n), np.empty(n)
        for k in range(n):
            if k == round(5.0 * rate_hz):
                ac.shift_altitude(-100.0)
            u = (h_ref - get_h()) / 100.0
            y = pilot.push(u)
            u_rec[k], y_rec[k] = u, y
            for _ in range(sub):
                set_cmd(-0.2 * y + 0.01 * (get_th() - th0))
                run()
    return time.perf_counter() - t0, u_rec, y_rec


def bare(rate_hz: float, duration_s: float) -> float:
    t0 = time.perf_counter()
    with Aircraft("c172p", altitude_ft=3000.0, speed_kcas=100.0, dt=1.0 / rate_hz) as ac:
        run = ac.fdm.run
        for _ in range(round(duration_s * rate_hz)):
            run()
    return time.perf_counter() - t0


def best(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    return min(fn() for _ in range(repeat))


def main() -> None:
    limit_blas_threads(1)  # the process is ours: one BLAS thread for small-matrix work (pilotmodel._blas)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for rate, dur in ((120.0, 120.0), (50.0, 60.0)):
        spec = ExperimentSpec(rate_hz=rate, duration_s=dur, remnant=0.05)   # JSBSim >= 120 Hz
        sub = spec.fdm_substeps
        t_prod = best(lambda spec=spec: _timed(lambda: run_trial(spec, PAPER)), args.repeat)
        t_bare = best(lambda spec=spec, dur=dur: bare(spec.fdm_rate_hz, dur), args.repeat)
        t_exact = best(lambda rate=rate, dur=dur, sub=sub: loop("exact", rate, dur, sub)[0], args.repeat)
        t_peer = best(lambda rate=rate, dur=dur, sub=sub: loop("tustin", rate, dur, sub)[0], args.repeat)
        _, u_e, y_e = loop("exact", rate, dur, sub)
        _, u_p, y_p = loop("tustin", rate, dur, sub)
        t = np.arange(u_e.size) / rate
        ref_e = simulate(PAPER, t, u_e).y
        ref_p = simulate(PAPER, t, u_p).y
        err_e = float(np.max(np.abs(y_e - ref_e)) / np.max(np.abs(ref_e)))
        err_p = float(np.max(np.abs(y_p - ref_p)) / np.max(np.abs(ref_p)))
        rows.append((rate, spec.fdm_rate_hz, dur, t_prod, t_bare, t_exact, t_peer, err_e, err_p))
    print("| trial | run_trial s | × real time | bare JSBSim s | loop, exact pilot s | loop, Tustin+FIFO s "
          "| run_trial / bare | exact / Tustin loop | error exact pilot | error Tustin+FIFO |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rate, fdm, dur, tp, tb, te, tt, ee, ep in rows:
        print(f"| {dur:g} s at {rate:g} Hz (JSBSim {fdm:g} Hz) | {tp:.3f} | {dur / tp:.0f}× | {tb:.3f} "
              f"| {te:.3f} | {tt:.3f} "
              f"| {tp / tb:.2f}× | {te / tt:.2f}× | {ee:.1e} | {ep:.1e} |")
    print("\nerrors: max |y - y_exact| / max |y_exact|, y_exact = pilotmodel.simulate of the same recorded "
          "input (piecewise-linear reading, exact delay)")


def _timed(fn) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
