"""Benchmark: exact simulation of the paper's model with its delay, against the peers.

Times ``pilotmodel.simulate`` on inputs of 1e3 … 1e6 samples at dt = 0.01 s, and in
the same run ``scipy.signal.lsim`` and ``control.forced_response`` (each given the
delay the way a user must: the input delayed by linear interpolation, as Simulink's
Transport Delay block does), and a bare ``scipy.signal.lfilter`` of the model's 2nd-order
FOH section with no delay and no initial-state handling (the practical ceiling).

Accuracy is measured against the closed-form response (residues; superposition of a
step and ramps for the piecewise-linear reading of the samples), computed independently
of every simulator, on the sizes where the closed form is affordable (N <= 1e4).

Usage: ``python benchmarks/core_simulate.py [--max-n 1000000] [--markdown]``
"""

from __future__ import annotations

import argparse
import platform
import time
from functools import partial

import control
import numpy as np
import scipy
from scipy import signal

import pilotmodel as pm
from pilotmodel._blas import limit_blas_threads

PAPER = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
DT = 0.01


def closed_form(model: pm.PilotParams, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Exact PL-input response from rest by superposition (O(N^2), chunked)."""
    c = model.to_coeffs()
    p = np.roots(c.den)
    r = np.array([(c.A3 * p[0] + c.A4) / (p[0] - p[1]), (c.A3 * p[1] + c.A4) / (p[1] - p[0])])
    slopes = np.diff(u) / DT
    ds = np.diff(np.concatenate([[0.0], slopes, [0.0]]))[:-1]
    x0 = t - t[0] - model.tau
    y = np.real(sum(ri * np.expm1(pi * np.maximum(x0, 0)) / pi for pi, ri in zip(p, r, strict=True))) * u[0]
    for k in np.flatnonzero(ds):
        x = np.maximum(x0 - k * DT, 0.0)
        y += ds[k] * np.real(sum(ri * (np.expm1(pi * x) / pi ** 2 - x / pi)
                                 for pi, ri in zip(p, r, strict=True)))
    return y


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        s = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - s)
    return best


def main() -> None:
    limit_blas_threads(1)  # the process is ours: one BLAS thread for small-matrix work (pilotmodel._blas)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-n", type=int, default=1_000_000)
    args = ap.parse_args()
    c = PAPER.to_coeffs()
    lti = signal.lti(c.num, c.den)
    sys_ctl = control.tf(c.num, c.den)
    b, a, _ = signal.cont2discrete((c.num, c.den), DT, method="foh")
    b = np.asarray(b).ravel()
    rng = np.random.default_rng(0)
    rows = []
    n = 1000
    while n <= args.max_n:
        t = np.arange(n) * DT
        u = np.concatenate([[0.0], np.cumsum(rng.normal(0.0, 0.02, n - 1))])
        delayed = np.interp(t - PAPER.tau, t, u, left=0.0)
        pm.simulate(PAPER, t[:100], u[:100])  # warm-up (imports, first expm)
        rep = 5 if n <= 100_000 else 3
        rep_slow = 3 if n <= 100_000 else 1
        t_pm = best_of(partial(pm.simulate, PAPER, t, u), rep)
        t_lf = best_of(partial(signal.lfilter, b, a, u), rep)
        t_ls = best_of(partial(signal.lsim, lti, delayed, t), rep_slow)
        t_fr = best_of(partial(control.forced_response, sys_ctl, T=t, U=delayed), rep_slow)
        y_pm = pm.simulate(PAPER, t, u).y
        y_ls = signal.lsim(lti, delayed, t)[1]
        y_fr = control.forced_response(sys_ctl, T=t, U=delayed).outputs
        err = {}
        if n <= 10_000:
            ref = closed_form(PAPER, t, u)
            scale = float(np.max(np.abs(ref)))
            err = {"pm": np.max(np.abs(y_pm - ref)) / scale, "lsim": np.max(np.abs(y_ls - ref)) / scale,
                   "fr": np.max(np.abs(y_fr - ref)) / scale}
        rows.append((n, t_pm, t_lf, t_ls, t_fr, err, float(np.max(np.abs(y_pm - y_ls)))))
        n *= 10
    print(f"# pilotmodel.simulate benchmark — {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"control {control.__version__}")
    print()
    print("| N | pilotmodel ms | bare lfilter ms (no delay) | lsim+interp ms | forced_response+interp ms "
          "| lsim / pilotmodel | forced_response / pilotmodel | pilotmodel / lfilter "
          "| error pilotmodel | error lsim+interp | error forced_response+interp |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n, tp, tl, ts, tf, err, _ in rows:
        def e(k: str, err: dict = err) -> str:
            return f"{err[k]:.1e}" if k in err else "—"
        print(f"| {n:.0e} | {tp * 1e3:.2f} | {tl * 1e3:.2f} | {ts * 1e3:.1f} | {tf * 1e3:.1f} | "
              f"{ts / tp:.0f}× | {tf / tp:.0f}× | {tp / tl:.2f}× | {e('pm')} | {e('lsim')} | {e('fr')} |")
    print()
    print("Errors are max |y - y_exact| / max |y_exact| against the closed-form response of the "
          "piecewise-linear input with the exact 0.66667 s delay (66.667 samples).")


if __name__ == "__main__":
    main()
