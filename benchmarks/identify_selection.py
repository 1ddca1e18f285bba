"""Benchmark of the structure choice (``auto``) on multisine tracking, and what the data can tell apart.

Pilots of every structure, drawn as in ``identify_structures.py`` (its RANGES and draw), in the
closed tracking loop of ``tests/identify/tracking.py`` (K/s element, 10 target sines on whole
periods of an 81.92 s window at 100 Hz, remnant white noise through 1/(0.2 s + 1) fed back
through the loop, carrying the stated share of the control variance).  Per case:

- time domain: every structure fitted by the default estimator (the fits of
  ``fit(structure="auto")``, taken through ``compare`` so that each row's noise-model order and
  nuisance count are at hand) and the choice of ``choose`` (lowest BIC, ties within WEAK_BIC to
  the structure with fewer parameters);
- frequency domain: ``fit_frf(structure="auto")`` on the measured FRF at the forcing bins;
- a right pick is the true structure or another name of its transfer function (``picked``);
- the search check: the true structure's fit reached the output-error cost of a refinement
  started at the truth (1e-6 relative);
- distinguishability, a priori and independent of the fit: for every competing structure S with
  no more parameters than the truth's and not a name of the same family, the noncentrality
  ``D_S = min_theta sum_k |H_true(w_k) - H_S(w_k; theta)|^2 / var_k`` over the forcing bins (the
  true response against S fitted to it, ``var_k = E|H_hat - H|^2`` the measured FRF's stated
  variance).  The real and imaginary parts each carry half of ``var_k``, so the likelihood-ratio
  statistic between S and the truth has noncentrality ``2 D_S``.  The case is *distinguishable*
  when every ``2 D_S`` reaches the noncentrality at which a 5 %-level likelihood-ratio test with
  ``max(k_true - k_S, 1)`` degrees of freedom rejects S with 95 % power (13.0 for one degree of
  freedom, 15.4 for two, 17.2 for three: D_S >= 6.5, 7.7, 8.6).  The rule does not depend on the
  selection criterion being evaluated.

    .venv/bin/python benchmarks/identify_selection.py --cases 2                # quick look
    .venv/bin/python benchmarks/identify_selection.py --cases 36 --seed 12 --json sel.json
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, least_squares
from scipy.stats import chi2, ncx2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from identify_structures import RANGES, SAME, cost_at_truth, draw, picked, tracking_recording
from pilotmodel._blas import limit_blas_threads
from pilotmodel.identify import FitSpec
from pilotmodel.identify.closed_loop import fit_closed_loop
from pilotmodel.identify.compare import compare
from pilotmodel.identify.fit import choose
from pilotmodel.identify.frf import FRF, fit_frf, measure_frf
from pilotmodel.model import STRUCTURE_NAMES, as_structure_model, get_structure


def power_noncentrality(df: int, level: float = 0.05, power: float = 0.95) -> float:
    """The noncentrality at which a ``level`` chi-square test with ``df`` degrees of freedom has ``power``."""
    crit = chi2.ppf(1 - level, df)
    return float(brentq(lambda lam: ncx2.sf(crit, df, lam) - power, 1e-6, 1e3))


LAMBDA = {df: power_noncentrality(df) for df in (1, 2, 3, 4)}


def competitors(name: str) -> list[str]:
    """Structures that could be chosen for a ``name`` pilot by parsimony: no more parameters,
    not a name of the same transfer-function family."""
    k = len(get_structure(name).names)
    same = SAME.get(name, {name})
    return [s for s in STRUCTURE_NAMES if s != name and s not in same and len(get_structure(s).names) <= k]


def distinguishability(truth: object, frf: FRF) -> dict[str, float]:
    """D_S for the competitors: S fitted to the TRUE response with the measured variance."""
    h = np.asarray(as_structure_model(truth).freqresp(frf.omega))
    clean = FRF(omega=frf.omega, H=h.astype(complex), var=frf.var, n_runs=1, bins=frf.bins)
    name = as_structure_model(truth).structure.name
    return {s: float(fit_frf(clean, structure=s).chi2) for s in competitors(name)}


def fd_chi2_at_truth(truth: object, frf: FRF, spec: FitSpec) -> float:
    """The frequency-domain cost of a refinement started at the truth (the FD search reference)."""
    sm = as_structure_model(truth)
    st = sm.structure
    names = st.names
    b = spec.for_structure(st.name).bounds
    lo = np.array([b[k][0] for k in names])
    hi = np.array([min(b[k][1], 5.0) if k == "tau" else b[k][1] for k in names])
    sig = np.sqrt(frf.var)

    def resid(x: np.ndarray) -> np.ndarray:
        r = (st.freqresp(dict(zip(names, map(float, x), strict=True)), frf.omega) - frf.H) / sig
        return np.concatenate([r.real, r.imag])

    x0 = np.clip(np.array([sm.values[k] for k in names]), lo, hi)
    sol = least_squares(resid, x0, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=400)
    return float(sol.fun @ sol.fun)


def told_apart(name: str, d: dict[str, float]) -> bool:
    k = len(get_structure(name).names)
    return all(2.0 * d[s] >= LAMBDA[max(k - len(get_structure(s).names), 1)] for s in competitors(name))


def one_case(task: tuple) -> dict:
    name, level, c, seed, with_two = task
    limit_blas_threads(1)
    rng = np.random.default_rng(seed)
    spec = FitSpec()
    truth = draw(name, rng)
    rec, _ = tracking_recording(truth, remnant=level, seed=int(rng.integers(1 << 30)))
    t0 = time.perf_counter()
    cmp = compare(rec, forcing="ft", spec=spec)
    t_td = time.perf_counter() - t0
    rows = []
    for r in cmp.rows:
        res = r.result
        ar = int(sum(res.noise.get("leftover_ar_order", [0])))
        k_s = len(res.names)
        rows.append({"structure": r.structure, "loglik": res.loglik, "bic": res.bic, "n_params": res.n_params,
                     "k_struct": k_s, "ar_order": ar, "n_nuisance": res.n_params - k_s - ar,
                     "n_eff": res.n_samples, "cost": res.cost, "params": res.values,
                     "repaired": any(w.startswith("refitted with") for w in res.warnings)})
    best = choose(cmp.rows)
    td = best.structure
    truth_row = next(r for r in cmp.rows if r.structure == name)
    ref = cost_at_truth(rec, truth, spec)
    frf = measure_frf(rec, forcing="ft")
    t0 = time.perf_counter()
    ff = fit_frf(frf, structure="auto")
    t_fd = time.perf_counter() - t0
    fd_rows = [{"structure": r["structure"], "bic": r["bic"], "chi2": r["chi2"], "params": r["params"],
                "k_struct": len(get_structure(r["structure"]).names)} for r in ff.comparison]
    d = distinguishability(truth, frf)
    fd_truth = next(r["chi2"] for r in ff.comparison if r["structure"] == name)
    fd_ref = fd_chi2_at_truth(truth, frf, spec)
    two = None
    if with_two or not picked(name, td, best.result.params):
        # what `pilotmodel fit --structure auto` runs on a recording with multisine forcing: the
        # input projected on the forcing bins first (no remnant fed back through the loop), then auto
        t0 = time.perf_counter()
        ts = fit_closed_loop(rec, spec.replace(structure="auto"), method="projection")
        two = {"structure": ts.structure, "ok": picked(name, ts.structure, ts.params),
               "seconds": time.perf_counter() - t0}
    return {"structure": name, "remnant": level, "case": c, "seed": seed, "two_stage": two,
            "truth": dict(as_structure_model(truth).values),
            "td": td, "td_ok": picked(name, td, best.result.params), "td_rows": rows,
            "fd": ff.structure, "fd_ok": picked(name, ff.structure, ff.params), "fd_rows": fd_rows,
            "truth_cost": truth_row.result.cost, "truth_start_cost": ref,
            "global": bool(truth_row.result.cost <= ref * (1 + 1e-6)),
            "fd_truth_chi2": fd_truth, "fd_truth_start_chi2": fd_ref,
            "fd_global": bool(fd_truth <= fd_ref * (1 + 1e-6) + 1e-9),
            "D": d, "distinguishable": told_apart(name, d), "t_td": t_td, "t_fd": t_fd}


def _frac(xs: list[bool]) -> str:
    return f"{sum(xs)}/{len(xs)}" if xs else "-"


def report(rows: list[dict], levels: list[float]) -> None:
    print("\nstructure  remnant  cases  TD auto  FD auto  distinguishable  TD auto (dist.)  FD auto (dist.)  "
          "true fit global (TD, FD)")
    for name in RANGES:
        for level in [*levels, None]:
            rr = [r for r in rows if r["structure"] == name and (level is None or r["remnant"] == level)]
            if not rr:
                continue
            dd = [r for r in rr if r["distinguishable"]]
            lab = "all" if level is None else f"{level:.1f}"
            print(f"{name:9s}  {lab:>7s}  {len(rr):5d}  {_frac([r['td_ok'] for r in rr]):>7s}  "
                  f"{_frac([r['fd_ok'] for r in rr]):>7s}  {_frac([r['distinguishable'] for r in rr]):>15s}  "
                  f"{_frac([r['td_ok'] for r in dd]):>15s}  {_frac([r['fd_ok'] for r in dd]):>15s}  "
                  f"{_frac([r['global'] for r in rr]):>7s} {_frac([r['fd_global'] for r in rr]):>7s}",
                  flush=True)
    print("\nmisses (TD: time domain, FD: frequency domain): the truth fit's search, competitors' D_S")
    for r in rows:
        if r["td_ok"] and r["fd_ok"]:
            continue
        comp = ", ".join(f"{s} {r['D'][s]:.1f}" for s in competitors(r["structure"]))
        tv = ", ".join(f"{k} {v:.3g}" for k, v in r["truth"].items())
        bt = {x["structure"]: x["bic"] for x in r["td_rows"]}
        bf = {x["structure"]: x["bic"] for x in r["fd_rows"]}
        two = r["two_stage"]
        ts = f"two-stage {two['structure']:9s}  " if two is not None else ""
        print(f"  {r['structure']:9s} {r['remnant']:.1f} #{r['case']:<3d} TD {r['td']:9s} "
              f"(dBIC {bt[r['td']] - bt[r['structure']]:+7.2f})  FD {r['fd']:9s} "
              f"(dBIC {bf[r['fd']] - bf[r['structure']]:+6.2f})  global {r['global']!s:5s}  "
              f"FD global {r['fd_global']!s:5s}  dist. {r['distinguishable']!s:5s}  {ts}D: {comp}  [{tv}]")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2, help="cases per structure (remnant levels in turn)")
    ap.add_argument("--seed", type=int, default=2027)
    ap.add_argument("--remnant", type=float, nargs="+", default=[0.1, 0.2, 0.3],
                    help="remnant shares of the control variance (at most 0.3)")
    ap.add_argument("--structures", nargs="+", default=list(RANGES), choices=list(RANGES))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--two-stage", action="store_true",
                    help="the two-stage (projection) auto on every case (default: on the time-domain misses)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if any(not 0.0 < x <= 0.3 for x in args.remnant):
        ap.error(f"--remnant: every level must be in (0, 0.3], got {args.remnant}")
    limit_blas_threads(1)
    rng = np.random.default_rng(args.seed)
    tasks = [(name, args.remnant[c % len(args.remnant)], c, int(rng.integers(1 << 31)), args.two_stage)
             for name in RANGES for c in range(args.cases)]
    tasks = [t for t in tasks if t[0] in args.structures]
    print("distinguishable when every competitor's D_S >= " + ", ".join(
        f"{v / 2:.2f} ({k} dof)" for k, v in LAMBDA.items()), flush=True)
    t_start = time.perf_counter()
    loads = [os.getloadavg()[0]]
    rows: list[dict] = []
    if args.workers > 1:
        import multiprocessing as mp
        with mp.get_context("fork").Pool(args.workers) as pool:
            it = pool.imap_unordered(one_case, tasks, chunksize=1)
            for row in it:
                rows.append(row)
    else:
        for i, task in enumerate(tasks):
            rows.append(one_case(task))
            if i % 10 == 9:
                loads.append(os.getloadavg()[0])
                print(f"  {i + 1}/{len(tasks)} cases, {time.perf_counter() - t_start:.0f} s, "
                      f"load {loads[-1]:.1f}", flush=True)
    loads.append(os.getloadavg()[0])
    rows.sort(key=lambda r: (list(RANGES).index(r["structure"]), r["case"]))
    report(rows, args.remnant)
    wall = time.perf_counter() - t_start
    n_ok = sum(r["td_ok"] for r in rows), sum(r["fd_ok"] for r in rows)
    dd = [r for r in rows if r["distinguishable"]]
    print(f"\nall: TD {n_ok[0]}/{len(rows)}, FD {n_ok[1]}/{len(rows)}; "
          f"distinguishable {len(dd)}/{len(rows)}: "
          f"TD {sum(r['td_ok'] for r in dd)}/{len(dd)}, FD {sum(r['fd_ok'] for r in dd)}/{len(dd)}")
    tw = [r for r in rows if r["two_stage"] is not None and not r["td_ok"]]
    if tw:
        print(f"two-stage (projection) auto on the {len(tw)} time-domain misses: right in "
              f"{sum(r['two_stage']['ok'] for r in tw)} (distinguishable: "
              f"{sum(r['two_stage']['ok'] for r in tw if r['distinguishable'])}/"
              f"{sum(r['distinguishable'] for r in tw)})")
    allt = [r for r in rows if r["two_stage"] is not None]
    if args.two_stage and allt:
        n_two = sum(r['two_stage']['ok'] for r in allt)
        print(f"two-stage (projection) auto on every case: {n_two}/{len(allt)}")
    print(f"{len(rows)} cases in {wall:.0f} s wall, {args.workers} worker(s); median TD (5 fits) "
          f"{np.median([r['t_td'] for r in rows]):.2f} s, "
          f"FD auto {np.median([r['t_fd'] for r in rows]):.2f} s; "
          f"load average {min(loads):.1f}-{max(loads):.1f}; seed {args.seed}")
    if args.json:
        summary = {"cases": len(rows), "wall_s": wall, "seed": args.seed, "remnant": args.remnant,
                   "loads": loads, "lambda": LAMBDA}
        Path(args.json).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
