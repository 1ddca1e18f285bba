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
drop) put there, from the loop re-flown without remnant.  Then, per level, the Clopper-Pearson
95 % bounds of every coverage figure, and the same closed-loop fits with other point estimates
and intervals read from the same re-flown loops (no refit): the bootstrap's bias correction
``2 theta_hat - median(theta*)`` with the basic interval ``(2 theta_hat - q_hi, 2 theta_hat - q_lo)``,
the bias-corrected (BC) percentile interval, and the percentile interval with its ends read at numpy's
default positions (type 7; the fit reads them at the Weibull positions, type 6).  And per level:
the share of trials whose truth lies between the refits' quartiles (50 % when the refits' spread
about the estimate is the estimator's own about the truth; more: the intervals are too wide), the
refits restarted from the point that generated them, and the fits moved by the global check.
With ``--truth-start``, also the fits whose criterion a refinement started at the truth ends below
(by more than 1e-7 relative: the fit stopped in a worse basin than the truth's).  ``--save`` keeps,
besides every trial's errors and coverage, the closed-loop estimate and its refits
(``<level>_closed_est``, ``<level>_closed_draws``: trials x draws x (K, T1, T2, T3, tau), NaN-padded), so
that other interval rules can be read from the same refits offline.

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


def _capture() -> dict:
    """Keep the closed-loop fit's estimate and re-flown-loop refits (the benchmark's own process: the
    module's function is wrapped, what it returns is unchanged)."""
    from pilotmodel.identify import closed_loop_ml

    seen: dict = {}
    if not hasattr(closed_loop_ml, "_bench_inner"):
        inner = closed_loop_ml.bootstrap_intervals
        closed_loop_ml._bench_inner = inner  # type: ignore[attr-defined]

        def wrapped(est, *a, **k):  # type: ignore[no-untyped-def]
            out = inner(est, *a, **k)
            closed_loop_ml._bench_seen.update(est=est.theta(), draws=out[1],  # type: ignore[attr-defined]
                                              cost=est.cost)
            return out

        closed_loop_ml.bootstrap_intervals = wrapped  # type: ignore[assignment]
        refit = closed_loop_ml.refit_replicate

        def counted(*a, **k):  # type: ignore[no-untyped-def]
            b, restarted = refit(*a, **k)
            got = closed_loop_ml._bench_seen  # type: ignore[attr-defined]
            got["restarted"] = got.get("restarted", 0) + restarted
            return b, restarted

        closed_loop_ml.refit_replicate = counted  # type: ignore[assignment]
        check = closed_loop_ml._global_check

        def checked(*a, **k):  # type: ignore[no-untyped-def]
            x = check(*a, **k)
            got = closed_loop_ml._bench_seen  # type: ignore[attr-defined]
            got["moved"] = got.get("moved", 0) + (x is not None)
            return x

        closed_loop_ml._global_check = checked  # type: ignore[assignment]
    seen.clear()
    closed_loop_ml._bench_seen = seen  # type: ignore[attr-defined]
    return seen


def variants(est: np.ndarray, D: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Point estimates and 95 % intervals from the same re-flown loops: (values, low, high) per kind."""
    from scipy.stats import norm

    q_lo, q_hi = np.quantile(D, 0.025, axis=0), np.quantile(D, 0.975, axis=0)
    out = {"basic": (2 * est - np.median(D, axis=0), 2 * est - q_hi, 2 * est - q_lo)}
    n = D.shape[0]
    z0 = norm.ppf(np.clip(np.mean(D < est, axis=0), 1 / (n + 1), n / (n + 1)))
    a_lo, a_hi = norm.cdf(2 * z0 + norm.ppf(0.025)), norm.cdf(2 * z0 + norm.ppf(0.975))
    lo = np.array([np.quantile(D[:, j], a_lo[j]) for j in range(D.shape[1])])
    hi = np.array([np.quantile(D[:, j], a_hi[j]) for j in range(D.shape[1])])
    out["bc"] = (est, lo, hi)
    # the percentile interval read as before (numpy's default, type 7: 2.475th of 60 draws), for comparison
    out["type7"] = (est, np.minimum(q_lo, est), np.maximum(q_hi, est))
    return out


def _judge_arrays(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[list[float], list[bool]]:
    return _judge(dict(zip(NAMES, map(float, v), strict=True)),
                  {k: (float(a), float(b)) for k, a, b in zip(NAMES, lo, hi, strict=True)})


def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    """Exact 95 % bounds of a proportion k/n."""
    from scipy.stats import beta

    lo = float(beta.ppf(0.025, k, n - k + 1)) if k > 0 else 0.0
    hi = float(beta.ppf(0.975, k + 1, n - k)) if k < n else 1.0
    return lo, hi


def median_bounds(x: np.ndarray) -> tuple[float, float]:
    """Distribution-free 95 % bounds of the median of ``x`` (order statistics, binomial law)."""
    from scipy.stats import binom

    xs = np.sort(np.asarray(x, dtype=float))
    n = xs.size
    j = int(binom.ppf(0.025, n, 0.5))          # P(B < j) <= 0.025 for B ~ Bin(n, 1/2)
    lo_i = max(j - 1, 0)
    return float(xs[lo_i]), float(xs[n - 1 - lo_i])


def _work(job: tuple[str, float, int, bool, bool]) -> dict:
    from pilotmodel.identify import fit
    from pilotmodel.identify.closed_loop import fit_closed_loop, loop_model
    from pilotmodel.identify.closed_loop_ml import reflown_loop

    cache, level, i, pem, truth_start = job
    rec = load(Path(cache), level, i + 1)[i]
    out: dict = {"i": i}
    seen = _capture()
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
        if name == "closed" and out[name] is not None and "draws" in seen:
            for kind, (v, lo, hi) in variants(seen["est"], seen["draws"]).items():
                out["closed_" + kind] = (*_judge_arrays(v, lo, hi), 0.0)
            # where the truth falls among the refits (calibrated intervals: uniform over trials)
            out["truth_rank"] = np.mean(seen["draws"] < np.array([PILOT.to_dict()[k] for k in NAMES]), axis=0)
            out["restarted"] = int(seen.get("restarted", 0))
            out["moved"] = int(seen.get("moved", 0))
            out["n_draws"] = int(seen["draws"].shape[0])
            out["est"] = np.asarray(seen["est"], dtype=float)
            out["est_cost"] = float(seen["cost"])
            out["draws"] = np.asarray(seen["draws"], dtype=float)
            seen.clear()
    if truth_start and "est_cost" in out:
        # is the estimate the global optimum? a refinement from the truth must not end lower
        from pilotmodel.identify.closed_loop_ml import fit_paper_ml

        at_truth = fit_paper_ml([(np.asarray(rec.u, float), np.asarray(rec.y, float))], rec.dt,
                                start=PILOT.to_dict())
        out["truth_lower"] = bool(at_truth.cost < out["est_cost"] * (1.0 - 1e-7))
    # excitation: the input the drop alone gives (true pilot, identified aircraft, no remnant)
    lm = loop_model(rec, "event_ft")
    r = np.asarray(rec.channels["event_ft"], float)
    u0, _ = reflown_loop(PILOT.to_dict(), lm, r, np.zeros((r.size, 1)), rec.dt)
    out["remnant_share"] = float(np.var(rec.u - u0[:, 0]) / np.var(rec.u))
    out["events"] = int(np.count_nonzero(np.diff(r)))
    return out


def _row(method: str, level: float, rows: list, sec: float | None) -> str:
    errs = np.array([r[0] for r in rows]) * SCALE
    cov = np.array([r[1] for r in rows])
    med = np.median(errs, axis=0)
    mad = np.median(np.abs(errs), axis=0)
    c = 100 * cov.mean(axis=0)
    ok_med = bool(np.all(np.abs(med) <= LIMITS))
    ok_cov = bool(np.all((c >= 92) & (c <= 98)))
    return (f"| {method} | {level:g} | {len(errs)} | " + " / ".join(f"{m:+.1f}" for m in med) + " | "
            + " / ".join(f"{m:.1f}" for m in mad) + " | " + " / ".join(f"{x:.1f}" for x in c)
            + (f" | {sec:.2f}" if sec is not None else " | same fit")
            + f" | {'yes' if ok_med else 'no'} / {'yes' if ok_cov else 'no'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.05, 0.1, 0.2])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--offset", type=int, default=0, help="skip the first trials of each level")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pem", action="store_true", help="also the previous closed-loop default (direct PEM)")
    ap.add_argument("--truth-start", action="store_true",
                    help="also refine each closed-loop fit from the truth and count where that ends lower")
    ap.add_argument("--save", type=Path, default=None, metavar="NPZ",
                    help="also write every trial's errors and coverage per method (numpy .npz)")
    args = ap.parse_args()
    saved: dict[str, np.ndarray] = {}
    print("| method | remnant (yoke std) | trials | median signed error K / T1 / T2 / T3 % / tau ms "
          "| median abs error | 95 % coverage K / T1 / T2 / T3 / tau % | CPU s per fit "
          "| targets: median / coverage |")
    print("|---|---:|---:|---|---|---|---:|---|", flush=True)
    t_all = time.perf_counter()
    notes = []
    for level in args.levels:
        jobs = [(str(args.cache), level, i, args.pem, args.truth_start)
                for i in range(args.offset, args.offset + args.trials)]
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
        for key, label in (("closed_basic", "closed-loop, bootstrap bias-corrected + basic interval"),
                           ("closed_bc", "closed-loop, BC percentile interval"),
                           ("closed_type7", "closed-loop, percentile ends read at type 7 (before)")):
            rows = [d[key] for d in done if d.get(key) is not None]
            if rows:
                print(_row(label, level, rows, None), flush=True)
        for key in ("direct", "closed"):
            cov = np.array([d[key][1] for d in done if d.get(key) is not None])
            err = np.array([d[key][0] for d in done if d.get(key) is not None]) * SCALE
            if err.size:
                notes.append(f"remnant {level:g}, {key}: median signed error with its distribution-free 95 % "
                             "bounds " + " / ".join(f"{np.median(e):+.1f} ({a:+.1f}, {b:+.1f})" for e, (a, b)
                                                    in zip(err.T, map(median_bounds, err.T), strict=True))
                             + " (K / T1 / T2 / T3 %, tau ms)")
            if cov.size:
                b = [clopper_pearson(int(c), cov.shape[0]) for c in cov.sum(axis=0)]
                notes.append(f"remnant {level:g}, {key}: coverage " + " / ".join(
                    f"{int(c)}/{cov.shape[0]} ({100 * lo:.1f}-{100 * hi:.1f} %)"
                    for c, (lo, hi) in zip(cov.sum(axis=0), b, strict=True))
                    + " (K / T1 / T2 / T3 / tau, Clopper-Pearson 95 % bounds)")
        for key in ("direct", "closed", "closed_basic", "closed_bc", "closed_type7", "pem"):
            got = [d for d in done if d.get(key) is not None]
            if got:
                saved[f"{level:g}_{key}_trial"] = np.array([d["i"] for d in got])
                saved[f"{level:g}_{key}_error"] = np.array([d[key][0] for d in got])
                saved[f"{level:g}_{key}_inside"] = np.array([d[key][1] for d in got])
                saved[f"{level:g}_{key}_cpu_s"] = np.array([d[key][2] for d in got])
        ranks = np.array([d["truth_rank"] for d in done if "truth_rank" in d])
        if ranks.size:
            mid = np.mean((ranks > 0.25) & (ranks < 0.75), axis=0)
            notes.append(f"remnant {level:g}, closed: the truth between the refits' quartiles in "
                         + " / ".join(f"{100 * m:.0f} %" for m in mid)
                         + " of trials (K / T1 / T2 / T3 / tau; 50 % if the refits' spread were the "
                         "estimator's); refits restarted from their generating point "
                         f"{sum(d['restarted'] for d in done)} of {sum(d['n_draws'] for d in done)}; "
                         "fits moved by the global check "
                         f"{sum(d['moved'] for d in done)} of {len(ranks)}")
            saved[f"{level:g}_closed_truth_rank"] = ranks
            got = [d for d in done if "draws" in d]
            nd = max(d["draws"].shape[0] for d in got)
            saved[f"{level:g}_closed_est"] = np.array([d["est"] for d in got])
            saved[f"{level:g}_closed_draws"] = np.array(
                [np.vstack([d["draws"], np.full((nd - d["draws"].shape[0], 5), np.nan)]) for d in got])
        if args.truth_start:
            low = [d["truth_lower"] for d in done if "truth_lower" in d]
            notes.append(f"remnant {level:g}, closed: a refinement from the truth ends below the fit in "
                         f"{sum(low)} of {len(low)} trials")
        if args.save is not None:
            np.savez(args.save, **saved)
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
