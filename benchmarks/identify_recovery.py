"""Parameter-recovery benchmark of ``pilotmodel.identify.fit``.

Synthetic recordings simulated with the core's exact simulator (``pilotmodel.simulate``):
K 0.2-3 (either sign), T1 0.3-2 s, T2 0.05-0.3 s, T3 0.2-2.5 s, tau 0.1-1.4 s; altitude-recovery
inputs (a step then a damped return, sometimes a second disturbance) and multisines; 30-100 Hz,
20-90 s; SNR 10, 20, 40 dB (noise std = RMS(clean output) / 10^(SNR/20)).  Four lab conditions:
white noise; coloured remnant (white noise through a first-order lag, 0.2-1 s); constant offsets
on input and output; recordings that do not start at rest (the pilot still reacting to an earlier
disturbance; the input level for 1.5 s before the record).

Per condition: globality (final cost <= that of a refinement started at the truth, within 1e-6
relative), efficiency (error / Cramér-Rao std from the Fisher information at the truth, for the
same model and nuisance parameters), coverage of the 95 % intervals, accuracy on the identifiable
cases (an efficient estimator meets every tolerance with probability >= 0.99), time per fit.
Side by side, on a subset of the same cases: the baseline a Python user would write today,
``scipy.optimize.least_squares`` over the five parameters from (K 1, T1 1, T2 0.1, T3 0.5,
tau 0.3), simulating with ``scipy.signal.lsim`` on the input delayed by interpolation.

    .venv/bin/python benchmarks/identify_recovery.py            # 200 cases, baseline on 24 (~4 min)
    .venv/bin/python benchmarks/identify_recovery.py --quick    # 48 cases, baseline on 8
    .venv/bin/python benchmarks/identify_recovery.py --full     # 600 cases, baseline on 60
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: the speed target is per core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter, lsim

import pilotmodel as pm
from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify._prep import prepare
from pilotmodel.identify._refine import NAMES, Layout, evaluate, initial_nuisance, refine
from pilotmodel.identify.fit import _bounds_for, _start_vector
from pilotmodel.model import PilotParams
from pilotmodel.signals import Recording

TOL = {"K": 0.10, "T1": 0.15, "T2": 0.25, "T3": 0.15, "tau": 0.03}  # relative, tau in s
CONDITIONS = ("white", "coloured", "offsets", "not_at_rest")


@dataclass
class Case:
    cid: int
    condition: str
    truth: PilotParams
    rec: Recording
    sigma: float
    kind: str
    fs: float
    snr: float
    ar: float  # AR(1) coefficient of the remnant (0: white)


def make_input(kind: str, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    t0 = rng.uniform(1.0, 3.0)
    if kind in ("step", "double"):
        w, zeta = rng.uniform(0.3, 0.9), rng.uniform(0.3, 0.9)
        tt = np.maximum(t - t0, 0.0)
        u = np.where(t >= t0, -np.exp(-zeta * w * tt) * np.cos(w * math.sqrt(1 - zeta ** 2) * tt), 0.0)
        if kind == "double":
            t1 = t0 + (t[-1] - t0) * rng.uniform(0.35, 0.65)
            t2 = np.maximum(t - t1, 0.0)
            u = u + np.where(t >= t1, rng.uniform(-0.8, 0.8) * np.exp(-zeta * w * t2) * np.cos(w * t2), 0.0)
        return u
    freqs = np.geomspace(0.1, 2.5, 10) * 2 * np.pi
    ph = rng.uniform(0, 2 * np.pi, freqs.size)
    u = np.sum(np.sin(freqs[:, None] * t[None, :] + ph[:, None]) / (1 + freqs[:, None]), axis=0)
    return np.clip(t / 2.0, 0, 1) * (u - u[0])


def make_case(cid: int, condition: str, rng: np.random.Generator) -> Case:
    K = rng.uniform(0.2, 3.0) * rng.choice([-1.0, 1.0], p=[0.25, 0.75])
    truth = PilotParams(K=K, T1=rng.uniform(0.3, 2.0), T2=rng.uniform(0.05, 0.3), T3=rng.uniform(0.2, 2.5),
                        tau=rng.uniform(0.1, 1.4))
    kind = str(rng.choice(["step", "double", "multisine"]))
    fs = float(rng.choice([30.0, 50.0, 60.0, 100.0]))
    dur = rng.uniform(20.0, 90.0)
    snr = float(rng.choice([10.0, 20.0, 40.0]))
    skip = 6.0 if condition == "not_at_rest" else 0.0
    t = np.arange(0, dur + skip, 1 / fs)
    u = make_input(kind, t - skip, rng) * (t >= skip)
    if skip:
        u = u + np.where((t > 0.5) & (t < skip - 1.5), rng.uniform(0.4, 1.0) * rng.choice([-1, 1]), 0.0)
    y = pm.simulate(truth, t, u).y
    keep = t >= skip - 1e-12
    t, u, y = t[keep] - t[keep][0], u[keep], y[keep]
    sigma = float(np.sqrt(np.mean(y ** 2)) / 10 ** (snr / 20))
    e = rng.standard_normal(t.size)
    a = 0.0
    if condition == "coloured":
        a = math.exp(-1 / (fs * rng.uniform(0.2, 1.0)))
        e = lfilter([1.0], [1, -a], e * math.sqrt(1 - a * a))  # stationary variance 1
    noise = sigma * e
    if condition == "offsets":
        u = u + rng.uniform(-0.3, 0.3)
        y = y + rng.uniform(-0.5, 0.5) * np.sqrt(np.mean(y ** 2))
    rec = Recording(t=t, u=u, y=y + noise)
    return Case(cid=cid, condition=condition, truth=truth, rec=rec, sigma=sigma, kind=kind, fs=fs, snr=snr,
                ar=a)


def crb(case: Case, spec: FitSpec) -> tuple[np.ndarray, np.ndarray]:
    """Cramér-Rao covariance of (K, T1, T2, T3, tau) for the case's noise (white, or the AR(1)
    remnant: Fisher information J' Sigma^-1 J through the whitening filter 1 - a q^-1), for the
    fit's own model (offset and initial-state nuisance parameters included)."""
    p = prepare(case.rec, offsets=spec.offsets, estimate_initial=spec.initial == "estimate")
    lay = Layout.build([p], {})
    x = initial_nuisance([p], lay, case.truth.to_dict())
    _, J = evaluate([p], lay, x)
    if case.ar:
        Jw = lfilter([1.0, -case.ar], [1.0], J, axis=0)
        Jw[0] *= math.sqrt(1 - case.ar ** 2)
        fim = Jw.T @ Jw / (case.sigma ** 2 * (1 - case.ar ** 2))
    else:
        fim = J.T @ J / case.sigma ** 2
    cov = np.linalg.pinv(fim)[:5, :5]
    return cov, np.sqrt(np.diag(cov))


