"""Benchmark: cost of one step of the exported filter against the Python simulation per sample.

For the paper's model (and a third-order precision model) at 50 and 100 Hz, in one run:

- the exported C module (``pilot_filter_step``) in double, float, Q31 and Q15, compiled
  with the system compiler at ``-O2``, timed over about 2e6 steps in the harness;
- ``pilotmodel.simulate`` (the toolkit's exact simulation: whole-array ``lfilter`` route)
  per sample, on 1e4 and 1e6 samples (best of 3);
- the same recursion stepped one sample at a time in Python
  (:meth:`pilotmodel.export.DiscreteFilter.run`), what a Python real-time loop costs;
- the FMU's step through fmpy (``simulate_fmu``, per communication step) and the Octave
  script (its loop), per sample.

Accuracy of each against ``pilotmodel.simulate`` is printed beside the cost (relative to
the output scale).  Usage: ``python benchmarks/export_c.py [--markdown]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from pilotmodel._blas import limit_blas_threads
from pilotmodel.export import c_module, discretize, export_files
from pilotmodel.export._toolchain import find_compiler, run_c_filter
from pilotmodel.export.targets import _run_fmu, _run_octave
from pilotmodel.model import PilotParams, get_structure
from pilotmodel.simulation import simulate_tf

MODELS = {
    "paper": PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667),
    "precision (3rd order)": get_structure("precision").model(K=3.0, TL=0.5, TI=1.0,
                                                              omega_nm=12.0, zeta_nm=0.3, tau=0.2),
}


def best(fn, n: int = 3) -> float:  # type: ignore[no-untyped-def]
    b = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        b = min(b, time.perf_counter() - t0)
    return b


def walk(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(np.cumsum(rng.normal(scale=0.02, size=n)), -1.0, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    limit_blas_threads(1)
    cc = find_compiler()
    print(f"# {platform.machine()} {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"compiler {cc}")
    rows = []
    for name, m in MODELS.items():
        for rate in (50.0, 100.0):
            f = discretize(m.num, m.den, m.tau, rate_hz=rate)
            u = walk(20000)
            t = np.arange(u.size) / rate
            ref = simulate_tf(m.num, m.den, t, u, tau=m.tau).y
            scale = float(np.max(np.abs(ref)))
            sim = {}
            for n in (10_000, 1_000_000):
                uu = walk(n, seed=2)
                tt = np.arange(n) / rate
                sim[n] = best(lambda uu=uu, tt=tt, m=m: simulate_tf(m.num, m.den, tt, uu, tau=m.tau)) / n
            py = best(lambda f=f, u=u: f.run(u), 1) / u.size
            row = {"model": name, "rate": rate, "sim_1e4_ns": sim[10_000] * 1e9,
                   "sim_1e6_ns": sim[1_000_000] * 1e9, "python_step_ns": py * 1e9}
            for prec in ("double", "float", "q31", "q15"):
                mod = c_module(f, precision=prec)  # type: ignore[arg-type]
                r = run_c_filter(mod.files(), u, timing_reps=100)
                err = float(np.max(np.abs(r.y - ref))) / scale
                row[f"{prec}_ns"] = float(r.ns_per_step or float("nan"))
                row[f"{prec}_err"] = err
                if mod.fixed is not None:
                    row[f"{prec}_bound"] = mod.fixed.error_bound_double / scale
            if rate == 50.0:
                uf = u[:5000]
                tf = t[:5000]
                reff = ref[:5000]
                e = export_files(m, to="fmu", rate_hz=rate)
                t0 = time.perf_counter()
                y, _ = _run_fmu(e, tf, uf)
                row["fmu_ns"] = (time.perf_counter() - t0) / uf.size * 1e9
                row["fmu_err"] = float(np.max(np.abs(y - reff))) / scale
                e = export_files(m, to="octave", rate_hz=rate)
                y, det = _run_octave(e, tf, uf, 300.0)
                row["octave_ns"] = det["octave_wall_s"] / uf.size * 1e9
                row["octave_err"] = float(np.max(np.abs(y - reff))) / scale
            rows.append(row)
            print(row, flush=True)
    if args.markdown:
        print("\n| model | rate | C double | C float | C Q31 | C Q15 | simulate 1e4 | simulate 1e6 "
              "| Python step | simulate 1e6 / C double |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(f"| {r['model']} | {r['rate']:g} Hz | {r['double_ns']:.3g} | {r['float_ns']:.3g} "
                  f"| {r['q31_ns']:.3g} | {r['q15_ns']:.3g} | {r['sim_1e4_ns']:.3g} "
                  f"| {r['sim_1e6_ns']:.3g} | {r['python_step_ns']:.3g} "
                  f"| {r['sim_1e6_ns'] / r['double_ns']:.2g}x |")
        print("\n| model | rate | err double | err float | err Q31 (bound) | err Q15 (bound) "
              "| FMU err, ns/step | Octave err, ns/sample |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            fmu = (f"{r['fmu_err']:.1e}, {r['fmu_ns']:.3g}" if "fmu_ns" in r else "")
            octv = (f"{r['octave_err']:.1e}, {r['octave_ns']:.3g}" if "octave_ns" in r else "")
            print(f"| {r['model']} | {r['rate']:g} Hz | {r['double_err']:.1e} | {r['float_err']:.1e} "
                  f"| {r['q31_err']:.1e} ({r['q31_bound']:.1e}) | {r['q15_err']:.1e} "
                  f"({r['q15_bound']:.1e}) | {fmu} | {octv} |")


if __name__ == "__main__":
    main()
