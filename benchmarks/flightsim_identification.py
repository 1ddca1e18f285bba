"""Closing the loop on the research: identify the pilot from simulated JSBSim recordings.

For each remnant level, ``--trials`` JSBSim trials (c172p, the paper's protocol and default
settings: 60 s at 50 Hz, attitude loop 0.01/deg, remnant corner ``--cutoff`` Hz) are fitted with
``pilotmodel.identify.fit`` (default FitSpec), one trial at a time, and all trials jointly.

Peer, in the same run: the *open-loop* twin of every trial — the same recorded input, the
pilot's exact response to it (``pilotmodel.simulate``) plus an independent remnant of the same
level and spectrum.  The twin has the same input and noise level but no feedback of the remnant
into the input, so the difference between the two columns is the closed-loop bias.

Run: ``.venv/bin/python benchmarks/flightsim_identification.py [--trials 4] [--cutoff 1.6]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pilotmodel._blas import limit_blas_threads
from pilotmodel.flightsim import ExperimentSpec, colored_noise, run_experiment
from pilotmodel.identify import fit
from pilotmodel.model import PilotParams
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate

PILOTS = {
    "paper": PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667),
    "acceptance": PilotParams(K=0.8, T1=0.8, T2=0.2, T3=1.4, tau=0.55),
}
NAMES = ("K", "T1", "T2", "T3", "tau")


def errors(est: PilotParams, true: PilotParams) -> np.ndarray:
    """Relative errors for K, T1, T2, T3; seconds for tau."""
    e, t = est.to_dict(), true.to_dict()
    return np.array([(e[k] - t[k]) / t[k] if k != "tau" else e[k] - t[k] for k in NAMES])


def passes(err: np.ndarray) -> bool:
    """The acceptance's closed-loop marks: tau within 0.06 s, K within 25 %, T3 within 30 %."""
    return bool(abs(err[4]) <= 0.06 and abs(err[0]) <= 0.25 and abs(err[3]) <= 0.30)


def main() -> None:
    limit_blas_threads(1)  # the process is ours: one BLAS thread for small-matrix work (pilotmodel._blas)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--cutoff", type=float, default=1.6)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.02, 0.05, 0.1, 0.2])
    args = ap.parse_args()
    print(f"remnant corner {args.cutoff:g} Hz, {args.trials} trials per level and pilot; "
          "median |error| over the trials (K, T1, T2, T3 in %, tau in ms); pass = the acceptance's marks")
    print("\n| pilot | remnant | loop | K % | T1 % | T2 % | T3 % | tau ms | pass "
          "| joint fit: K %, T3 %, tau ms |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|---|")
    t_start = time.perf_counter()
    n_fits = 0
    for pname, pilot in PILOTS.items():
        for level in args.levels:
            spec = ExperimentSpec(remnant=level, remnant_cutoff_hz=args.cutoff, n_trials=args.trials,
                                  seed=101)
            exp = run_experiment(spec, pilot)
            closed = [t.recording for t in exp.trials]
            rng = np.random.default_rng(np.random.SeedSequence(202, spawn_key=(int(level * 1000),)))
            opened = []
            for rec in closed:
                y = simulate(pilot, rec.t, rec.u).y + colored_noise(
                    rng, rec.n_samples, std=level, dt=rec.dt, cutoff_hz=args.cutoff)
                opened.append(Recording(t=rec.t, u=rec.u, y=y))
            for loop, recs in (("closed", closed), ("open twin", opened)):
                errs = np.array([errors(fit(r).params, pilot) for r in recs])
                n_fits += len(recs)
                joint = errors(fit(recs).params, pilot)
                n_fits += 1
                med = np.median(np.abs(errs), axis=0)
                ok = sum(passes(e) for e in errs)
                print(f"| {pname} | {level:g} | {loop} | {100 * med[0]:.1f} | {100 * med[1]:.1f} | "
                      f"{100 * med[2]:.1f} | {100 * med[3]:.1f} | {1000 * med[4]:.0f} | {ok}/{len(errs)} | "
                      f"{100 * joint[0]:+.1f}, {100 * joint[3]:+.1f}, {1000 * joint[4]:+.0f} |", flush=True)
    print(f"\n{n_fits} fits in {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
