"""Is the default fit biased on closed-loop recordings?  Many independent trials, closed vs open loop.

The identification benchmark of the flight tests (``benchmarks/flightsim_identification.py``) draws
every remnant level from one seed, so its rows share one remnant realisation, scaled: its trend with
the level is one draw's error growing, not necessarily a bias.  This script fits many trials with
independent remnant instead and compares the median *signed* errors (a bias shows there) and the
coverage of the 95 % intervals:

- ``linear``: a linear closed loop without JSBSim, altitude ``h'' = -c h' + b yoke`` (b 0.5, c 1 1/s,
  discretised exactly for the yoke interpolated linearly between samples, as the flight tests do),
  the pilot advanced sample by sample (``flightsim.online_pilot.OnlinePilot``), a 1-unit drop at 5 s,
  remnant through a first-order lag (``flightsim.colored_noise``) added to the yoke; 60 s at 50 Hz.
  Peer in the same run: the open-loop twin (the same input, the exact response plus independent
  remnant of the same level and spectrum).
- ``jsbsim``: ``flightsim.run_experiment`` with the default protocol, independent seeds.

Pilot: the paper's (K 0.7333, T1 0.7, T2 0.2, T3 1.3667, tau 0.66667).  Remnant corner 1.6 Hz.

    .venv/bin/python benchmarks/identify_closed_loop.py [--trials 40] [--levels 0.05 0.2] [--no-jsbsim]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import math
import time

import numpy as np
from scipy.linalg import expm

from pilotmodel.flightsim import ExperimentSpec, colored_noise, run_experiment
from pilotmodel.flightsim.online_pilot import OnlinePilot
from pilotmodel.identify import fit
from pilotmodel.model import PilotParams
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate

PILOT = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
NAMES = ("K", "T1", "T2", "T3", "tau")
DT, N_SAMPLES, B, C, CUTOFF_HZ = 0.02, 3000, 0.5, 1.0, 1.6


def _plant() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x+ = Phi x + G0 y_k + G1 (y_(k+1) - y_k): exact for the yoke linear over the step."""
    A = np.array([[0.0, 1.0], [0.0, -C]])
    M = np.zeros((4, 4))
    M[:2, :2] = A * DT
    M[1, 2] = B * DT
    M[2, 3] = 1.0
    E = expm(M)
    return E[:2, :2], E[:2, 2], E[:2, 3]


PHI, G0, G1 = _plant()


def linear_trial(level: float, seed: int, closed: bool) -> Recording:
    rng = np.random.default_rng(seed)
    v = colored_noise(rng, N_SAMPLES, std=level, dt=DT, cutoff_hz=CUTOFF_HZ)
    pilot = OnlinePilot(PILOT, dt=DT, n_samples=N_SAMPLES)
    x = np.zeros(2)
    u = np.zeros(N_SAMPLES)
    y = np.zeros(N_SAMPLES)
    for k in range(N_SAMPLES):
        u[k] = -(x[0] - (1.0 if k * DT >= 5.0 else 0.0))   # the reference drops by 1 at 5 s
        y[k] = pilot.push(u[k]) + v[k]
        if k == N_SAMPLES - 1:
            break
        nxt = pilot.next_output()
        y_next = y[k] if nxt is None else nxt + v[k + 1]
        x = PHI @ x + G0 * y[k] + G1 * (y_next - y[k])
    t = DT * np.arange(N_SAMPLES)
    if not closed:
        y = simulate(PILOT, t, u).y + colored_noise(rng, N_SAMPLES, std=level, dt=DT, cutoff_hz=CUTOFF_HZ)
    return Recording(t=t, u=u, y=y)


def judge(recs: list[Recording]) -> tuple[np.ndarray, np.ndarray]:
    """(errors: relative for K..T3, s for tau; interval holds the truth), one row per trial."""
    errs, cov = [], []
    truth = PILOT.to_dict()
    for r in recs:
        res = fit(r)
        e = res.params.to_dict()
        errs.append([(e[k] - truth[k]) / truth[k] if k != "tau" else e[k] - truth[k] for k in NAMES])
        cov.append([res.ci95[k][0] <= truth[k] <= res.ci95[k][1] for k in NAMES])
    return np.array(errs), np.array(cov)


def row(name: str, level: float, errs: np.ndarray, cov: np.ndarray) -> str:
    scale = np.array([100, 100, 100, 100, 1000])
    med = np.median(errs, axis=0) * scale
    mad = np.median(np.abs(errs), axis=0) * scale
    return (f"| {name} | {level:g} | {len(errs)} | " + " / ".join(f"{m:+.1f}" for m in med) + " | "
            + " / ".join(f"{m:.1f}" for m in mad) + " | " + " / ".join(f"{100 * c:.0f}" for c in cov.mean(0))
            + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40,
                    help="trials per cell (JSBSim: rounded up to 8 per seed)")
    ap.add_argument("--levels", type=float, nargs="+", default=[0.05, 0.2])
    ap.add_argument("--no-jsbsim", action="store_true")
    args = ap.parse_args()
    print("| loop | remnant (yoke std) | trials | median signed error K / T1 / T2 / T3 % / tau ms "
          "| median abs error | 95 % coverage K / T1 / T2 / T3 / tau % |")
    print("|---|---:|---:|---|---|---|")
    t0 = time.perf_counter()
    for level in args.levels:
        for closed in (True, False):
            recs = [linear_trial(level, 5000 + s, closed) for s in range(args.trials)]
            print(row("linear, closed" if closed else "linear, open twin", level, *judge(recs)), flush=True)
        if not args.no_jsbsim:
            recs = []
            for seed in range(201, 201 + math.ceil(args.trials / 8)):
                spec = ExperimentSpec(remnant=level, remnant_cutoff_hz=CUTOFF_HZ, n_trials=8, seed=seed)
                recs += [tr.recording for tr in run_experiment(spec, PILOT).trials]
            print(row("JSBSim, closed", level, *judge(recs)), flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
