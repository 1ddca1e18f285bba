"""Time of ``compare`` (all five structures) on one 81.92 s, 100 Hz multisine recording, in-process,
against another tree of the project (e.g. the previous commit) in the same minutes.

The recording is the one ``identify_structures.py`` times: a precision-model pilot drawn with
seed 7 in closed-loop tracking (``tests/identify/tracking.py``), remnant 20 %, 8192 samples.
Each tree runs in its own process (one BLAS thread), rounds alternate between the trees so
that both see the same load, and every round times ``--repeat`` calls after a warm-up.  The
figures are the best and the median wall time per tree, the CPU time, their ratio and the load
average (``os.getloadavg``) at the start and end.  It also checks that both trees chose the same
structure and reached the same costs (relative difference printed).

    git worktree add --detach /tmp/base HEAD            # the tree to compare against
    .venv/bin/python benchmarks/identify_speed.py --baseline /tmp/base --rounds 4 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

WORKER = r"""
import os, sys, json, time
os.environ["OMP_NUM_THREADS"] = "1"; os.environ["OPENBLAS_NUM_THREADS"] = "1"
root = sys.argv[1]; repeat = int(sys.argv[2]); data = sys.argv[3]
sys.path.insert(0, os.path.join(root, "src")); sys.path.insert(0, data)
import numpy as np
from tracking import tracking_recording
from pilotmodel._blas import limit_blas_threads
from pilotmodel.identify.compare import compare
from pilotmodel.model import get_structure
limit_blas_threads(1)
rng = np.random.default_rng(7)
r = {"K": (1.0, 2.5), "TL": (0.3, 0.7), "TI": (0.7, 3.0), "omega_nm": (7, 15), "zeta_nm": (0.1, 0.5),
     "tau": (0.15, 0.35)}
pilot = get_structure("precision").model({k: float(rng.uniform(*b)) for k, b in r.items()}).to_pilot()
rec, _ = tracking_recording(pilot, remnant=0.2, seed=7)
compare(rec, forcing="ft")
wall, cpu = [], []
for _ in range(repeat):
    t0, c0 = time.perf_counter(), time.process_time()
    cmp = compare(rec, forcing="ft")
    wall.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
print(json.dumps({"wall": wall, "cpu": cpu, "chosen": cmp.chosen,
                  "costs": {row.structure: row.result.cost for row in cmp.rows}}))
"""


def run(root: Path, repeat: int) -> dict:
    data = str(HERE / "tests" / "identify")
    out = subprocess.run([sys.executable, "-c", WORKER, str(root), str(repeat), data],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another tree of the project (a git worktree)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3, help="timed calls per round (after a warm-up)")
    args = ap.parse_args()
    trees = {"new": HERE}
    if args.baseline is not None:
        trees["old"] = args.baseline.resolve()
    load0 = os.getloadavg()
    res: dict[str, dict[str, list]] = {k: {"wall": [], "cpu": []} for k in trees}
    last: dict[str, dict] = {}
    for i in range(args.rounds):
        order = list(trees) if i % 2 == 0 else list(trees)[::-1]
        for k in order:
            o = run(trees[k], args.repeat)
            res[k]["wall"] += o["wall"]
            res[k]["cpu"] += o["cpu"]
            last[k] = o
            print(f"round {i + 1} {k}: " + ", ".join(f"{t:.3f}" for t in o["wall"]) + f" s (load "
                  f"{os.getloadavg()[0]:.2f})", flush=True)
    load1 = os.getloadavg()
    print(f"load average at start {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, at end "
          f"{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    for k in trees:
        w, c = res[k]["wall"], res[k]["cpu"]
        print(f"{k} ({trees[k]}): best {min(w):.3f} s, median {statistics.median(w):.3f} s wall; CPU best "
              f"{min(c):.3f} s, median {statistics.median(c):.3f} s ({len(w)} calls); "
              f"chose {last[k]['chosen']}")
    if "old" in trees:
        bw = min(res["new"]["wall"]) / min(res["old"]["wall"])
        mw = statistics.median(res["new"]["wall"]) / statistics.median(res["old"]["wall"])
        mc = statistics.median(res["new"]["cpu"]) / statistics.median(res["old"]["cpu"])
        print(f"ratio new/old: best {bw:.3f}, median wall {mw:.3f}, median CPU {mc:.3f}")
        for s, c in last["new"]["costs"].items():
            o = last["old"]["costs"].get(s)
            if o is not None:
                print(f"  {s:10s} cost new {c:.10g} old {o:.10g} (relative {(c - o) / o:+.2e})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