def local_from_truth(case: Case, spec: FitSpec, ar: list[list[float]]) -> float:
    """Cost of a local refinement started at the truth, with the fit's final cost function (the
    same noise-model whitening filter, when the fit used one)."""
    p = prepare(case.rec, offsets=spec.offsets, estimate_initial=spec.initial == "estimate")
    lay = Layout.build([p], {})
    bounds = _bounds_for(spec, case.rec.duration)
    x0 = _start_vector([p], lay, case.truth.to_dict(), bounds)
    whiten = [np.asarray(a) for a in ar] if ar else None
    return refine([p], lay, x0, bounds, whiten=whiten).cost


def identifiable(case: Case, cov: np.ndarray, rng: np.random.Generator) -> bool:
    """P(an efficient estimator meets every tolerance) >= 0.99 (2000 Gaussian draws)."""
    draws = rng.multivariate_normal(np.zeros(5), cov, size=2000, check_valid="ignore")
    tv = np.array([getattr(case.truth, k) for k in NAMES])
    scale = np.array([abs(tv[i]) if k != "tau" else 1.0 for i, k in enumerate(NAMES)])
    tol = np.array([TOL[k] for k in NAMES])
    ok = np.all(np.abs(draws) / scale <= tol, axis=1)
    return bool(ok.mean() >= 0.99)


