"""Start-up time of the command line and of ``import pilotmodel``, as ratios to ``import numpy``.

Every figure is the wall time of a fresh process (the way a user meets it), measured round-robin
over all the cases so that machine load falls on each alike; best and median of ``--repeat`` runs.

Targets (each measured against its peer in the same run):

* ``pilotmodel --help``, every ``pilotmodel CMD --help``, ``pilotmodel --version``,
  ``import pilotmodel`` and a refused input (a missing file, exit status 2): <= 2x
  ``python -c "import numpy"``;
* ``pilotmodel fit`` of a 60 s, 100 Hz recording (written here with the paper's model and 30 dB
  noise), the whole command: < (``python -c "import scipy.signal"``) + 0.3 s.

Usage::

    .venv/bin/python benchmarks/cli_startup.py [--repeat 7] [--json] [--before SRC]

``--before SRC`` also times every pilotmodel case with ``PYTHONPATH=SRC`` (e.g. the ``src`` folder
of an older checkout: ``git archive OLD | tar -x -C /tmp/old``), interleaved with the others, so
that before and after are measured in the same run.

Bytecode: an installed package runs from the ``.pyc`` files pip writes at install, and so do numpy
and scipy here.  A source checkout gets them on its first run, unless ``PYTHONDONTWRITEBYTECODE``
is set: then Python compiles every pilotmodel module again in every process (about 0.1 s on the fit
path of a quiet machine), a cost no installed copy pays.  So the script first byte-compiles the
pilotmodel package it times (``compileall``, as pip does; stale files only), unless
``--no-compile`` asks to measure the checkout as it stands.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import pilotmodel
from pilotmodel import PilotParams, simulate
from pilotmodel.cli import COMMANDS

PAPER = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
HELP_RATIO = 2.0
FIT_MARGIN_S = 0.3


def _cli() -> list[str]:
    """The installed ``pilotmodel`` script beside this interpreter, else ``python -m pilotmodel.cli``."""
    script = Path(sys.executable).with_name("pilotmodel")
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    found = shutil.which("pilotmodel")
    return [found] if found else [sys.executable, "-m", "pilotmodel.cli"]


def _recording(path: Path) -> None:
    """A 60 s, 100 Hz step trial of the paper's pilot (altitude drop at 2 s, second event at 30 s)."""
    rng = np.random.default_rng(1)
    t = np.round(np.arange(6000) * 0.01, 10)
    s1, s2 = np.clip(t - 2.0, 0.0, None), np.clip(t - 30.0, 0.0, None)
    u = np.where(t >= 2.0, -np.exp(-s1 / 4.0) * np.cos(2 * np.pi * 0.08 * s1), 0.0)
    u = u + np.where(t >= 30.0, 0.5 * np.exp(-s2 / 3.0), 0.0)
    y = np.asarray(simulate(PAPER, t, u).y)
    y = y + rng.normal(0.0, np.sqrt(np.mean(y**2)) / 10 ** (30 / 20), t.size)
    rows = "\n".join(f"{a:.6g},{b:.6f},{c:.6f}" for a, b, c in zip(t, u, y, strict=True))
    path.write_text("time,input,output\n" + rows + "\n", encoding="utf-8")


def _commands() -> list[str]:
    # COMMANDS holds names; an older checkout's held the modules themselves
    return [c if isinstance(c, str) else c.__name__.rsplit("._", 1)[-1] for c in COMMANDS]


def _cases(work: Path) -> dict[str, tuple[list[str], int]]:
    """name -> (command line, expected exit status)."""
    py, cli = sys.executable, _cli()
    rec = work / "rec60.csv"
    _recording(rec)
    cases: dict[str, tuple[list[str], int]] = {
        "import numpy": ([py, "-c", "import numpy"], 0),
        "import scipy.signal": ([py, "-c", "import scipy.signal"], 0),
        "import pilotmodel": ([py, "-c", "import pilotmodel"], 0),
        "pilotmodel --help": ([*cli, "--help"], 0),
        "pilotmodel --version": ([*cli, "--version"], 0),
    }
    for name in _commands():
        cases[f"pilotmodel {name} --help"] = ([*cli, name, "--help"], 0)
    cases["fit missing.csv (exit 2)"] = ([*cli, "fit", str(work / "missing.csv")], 2)
    cases["simulate, missing model (exit 2)"] = (
        [*cli, "simulate", "--model", str(work / "missing.json"), "--input", str(rec),
         "--out", str(work / "o.csv")], 2)
    cases["fit 60 s at 100 Hz --json"] = ([*cli, "fit", str(rec), "--json", "--quiet"], 0)
    return cases


