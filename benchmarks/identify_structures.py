"""Benchmark of the model structures on closed-loop multisine tracking recordings.

Pilots of every structure in a compensatory tracking loop with a K/s controlled element
(``e = ft - y``, ``y = Hc u``, ``u = Hp e + n``): 10 target sines on whole periods of an 81.92 s
window at 100 Hz (8192 samples), remnant (white noise through 1/(0.2 s + 1), fed back through the
loop) carrying 10-50 % of the control variance.  Pilots drawn per structure:

- precision: K 1-2.5, TL 0.3-0.7 s, TI 0.7-3 s, omega_nm 7-15 rad/s, zeta_nm 0.1-0.5, tau 0.15-0.35 s
- gain-nm:   K 1-3, omega_nm 7-15, zeta_nm 0.1-0.5, tau 0.15-0.35
- lead-nm:   K 0.8-2, TL 0.2-0.6, omega_nm 7-15, zeta_nm 0.1-0.5, tau 0.15-0.35
- paper:     K 1-3, T1 0.3-1.5 s, T2 0.05-0.2 s, T3 0.1-0.8 s, tau 0.15-0.35

Per case: the fit of the true structure (default estimator: output error, sandwich intervals):
global optimum found (final cost <= that of a refinement started at the truth, 1e-6 relative),
95 % coverage of every parameter; ``auto`` (at <= 30 % remnant) picks the true structure
(lead-nm and coeffs are the same transfer functions: either counts); the measured frequency
response's error against the true H within its stated std (|dH|^2/var, 95 % circle).  Peers in
the same run, on a subset: ``scipy.optimize.least_squares`` + ``scipy.signal.lsim`` (input delayed
by interpolation) of the true structure from one generic start, and a frequency-domain local fit
(Nelder-Mead on the complex error, as course material does) from five starts.  Time: ``compare``
of all five structures on one recording, in-process.

    .venv/bin/python benchmarks/identify_structures.py            # 3 cases per structure and level
    .venv/bin/python benchmarks/identify_structures.py --cases 10
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize
from scipy.signal import lsim

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "identify"))
from tracking import tracking_recording

from pilotmodel._blas import limit_blas_threads
from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify._general import _Problem, _refine
from pilotmodel.identify._prep import prepare
from pilotmodel.identify.compare import compare
from pilotmodel.identify.frf import measure_frf, median_error_db
from pilotmodel.model import get_structure

RANGES = {
    "precision": {"K": (1.0, 2.5), "TL": (0.3, 0.7), "TI": (0.7, 3.0), "omega_nm": (7, 15),
                  "zeta_nm": (0.1, 0.5), "tau": (0.15, 0.35)},
    "gain-nm": {"K": (1.0, 3.0), "omega_nm": (7, 15), "zeta_nm": (0.1, 0.5), "tau": (0.15, 0.35)},
    "lead-nm": {"K": (0.8, 2.0), "TL": (0.2, 0.6), "omega_nm": (7, 15), "zeta_nm": (0.1, 0.5),
                "tau": (0.15, 0.35)},
    "paper": {"K": (1.0, 3.0), "T1": (0.3, 1.5), "T2": (0.05, 0.2), "T3": (0.1, 0.8), "tau": (0.15, 0.35)},
}
GENERIC = {"precision": {"K": 1.0, "TL": 1.0, "TI": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.1},
           "gain-nm": {"K": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.1},
           "lead-nm": {"K": 1.0, "TL": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.1},
           "paper": {"K": 1.0, "T1": 1.0, "T2": 0.1, "T3": 0.5, "tau": 0.1}}
SAME = {"lead-nm": {"lead-nm", "coeffs"}, "coeffs": {"lead-nm", "coeffs"}}


def draw(name: str, rng: np.random.Generator) -> object:
    vals = {k: float(rng.uniform(*r)) for k, r in RANGES[name].items()}
    return get_structure(name).model(vals).to_pilot()


def cost_at_truth(rec, model, spec: FitSpec) -> float:
    """Output-error cost of a refinement started at the truth (the globality reference)."""
    from pilotmodel.model import as_structure_model
    sm = as_structure_model(model)
    st = sm.structure
    p = prepare(rec, offsets=True, estimate_initial=True)
    bounds = {k: b for k, b in spec.for_structure(st.name).bounds.items()}
    bounds["tau"] = (bounds["tau"][0], min(bounds["tau"][1], 0.9 * rec.duration))
    free = st.names
    lo = np.array([bounds[k][0] for k in free])
    hi = np.array([bounds[k][1] for k in free])
    prob = _Problem([p], st, free, {}, None)
    x0 = np.array([sm.values[k] for k in free])
    _, cost, *_ = _refine(prob, x0, lo, hi)
    return cost


def lsim_peer(rec, name: str) -> tuple[dict[str, float], float, float]:
    """least_squares + lsim from the generic start: (estimates, output-error cost, seconds)."""
    st = get_structure(name)
    names = st.names
    t, e, u = rec.t, rec.u, rec.y
    x0 = np.array([GENERIC[name][k] for k in names] + [0.0])

    def resid(x: np.ndarray) -> np.ndarray:
        v = dict(zip(names, x[:-1], strict=True))
        try:
            num, den = st.tf(v)
            ed = np.interp(t - v["tau"], t, e, left=0.0)
            _, y, _ = lsim((num, den), ed, t)
        except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
            return np.full(t.size, 1e6)
        return np.nan_to_num(y + x[-1] - u, nan=1e6, posinf=1e6, neginf=-1e6)

    lo = [(-np.inf if k == "K" else 1e-3) for k in names] + [-np.inf]
    hi = [(1.5 if k == "tau" else np.inf) for k in names] + [np.inf]
    lo[names.index("tau")] = 0.0
    t0 = time.perf_counter()
    sol = least_squares(resid, x0, bounds=(lo, hi), max_nfev=300)
    sec = time.perf_counter() - t0
    r = sol.fun
    return dict(zip(names, map(float, sol.x[:-1]), strict=True)), float(r @ r), sec


def frequency_peer(frf, name: str, rng: np.random.Generator) -> tuple[dict[str, float], float]:
    """Nelder-Mead on sum |H_hat - H(theta)|^2 from five starts (the generic one and four jittered)."""
    st = get_structure(name)
    names = st.names
    best = (math.inf, None)
    for i in range(5):
        x0 = np.array([GENERIC[name][k] * (1.0 if i == 0 else rng.uniform(0.5, 2.0)) for k in names])

        def J(x: np.ndarray) -> float:
            if np.any(x[1:] < 0) or x[names.index("tau")] < 0:
                return 1e6
            try:
                h = st.freqresp(dict(zip(names, x, strict=True)), frf.omega)
            except (ValueError, ZeroDivisionError):
                return 1e6
            return float(np.sum(np.abs(frf.H - h) ** 2))

        sol = minimize(J, x0, method="Nelder-Mead", options={"maxiter": 4000, "xatol": 1e-6, "fatol": 1e-10})
        if sol.fun < best[0]:
            best = (float(sol.fun), sol.x)
    return dict(zip(names, map(float, best[1]), strict=True)), best[0]


def frequency_selection(args: argparse.Namespace, rng: np.random.Generator) -> int:
    """``auto`` in the frequency domain: the structure chosen from the measured FRF (forcing bins:
    no closed-loop bias), per structure and remnant level."""
    from pilotmodel.identify.frf import fit_frf
    print("structure  remnant  cases  FD auto picks the true structure  median |dH| dB  median s")
    for name in RANGES:
        for level in args.levels:
            ok, dbs, secs = 0, [], []
            for _ in range(args.cases):
                truth = draw(name, rng)
                rec, _ = tracking_recording(truth, remnant=level, seed=int(rng.integers(1 << 30)))
                frf = measure_frf(rec, forcing="ft")
                t0 = time.perf_counter()
                ff = fit_frf(frf, structure="auto")
                secs.append(time.perf_counter() - t0)
                ok += ff.structure in SAME.get(name, {name})
                dbs.append(ff.median_db)
            print(f"{name:9s}  {level:6.1f}  {args.cases:5d}  {ok:3d}/{args.cases:<3d}  "
                  f"{np.median(dbs):14.2f}  {np.median(secs):8.2f}", flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=3, help="cases per structure and remnant level")
    ap.add_argument("--levels", type=float, nargs="+", default=[0.1, 0.3, 0.5])
    ap.add_argument("--peer-cases", type=int, default=1, help="cases per cell that also run the peers")
    ap.add_argument("--json", default=None)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--frequency-only", action="store_true",
                    help="only the frequency-domain selection: fit_frf(structure='auto') on the measured FRF")
    args = ap.parse_args()
    limit_blas_threads(1)
    rng = np.random.default_rng(args.seed)
    if args.frequency_only:
        return frequency_selection(args, rng)
    spec = FitSpec()
    rows = []
    t_start = time.perf_counter()
    for name in RANGES:
        for level in args.levels:
            for c in range(args.cases):
                truth = draw(name, rng)
                rec, h_true = tracking_recording(truth, remnant=level, seed=int(rng.integers(1 << 30)))
                t0 = time.perf_counter()
                res = fit(rec, spec, structure=name)
                t_fit = time.perf_counter() - t0
                ref = cost_at_truth(rec, truth, spec)
                from pilotmodel.model import as_structure_model
                tv = as_structure_model(truth).values
                cover = {k: res.ci95[k][0] <= tv[k] <= res.ci95[k][1] for k in res.names}
                frf = measure_frf(rec, forcing="ft")
                z = (np.abs(frf.H - h_true) ** 2 / frf.var).tolist()
                row = {"structure": name, "remnant": level, "case": c, "truth": dict(tv),
                       "est": res.values, "global": bool(res.cost <= ref * (1 + 1e-6)), "cost": res.cost,
                       "cost_truth_start": ref, "cover": cover, "t_fit": t_fit, "frf_z": z,
                       "median_db": median_error_db(frf, res.params)}
                if level <= 0.3 + 1e-9:
                    t0 = time.perf_counter()
                    auto = fit(rec, spec, structure="auto")
                    row["auto"] = auto.structure
                    row["auto_ok"] = auto.structure in SAME.get(name, {name})
                    row["t_auto"] = time.perf_counter() - t0
                if c < args.peer_cases:
                    est, cost, sec = lsim_peer(rec, name)
                    row["lsim"] = {"est": est, "cost": cost, "seconds": sec,
                                   "ok": bool(cost <= res.cost * (1 + 1e-3)),
                                   "rel_err": {k: abs(est[k] - tv[k]) / abs(tv[k]) for k in est}}
                    fe, _ = frequency_peer(frf, name, rng)
                    row["fd5"] = {"est": fe, "rel_err": {k: abs(fe[k] - tv[k]) / abs(tv[k]) for k in fe},
                                  "median_db": median_error_db(frf, get_structure(name).model(fe))}
                rows.append(row)
                print(f"{name:9s} remnant {level:.1f} case {c}: global {row['global']} cover "
                      f"{sum(cover.values())}/{len(cover)} auto {row.get('auto', '-')} fit {t_fit:.1f} s",
                      flush=True)
    # timing: compare of all structures on one 81.92 s, 100 Hz recording
    rec, _ = tracking_recording(draw("precision", rng), remnant=0.2, seed=7)
    t0 = time.perf_counter()
    cmp = compare(rec, forcing="ft")
    t_cmp = time.perf_counter() - t0
    t0 = time.perf_counter()
    lsim_peer(rec, "precision")
    t_peer = time.perf_counter() - t0
    summary = {"cases": len(rows), "wall_s": time.perf_counter() - t_start, "compare_s": t_cmp,
               "compare_chosen": cmp.chosen, "lsim_peer_precision_s": t_peer, "load": os.getloadavg()[0]}
    print("\nstructure  remnant  cases  global  coverage  auto-ok  FRF z-mean  FRF in 95 %  median fit s")
    for name in RANGES:
        for level in args.levels:
            rr = [r for r in rows if r["structure"] == name and r["remnant"] == level]
            cov = [v for r in rr for v in r["cover"].values()]
            z = np.concatenate([r["frf_z"] for r in rr])
            auto = [r["auto_ok"] for r in rr if "auto_ok" in r]
            print(f"{name:9s}  {level:6.1f}  {len(rr):5d}  {sum(r['global'] for r in rr):3d}/{len(rr):<3d} "
                  f"{100 * np.mean(cov):7.1f} %  {(f'{sum(auto)}/{len(auto)}' if auto else '-'):>7s}  "
                  f"{z.mean():9.2f}  {100 * np.mean(z <= -math.log(0.05)):9.1f} %  "
                  f"{np.median([r['t_fit'] for r in rr]):8.2f}")
    peers = [r for r in rows if "lsim" in r]
    print(f"\npeers on {len(peers)} cases: least_squares+lsim from a generic start reached our cost (0.1 %) "
          f"in {sum(r['lsim']['ok'] for r in peers)}/{len(peers)}; median time "
          f"{np.median([r['lsim']['seconds'] for r in peers]):.2f} s against our "
          f"{np.median([r['t_fit'] for r in peers]):.2f} s")
    ours_db = np.median([r["median_db"] for r in peers])
    fd_db = np.median([r["fd5"]["median_db"] for r in peers])
    fd_err = np.median([max(r["fd5"]["rel_err"].values()) for r in peers]) * 100
    our_err = np.median([max(abs(r["est"][k] - r["truth"][k]) / abs(r["truth"][k]) for k in r["truth"])
                         for r in peers]) * 100
    print(f"frequency-domain Nelder-Mead from five starts: median |dH| {fd_db:.2f} dB (ours, time domain: "
          f"{ours_db:.2f} dB); its worst parameter error median {fd_err:.1f} % (ours {our_err:.1f} %)")
    print(f"compare of 5 structures on one 8192-sample recording: {t_cmp:.2f} s in-process (chose "
          f"{cmp.chosen}); one least_squares+lsim precision fit: {t_peer:.2f} s; load {summary['load']:.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
