"""Benchmark of fits of windows cut from a running multisine (``initial="window"`` against "estimate").

A lab recording is usually a window cut from a running experiment: the multisine has run for a
while (the run-in) when the record starts, so the output over the first delay is driven by input
from before t0.  ``FitSpec(initial="estimate")`` (the default) takes the input as held at u[0]
before the record; ``initial="window"`` assumes nothing about it and leaves the first
``M = ceil(tau_max / dt)`` output samples out of the criterion (the state at t0 free).

Pilots of the chosen structures (default gain-nm, lead-nm, precision; paper and coeffs on
request), drawn with ``identify_structures.draw`` (its RANGES), in OPEN loop: the input is a
multisine on integer periods of the window, simulated exactly (``pilotmodel.simulate``) from rest
at t = 0 through the run-in, and the window cut out.  Two kinds of window:

- ``short``: 10.24 s at 50 Hz after a 5.12 s run-in; seven equal sines on periods
  1, 3, 7, 13, 23, 37, 53 of the window (0.6 to 32.5 rad/s), as in the finding that started this;
- ``lab``: 81.92 s at 100 Hz after one whole period (81.92 s) of run-in; the ten sines of the
  tracking recordings (``tests/identify/tracking.py`` BINS, 0.38 to 18 rad/s, amplitudes
  1/(1 + w/3)).

The input has unit RMS over the window.  Remnant: white noise through 1/(0.2 s + 1), run from
t = 0 (stationary in the window), added to the output, scaled so that it carries ``level`` of the
measured output's variance over the window.

Per case and per initial mode (estimate, window), the true structure's fit (default estimator,
``FitSpec(structure=...)``): the signed error of every parameter, whether its ``ci95`` holds the
truth, the output-error VAF over the samples after M (both modes scored on the same samples),
the noise floor's VAF there (what the true model reaches) and the model's VAF against the
noise-free output there, the residual RMS over the first 0.5 s against that after M, CPU seconds
of the fit (``time.process_time``, one BLAS thread), and ``n_samples``; the search check (the
fit's cost against a local refinement started at the truth, 1e-6 relative, on the same
criterion); and ``fit(structure="auto")``'s pick (right: the true structure or another name of
its transfer function, ``identify_structures.picked``), with the BIC by which the true structure
lost when it lost.  A structure a mode refuses (ParameterError) is reported as refused and the
run goes on.  Peer on a subset (``--peers``): ``identify_structures.lsim_peer``, a plain
``scipy.optimize.least_squares`` + ``scipy.signal.lsim`` fit of the true structure from a
generic start on the same window (from rest, every sample), its errors and its VAF after M.

    .venv/bin/python benchmarks/identify_windows.py --cases 2                 # quick look
    .venv/bin/python benchmarks/identify_windows.py --cases 24 --structures gain-nm lead-nm precision \
        paper coeffs --kinds short lab --levels 0.1 0.2 0.3 --seed 6200 --workers 1 --json w.json   # ~35 min
    .venv/bin/python benchmarks/identify_windows.py --report-json w.json      # tables of a run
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
from scipy.signal import lfilter

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "identify"))
from tracking import BINS

from identify_structures import ALL_RANGES, cost_at_truth, draw, lsim_peer, picked
from pilotmodel._blas import limit_blas_threads
from pilotmodel.errors import ParameterError
from pilotmodel.identify import FitSpec, fit
from pilotmodel.model import as_structure_model, get_structure
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate

#: The two kinds of window: sample rate (Hz), window and run-in (s), sine periods in the window,
#: amplitude law ("flat" or "tracking": 1/(1 + w/3)).
KINDS: dict[str, dict] = {
    "short": {"rate": 50.0, "duration": 10.24, "runin": 5.12, "bins": (1, 3, 7, 13, 23, 37, 53),
              "amp": "flat"},
    "lab": {"rate": 100.0, "duration": 81.92, "runin": 81.92, "bins": tuple(int(b) for b in BINS),
            "amp": "tracking"},
}
MODES = ("estimate", "window")
#: Remnant filter time constant, s (white noise through 1/(TC s + 1)).
TC = 0.2
#: The start over which the residual is compared with the rest, s.
HEAD = 0.5


def window_recording(truth: object, kind: str, level: float, rng: np.random.Generator
                     ) -> tuple[Recording, dict[str, np.ndarray]]:
    """A window of ``truth`` driven by a running multisine: the recording, and the truth behind
    it: ``clean`` and ``noise`` over the window, ``t_all``/``u_all`` of the whole experiment
    (run-in and window) and ``n0``, the window's first sample in them."""
    k = KINDS[kind]
    dt = 1.0 / k["rate"]
    n = round(k["duration"] * k["rate"])
    n0 = round(k["runin"] * k["rate"])
    t = dt * np.arange(n0 + n)
    w = 2 * np.pi * np.asarray(k["bins"], float) / k["duration"]
    amp = np.ones_like(w) if k["amp"] == "flat" else 1.0 / (1.0 + w / 3.0)
    ph = rng.uniform(0, 2 * np.pi, w.size)
    u = (amp[:, None] * np.sin(w[:, None] * t[None, :] + ph[:, None])).sum(axis=0)
    u = u / np.sqrt(np.mean(u[n0:] ** 2))
    y = simulate(truth, t, u).y
    a = math.exp(-dt / TC)
    noise = lfilter([1 - a], [1, -a], rng.standard_normal(t.size))[n0:]
    clean = y[n0:]
    noise = noise * math.sqrt(level / (1 - level) * np.var(clean) / np.var(noise))
    rec = Recording(t=dt * np.arange(n), u=u[n0:], y=clean + noise)
    return rec, {"clean": clean, "noise": noise, "t_all": t, "u_all": u, "n0": np.asarray(n0)}


