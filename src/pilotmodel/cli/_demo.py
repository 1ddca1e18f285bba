"""``pilotmodel demo``: the whole research system in one command (what ``make demo`` runs)."""

from __future__ import annotations

import argparse
import time
from typing import Any

from ..errors import ParameterError
from ._common import print_json

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser(
        "demo",
        help="run the whole chain: JSBSim tests -> fit -> state space -> circuit -> ngspice -> report",
        description="Fly pilot response tests in JSBSim (the paper's protocol, the paper's pilot as the "
                    "hidden truth, remnant on), identify the pilot from the recordings, compare the "
                    "paper's two model forms (fitted to all trials but the last, validated on it), check the "
                    "state-space realization, synthesize the ARC circuit with E-series parts, verify it in "
                    "ngspice with a macromodel op-amp, and write DIR/report.html and DIR/results.json.",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (e.g. out/demo)")
    p.add_argument("--trials", type=int, default=3, help="flight tests to fly (default 3)")
    p.add_argument("--quick", action="store_true", help="shorter trials and fewer Monte Carlo runs")
    p.add_argument("--seed", type=int, default=1, help="seed of the flight tests (default 1)")
    p.add_argument("--monte-carlo", type=int, default=None, metavar="N",
                   help="Monte Carlo runs of the circuit (default 200; 20 with --quick)")
    p.add_argument("--setup-seconds", type=float, default=None, metavar="S",
                   help="set-up time measured by make, printed and recorded beside the run time")
    p.add_argument("--json", action="store_true", help="print the recovered parameters and timings as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the demo and print where the report is and what was recovered."""
    from ..demo import DemoSpec, run_demo
    from ..model import parameter_unit
    from ..progress import TerminalProgress
    from ..report.facts import PARAM_NAMES

    if args.setup_seconds is not None and not 0.0 <= args.setup_seconds < 1e9:
        # checked before anything is written: a refusal leaves no partly written folder
        raise ParameterError(f"--setup-seconds must be a finite number of seconds >= 0, got "
                             f"{args.setup_seconds!r}")
    t0 = time.perf_counter()
    # forced: the stage lines also go to logs (make demo, CI), as before
    progress = TerminalProgress("demo", force=True, quiet=args.quiet)
    spec = DemoSpec(trials=args.trials, quick=args.quick, seed=args.seed, monte_carlo=args.monte_carlo)
    outcome = run_demo(args.out, spec, progress=progress, setup_s=args.setup_seconds)
    progress(1, 1, "done")
    wall = time.perf_counter() - t0
    if args.json:
        print_json({"report": str(outcome.files.html), "results": str(outcome.files.results),
                    "truth": outcome.truth, "recovered": outcome.recovered, "errors": outcome.errors,
                    "within_tolerance": outcome.within_tolerance, "ci95": outcome.ci95,
                    "truth_inside_ci95": outcome.truth_inside_ci95, "run_s": wall,
                    "setup_s": args.setup_seconds, "stages_s": outcome.stage_s})
        return 0
    print(f"report: {outcome.files.html.resolve()}")
    print(f"results: {outcome.files.results.resolve()}")
    print("recovered parameters against the hidden truth (the paper's pilot):")
    print(f"  {'':9} {'truth':>9} {'recovered':>10} {'error':>9}  95 % interval")
    for k in PARAM_NAMES:
        unit = parameter_unit(k)
        name = f"{k} ({unit})" if unit else k
        err = outcome.errors[k]
        err_text = f"{err:+.3f} s" if k == "tau" else f"{100 * err:+.1f} %"
        lo, hi = outcome.ci95[k]
        print(f"  {name:9} {outcome.truth[k]:9.4g} {outcome.recovered[k]:10.4g} {err_text:>9}  "
              f"[{lo:.4g}, {hi:.4g}]")
    verdict = "all within" if outcome.within_tolerance else "NOT all within"
    print(f"  {verdict} the identification tolerances (K 10 %, T1 15 %, T2 25 %, T3 15 %, tau 0.03 s)")
    missed = [k for k in PARAM_NAMES if not outcome.truth_inside_ci95[k]]
    print("  the truth is inside every 95 % interval" if not missed else
          f"  the truth is outside the 95 % interval of {', '.join(missed)} (each misses in one test in 20)")
    if args.setup_seconds is not None:
        print(f"set-up time: {args.setup_seconds:.1f} s")
    print(f"run time: {wall:.1f} s")
    return 0