def within(est: dict[str, float], truth: PilotParams) -> bool:
    for k in NAMES:
        e = est[k] - getattr(truth, k)
        if k != "tau":
            e /= abs(getattr(truth, k))
        if abs(e) > TOL[k]:
            return False
    return True


# -- baseline ----------------------------------------------------------------------------------

def _baseline_sim(x: np.ndarray, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    K, T1, T2, T3, tau = x
    ud = np.interp(t - tau, t, u, left=0.0)
    _, y, _ = lsim(([K * T3, K], [T1 * T2, T1 + T2, 1.0]), ud, t)
    return np.asarray(y)


def baseline_fit(rec: Recording, x0: np.ndarray) -> tuple[np.ndarray, float]:
    t, u, y = rec.t - rec.t[0], rec.u, rec.y
    lo = [-np.inf, 1e-3, 1e-3, 1e-3, 0.0]
    hi = [np.inf, 50.0, 50.0, 50.0, 5.0]
    sol = least_squares(lambda x: y - _baseline_sim(x, t, u), x0, bounds=(lo, hi))
    return sol.x, float(2 * sol.cost)


BASE_START = np.array([1.0, 1.0, 0.1, 0.5, 0.3])


def summarize(rows: list[dict], label: str) -> dict:
    out: dict = {"cases": len(rows)}
    if not rows:
        return out
    out["globality_pct"] = 100 * np.mean([r["global"] for r in rows])
    z = np.array([r["z"] for r in rows])
    out["efficiency_rms"] = {k: float(np.sqrt(np.mean(z[:, i] ** 2))) for i, k in enumerate(NAMES)}
    idf = [r for r in rows if r["identifiable"]]
    zi = np.array([r["z"] for r in idf]) if idf else np.zeros((0, 5))
    out["efficiency_rms_identifiable"] = {k: float(np.sqrt(np.mean(zi[:, i] ** 2))) if idf else None
                                          for i, k in enumerate(NAMES)}
    if "covered" in rows[0]:
        out["coverage_pct"] = 100 * float(np.mean([r["covered"] for r in rows]))
    out["identifiable"] = len(idf)
    out["accuracy_identifiable_pct"] = 100 * float(np.mean([r["within"] for r in idf])) if idf else None
    out["time_median_s"] = float(np.median([r["time"] for r in rows]))
    out["time_mean_s"] = float(np.mean([r["time"] for r in rows]))
    out["cpu_median_s"] = float(np.median([r["cpu"] for r in rows]))
    out["cpu_mean_s"] = float(np.mean([r["cpu"] for r in rows]))
    return out


def speed_check(n_repeat: int) -> dict:
    """The issue's speed target: a 60 s trial at 100 Hz, fitted globally, vs the baseline."""
    rng = np.random.default_rng(12345)
    truth = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    t = np.arange(0, 60, 0.01)
    u = make_input("double", t, rng)
    y = pm.simulate(truth, t, u).y
    y = y + np.sqrt(np.mean(y ** 2)) / 10 ** (20 / 20) * rng.standard_normal(t.size)
    rec = Recording(t=t, u=u, y=y)
    fit(rec)  # warm-up
    ours, ours_cpu = [], []
    for _ in range(n_repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = fit(rec)
        ours.append(time.perf_counter() - t0)
        ours_cpu.append(time.process_time() - c0)
    t0, c0 = time.perf_counter(), time.process_time()
    bx, _ = baseline_fit(rec, BASE_START)
    base, base_cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"n_samples": rec.n_samples, "fit_best_s": min(ours), "fit_median_s": float(np.median(ours)),
            "fit_cpu_best_s": min(ours_cpu), "fit_cpu_median_s": float(np.median(ours_cpu)),
            "baseline_s": base, "baseline_cpu_s": base_cpu,
            "speedup_vs_baseline_median": base / float(np.median(ours)),
            "speedup_cpu_vs_baseline_median": base_cpu / float(np.median(ours_cpu)),
            "fit_within_tol": within(res.params.to_dict(), truth),
            "baseline_within_tol": within(dict(zip(NAMES, bx, strict=True)), truth)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="12 cases per condition, baseline on 8")
    g.add_argument("--full", action="store_true", help="150 cases per condition, baseline on 60")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    per_cond = 12 if args.quick else 150 if args.full else 50
    n_base = 8 if args.quick else 60 if args.full else 24
    rng = np.random.default_rng(args.seed)
    screen_rng = np.random.default_rng(args.seed + 1)
    spec = FitSpec()
    rows: list[dict] = []
    base_rows: list[dict] = []
    total = per_cond * len(CONDITIONS)
    t_start = time.perf_counter()
    cid = 0
    for ci in range(per_cond):
        for cond in CONDITIONS:
            case = make_case(cid, cond, rng)
            cid += 1
            t0, c0 = time.perf_counter(), time.process_time()
            res = fit(case.rec, spec)
            el, cpu = time.perf_counter() - t0, time.process_time() - c0
            local = local_from_truth(case, spec, res.noise["ar_coefficients"])
            cov, sd = crb(case, spec)
            est = res.params.to_dict()
            z = [(est[k] - getattr(case.truth, k)) / sd[i] for i, k in enumerate(NAMES)]
            covered = [res.ci95[k][0] <= getattr(case.truth, k) <= res.ci95[k][1] for k in NAMES]
            row = {"cid": case.cid, "condition": cond, "global": res.cost <= local * (1 + 1e-6),
                   "z": z, "covered": float(np.mean(covered)),
                   "identifiable": identifiable(case, cov, screen_rng),
                   "within": within(est, case.truth), "time": el, "cpu": cpu, "n": case.rec.n_samples,
                   "kind": case.kind, "fs": case.fs, "snr": case.snr, "truth": case.truth.to_dict(),
                   "est": est, "crb_sd": sd.tolist(), "cost": res.cost, "local_cost": local,
                   "method": res.method, "ar": res.noise["ar_order"]}
            rows.append(row)
            if ci < n_base // len(CONDITIONS) + (1 if ci < n_base % len(CONDITIONS) else 0):
                t0, c0 = time.perf_counter(), time.process_time()
                bx, bcost = baseline_fit(case.rec, BASE_START)
                bel, bcpu = time.perf_counter() - t0, time.process_time() - c0
                _, bcost_true = baseline_fit(case.rec, np.array([case.truth.to_dict()[k] for k in NAMES]))
                best = dict(zip(NAMES, bx, strict=True))
                bz = [(best[k] - getattr(case.truth, k)) / sd[i] for i, k in enumerate(NAMES)]
                base_rows.append({"cid": case.cid, "condition": cond,
                                  "global": bcost <= bcost_true * (1 + 1e-6),
                                  "z": bz, "identifiable": row["identifiable"],
                                  "within": within(best, case.truth), "time": bel, "cpu": bcpu,
                                  "ours_time": el,
                                  "ours_global": row["global"], "ours_within": row["within"]})
            done = len(rows)
            if done % 20 == 0 or done == total:
                print(f"  {done}/{total} cases, {time.perf_counter() - t_start:.0f} s", file=sys.stderr)
    report: dict = {"cases": len(rows), "seed": args.seed, "conditions": {}}
    for cond in CONDITIONS:
        report["conditions"][cond] = summarize([r for r in rows if r["condition"] == cond], cond)
    report["all"] = summarize(rows, "all")
    sub_ids = {r["cid"] for r in base_rows}
    report["baseline"] = summarize(base_rows, "baseline")
    report["ours_on_baseline_cases"] = summarize([r for r in rows if r["cid"] in sub_ids], "ours")
    report["speed"] = speed_check(5 if args.quick else 9)
    report["wall_s"] = time.perf_counter() - t_start
    print(json.dumps(report, indent=1, default=float))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(report, rows=rows, baseline_rows=base_rows), fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