def skip_samples(rec: Recording, spec: FitSpec) -> int:
    """M: the samples ``initial="window"`` leaves out (the delay's upper bound, capped at 0.9 x
    the duration, or the fixed delay, in samples, rounded up), for either mode."""
    from pilotmodel.identify.fit import window_skip
    return window_skip(spec.replace(initial="window"), rec, [rec])


def _vaf(e: np.ndarray, y: np.ndarray) -> float:
    return float(100 * (1 - np.var(e) / np.var(y)))


def cost_from_truth(rec: Recording, truth: object, spec: FitSpec, mode: str, m: int) -> float | None:
    """The cost of a local refinement started at the truth, on the fit's own criterion (None
    where this tree's internals do not offer it for ``mode``)."""
    if mode == "estimate":
        return cost_at_truth(rec, truth, spec)
    from pilotmodel.identify._general import _Problem, _refine
    from pilotmodel.identify._prep import prepare
    try:
        p = prepare(rec, offsets=True, estimate_initial=True, skip=m)   # type: ignore[call-arg]
    except TypeError:
        return None
    sm = as_structure_model(truth)
    st = sm.structure
    bounds = dict(spec.for_structure(st.name).bounds)
    bounds["tau"] = (bounds["tau"][0], min(bounds["tau"][1], 0.9 * rec.duration))
    free = st.names
    lo = np.array([bounds[k][0] for k in free])
    hi = np.array([bounds[k][1] for k in free])
    prob = _Problem([p], st, free, {}, None)
    _, cost, *_ = _refine(prob, np.array([sm.values[k] for k in free]), lo, hi)
    return float(cost)


def model_vaf(model: object, truth: dict[str, np.ndarray], m: int) -> float:
    """VAF of ``model`` run on the whole experiment (from rest at t = 0, like the truth) against the
    noise-free output, over the window's samples after m: the transfer function's quality alone,
    without the fit's initial state and offsets."""
    n0 = int(truth["n0"])
    try:
        y = simulate(model, truth["t_all"], truth["u_all"]).y[n0:]
    except (ValueError, ParameterError, np.linalg.LinAlgError):
        return math.nan
    return _vaf(truth["clean"][m:] - y[m:], truth["clean"][m:])


