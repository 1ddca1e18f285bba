"""``pilotmodel report``: fit (or take) the model and write a self-contained HTML report."""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import ParameterError
from ._common import print_json
from ._compare import STRUCTURES
from ._fit import add_fit_options, add_run_option, read_recordings, spec_from_args

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``report`` subcommand."""
    p = sub.add_parser(
        "report", help="fit the model to recordings and write an HTML report",
        description="Fit the pilot model to one or more recordings of one pilot (or take --model) and "
                    "write DIR/report.html — one self-contained page: the recordings, measured vs model "
                    "with residuals, the parameter table with intervals, the model-selection table of "
                    "the structures compared (as 'pilotmodel compare') with a Bode plot of the measured "
                    "frequency response and each model, the state-space check, the Bode "
                    "plot with the delay-approximation table, the circuit with --realize/--spice, and the "
                    "parameters across trials — plus DIR/results.json (every number on the page) and "
                    "PNG copies of the figures in DIR/figures/.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC",
                   help="recording files (CSV, X-Plane Data.txt, .mat)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--model", metavar="MODEL.json",
                   help="report this model (any structure) instead of fitting one")
    p.add_argument("--structure", default="paper", metavar="NAME",
                   help="the structure fitted: paper (default), coeffs, precision, gain-nm, lead-nm, or "
                        "auto (every structure fitted, the lowest BIC chosen)")
    p.add_argument("--realize", action="store_true", help="synthesize the ARC op-amp circuit")
    p.add_argument("--spice", action="store_true", help="verify the circuit in ngspice (implies --realize)")
    p.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                   help="Monte Carlo runs over component tolerances (implies --spice; default 0)")
    p.add_argument("--series", default="E96", help="resistor E-series (default E96)")
    p.add_argument("--cap-series", default="E24", help="capacitor E-series (default E24)")
    p.add_argument("--opamp", default="TL072", help="op-amp model (default TL072)")
    p.add_argument("--format", choices=("csv", "xplane", "mat"), default=None,
                   help="recording format (default: by extension and content)")
    p.add_argument("--time-col", default=None, metavar="C", help="time column")
    p.add_argument("--input-col", default=None, metavar="C",
                   help="the pilot's input column (e.g. altitude deviation, tracking error)")
    p.add_argument("--output-col", default=None, metavar="C",
                   help="the pilot's output column (e.g. yoke, control)")
    p.add_argument("--nan-policy", choices=("refuse", "drop", "interpolate"), default="refuse",
                   help="missing values: refuse (default), drop the rows, or interpolate")
    p.add_argument("--resample", action="store_true", help="resample non-uniform time stamps (reported)")
    add_run_option(p)
    add_fit_options(p, seed_flag="--bootstrap-seed")
    p.add_argument("--no-trials", action="store_true", help="skip the per-trial fits")
    p.add_argument("--structures", default=None, metavar="a,b,...|all|none",
                   help="model structures of the model-selection section (default: paper,coeffs, "
                        "and precision where the recordings have multisine forcing; "
                        f"all: {','.join(STRUCTURES)}; none: no such section)")
    p.add_argument("--validate", nargs="+", default=[], metavar="REC",
                   help="validation recordings for the model-selection table (not used in any fit)")
    p.add_argument("--forcing-col", default=None, metavar="C",
                   help="forcing signal column for the measured frequency response (default: the "
                        "input's line spectrum)")
    p.add_argument("--title", default="Pilot model report", help="page title")
    p.add_argument("--json", action="store_true", help="print results.json on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read, fit, build and write the report.

    Options and files are all checked before anything is printed, so bad input gives exactly
    one line on stderr (and no report).
    """
    from ..identify.spec import STRUCTURE_CHOICES
    from ..io import read_transfer_model
    from ..progress import TerminalProgress
    from ..report.pipeline import ReportSpec, make_report, write_report

    if args.structure not in STRUCTURE_CHOICES:
        raise ParameterError(f"--structure {args.structure!r}: expected one of "
                             f"{', '.join(STRUCTURE_CHOICES)}")

    spice = args.spice or args.monte_carlo > 0
    spec = ReportSpec(realize=args.realize or spice, spice=spice, monte_carlo=args.monte_carlo,
                      series=args.series, cap_series=args.cap_series, opamp=args.opamp,
                      per_trial=not args.no_trials, title=args.title, fit_spec=spec_from_args(args),
                      forcing=args.forcing_col, structures=_structures(args.structures))
    model = read_transfer_model(args.model) if args.model else None
    recs = read_recordings(args, args.recordings)
    val = read_recordings(args, args.validate)
    progress = TerminalProgress("report", force=True, quiet=args.quiet)  # forced: lines in logs too
    progress(0, None, f"read {len(recs)} recording(s)")
    report = make_report(recs, spec=spec, model=model, validate=val, progress=progress)
    files = write_report(report, args.out)
    if args.json:
        print_json(report.results)
    progress(1, 1, f"wrote {files.html} ({len(files.figures)} figures, {files.results.name})")
    return 0


def _structures(text: str | None) -> tuple[str, ...] | None:
    """``--structures``: None (the report's default), a tuple of names, ``all`` or ``none``."""
    if text is None:
        return None
    if text.strip() == "all":
        return STRUCTURES
    if text.strip() == "none":
        return ()
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in STRUCTURES]
    if bad or not names or len(set(names)) != len(names):
        what = ", ".join(bad) if bad else ("a name twice" if names else "empty list")
        raise ParameterError(f"--structures {text!r}: {what} (expected names from {', '.join(STRUCTURES)}, "
                             "or all, or none)")
    return names
