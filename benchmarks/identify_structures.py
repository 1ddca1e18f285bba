"""Benchmark of the model structures on multisine tracking recordings (closed and open loop).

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

Open-loop cases (``--open``): the same pilots driven by the loop's noise-free error signal, the
remnant added to the output only (not fed back): the clean case for the sandwich intervals.
Cases run in a pool of ``--workers`` processes; the ``compare`` timing runs alone before them.

    .venv/bin/python benchmarks/identify_structures.py --cases 2            # quick look
    .venv/bin/python benchmarks/identify_structures.py --cases 200 --open 60 --auto-every 3 --peers 2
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
from pilotmodel.model import as_structure_model, get_structure

RANGES = {
    "precision": {"K": (1.0, 2.5), "TL": (0.3, 0.7), "TI": (0.7, 3.0), "omega_nm": (7, 15),
                  "zeta_nm": (0.1, 0.5), "tau": (0.15, 0.35)},
    "gain-nm": {"K": (1.0, 3.0), "omega_nm": (7, 15), "zeta_nm": (0.1, 0.5), "tau": (0.15, 0.35)},
    "lead-nm": {"K": (0.8, 2.0), "TL": (0.2, 0.6), "omega_nm": (7, 15), "zeta_nm": (0.1, 0.5),
                "tau": (0.15, 0.35)},
    "paper": {"K": (1.0, 3.0), "T1": (0.3, 1.5), "T2": (0.05, 0.2), "T3": (0.1, 0.8), "tau": (0.15, 0.35)},
    "coeffs": {"K": (1.0, 2.0), "TL": (0.1, 0.5), "omega0": (3.0, 12.0), "zeta": (0.3, 1.5),
               "tau": (0.15, 0.35)},
}
#: Every structure's ranges (``--structures`` narrows RANGES, not what can be drawn).
ALL_RANGES = dict(RANGES)
GENERIC = {"precision": {"K": 1.0, "TL": 1.0, "TI": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.1},
           "gain-nm": {"K": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.1},
           "lead-nm": {"K": 1.0, "TL": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.1},
           "paper": {"K": 1.0, "T1": 1.0, "T2": 0.1, "T3": 0.5, "tau": 0.1},
           "coeffs": {"A1": 2.0, "A2": 25.0, "A3": 5.0, "A4": 25.0, "tau": 0.1}}
#: One transfer-function family under several names: lead-nm is coeffs with complex poles (and,
#: with zeta_nm >= 1, the paper's two real lags and a lead); paper is coeffs with real poles.
SAME = {"lead-nm": {"lead-nm", "coeffs"}, "coeffs": {"lead-nm", "coeffs", "paper"},
        "paper": {"paper", "coeffs", "lead-nm"}}


def draw(name: str, rng: np.random.Generator) -> object:
    vals = {k: float(rng.uniform(*r)) for k, r in ALL_RANGES[name].items()}
    if name == "coeffs":   # drawn as gain, lead, pole frequency and damping
        w0, z, K, TL = vals.pop("omega0"), vals.pop("zeta"), vals.pop("K"), vals.pop("TL")
        vals.update(A1=2 * z * w0, A2=w0 * w0, A3=K * TL * w0 * w0, A4=K * w0 * w0)
    return get_structure(name).model(vals).to_pilot()


def picked(name: str, st: str, model: object) -> bool:
    """``auto`` chose the true structure (or another name of the same transfer function: lead-nm
    with real poles for a paper pilot, and so on; see SAME)."""
    if st == name:
        return True
    if st not in SAME.get(name, {name}):
        return False
    if name == "paper" and st == "lead-nm":   # only with real poles
        return bool(as_structure_model(model).values["zeta_nm"] >= 1.0)
    return True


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


def lsim_peer(rec, name: str, max_nfev: int = 300) -> tuple[dict[str, float], float, float]:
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
    sol = least_squares(resid, x0, bounds=(lo, hi), max_nfev=max_nfev)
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


#: Remnant levels of the run (set by main; the closed-loop comparison subset is sized from it).
RANGES_LEVELS: list[float] = [0.1, 0.3, 0.5]
COMPARISON = [2]


def _cl_row(res, tv: dict, seconds: float) -> dict:
    cover = {k: bool(res.ci95[k][0] <= tv[k] <= res.ci95[k][1]) for k in res.names}
    return {"method": res.method.split(";")[0], "est": res.values, "std": dict(res.std),
            "ci95": {k: list(v) for k, v in res.ci95.items()}, "cover": cover, "t_fit": seconds}


def one_case(task: tuple) -> dict:
    """One case: (kind, structure, remnant, case, seed, with auto, with peers)."""
    kind, name, level, c, seed, with_auto, with_peers = task
    limit_blas_threads(1)
    rng = np.random.default_rng(seed)
    spec = FitSpec()
    truth = draw(name, rng)
    rec, h_true = tracking_recording(truth, remnant=level, seed=int(rng.integers(1 << 30)),
                                     open_loop=kind == "open")
    t0 = time.perf_counter()
    res = fit(rec, spec, structure=name)
    t_fit = time.perf_counter() - t0
    ref = cost_at_truth(rec, truth, spec)
    tv = as_structure_model(truth).values
    cover = {k: bool(res.ci95[k][0] <= tv[k] <= res.ci95[k][1]) for k in res.names}
    frf = measure_frf(rec, forcing="ft")
    z = (np.abs(frf.H - h_true) ** 2 / frf.var).tolist()
    # the FRF's own stated 95 % circle (F-based for an estimated variance)
    r95 = getattr(frf, "circle95", np.sqrt(-math.log(0.05) * frf.var))
    frf_in = (np.abs(frf.H - h_true) <= r95).tolist()
    row = {"kind": kind, "structure": name, "remnant": level, "case": c, "truth": dict(tv), "est": res.values,
           "std": dict(res.std), "ci95": {k: list(v) for k, v in res.ci95.items()},
           "global": bool(res.cost <= ref * (1 + 1e-6)), "cost": res.cost, "cost_truth_start": ref,
           "cover": cover, "t_fit": t_fit, "frf_z": z, "frf_in": frf_in,
           "median_db": median_error_db(frf, res.params)}
    if kind == "closed":
        # what `pilotmodel fit` runs on this recording (it carries the forcing column 'ft'); its
        # global optimum checked on the stage-2 recording it fits (the projected input)
        from pilotmodel.identify.closed_loop import fit_closed_loop, fit_recordings, projected_input
        t0 = time.perf_counter()
        cl = fit_recordings(rec, spec.replace(structure=name))
        t_cl = time.perf_counter() - t0
        row["cl"] = _cl_row(cl, tv, t_cl)
        stage = rec.replace(u=projected_input(rec, ["ft"]))
        row["cl"]["global"] = None
        if cl.method.startswith("two-stage (projection)"):
            # the stage-2 search (its cost against the truth-start's) and the line fit (its
            # criterion against a refinement from the truth with the same weights)
            s2 = float(cl.noise.get("stage2_cost", cl.cost))
            ok = s2 <= cost_at_truth(stage, truth, spec) * (1 + 1e-6)
            if "line_criterion" in cl.noise:
                from pilotmodel.identify.closed_loop import indirect_line_fit
                _, _, crit_t = indirect_line_fit([rec], [("ft",)], name, dict(tv),
                                                 weights_at=dict(cl.noise["stage2_values"]),
                                                 search=False)
                ok = ok and cl.noise["line_criterion"] <= crit_t * (1 + 1e-6)
            row["cl"]["global"] = bool(ok)
        if with_peers or c < COMPARISON[0] * len(RANGES_LEVELS):   # the other method, on a subset
            other = "pem" if cl.method.startswith("two-stage") else "projection"
            t0 = time.perf_counter()
            alt = fit_closed_loop(rec, spec.replace(structure=name), method=other)
            row["cl_" + other] = _cl_row(alt, tv, time.perf_counter() - t0)
    if with_auto:
        t0 = time.perf_counter()
        auto = fit(rec, spec, structure="auto")
        row["auto"] = auto.structure
        row["auto_ok"] = picked(name, auto.structure, auto.params)
        row["t_auto"] = time.perf_counter() - t0
        from pilotmodel.identify.frf import fit_frf
        ff = fit_frf(frf, structure="auto")
        row["fd_auto"] = ff.structure
        row["fd_auto_ok"] = picked(name, ff.structure, ff.params)
    if with_peers:
        est, cost, sec = lsim_peer(rec, name)
        row["lsim"] = {"est": est, "cost": cost, "seconds": sec, "ok": bool(cost <= res.cost * (1 + 1e-3)),
                       "rel_err": {k: abs(est[k] - tv[k]) / abs(tv[k]) for k in est}}
        fe, _ = frequency_peer(frf, name, rng)
        row["fd5"] = {"est": fe, "rel_err": {k: abs(fe[k] - tv[k]) / abs(tv[k]) for k in fe},
                      "median_db": median_error_db(frf, get_structure(name).model(fe))}
    return row


def _pct(xs: list[bool]) -> str:
    return f"{100 * np.mean(xs):5.1f} %" if xs else "  –  "


def report(rows: list[dict], levels: list[float], kinds: list[str]) -> None:
    for kind in kinds:
        print(f"\n{kind}-loop cases")
        print("structure  remnant  cases  global     coverage  auto-TD   auto-FD   FRF z-mean  FRF in 95 %  "
              "median fit s")
        for name in RANGES:
            for level in [*levels, None]:
                rr = [r for r in rows if r["kind"] == kind and r["structure"] == name
                      and (level is None or r["remnant"] == level)]
                if not rr:
                    continue
                cov = [v for r in rr for v in r["cover"].values()]
                z = np.concatenate([r["frf_z"] for r in rr])
                zin = np.concatenate([r.get("frf_in", np.asarray(r["frf_z"]) <= -math.log(0.05)) for r in rr])
                auto = [r["auto_ok"] for r in rr if "auto_ok" in r]
                fda = [r["fd_auto_ok"] for r in rr if "fd_auto_ok" in r]
                lab = "all" if level is None else f"{level:.1f}"
                print(f"{name:9s}  {lab:>7s}  {len(rr):5d}  {sum(r['global'] for r in rr):4d}/{len(rr):<4d} "
                      f"{_pct(cov)}  {(f'{sum(auto)}/{len(auto)}' if auto else '-'):>8s}  "
                      f"{(f'{sum(fda)}/{len(fda)}' if fda else '-'):>8s}  {z.mean():9.2f}  "
                      f"{100 * np.mean(zin):9.1f} %  "
                      f"{np.median([r['t_fit'] for r in rr]):8.2f}")
        for name in RANGES:
            rr = [r for r in rows if r["kind"] == kind and r["structure"] == name]
            if rr:
                per = {k: _pct([r["cover"][k] for r in rr]) for k in rr[0]["cover"]}
                print(f"  coverage per parameter, {name}: " + ", ".join(f"{k} {v}" for k, v in per.items()))
        if kind == "closed":
            closed_estimators(rows, levels)
    print("\nglobal optimum (final cost <= the truth-start refinement's, 1e-6 relative), per structure:")
    for name in RANGES:
        mine = [r for r in rows if r["structure"] == name]
        direct = [r["global"] for r in mine if r["kind"] == "closed"]
        stage2 = [r["cl"]["global"] for r in mine if r.get("cl", {}).get("global") is not None]
        opened = [r["global"] for r in mine if r["kind"] == "open"]
        parts = [f"{lab} {sum(gs)}/{len(gs)}" for lab, gs in (("closed loop, direct fit", direct),
                                                              ("closed loop, projection's stage 2", stage2),
                                                              ("open loop", opened)) if gs]
        allg = direct + stage2 + opened
        if allg:
            print(f"  {name}: " + "; ".join(parts) + f"; all {sum(allg)}/{len(allg)} "
                  f"({100 * np.mean(allg):.1f} %)")


def _bias(rr: list[dict], key: str, k: str) -> float:
    """Median signed error of parameter k, % of the truth."""
    return float(np.median([100 * (r[key]["est"][k] - r["truth"][k]) / abs(r["truth"][k]) for r in rr]))


def closed_loop_table(rows: list[dict], levels: list[float], key: str, title: str) -> None:
    rows = [r for r in rows if r["kind"] == "closed" and key in r]
    if not rows:
        return
    meth = sorted({r[key]["method"] for r in rows})
    print(f"\nclosed loop, {title} ({', '.join(meth)})")
    print("structure  remnant  cases  global     coverage  median fit s  direct fit's coverage, same cases")
    for name in RANGES:
        for level in [*levels, None]:
            rr = [r for r in rows if r["structure"] == name and (level is None or r["remnant"] == level)]
            if not rr:
                continue
            cov = [v for r in rr for v in r[key]["cover"].values()]
            dcov = [v for r in rr for v in r["cover"].values()]
            g = [r[key]["global"] for r in rr if r[key].get("global") is not None]
            lab = "all" if level is None else f"{level:.1f}"
            gs = f"{sum(g):4d}/{len(g):<4d}" if g else "   –     "
            print(f"{name:9s}  {lab:>7s}  {len(rr):5d}  {gs} {_pct(cov)}  "
                  f"{np.median([r[key]['t_fit'] for r in rr]):8.2f}      {_pct(dcov)}")
    for name in RANGES:
        rr = [r for r in rows if r["structure"] == name]
        if rr:
            ks = list(rr[0][key]["cover"])
            cv = ", ".join(f"{k} {_pct([r[key]['cover'][k] for r in rr])}" for k in ks)
            print(f"  {name}: coverage " + cv
                  + "; median signed error " + ", ".join(f"{k} {_bias(rr, key, k):+.1f} %" for k in ks)
                  + " (direct fit: " + ", ".join(f"{k} {_bias(rr, 'est_row', k):+.1f} %" for k in ks) + ")")


def closed_estimators(rows: list[dict], levels: list[float]) -> None:
    for r in rows:
        r["est_row"] = {"est": r["est"]}
    closed_loop_table(rows, levels, "cl", "what `pilotmodel fit` runs (the recording carries 'ft')")
    closed_loop_table(rows, levels, "cl_pem", "the direct prediction-error fit, on a subset")
    closed_loop_table(rows, levels, "cl_projection", "the two-stage projection, on a subset")
    for r in rows:
        r.pop("est_row", None)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=3, help="closed-loop cases per structure (levels in turn)")
    ap.add_argument("--open", type=int, default=0, help="open-loop cases per structure (levels in turn)")
    ap.add_argument("--levels", type=float, nargs="+", default=[0.1, 0.3, 0.5])
    ap.add_argument("--auto-every", type=int, default=1, help="auto on every k-th closed-loop case (0: none)")
    ap.add_argument("--peers", type=int, default=1, help="closed-loop cases per structure that run the peers")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--structures", nargs="+", default=list(RANGES))
    ap.add_argument("--json", default=None)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--compare-repeat", type=int, default=3)
    ap.add_argument("--comparison-cases", type=int, default=2,
                    help="closed-loop cases per structure and level that also run the other method")
    ap.add_argument("--frequency-only", action="store_true",
                    help="only the frequency-domain selection: fit_frf(structure='auto') on the measured FRF")
    ap.add_argument("--report-json", default=None, metavar="FILE",
                    help="print the tables of a run's JSON (complete or partial) and stop")
    args = ap.parse_args()
    RANGES_LEVELS[:] = args.levels
    if args.report_json:
        rows = json.loads(Path(args.report_json).read_text())["rows"]
        report(rows, args.levels, [k for k in ("closed", "open") if any(r["kind"] == k for r in rows)])
        return 0
    COMPARISON[0] = args.comparison_cases
    limit_blas_threads(1)
    rng = np.random.default_rng(args.seed)
    if args.frequency_only:
        return frequency_selection(args, rng)
    for k in [k for k in list(RANGES) if k not in args.structures]:
        del RANGES[k]
    t_start = time.perf_counter()
    # timing first, alone: compare of all structures on one 81.92 s, 100 Hz recording, in-process
    rec, _ = tracking_recording(draw("precision", np.random.default_rng(7)), remnant=0.2, seed=7)
    if args.compare_repeat:
        compare(rec, forcing="ft")                   # warm-up (imports, caches)
    t_cmp, c_cmp = [math.nan], [math.nan]
    if args.compare_repeat:
        t_cmp, c_cmp = [], []
    chosen, t_peer = None, math.nan
    for _ in range(args.compare_repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        cmp = compare(rec, forcing="ft")
        t_cmp.append(time.perf_counter() - t0)
        c_cmp.append(time.process_time() - c0)
        chosen = cmp.chosen
    load_cmp = os.getloadavg()[0]
    if args.compare_repeat:
        t0 = time.perf_counter()
        lsim_peer(rec, "precision")
        t_peer = time.perf_counter() - t0
        runs = ", ".join(f"{t:.2f}" for t in t_cmp)
        print(f"compare of {len(cmp.rows)} structures on one 8192-sample recording: best {min(t_cmp):.2f} s "
              f"wall (runs {runs}; CPU {min(c_cmp):.2f} s), chose {chosen}; one "
              f"least_squares+lsim precision fit {t_peer:.2f} s; load {load_cmp:.1f}", flush=True)
    tasks = []
    for kind, n in (("closed", args.cases), ("open", args.open)):
        for name in RANGES:
            for c in range(n):
                level = args.levels[c % len(args.levels)]
                with_auto = (kind == "closed" and level <= 0.3 + 1e-9 and args.auto_every > 0
                             and (c // len(args.levels)) % args.auto_every == 0)
                with_peers = kind == "closed" and c < args.peers * len(args.levels) and level == 0.3
                tasks.append((kind, name, level, c, int(rng.integers(1 << 31)), with_auto, with_peers))
    # interleaved (each case has its own seed): a run stopped early still has every structure
    tasks = [tasks[i] for i in np.random.default_rng(args.seed + 1).permutation(len(tasks))]
    import multiprocessing as mp
    rows = []
    loads = []
    with mp.get_context("fork").Pool(args.workers) as pool:
        for i, row in enumerate(pool.imap_unordered(one_case, tasks, chunksize=1)):
            rows.append(row)
            if i % 50 == 0:
                loads.append(os.getloadavg()[0])
                print(f"  {i + 1}/{len(tasks)} cases, {time.perf_counter() - t_start:.0f} s, "
                      f"load {loads[-1]:.1f}", flush=True)
                if args.json:       # what is done so far (read back with --report-json)
                    Path(args.json).write_text(json.dumps({"summary": {"partial": True, "loads": loads},
                                                           "rows": rows}, default=float))
    loads.append(os.getloadavg()[0])
    report(rows, args.levels, [k for k, n in (("closed", args.cases), ("open", args.open)) if n])
    peers = [r for r in rows if "lsim" in r]
    if peers:
        print(f"\npeers on {len(peers)} closed-loop cases (30 % remnant): least_squares+lsim from a generic "
              f"start reached our cost (0.1 %) in {sum(r['lsim']['ok'] for r in peers)}/{len(peers)}; "
              f"median time {np.median([r['lsim']['seconds'] for r in peers]):.2f} s against our "
              f"{np.median([r['t_fit'] for r in peers]):.2f} s")
        ours_db = np.median([r["median_db"] for r in peers])
        fd_db = np.median([r["fd5"]["median_db"] for r in peers])
        fd_err = np.median([max(r["fd5"]["rel_err"].values()) for r in peers]) * 100
        our_err = np.median([max(abs(r["est"][k] - r["truth"][k]) / abs(r["truth"][k]) for k in r["truth"])
                             for r in peers]) * 100
        print(f"frequency-domain Nelder-Mead from five starts: median |dH| {fd_db:.2f} dB (ours, time "
              f"domain: {ours_db:.2f} dB); its worst parameter error median {fd_err:.1f} % "
              f"(ours {our_err:.1f} %)")
    wall = time.perf_counter() - t_start
    print(f"\n{len(rows)} cases in {wall:.0f} s wall with {args.workers} workers; load average during the "
          f"run {min(loads):.1f}-{max(loads):.1f}")
    if args.json:
        summary = {"cases": len(rows), "wall_s": wall, "compare_s": t_cmp, "compare_cpu_s": c_cmp,
                   "compare_chosen": chosen, "lsim_peer_precision_s": t_peer, "load_compare": load_cmp,
                   "loads": loads}
        Path(args.json).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