def one_mode(rec: Recording, truth_sig: dict[str, np.ndarray], truth: object, name: str, mode: str,
             with_auto: bool, with_check: bool) -> dict:
    tv = as_structure_model(truth).values
    spec = FitSpec(structure=name, initial=mode)   # type: ignore[arg-type]
    m = skip_samples(rec, spec)
    row: dict = {"M": m}
    c0 = time.process_time()
    try:
        res = fit(rec, spec)
    except ParameterError as exc:
        row["refused"] = str(exc)
        return row
    row["cpu_fit"] = time.process_time() - c0
    r0 = res.recordings[0]
    e = np.asarray(r0.residuals)
    ym = np.asarray(r0.y_model)
    y = np.asarray(rec.y)
    clean, noise = truth_sig["clean"], truth_sig["noise"]
    h = round(HEAD / rec.dt)
    row.update({
        "est": dict(res.values), "n_samples": int(res.n_samples), "n_residuals": int(e.size),
        "err": {k: (res.values[k] - tv[k]) / abs(tv[k]) for k in tv},
        "cover": {k: bool(res.ci95[k][0] <= tv[k] <= res.ci95[k][1]) for k in res.names},
        "vaf_after": _vaf(e[m:], y[m:]), "vaf_floor": _vaf(noise[m:], y[m:]),
        "vaf_clean": _vaf(clean[m:] - ym[m:], clean[m:]), "vaf_model": model_vaf(res.params, truth_sig, m),
        "vaf_reported": float(res.vaf),
        "head_ratio": float(np.sqrt(np.mean(e[:h] ** 2) / np.mean(e[m:] ** 2))), "cost": float(res.cost)})
    if with_check:
        c0 = time.process_time()
        ref = cost_from_truth(rec, truth, spec, mode, m)
        row["cpu_check"] = time.process_time() - c0
        row["global"] = None if ref is None else bool(res.cost <= ref * (1 + 1e-6))
        row["cost_truth_start"] = ref
    if with_auto:
        c0 = time.process_time()
        try:
            auto = fit(rec, spec, structure="auto")
        except ParameterError as exc:
            row["auto_refused"] = str(exc)
        else:
            row["cpu_auto"] = time.process_time() - c0
            row["auto"] = auto.structure
            row["auto_ok"] = picked(name, auto.structure, auto.params)
            mine = [c for c in auto.comparison if c.get("structure") == name]
            row["auto_lost_by"] = float(mine[0]["delta_bic"]) if mine and "delta_bic" in mine[0] else None
            row["auto_notes"] = [w for w in auto.warnings if w.startswith("structure not fitted")]
    return row


def one_case(task: tuple) -> dict:
    """One case: (kind, structure, remnant, case, seed, modes, with auto, with peer, with check)."""
    kind, name, level, c, seed, modes, with_auto, with_peer, with_check = task
    limit_blas_threads(1)
    rng = np.random.default_rng(seed)
    truth = draw(name, rng)
    rec, truth_sig = window_recording(truth, kind, level, rng)
    tv = as_structure_model(truth).values
    row: dict = {"kind": kind, "structure": name, "remnant": level, "case": c, "seed": seed,
                 "truth": dict(tv), "N": rec.n_samples}
    for mode in modes:
        row[mode] = one_mode(rec, truth_sig, truth, name, mode, with_auto, with_check)
    if with_peer:
        est, cost, sec = lsim_peer(rec, name)
        m = skip_samples(rec, FitSpec(structure=name))
        try:
            peer = get_structure(name).model(est)
            ym = simulate(peer, rec.t, rec.u).y
            vaf = _vaf(rec.y[m:] - ym[m:], rec.y[m:])
        except (ValueError, ParameterError, np.linalg.LinAlgError):
            peer, vaf = None, math.nan
        row["lsim"] = {"est": est, "cost": cost, "seconds": sec, "vaf_after": vaf,
                       "vaf_model": math.nan if peer is None else model_vaf(peer, truth_sig, m),
                       "err": {k: (est[k] - tv[k]) / abs(tv[k]) for k in tv}}
    return row


# --------------------------------------------------------------------------------------- tables


def _pct(xs: list[bool]) -> str:
    return f"{100 * np.mean(xs):5.1f}" if xs else "   - "


def _med(xs: list[float], fmt: str = "{:+.1f}") -> str:
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    return fmt.format(float(np.median(xs))) if xs else "-"


