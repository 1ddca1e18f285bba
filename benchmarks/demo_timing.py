"""Wall time of `pilotmodel demo` and `pilotmodel report`, stage by stage.

No peer program runs this chain: its figure of merit is the demo's run time, under 3 minutes on
2 cores.  This script runs the full demo once (3 JSBSim trials of 60 s, the fit, the state-space
check, the ARC synthesis, ngspice transient + AC + Laplace-source check, 200 Monte Carlo runs,
the report) and a report on three simulated 40 s recordings without the circuit, and prints a
Markdown table of the stage times.

Run: .venv/bin/python benchmarks/demo_timing.py
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from pilotmodel._blas import limit_blas_threads
from pilotmodel.demo import DemoSpec, run_demo
from pilotmodel.model import PilotParams
from pilotmodel.report.pipeline import ReportSpec, make_report, write_report
from pilotmodel.signals import Provenance, Recording
from pilotmodel.simulation import simulate

TARGET_S = 180.0


def _cpu() -> float:
    """CPU seconds of this process and its finished children (ngspice), user + system."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _recordings() -> list[Recording]:
    truth = PilotParams(K=1.15, T1=0.9, T2=0.12, T3=2.1, tau=0.42)
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 40.0 + 1e-9, 0.02)
    out = []
    for i in range(3):
        u = (-np.where(t >= 2.0 + i, np.exp(-np.clip(t - 3.0 - i, 0, None) / 3.0), 0.0)
             + 0.5 * np.where(t >= 22.0, np.exp(-np.clip(t - 22.0, 0, None) / 2.0), 0.0))
        y = simulate(truth, t, u).y
        y = y + np.sqrt(np.mean(y ** 2)) / 10 ** 1.5 * rng.standard_normal(t.size)
        out.append(Recording(t=t, u=u, y=y, provenance=Provenance(file=f"trial_{i + 1:02d}.csv")))
    return out


def main() -> None:
    limit_blas_threads(1)  # the process is ours: one BLAS thread for small-matrix work (pilotmodel._blas)
    print(f"# pilotmodel demo / report timing ({os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f})\n")
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), _cpu()
        outcome = run_demo(Path(tmp) / "demo", DemoSpec())
        demo_s, demo_cpu = time.perf_counter() - t0, _cpu() - c0
        st = outcome.stage_s
        rows = [("flight tests (JSBSim, 3 × 60 s)", st.get("flight_tests_s")),
                ("joint fit (3 recordings)", st.get("fit_s")),
                ("per-trial fits (3)", st.get("trial_fits_s")),
                ("circuit: synthesis + ngspice + 200 Monte Carlo runs", st.get("circuit_s")),
                ("whole demo (incl. figures and files)", demo_s)]
        print("| demo stage | wall s |\n|---|---:|")
        for name, sec in rows:
            print(f"| {name} | {sec:.1f} |" if sec is not None else f"| {name} | — |")
        print(f"\ndemo: {demo_s:.1f} s = {demo_s / TARGET_S:.2f} × the 3-minute target "
              f"({demo_cpu:.1f} s of CPU with ngspice's; remnant {DemoSpec().remnant:g}); "
              f"recovery within tolerance: {outcome.within_tolerance}; errors "
              + ", ".join(f"{k} {v:+.3f}" for k, v in outcome.errors.items()))
        recs = _recordings()
        t0 = time.perf_counter()
        rep = make_report(recs, spec=ReportSpec())
        build_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        files = write_report(rep, Path(tmp) / "report")
        write_s = time.perf_counter() - t0
        size = files.html.stat().st_size
        print(f"\nreport on 3 simulated recordings (40 s, 50 Hz), no circuit: build {build_s:.1f} s "
              f"(fit {rep.results['timings']['fit_s']:.2f} s, per-trial fits "
              f"{rep.results['timings']['trial_fits_s']:.2f} s), write {write_s:.2f} s, "
              f"{len(files.figures)} figures, report.html {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