def _run_once(cmd: list[str], expect: int, env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=600, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != expect:
        raise SystemExit(f"{' '.join(cmd)}: exit {proc.returncode}, expected {expect}\n{proc.stderr}")
    return wall


BEFORE = "before: "
#: The cases an older checkout is timed on too (commands it may lack are left out).
BEFORE_CASES = ("import pilotmodel", "pilotmodel --help", "pilotmodel --version", "pilotmodel model --help",
                "pilotmodel fit --help", "pilotmodel realize --help", "fit missing.csv (exit 2)",
                "simulate, missing model (exit 2)", "fit 60 s at 100 Hz --json")


def compile_bytecode(before: str | None = None) -> None:
    """Byte-compile the pilotmodel package being timed (and the ``--before`` one), as pip does."""
    for src in (Path(pilotmodel.__file__).parent, *([Path(before) / "pilotmodel"] if before else [])):
        if not compileall.compile_dir(str(src), quiet=1):
            raise SystemExit(f"{src}: byte-compiling failed")


def measure(repeat: int, before: str | None = None) -> dict[str, dict[str, float]]:
    """Best and median wall time of every case (seconds), round-robin over ``repeat`` rounds."""
    with tempfile.TemporaryDirectory() as tmp:
        runs = {name: (cmd, expect, None) for name, (cmd, expect) in _cases(Path(tmp)).items()}
        if before:
            env = dict(os.environ, PYTHONPATH=str(Path(before).resolve()))
            runs |= {BEFORE + name: (cmd, expect, env) for name, (cmd, expect, _) in runs.items()
                     if name in BEFORE_CASES}
        times: dict[str, list[float]] = {name: [] for name in runs}
        for cmd, expect, env in runs.values():  # one warm-up round: file-system caches
            _run_once(cmd, expect, env)
        for _ in range(repeat):
            for name, (cmd, expect, env) in runs.items():
                times[name].append(_run_once(cmd, expect, env))
    return {name: {"best_s": min(v), "median_s": statistics.median(v)} for name, v in times.items()}


#: The margin itself, measured in one process: ``import scipy.signal``, then the whole fit command
#: (parsing, imports, reading, fitting, the JSON); the time after the import is printed.  Two
#: separate processes' best times carry the noise of two imports of scipy.signal (on a loaded
#: machine its best and median differ by a second); this figure carries none of it.
MARGIN_PROBE = """
import contextlib, io, sys, time
import scipy.signal
t0 = time.perf_counter()
from pilotmodel.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(sys.argv[1:])
print(time.perf_counter() - t0, rc)
"""
MARGIN = "fit after import scipy.signal, one process"


def measure_margin(repeat: int, before: str | None = None) -> dict[str, dict[str, float]]:
    """Best and median of the in-process margin (see :data:`MARGIN_PROBE`), round-robin."""
    envs = {MARGIN: None} | ({BEFORE + MARGIN: dict(os.environ, PYTHONPATH=str(Path(before).resolve()))}
                             if before else {})
    times: dict[str, list[float]] = {name: [] for name in envs}
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "rec60.csv"
        _recording(rec)
        cmd = [sys.executable, "-c", MARGIN_PROBE, "fit", str(rec), "--json", "--quiet"]
        for k in range(repeat + 1):  # the first round warms the caches
            for name, env in envs.items():
                proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=600, env=env)
                out = proc.stdout.split()
                if proc.returncode != 0 or len(out) != 2 or out[1] != "0":
                    raise SystemExit(f"margin probe failed: {proc.stderr[-2000:]}")
                if k:
                    times[name].append(float(out[0]))
    return {name: {"best_s": min(v), "median_s": statistics.median(v)} for name, v in times.items()}


