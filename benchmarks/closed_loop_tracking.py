"""The tracking task's recordings through the command line: frf, fit --structure auto, compare.

Flies ``pilotmodel experiment --task tracking`` (c172p, default precision-model pilot with
neuromuscular dynamics, multisine target and disturbance, 81.92 s windows at 100 Hz after an
8.08 s run-in, remnant 20 % of the control variance), then, on the recorded CSV files:

- ``pilotmodel frf --forcing-col target|disturbance``: the measured H at the forcing frequencies
  against the true pilot's (truth.json), error in dB and degrees;
- ``pilotmodel fit --structure auto`` (all runs jointly; the recordings carry target and
  disturbance, so the closed-loop fit is used) and the same with ``--direct``;
- ``pilotmodel fit --domain frequency --structure auto --forcing-col target``;
- ``pilotmodel compare`` on all runs but the last, validated on the last.

Prints Markdown tables for BENCHMARKS.md.

    .venv/bin/python benchmarks/closed_loop_tracking.py [--runs 4] [--track pitch] [--seed 41]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pilotmodel._blas import limit_blas_threads
from pilotmodel.model import get_structure


def cli(*args: str) -> dict:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pilotmodel", *args], capture_output=True, text=True,
                         check=False)
    if res.returncode != 0:
        raise SystemExit(f"pilotmodel {' '.join(args)} failed: {res.stderr}")
    out = json.loads(res.stdout) if "--json" in args else {}
    out["_seconds"] = time.perf_counter() - t0
    return out


def main() -> None:
    limit_blas_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--track", choices=("pitch", "altitude"), default="pitch")
    ap.add_argument("--seed", type=int, default=41)
    ap.add_argument("--remnant-fraction", type=float, default=0.2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        exp = cli("experiment", "--task", "tracking", "--track", args.track, "--trials", str(args.runs),
                  "--seed", str(args.seed), "--remnant-fraction", str(args.remnant_fraction),
                  "--out", str(d), "--json", "--quiet")
        truth = json.loads((d / "truth.json").read_text())
        st = get_structure(truth["structure"])
        model = st.model(**truth["params"])
        files = sorted(str(p) for p in d.glob("track*.csv"))
        fr = [100 * r["remnant_fraction"] for r in exp["trials"]]
        print(f"{args.track} tracking, {args.runs} runs (seed {args.seed}), remnant "
              f"{min(fr):.1f}-{max(fr):.1f} % of the control variance, flown in {exp['_seconds']:.0f} s; "
              f"truth {truth['structure']} "
              + ", ".join(f"{k} {v:g}" for k, v in truth["params"].items()))
        print("\n| forcing | omega rad/s | true dB | measured dB (± 1 sd) | true deg | measured deg "
              "| error dB / deg |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for col in ("target", "disturbance"):
            f = cli("frf", *files, "--forcing-col", col, "--json")
            w = np.array(f["omega"])
            H = model.freqresp(w)
            tdb, tdeg = 20 * np.log10(np.abs(H)), np.degrees(np.unwrap(np.angle(H)))
            mdb, mdeg = np.array(f["mag_db"]), np.array(f["phase_deg"])
            sdb = np.array(f.get("mag_db_std", [np.nan] * w.size))
            dphase = (mdeg - tdeg + 180) % 360 - 180
            for i in range(w.size):
                print(f"| {col} | {w[i]:.2f} | {tdb[i]:.2f} | {mdb[i]:.2f} ± {sdb[i]:.2f} | "
                      f"{tdeg[i]:.1f} | {tdeg[i] + dphase[i]:.1f} | {mdb[i] - tdb[i]:+.2f} / "
                      f"{dphase[i]:+.1f} |")
            print(f"| {col}: median abs error | | | | | | {np.median(np.abs(mdb - tdb)):.2f} dB / "
                  f"{np.median(np.abs(dphase)):.1f} deg |")
        print("\n| fit | chosen | " + " | ".join(st.names) + " | all in 95 % CI | s |")
        print("|---|---|" + "---:|" * len(st.names) + "---|---:|")
        auto = ("fit", *files, "--structure", "auto", "--json")
        runs = [("fit --structure auto (closed loop, default)", auto),
                ("fit --structure auto --direct", (*auto, "--direct")),
                ("fit --domain frequency --structure auto",
                 (*auto, "--domain", "frequency", "--forcing-col", "target"))]
        for label, a in runs:
            r = cli(*a)
            chosen = r.get("structure")
            vals = r.get("params") or {}
            ci = r.get("ci95") or {}
            cells = []
            inside = chosen == truth["structure"]
            for k in st.names:
                if k in vals:
                    cells.append(f"{vals[k]:.4g} [{ci[k][0]:.3g}, {ci[k][1]:.3g}]" if k in ci
                                 else f"{vals[k]:.4g}")
                    if k in ci:
                        inside = inside and ci[k][0] <= truth["params"][k] <= ci[k][1]
                else:
                    cells.append("-")
            print(f"| {label} | {chosen} | " + " | ".join(cells) + f" | {'yes' if inside else 'no'} | "
                  f"{r['_seconds']:.0f} |")
        print("| truth | " + truth["structure"] + " | "
              + " | ".join(f"{truth['params'][k]:g}" for k in st.names) + " | | |")
        if len(files) > 1:
            c = cli("compare", *files[:-1], "--validate", files[-1], "--forcing-col", "target", "--json")
            print(f"\ncompare ({len(files) - 1} runs, validated on the last; {c['_seconds']:.0f} s): chosen "
                  f"{c.get('chosen')!r}; {c.get('reason', '')}")
            for row in c.get("rows", []):
                print(f"- {row.get('structure')}: BIC {row.get('bic', float('nan')):.1f}, validation VAF "
                      f"{row.get('vaf_validation', float('nan')):.1f} %, median miss "
                      f"{row.get('median_db', float('nan')):.2f} dB")


if __name__ == "__main__":
    main()
