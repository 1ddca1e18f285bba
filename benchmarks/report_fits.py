"""CPU time of a report on one multisine recording, and how many fits it makes.

The report fits the model (``--structure``) and then fits the structures of its model-selection
table.  Where its main fit is the direct fit of the same recordings, that fit fills its row of
the table instead of being made again, and with ``auto`` every structure's fit does.  This script
counts the fits (calls of ``fit_for_table``, the table's own fitting, and of ``fit``/``fit_auto``)
and times ``make_report`` in-process, so the same script run on two trees
(``PYTHONPATH=tree/src``), alternately, gives the before/after ratio on the same data.

The recording: a precision-model pilot (K 1.6, TL 0.5 s, TI 1.5 s, omega_nm 11 rad/s, zeta_nm
0.3, tau 0.25 s) on the tracking error of 10 sines on whole periods of 81.92 s at 100 Hz, with
20 % of the control variance as remnant (white noise through 1/(0.2 s + 1)); open loop.

Run: PYTHONPATH=TREE/src .venv/bin/python benchmarks/report_fits.py [--repeat 3] [--json F]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import resource
import time

import numpy as np
from scipy.signal import lfilter

from pilotmodel.model import get_structure
from pilotmodel.report.pipeline import ReportSpec, make_report
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate

N, DT = 8192, 0.01
BINS = (6, 11, 19, 27, 41, 59, 83, 113, 157, 211)


def recording(seed: int = 7) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT
    w = 2 * np.pi * np.array(BINS) / (N * DT)
    amps = 1.0 / (1.0 + (w / 3.0) ** 2)
    e = (amps * np.sin(np.outer(t, w) + rng.uniform(0, 2 * np.pi, w.size))).sum(axis=1)
    pilot = get_structure("precision").model(K=1.6, TL=0.5, TI=1.5, omega_nm=11.0, zeta_nm=0.3, tau=0.25)
    u = simulate(pilot, t, e).y
    a = np.exp(-DT / 0.2)
    n = lfilter([1 - a], [1, -a], rng.standard_normal(N))
    n *= np.sqrt(0.2 / 0.8 * np.var(u) / np.var(n))      # remnant 20 % of the control variance
    return Recording(t=t, u=e, y=u + n, input_name="e", output_name="u")


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _count_fits() -> dict[str, int]:
    """Wrap the fitting entry points the report reaches and count their calls."""
    import pilotmodel.identify.compare as cmp
    import pilotmodel.identify.fit as fit_mod
    import pilotmodel.report.pipeline as pipe

    counts = {"table": 0, "main": 0}

    def wrap(mod: object, name: str, key: str) -> None:
        real = getattr(mod, name, None)
        if real is None:
            return

        def inner(*a: object, **k: object) -> object:
            counts[key] += 1
            return real(*a, **k)
        setattr(mod, name, inner)

    wrap(cmp, "fit_for_table", "table")
    for name in ("fit", "fit_auto", "fit_recordings"):
        wrap(pipe, name, "main")
    del fit_mod
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rec = recording()
    counts = _count_fits()
    out = {}
    for structure in ("paper", "auto"):
        from pilotmodel.identify import FitSpec
        spec = ReportSpec(fit_spec=FitSpec(structure=structure), per_trial=False)
        cpu = []
        try:
            for _ in range(args.repeat):
                counts.update(table=0, main=0)
                c0, t0 = _cpu(), time.perf_counter()
                rep = make_report([rec], spec=spec)
                cpu.append(_cpu() - c0)
                wall = time.perf_counter() - t0
        except Exception as exc:    # an older tree may fail here: say so, go on
            out[structure] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"--structure {structure}: failed, {type(exc).__name__}: {exc}")
            continue
        rows = rep.results["model_selection"]["rows"]
        out[structure] = {"cpu_s": cpu, "median_cpu_s": float(np.median(cpu)), "last_wall_s": wall,
                          "table_fits": counts["table"], "structures": [r["structure"] for r in rows],
                          "fitted": rep.results["forms"].get("structure", "paper"),
                          "chosen": rep.results["model_selection"]["chosen"]}
        print(f"--structure {structure}: CPU {np.median(cpu):.2f} s (median of {args.repeat}: "
              f"{', '.join(f'{c:.2f}' for c in cpu)}), main fit {out[structure]['fitted']}, "
              f"table fits {counts['table']} for {len(rows)} rows, table's choice "
              f"{out[structure]['chosen']}; load {os.getloadavg()[0]:.1f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
