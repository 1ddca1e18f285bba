"""Benchmark of batch identification: N synthetic recordings (60 s at 30 Hz) fitted with
1 local worker, 2 local workers, and a local Dask cluster of 2 worker processes, in the same run.

Reports wall time, fits per second, speed-up against one worker, the mean time of one fit (from the
table's ``wall_time_s``), the overhead per task (wall x workers - the fits' own time, per task) and
the time 10,000 fits would take at the measured rate.  Each configuration writes its own results
table; the tables are checked to hold the same estimates.  Each Dask cluster first runs a warm-up
batch of 6 recordings (timed and shown apart), so the figures are those of a cluster in use — whose
workers have imported the fitting code, as the pool's forked workers have from this process.  Beside
the wall-clock figures, the CPU time of every process involved (this one, the pool's workers, the
nannies, Dask workers and scheduler) per fit: on a shared machine the wall-clock ratios follow the
other jobs (a configuration of more processes gets more of a contended CPU), the CPU per fit does not.

    .venv/bin/python benchmarks/studies_batch.py --n 200          # a quick run
    .venv/bin/python benchmarks/studies_batch.py --n 10000        # the issue's size
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from pilotmodel.studies.batch_driver import run_batch
from pilotmodel.studies.store import read_results
from pilotmodel.studies.synthetic import make_study


def _make_chunk(args: tuple[str, int, int, int]) -> int:
    folder, first_pilot, n_pilots, n_trials = args
    make_study(folder, n_pilots=n_pilots, n_trials=n_trials, duration_s=60.0, rate_hz=30.0,
               seed=first_pilot, name=f"q{first_pilot:05d}_{{pilot:02d}}_trial{{trial:02d}}.csv")
    return n_pilots * n_trials


def make_data(folder: Path, n: int, trials_per_pilot: int = 20) -> None:
    """n recordings, 20 per pilot, written by 2 processes."""
    pilots = max(1, n // trials_per_pilot)
    jobs = []
    for i in range(0, pilots, 10):
        k = min(10, pilots - i)
        jobs.append((str(folder), i, k, trials_per_pilot))
    rest = n - pilots * trials_per_pilot
    if rest > 0:
        jobs.append((str(folder), pilots + 1, 1, rest))
    with ProcessPoolExecutor(2) as ex:
        made = sum(ex.map(_make_chunk, jobs))
    assert made == n, (made, n)


_SAMPLER = r"""
import json, sys, select, psutil
root = psutil.Process(int(sys.argv[1])); me = psutil.Process().pid
first, last, started = {}, {}, True
while True:
    for p in [root, *root.children(recursive=True)]:
        if p.pid == me:
            continue
        try:
            t = p.cpu_times()
        except psutil.Error:
            continue
        first.setdefault(p.pid, t.user + t.system if started else 0.0)
        last[p.pid] = t.user + t.system
    if started:
        print("ready", flush=True)
    started = False
    if select.select([sys.stdin], [], [], 0.1)[0]:
        break
