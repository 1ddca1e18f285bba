"""``pilotmodel report``: fit (or take) the model and write a self-contained HTML report."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import print_json
from ._fit import add_fit_options, spec_from_args

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``report`` subcommand."""
    p = sub.add_parser(
        "report", help="fit the model to recordings and write an HTML report",
        description="Fit the pilot model to one or more recordings of one pilot (or take --model) and "
                    "write DIR/report.html — one self-contained page: the recordings, measured vs model "
                    "with residuals, the parameter table with intervals, the state-space check, the Bode "
                    "plot with the delay-approximation table, the circuit with --realize/--spice, and the "
                    "parameters across trials — plus DIR/results.json (every number on the page) and "
                    "PNG copies of the figures in DIR/figures/.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC",
                   help="recording files (CSV, X-Plane Data.txt, .mat)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--model", metavar="MODEL.json", help="report this model instead of fitting one")
    p.add_argument("--realize", action="store_true", help="synthesize the ARC op-amp circuit")
    p.add_argument("--spice", action="store_true", help="verify the circuit in ngspice (implies --realize)")
    p.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                   help="Monte Carlo runs over component tolerances (implies --spice; default 0)")
    p.add_argument("--series", default="E96", help="resistor E-series (default E96)")
    p.add_argument("--cap-series", default="E24", help="capacitor E-series (default E24)")
    p.add_argument("--opamp", default="TL072", help="op-amp model (default TL072)")
    p.add_argument("--format", dest="fmt", choices=("csv", "xplane", "mat"), default=None,
                   help="recording format (default: by extension and content)")
    p.add_argument("--time-col", default=None, metavar="C", help="time column")
    p.add_argument("--input-col", default=None, metavar="C", help="input column (altitude deviation)")
    p.add_argument("--output-col", default=None, metavar="C", help="output column (yoke)")
    p.add_argument("--nan-policy", choices=("refuse", "drop", "interpolate"), default="refuse",
                   help="missing values: refuse (default), drop the rows, or interpolate")
    p.add_argument("--resample", action="store_true", help="resample non-uniform time stamps (reported)")
    add_fit_options(p, seed_flag="--bootstrap-seed")
    p.add_argument("--no-trials", action="store_true", help="skip the per-trial fits")
    p.add_argument("--title", default="Pilot model report", help="page title")
    p.add_argument("--json", action="store_true", help="print results.json on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read, fit, build and write the report.

    Options and files are all checked before anything is printed, so bad input gives exactly
    one line on stderr (and no report).
    """
    from ..io import ReadSpec, read_model, read_recording
    from ..progress import TerminalProgress
    from ..report.pipeline import ReportSpec, make_report, write_report

    spice = args.spice or args.monte_carlo > 0
    spec = ReportSpec(realize=args.realize or spice, spice=spice, monte_carlo=args.monte_carlo,
                      series=args.series, cap_series=args.cap_series, opamp=args.opamp,
                      per_trial=not args.no_trials, title=args.title, fit_spec=spec_from_args(args))
    model = read_model(args.model) if args.model else None
    rs = ReadSpec(time_col=args.time_col, input_col=args.input_col, output_col=args.output_col,
                  nan_policy=args.nan_policy, resample=args.resample)
    recs = [read_recording(path, rs, fmt=args.fmt) for path in args.recordings]
    progress = TerminalProgress("report", force=True, quiet=args.quiet)  # forced: lines in logs too
    progress(0, None, f"read {len(recs)} recording(s)")
    report = make_report(recs, spec=spec, model=model, progress=progress)
    files = write_report(report, args.out)
    if args.json:
        print_json(report.results)
    progress(1, 1, f"wrote {files.html} ({len(files.figures)} figures, {files.results.name})")
    return 0
