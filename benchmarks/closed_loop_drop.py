"""Closed-loop identification on JSBSim trials of the paper's protocol: direct fit vs closed-loop fit.

The trials are flown once by ``benchmarks/closed_loop_cache.py`` (each remnant level its own seed,
every trial its own remnant draw: the default protocol, c172p, 60 s at 50 Hz, one 100 ft drop at
5 s, remnant corner 1.6 Hz, the paper's pilot) and read from its cache folder; every trial is
fitted alone by

- ``direct``: today's default ``pilotmodel.identify.fit`` (output error, sandwich intervals);
- ``closed-loop``: ``pilotmodel.identify.closed_loop.fit_closed_loop`` with the recorded external
  signal (``event_ft``), method ``auto`` (what ``pilotmodel fit`` runs on such a recording);
- optionally (``--pem``) the previous closed-loop default, the direct PEM with an AR noise model.

Printed: one Markdown row per method and level: median signed error (K, T1, T2, T3 in %, tau in
ms), median absolute error, 95 % coverage, seconds per fit; whether the targets hold (median
within 5 % for K and T3, 10 % for T1 and T2, 10 ms for tau; coverage 92-98 %); and per level the
excitation: the events per trial and the share of the input's variance that the remnant (not the
drop) put there, from the loop re-flown without remnant.

    .venv/bin/python benchmarks/closed_loop_cache.py --cache /tmp/cl_cache --trials 60
    .venv/bin/python benchmarks/closed_loop_drop.py --cache /tmp/cl_cache [--trials 60] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from closed_loop_cache import PILOT, load

NAMES = ("K", "T1", "T2", "T3", "tau")
SCALE = np.array([100.0, 100.0, 100.0, 100.0, 1000.0])
LIMITS = np.array([5.0, 10.0, 10.0, 5.0, 10.0])


def _judge(values: dict[str, float], ci: dict[str, tuple[float, float]]) -> tuple[list[float], list[bool]]:
    truth = PILOT.to_dict()
    e = [(values[k] - truth[k]) / truth[k] if k != "tau" else values[k] - truth[k] for k in NAMES]
    return e, [bool(ci[k][0] <= truth[k] <= ci[k][1]) for k in NAMES]


def _work(job: tuple[str, float, int, bool]) -> dict:
    from pilotmodel.identify import fit
    from pilotmodel.identify.closed_loop import fit_closed_loop, loop_model
    from pilotmodel.identify.closed_loop_ml import reflown_loop

    cache, level, i, pem = job
    rec = load(Path(cache), level, i + 1)[i]
    out: dict = {"i": i}
    runs = [("direct", lambda: fit(rec)), ("closed", lambda: fit_closed_loop(rec))]
    if pem:
        runs.append(("pem", lambda: fit_closed_loop(rec, method="pem")))
    for name, fn in runs:
        t0 = time.process_time()
        try:
            res = fn()
            out[name] = (*_judge(res.values, res.ci95), time.process_time() - t0)
        except Exception as exc:  # a failed fit is counted, not fatal
            out[name] = None
            out[name + "_error"] = f"{type(exc).__name__}: {exc}"
    # excitation: the input the drop alone gives (true pilot, identified aircraft, no remnant)
    lm = loop_model(rec, "event_ft")
    r = np.asarray(rec.channels["event_ft"], float)
    u0, _ = reflown_loop(PILOT.to_dict(), lm, r, np.zeros((r.size, 1)), rec.dt)
    out["remnant_share"] = float(np.var(rec.u - u0[:, 0]) / np.var(rec.u))
    out["events"] = int(np.count_nonzero(np.diff(r)))
    return out


def _row(method: str, level: float, rows: list, sec: float) -> str:
    errs = np.array([r[0] for r in rows]) * SCALE
    cov = np.array([r[1] for r in rows])
    med = np.median(errs, axis=0)
    mad = np.median(np.abs(errs), axis=0)
    c = 100 * cov.mean(axis=0)
    ok_med = bool(np.all(np.abs(med) <= LIMITS))
    ok_cov = bool(np.all((c >= 92) & (c <= 98)))
    return (f"| {method} | {level:g} | {len(errs)} | " + " / ".join(f"{m:+.1f}" for m in med) + " | "
            + " / ".join(f"{m:.1f}" for m in mad) + " | " + " / ".join(f"{x:.1f}" for x in c)
            + f" | {sec:.2f} | {'yes' if ok_med else 'no'} / {'yes' if ok_cov else 'no'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.05, 0.1, 0.2])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--offset", type=int, default=0, help="skip the first trials of each level")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pem", action="store_true", help="also the previous closed-loop default (direct PEM)")
    args = ap.parse_args()
    print("| method | remnant (yoke std) | trials | median signed error K / T1 / T2 / T3 % / tau ms "
          "| median abs error | 95 % coverage K / T1 / T2 / T3 / tau % | CPU s per fit "
          "| targets: median / coverage |")
    print("|---|---:|---:|---|---|---|---:|---|", flush=True)
    t_all = time.perf_counter()
    notes = []
    for level in args.levels:
        jobs = [(str(args.cache), level, i, args.pem) for i in range(args.offset, args.offset + args.trials)]
        with Pool(max(1, min(2, args.workers))) as pool:
            done = pool.map(_work, jobs, chunksize=1)
        names = [("direct", "direct (default fit)"), ("closed", "closed-loop (fit_closed_loop, auto)")]
        if args.pem:
            names.append(("pem", "closed-loop PEM (previous default)"))
        for key, label in names:
            rows = [d[key] for d in done if d.get(key) is not None]
            failed = [d[key + "_error"] for d in done if d.get(key) is None]
            if rows:
                print(_row(label, level, rows, float(np.mean([r[2] for r in rows]))), flush=True)
            if failed:
                notes.append(f"remnant {level:g}, {label}: {len(failed)} failed ({failed[0]})")
        share = np.array([d["remnant_share"] for d in done])
        ev = sorted({d["events"] for d in done})
        notes.append(f"remnant {level:g}: events per trial {ev}; share of the input variance put there by "
                     f"the remnant (not the drop): median {100 * np.median(share):.2g} % "
                     f"(range {100 * share.min():.2g}-{100 * share.max():.2g} %)")
    print()
    for n in notes:
        print("- " + n)
    print(f"\n{time.perf_counter() - t_all:.0f} s in all")


if __name__ == "__main__":
    main()