def report(rows: list[dict], modes: list[str]) -> None:
    kinds = [k for k in KINDS if any(r["kind"] == k for r in rows)]
    names = [n for n in ALL_RANGES if any(r["structure"] == n for r in rows)]
    levels = sorted({r["remnant"] for r in rows})
    for kind in kinds:
        kr = [r for r in rows if r["kind"] == kind]
        kd = KINDS[kind]
        print(f"\n{kind} windows: {kd['duration']} s at {kd['rate']:g} Hz after {kd['runin']} s of run-in, "
              f"N {kr[0]['N']}, M {kr[0][modes[-1]].get('M')} (open loop, coloured remnant)")
        print("structure  remnant  mode      cases  coverage %  VAF after M  floor  vs clean  model  "
              "head/rest  auto right  true lost by BIC  search  CPU fit s  CPU auto s")
        for name in names:
            for level in [*levels, None]:
                rr = [r for r in kr if r["structure"] == name and (level is None or r["remnant"] == level)]
                if not rr:
                    continue
                for mode in modes:
                    mm = [r[mode] for r in rr if mode in r]
                    ok = [x for x in mm if "refused" not in x]
                    lab = "all" if level is None else f"{level:.1f}"
                    if not ok:
                        print(f"{name:9s}  {lab:>7s}  {mode:8s}  {len(mm):5d}  refused: "
                              f"{mm[0]['refused'] if mm else '-'}")
                        continue
                    cov = [v for x in ok for v in x["cover"].values()]
                    auto = [x["auto_ok"] for x in ok if "auto_ok" in x]
                    lost = [x["auto_lost_by"] for x in ok if x.get("auto_ok") is False]
                    g = [x["global"] for x in ok if x.get("global") is not None]
                    # the start's residual against the rest: for the mode that fits the start
                    head = _med([x["head_ratio"] for x in ok], "{:.2f}") if mode != "window" else "-"
                    print(f"{name:9s}  {lab:>7s}  {mode:8s}  {len(ok):5d}  {_pct(cov):>10s}  "
                          f"{_med([x['vaf_after'] for x in ok], '{:.2f}'):>11s}  "
                          f"{_med([x['vaf_floor'] for x in ok], '{:.2f}'):>5s}  "
                          f"{_med([x['vaf_clean'] for x in ok], '{:.2f}'):>8s}  "
                          f"{_med([x.get('vaf_model') for x in ok], '{:.2f}'):>5s}  "
                          f"{head:>9s}  "
                          f"{(f'{sum(auto)}/{len(auto)}' if auto else '-'):>10s}  "
                          f"{_med(lost, '{:.1f}'):>16s}  "
                          f"{(f'{sum(g)}/{len(g)}' if g else '-'):>6s}  "
                          f"{_med([x['cpu_fit'] for x in ok], '{:.2f}'):>9s}  "
                          f"{_med([x.get('cpu_auto') for x in ok], '{:.2f}'):>10s}")
        print(f"\n{kind}: per parameter, all levels: median signed error % (median |error| %) and 95 % "
              "coverage %; window better: cases where window's |error| < estimate's")
        for name in names:
            rr = [r for r in kr if r["structure"] == name]
            for mode in modes:
                ok = [r[mode] for r in rr if mode in r and "refused" not in r[mode]]
                if not ok:
                    continue
                ks = list(rr[0]["truth"])
                cells = [f"{k} {_med([100 * x['err'][k] for x in ok])} "
                         f"({_med([100 * abs(x['err'][k]) for x in ok], '{:.1f}')}) "
                         f"cov {_pct([x['cover'][k] for x in ok]).strip()}" for k in ks]
                print(f"  {name:9s} {mode:8s} " + "; ".join(cells))
            pair = [r for r in rr if all(m in r and "refused" not in r[m] for m in ("estimate", "window"))]
            if pair:
                ks = list(pair[0]["truth"])
                wins = {k: sum(abs(r["window"]["err"][k]) < abs(r["estimate"]["err"][k]) for r in pair)
                        for k in ks}
                better = [f"{k} {wins[k]}/{len(pair)}" for k in ks]
                print(f"  {name:9s} window better: " + ", ".join(better))
            peers = [r for r in rr if "lsim" in r]
            if peers:
                ks = list(peers[0]["truth"])
                cells = [f"{k} {_med([100 * r['lsim']['err'][k] for r in peers])} "
                         f"({_med([100 * abs(r['lsim']['err'][k]) for r in peers], '{:.1f}')})" for k in ks]
                ours = [r["window"]["vaf_after"] for r in peers if "vaf_after" in r.get("window", {})]
                vp = _med([r["lsim"]["vaf_after"] for r in peers], "{:.2f}")
                vm = _med([r["lsim"].get("vaf_model") for r in peers], "{:.2f}")
                om = _med([r["window"].get("vaf_model") for r in peers if "window" in r], "{:.2f}")
                sec = _med([r["lsim"]["seconds"] for r in peers], "{:.2f}")
                print(f"  {name:9s} peer least_squares+lsim from a generic start, {len(peers)} cases: "
                      + "; ".join(cells) + f"; VAF after M {vp} (window fit {_med(ours, '{:.2f}')}), "
                      f"model VAF {vm} (window fit {om}); {sec} s")
        wrong = [(r["structure"], r["remnant"], mode, r[mode]["auto"], r[mode].get("auto_lost_by"))
                 for r in kr for mode in modes if mode in r and r[mode].get("auto_ok") is False]
        if wrong:
            print(f"  {kind} wrong picks (truth, remnant, mode, picked, BIC lost by): "
                  + "; ".join(f"{a} {b} {c} {d} {e:.1f}" if e is not None else f"{a} {b} {c} {d}"
                              for a, b, c, d, e in wrong))
        bad_m = [r for r in kr for mode in modes if mode == "window" and mode in r and "n_samples" in r[mode]
                 and r[mode]["n_samples"] != r["N"] - r[mode]["M"]]
        if bad_m:
            print(f"  {kind}: n_samples differs from N - M in {len(bad_m)} window fits")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=3, help="cases per structure and kind (levels in turn)")
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=list(KINDS))
    ap.add_argument("--levels", type=float, nargs="+", default=[0.1, 0.2, 0.3])
    ap.add_argument("--structures", nargs="+", default=["gain-nm", "lead-nm", "precision"],
                    choices=list(ALL_RANGES))
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=["estimate", "window", "rest"])
    ap.add_argument("--auto-every", type=int, default=1, help="auto on every k-th case (0: none)")
    ap.add_argument("--peers", type=int, default=3,
                    help="cases per structure and kind with the peer (the first ones)")
    ap.add_argument("--no-check", action="store_true",
                    help="skip the search check (a refinement from the truth)")
    ap.add_argument("--seed", type=int, default=6100)
    ap.add_argument("--run-only", nargs="+", default=None, metavar="NAME",
                    help="run only these structures' cases, drawn as in the run of every --structures "
                         "(the case seeds depend on the whole list: rerun one structure's cases of a run)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", default=None)
    ap.add_argument("--report-json", default=None, metavar="FILE",
                    help="print the tables of a run's JSON (complete or partial) and stop")
    args = ap.parse_args()
    if args.report_json:
        data = json.loads(Path(args.report_json).read_text())
        report(data["rows"], data["summary"].get("modes", list(MODES)))
        return 0
    limit_blas_threads(1)
    rng = np.random.default_rng(args.seed)
    tasks = []
    for kind in args.kinds:
        for name in args.structures:
            for c in range(args.cases):
                level = args.levels[c % len(args.levels)]
                rep = c // len(args.levels)
                tasks.append((kind, name, level, c, int(rng.integers(1 << 31)), tuple(args.modes),
                              args.auto_every > 0 and rep % args.auto_every == 0, c < args.peers,
                              not args.no_check))
    # interleaved (each case has its own seed): a run stopped early still has every structure and kind
    tasks = [tasks[i] for i in np.random.default_rng(args.seed + 1).permutation(len(tasks))]
    if args.run_only:   # the cases of those structures only, with the seeds the whole list gives them
        tasks = [t for t in tasks if t[1] in args.run_only]
    t_start = time.perf_counter()
    c_start = time.process_time()
    rows: list[dict] = []
    loads = [os.getloadavg()[0]]

    def save(partial: bool) -> None:
        if args.json:
            summary = {"partial": partial, "cases": len(rows), "seed": args.seed, "modes": args.modes,
                       "wall_s": time.perf_counter() - t_start, "loads": loads, "argv": sys.argv[1:]}
            tmp = Path(args.json + ".tmp")
            tmp.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1, default=float))
            tmp.replace(args.json)

    if args.workers == 1:
        it = map(one_case, tasks)
        pool = None
    else:
        import multiprocessing as mp
        pool = mp.get_context("fork").Pool(args.workers)
        it = pool.imap_unordered(one_case, tasks, chunksize=1)
    for i, row in enumerate(it):
        rows.append(row)
        if i % 10 == 0 or i + 1 == len(tasks):
            loads.append(os.getloadavg()[0])
            print(f"  {i + 1}/{len(tasks)} cases, {time.perf_counter() - t_start:.0f} s, "
                  f"load {loads[-1]:.1f}", flush=True)
        save(True)
    if pool is not None:
        pool.close()
        pool.join()
    loads.append(os.getloadavg()[0])
    report(rows, args.modes)
    wall = time.perf_counter() - t_start
    cpu = time.process_time() - c_start
    print(f"\n{len(rows)} cases in {wall:.0f} s wall ({cpu:.0f} s CPU in this process) with {args.workers} "
          f"worker(s); load average during the run {min(loads):.1f}-{max(loads):.1f}")
    save(False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