print(json.dumps(sum(last[p] - first[p] for p in last)), flush=True)
"""


class CpuMeter:
    """CPU time (user + system) of this process and all its descendants while the block runs.

    A separate sampler process reads the descendants (pool workers, nannies, Dask workers, a
    command-line scheduler) every 0.1 s — not a thread here: a second thread in this process would
    make the pool start its workers by forkserver instead of fork.  A process that ends between two
    samples loses at most its last 0.1 s.  Unlike wall time, the sum hardly depends on what else the
    machine runs: it is what a fit costs with everything its configuration needs around it.
    """

    def __enter__(self) -> CpuMeter:
        self._proc = subprocess.Popen([sys.executable, "-c", _SAMPLER, str(os.getpid())],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self._proc.stdout is not None
        self._proc.stdout.readline()  # "ready": the first sample is taken
        return self

    def __exit__(self, *exc: object) -> None:
        out, _ = self._proc.communicate("stop\n", timeout=60)
        self.cpu_s = float(out.strip().splitlines()[-1])


def _measure(label: str, data: Path, out: Path, *, workers: int | None = None,
             scheduler: str | None = None, warm: Path | None = None) -> dict[str, float | str]:
    cold = math.nan
    if warm is not None:
        # a cluster that has run one batch already: its workers have imported the fitting code
        # (a pool's forked workers inherit it from this process); the first batch's time is shown
        wout = out.with_name(out.stem + "-warmup.csv")
        wout.unlink(missing_ok=True)
        t0 = time.perf_counter()
        run_batch(warm, out=wout, workers=workers, scheduler=scheduler, handle_signals=False)
        cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    with CpuMeter() as meter:
        res = run_batch(data, out=out, workers=workers, scheduler=scheduler, handle_signals=False)
    wall = time.perf_counter() - t0
    tab = read_results(out)
    fit_s = tab.column("wall_time_s")
    n = tab.n_rows
    used = res.workers
    print(f"{label}: {n} rows in {wall:.1f} s", file=sys.stderr)
    return {"label": label, "n": n, "errors": res.n_error, "wall": wall, "rate": n / wall,
            "fit_mean": float(np.mean(fit_s)), "overhead": (wall * used - float(np.sum(fit_s))) / n,
            "workers": used, "table": str(out), "cold": cold,
            "cpu_per_fit": meter.cpu_s / n}


@contextlib.contextmanager
def _cli_cluster(folder: Path) -> Iterator[str]:
    """``dask scheduler`` and two ``dask worker`` processes (1 thread each) on 127.0.0.1."""
    folder.mkdir(parents=True, exist_ok=True)
    dask = [str(Path(sys.executable).with_name("dask"))]
    sfile = folder / "scheduler.json"
    sfile.unlink(missing_ok=True)
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sfile)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        while not sfile.exists() or not sfile.read_text().strip():
            time.sleep(0.1)
        for k in (1, 2):
            procs.append(subprocess.Popen([*dask, "worker", "--scheduler-file", str(sfile), "--nthreads", "1",
                                           "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{k}",
                                           "--local-directory", str(folder / f"w{k}")],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          start_new_session=True))
        import distributed

        address = json.loads(sfile.read_text())["address"]
        with distributed.Client(address, set_as_default=False) as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(30)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200, help="number of recordings (default 200)")
    ap.add_argument("--only", nargs="+", choices=("w1", "w2", "dask", "dask-cli"),
                    default=["w1", "w2", "dask", "dask-cli"],
                    help="configurations to run (default all: 1 worker, 2 workers, Dask LocalCluster, "
                         "Dask scheduler + workers from the command line)")
    ap.add_argument("--keep", metavar="DIR", help="keep the data and tables in DIR")
    args = ap.parse_args(argv)
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="pm-bench-studies-"))
    data = root / "data"
    data.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if len(list(data.glob("*.csv"))) != args.n:
        for f in data.glob("*.csv"):
            f.unlink()
        make_data(data, args.n)
        print(f"made {args.n} recordings (60 s at 30 Hz) in {time.perf_counter() - t0:.1f} s under {root}",
              file=sys.stderr)
    for name in ("w1.csv", "w2.csv", "dask.csv", "dask-cli.csv"):
        (root / name).unlink(missing_ok=True)
    warm = root / "warmup"
    if len(list(warm.glob("*.csv"))) != 6:
        warm.mkdir(exist_ok=True)
        make_study(warm, n_pilots=1, n_trials=6, duration_s=60.0, rate_hz=30.0, seed=424242,
                   name="w{pilot:02d}_trial{trial:02d}.csv")
    rows = []
    if "w1" in args.only:
        rows.append(_measure("1 local worker (in process)", data, root / "w1.csv", workers=1))
    if "w2" in args.only:
        rows.append(_measure("2 local workers (process pool)", data, root / "w2.csv", workers=2))
    if "dask" in args.only:
        import distributed  # the 'dask' extra

        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=None, silence_logs=40) as cluster:
            rows.append(_measure("Dask LocalCluster, 2 workers", data, root / "dask.csv",
                                 scheduler=cluster.scheduler_address, warm=warm))
    if "dask-cli" in args.only:
        with _cli_cluster(root / "cluster") as address:
            rows.append(_measure("Dask scheduler + 2 `dask worker` (CLI, nanny)", data, root / "dask-cli.csv",
                                 scheduler=address, warm=warm))
    # the same estimates in every table, to a tiny fraction of their standard errors (the optimizer's
    # stopping point can move in the last digits with numpy's alignment-dependent SIMD sums)
    ref = {r["file"]: r for r in read_results(rows[0]["table"]).rows}
    worst = 0.0
    for r in rows[1:]:
        for x in read_results(r["table"]).rows:
            y = ref[x["file"]]
            for p in ("K", "T1", "T2", "T3", "tau"):
                if y[f"{p}_std"] > 0:
                    worst = max(worst, abs(x[p] - y[p]) / y[f"{p}_std"])
    assert worst < 0.01, worst
    base = float(rows[0]["wall"])
    print(f"\nN = {args.n} recordings, 60 s at 30 Hz (1801 samples), {os.cpu_count()} CPU(s)\n")
    print("| configuration | wall s | fits/s | speed-up vs 1 worker | mean fit s | overhead per task ms "
          "| CPU s per fit, all processes | 10,000 fits would take |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        est = 10_000 / float(r["rate"])
        print(f"| {r['label']} | {float(r['wall']):.1f} | {float(r['rate']):.2f} | "
              f"{(base / float(r['wall'])) if rows[0]['workers'] == 1 else math.nan:.2f}× | "
              f"{float(r['fit_mean']):.3f} | "
              f"{1e3 * float(r['overhead']):.1f} | {float(r['cpu_per_fit']):.3f} | {est / 60:.1f} min |")
    pool = next((r for r in rows if r["label"].startswith("2 local")), None)
    if pool is not None:
        print("\n| Dask configuration | mean fit / pool's | throughput / pool's | CPU per fit / pool's "
              "| first batch (6 fits, cold workers) s |")
        print("|---|---:|---:|---:|---:|")
        for r in rows:
            if str(r["label"]).startswith("Dask"):
                print(f"| {r['label']} | {float(r['fit_mean']) / float(pool['fit_mean']):.3f} | "
                      f"{float(r['rate']) / float(pool['rate']):.3f} | "
                      f"{float(r['cpu_per_fit']) / float(pool['cpu_per_fit']):.3f} | "
                      f"{float(r['cold']):.1f} |")
    print(f"\nAll tables hold the same estimates: largest difference {worst:.1e} standard errors.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