def verdict(res: dict[str, dict[str, float]]) -> dict[str, object]:
    """Ratios to ``import numpy`` and the fit's margin over ``import scipy.signal``, with pass/fail."""
    base = res["import numpy"]["best_s"]
    ratios_all = {name: r["best_s"] / base for name, r in res.items()
                  if name not in ("import numpy", "import scipy.signal") and "fit 60 s" not in name}
    ratios = {k: v for k, v in ratios_all.items() if not k.startswith(BEFORE)}
    fit_extra = res["fit 60 s at 100 Hz --json"]["best_s"] - res["import scipy.signal"]["best_s"]
    fit_extra_median = (res["fit 60 s at 100 Hz --json"]["median_s"]
                        - res["import scipy.signal"]["median_s"])
    before = {}
    fit_before = BEFORE + "fit 60 s at 100 Hz --json"
    if fit_before in res:
        before = {"before_ratios_to_import_numpy":
                  {k: v for k, v in ratios_all.items() if k.startswith(BEFORE)},
                  "before_fit_minus_import_scipy_signal_s":
                  res[fit_before]["best_s"] - res["import scipy.signal"]["best_s"]}
    return before | {
        "ratios_to_import_numpy": ratios,
        "worst_ratio": max(ratios.values()),
        "ratios_ok": max(ratios.values()) <= HELP_RATIO,
        "fit_minus_import_scipy_signal_s": fit_extra,
        "fit_minus_import_scipy_signal_median_s": fit_extra_median,
        "fit_ok": fit_extra < FIT_MARGIN_S,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7, help="rounds over all the cases (default 7)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--before", metavar="SRC", default=None,
                    help="also time the pilotmodel cases with PYTHONPATH=SRC (an older checkout's src)")
    ap.add_argument("--no-compile", action="store_true",
                    help="do not byte-compile the package first (see the module docstring)")
    args = ap.parse_args(argv)
    if not args.no_compile:
        compile_bytecode(args.before)
    res = measure(max(1, args.repeat), args.before)
    margin = measure_margin(max(1, args.repeat), args.before)
    v = verdict(res)
    if args.json:
        print(json.dumps({"times": res, "in_process_margin": margin, **v, "repeat": args.repeat,
                          "python": sys.version.split()[0],
                          "compiled": not args.no_compile,
                          "dont_write_bytecode": bool(os.environ.get("PYTHONDONTWRITEBYTECODE")),
                          "cpus": os.cpu_count(), "load": os.getloadavg()[0]}, indent=2))
        return 0 if v["ratios_ok"] and v["fit_ok"] else 1
    ratios = dict(v["ratios_to_import_numpy"])  # type: ignore[call-overload]
    ratios |= v.get("before_ratios_to_import_numpy", {})  # type: ignore[operator]
    how = "as it stands" if args.no_compile else "byte-compiled first"
    dont = ", PYTHONDONTWRITEBYTECODE set" if os.environ.get("PYTHONDONTWRITEBYTECODE") else ""
    print(f"{args.repeat} rounds, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; "
          f"pilotmodel {how}{dont}\n")
    print("| case | best s | median s | best / import numpy |")
    print("|---|---:|---:|---:|")
    for name, r in res.items():
        ratio = f"{ratios[name]:.2f}" if name in ratios else ""
        print(f"| {name} | {r['best_s']:.3f} | {r['median_s']:.3f} | {ratio} |")
    print(f"\nworst ratio {v['worst_ratio']:.2f} (target <= {HELP_RATIO:g}): "
          f"{'met' if v['ratios_ok'] else 'MISSED'}")
    print(f"fit - import scipy.signal: {v['fit_minus_import_scipy_signal_s']:+.3f} s best, "
          f"{v['fit_minus_import_scipy_signal_median_s']:+.3f} s median (target < +{FIT_MARGIN_S:g} s): "
          f"{'met' if v['fit_ok'] else 'MISSED'}")
    if "before_fit_minus_import_scipy_signal_s" in v:
        print(f"before: fit - import scipy.signal {v['before_fit_minus_import_scipy_signal_s']:+.3f} s best")
    for name, r in margin.items():
        print(f"{name}: +{r['best_s']:.3f} s best, +{r['median_s']:.3f} s median")
    return 0 if v["ratios_ok"] and v["fit_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
