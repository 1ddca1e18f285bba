"""Instrumental variables from the external signal on the cached JSBSim drop trials (a measurement).

The instruments are built from the drop alone: the input the loop would have had without remnant,
``u_hat`` (the aircraft identified from the yoke to the input, ``closed_loop.loop_model``; the loop
re-flown with the direct fit's pilot and no remnant, ``closed_loop_ml.reflown_loop``), filtered by
a bank of first-order lags (0.05, 0.2, 0.7, 2 s) and delayed by 0.5, 0.67 and 0.85 s: twelve
instruments, uncorrelated with the remnant whatever pilot built them.  The pilot's five parameters
minimize the two-stage least-squares criterion ``e' W (W'W)^-1 W' e`` of the output error ``e``
(exact first-order hold, fractional delay), started from the direct fit and from the closed-loop
maximum likelihood (the better criterion kept).  Printed: the median signed and absolute errors per
level against the direct fit and the closed-loop ML of the same trials (no intervals: IV is
measured here as a point estimator only).

    .venv/bin/python benchmarks/closed_loop_iv.py --cache /tmp/cl_cache --levels 0.1 --trials 60
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent))
from closed_loop_cache import PILOT, load

NAMES = ("K", "T1", "T2", "T3", "tau")
SCALE = np.array([100.0, 100.0, 100.0, 100.0, 1000.0])
LAGS = (0.05, 0.2, 0.7, 2.0)
SHIFTS = (0.5, 0.67, 0.85)


def instruments(u_hat: np.ndarray, dt: float) -> np.ndarray:
    """The instrument bank: ``u_hat`` through each lag, read at each delay."""
    from pilotmodel.identify._kernel import delayed_lag_at, lag_response, split_delay

    cols = []
    for T in LAGS:
        x = lag_response(T, u_hat, dt)
        for s in SHIFTS:
            cols.append(delayed_lag_at(x, u_hat, T, dt, *split_delay(s, dt)))
    return np.column_stack(cols)


def fit_iv(u: np.ndarray, y: np.ndarray, W: np.ndarray, dt: float, starts: list[dict[str, float]]
           ) -> dict[str, float]:
    """Two-stage least squares of the paper's pilot with instruments ``W``."""
    from pilotmodel.identify.closed_loop_ml import paper_response

    L = np.linalg.cholesky(W.T @ W)

    def resid(x: np.ndarray) -> np.ndarray:
        K, T1, T2, T3 = np.exp(x[:4])
        tau = float(x[4])
        if abs(T1 - T2) < 1e-6:
            T2 = T1 * (1 - 1e-6)
        Z = paper_response(u, dt, float(T1), float(T2), max(tau, 0.0))
        pc = np.array([K * (T1 - T3) / (T1 - T2), K * (T3 - T2) / (T1 - T2)])
        e = y - Z @ pc
        return np.asarray(np.linalg.solve(L, W.T @ e))

    best = None
    for s in starts:
        x0 = np.r_[np.log([s["K"], s["T1"], max(s["T2"], 1e-3), s["T3"]]), s["tau"]]
        sol = least_squares(resid, x0, x_scale=np.r_[0.2, 0.5, 0.5, 0.5, 0.05], diff_step=1e-6,
                            bounds=(np.r_[np.log([1e-3, 5e-3, 5e-3, 5e-3]), 0.0],
                                    np.r_[np.log([100.0, 50.0, 50.0, 50.0]), 2.0]), max_nfev=200)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    K, T1, T2, T3 = (float(v) for v in np.exp(best.x[:4]))
    if T2 > T1:
        T1, T2 = T2, T1
    return {"K": K, "T1": T1, "T2": T2, "T3": T3, "tau": float(best.x[4])}


def _err(v: dict[str, float]) -> list[float]:
    t = PILOT.to_dict()
    return [(v[k] - t[k]) / t[k] if k != "tau" else v[k] - t[k] for k in NAMES]


def main() -> None:
    from pilotmodel.identify import fit
    from pilotmodel.identify.closed_loop import loop_model
    from pilotmodel.identify.closed_loop_ml import fit_paper_ml, reflown_loop

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.1])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--offset", type=int, default=0)
    args = ap.parse_args()
    print("| method | remnant | trials | median signed error K / T1 / T2 / T3 % / tau ms | median abs error "
          "| CPU s per fit |\n|---|---:|---:|---|---|---:|")
    for level in args.levels:
        recs = load(args.cache, level, args.offset + args.trials)[args.offset:]
        rows: dict[str, list[list[float]]] = {"direct": [], "ml": [], "iv": []}
        cpu = {k: 0.0 for k in rows}
        for rec in recs:
            t0 = time.process_time()
            d = fit(rec).values
            cpu["direct"] += time.process_time() - t0
            t0 = time.process_time()
            m = fit_paper_ml([(rec.u, rec.y)], rec.dt).values
            cpu["ml"] += time.process_time() - t0
            t0 = time.process_time()
            r = np.asarray(rec.channels["event_ft"], float)
            lm = loop_model(rec, "event_ft")
            U, _ = reflown_loop(d, lm, r, np.zeros((r.size, 1)), rec.dt)
            W = instruments(U[:, 0], rec.dt)
            v = fit_iv(np.asarray(rec.u, float), np.asarray(rec.y, float), W, rec.dt, [d, m])
            cpu["iv"] += time.process_time() - t0
            for k, vals in (("direct", d), ("ml", m), ("iv", v)):
                rows[k].append(_err(vals))
        for k, label in (("direct", "direct (default fit)"), ("ml", "closed-loop ML (estimate only)"),
                         ("iv", "instrumental variables (2SLS, drop-built instruments)")):
            e = np.array(rows[k]) * SCALE
            med, mad = np.median(e, axis=0), np.median(np.abs(e), axis=0)
            print(f"| {label} | {level:g} | {len(e)} | " + " / ".join(f"{x:+.1f}" for x in med) + " | "
                  + " / ".join(f"{x:.1f}" for x in mad) + f" | {cpu[k] / len(e):.2f} |", flush=True)
    print("\nIV's CPU excludes the direct fit it starts from (and the ML start it also tries).")


if __name__ == "__main__":
    main()
