"""Closed-loop identification on JSBSim trials of the paper's protocol: direct fit vs closed-loop fit.

Each remnant level flies its own seeds (``run_experiment``, the default protocol: c172p, 60 s at
50 Hz, a 100 ft drop at 5 s, remnant corner 1.6 Hz, the paper's pilot), 8 trials per seed, every
trial fitted alone by

- ``direct``: today's default ``pilotmodel.identify.fit`` (output error, sandwich intervals);
- ``closed-loop``: ``pilotmodel.identify.closed_loop.fit_closed_loop`` with the recorded external
  signal (``event_ft``), method ``auto``;
- optionally (``--two-stage N``) the two-stage loop-model fit on the first N trials of a level.

Printed: one Markdown row per method and level: median signed error (K, T1, T2, T3 in %, tau in
ms), median absolute error, 95 % coverage, seconds per fit; then whether the targets hold
(median within 5 % for K and T3, 10 % for T1 and T2, 10 ms for tau; coverage 92-98 %).

    .venv/bin/python benchmarks/closed_loop_drop.py [--trials 40 40 24] [--levels 0.05 0.1 0.2]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from pilotmodel._blas import limit_blas_threads
from pilotmodel.flightsim import ExperimentSpec, run_experiment
from pilotmodel.identify import fit
from pilotmodel.identify.closed_loop import fit_closed_loop
from pilotmodel.model import PilotParams

PILOT = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
NAMES = ("K", "T1", "T2", "T3", "tau")
SCALE = np.array([100.0, 100.0, 100.0, 100.0, 1000.0])
LIMITS = np.array([5.0, 10.0, 10.0, 5.0, 10.0])


def judge(results: list) -> tuple[np.ndarray, np.ndarray]:
    truth = PILOT.to_dict()
    errs, cov = [], []
    for res in results:
        e = res.params.to_dict()
        errs.append([(e[k] - truth[k]) / truth[k] if k != "tau" else e[k] - truth[k] for k in NAMES])
        cov.append([res.ci95[k][0] <= truth[k] <= res.ci95[k][1] for k in NAMES])
    return np.array(errs) * SCALE, np.array(cov)


def row(method: str, level: float, errs: np.ndarray, cov: np.ndarray, sec: float) -> str:
    med = np.median(errs, axis=0)
    mad = np.median(np.abs(errs), axis=0)
    c = 100 * cov.mean(axis=0)
    ok_med = bool(np.all(np.abs(med) <= LIMITS))
    ok_cov = bool(np.all((c >= 92) & (c <= 98)))
    return (f"| {method} | {level:g} | {len(errs)} | " + " / ".join(f"{m:+.1f}" for m in med) + " | "
            + " / ".join(f"{m:.1f}" for m in mad) + " | " + " / ".join(f"{x:.0f}" for x in c)
            + f" | {sec:.1f} | {'yes' if ok_med else 'no'} / {'yes' if ok_cov else 'no'} |")


def main() -> None:
    limit_blas_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=float, nargs="+", default=[0.05, 0.1, 0.2])
    ap.add_argument("--trials", type=int, nargs="+", default=[40],
                    help="trials per level (one value for all, or one per level); rounded up to 8 per seed")
    ap.add_argument("--two-stage", type=int, default=0, metavar="N",
                    help="also fit the first N trials of each level with the two-stage loop-model method")
    args = ap.parse_args()
    trials = args.trials * len(args.levels) if len(args.trials) == 1 else args.trials
    print("| method | remnant (yoke std) | trials | median signed error K / T1 / T2 / T3 % / tau ms "
          "| median abs error | 95 % coverage K / T1 / T2 / T3 / tau % | s per fit "
          "| targets: median / coverage |")
    print("|---|---:|---:|---|---|---|---:|---|")
    t_all = time.perf_counter()
    for li, (level, n) in enumerate(zip(args.levels, trials, strict=True)):
        recs = []
        for s in range(math.ceil(n / 8)):
            spec = ExperimentSpec(remnant=level, n_trials=8, seed=1000 * (li + 1) + s)
            recs += [tr.recording for tr in run_experiment(spec, PILOT).trials]
        recs = recs[:n]
        methods = [("direct (default fit)", lambda r: fit(r)),
                   ("closed-loop (fit_closed_loop)", lambda r: fit_closed_loop(r))]
        for name, fn in methods:
            t0 = time.perf_counter()
            results = [fn(r) for r in recs]
            sec = (time.perf_counter() - t0) / len(recs)
            print(row(name, level, *judge(results), sec), flush=True)
        if args.two_stage:
            sub = recs[:args.two_stage]
            t0 = time.perf_counter()
            results = [fit_closed_loop(r, method="loop") for r in sub]
            sec = (time.perf_counter() - t0) / len(sub)
            print(row("two-stage, loop model", level, *judge(results), sec), flush=True)
    print(f"\n{time.perf_counter() - t_all:.0f} s in all")


if __name__ == "__main__":
    main()
