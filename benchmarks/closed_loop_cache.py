"""Fly JSBSim trials of the paper's drop protocol once per remnant level and keep them (a cache).

Each level flies its own seed (``SEEDS``); trial ``i`` of a level is ``run_trial(spec, pilot,
trial_index=i)``, whose random draws come from the stream ``(seed, 1, i)``: every trial has its
own remnant, independent of the others and of the other levels.  The default protocol: c172p,
60 s at 50 Hz, a 100 ft drop at 5 s, remnant corner 1.6 Hz, the paper's pilot.

Written per level: ``DIR/level_<remnant>.npz`` with arrays ``t``, ``u``, ``y`` (trials x samples),
the external signal ``event_ft``, ``altitude_dev_ft``, the remnant rms, clipped samples; trials
already in the file are kept (the file grows to ``--trials``).

    .venv/bin/python benchmarks/closed_loop_cache.py --cache /tmp/cl_cache [--trials 60] \
        [--levels 0.05 0.1 0.2] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from pilotmodel.flightsim import ExperimentSpec
from pilotmodel.flightsim.experiment import run_trial
from pilotmodel.model import PilotParams
from pilotmodel.signals import Recording

PILOT = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
#: One seed per remnant level (levels never share a draw).
SEEDS = {0.02: 5020, 0.05: 5050, 0.1: 5100, 0.2: 5200}


def seed_of(level: float) -> int:
    return SEEDS.get(level, 5000 + round(1000 * level))


def _fly(job: tuple[float, int]) -> tuple[int, dict[str, np.ndarray | float]]:
    level, i = job
    tr = run_trial(ExperimentSpec(remnant=level, seed=seed_of(level)), PILOT, trial_index=i)
    r = tr.recording
    return i, {"t": r.t, "u": r.u, "y": r.y, "event_ft": r.channels["event_ft"],
               "altitude_dev_ft": r.channels["altitude_dev_ft"], "remnant_rms": tr.remnant_rms,
               "n_clipped": float(tr.n_clipped)}


def path_of(cache: Path, level: float) -> Path:
    return cache / f"level_{level:g}.npz"


def load(cache: Path, level: float, n: int | None = None) -> list[Recording]:
    """The cached trials of one level as recordings (``event_ft``, ``altitude_dev_ft`` channels)."""
    z = np.load(path_of(cache, level))
    m = z["u"].shape[0] if n is None else min(n, z["u"].shape[0])
    return [Recording(t=z["t"], u=z["u"][i], y=z["y"][i],
                      channels={"event_ft": z["event_ft"][i], "altitude_dev_ft": z["altitude_dev_ft"][i]})
            for i in range(m)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--levels", type=float, nargs="+", default=[0.05, 0.1, 0.2])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    keys = ("u", "y", "event_ft", "altitude_dev_ft", "remnant_rms", "n_clipped")
    for level in args.levels:
        p = path_of(args.cache, level)
        old: dict[str, np.ndarray] = dict(np.load(p)) if p.exists() else {}
        have = old["u"].shape[0] if old else 0
        if have >= args.trials:
            print(f"remnant {level:g}: {have} trials cached")
            continue
        t0 = time.perf_counter()
        jobs = [(level, i) for i in range(have + 1, args.trials + 1)]
        with Pool(max(1, min(2, args.workers))) as pool:
            done = sorted(pool.map(_fly, jobs, chunksize=2), key=lambda x: x[0])
        new = {k: np.array([d[k] for _, d in done]) for k in keys}
        out = {k: (np.concatenate([old[k], new[k]]) if old else new[k]) for k in keys}
        out["t"] = done[0][1]["t"]  # type: ignore[assignment]
        out["seed"] = np.array(seed_of(level))
        np.savez(p, **out)
        print(f"remnant {level:g}: {len(jobs)} trials flown in {time.perf_counter() - t0:.0f} s "
              f"(seed {seed_of(level)}), {out['u'].shape[0]} cached; clipped samples "
              f"{int(out['n_clipped'].sum())}", flush=True)


if __name__ == "__main__":
    main()
