"""``pilotmodel frf``: the measured frequency response at the forcing frequencies (argument parsing only)."""

from __future__ import annotations

import argparse
from typing import Any

from .._files import atomic_write_text
from ._common import print_json
from ._fit import add_run_option, read_recordings

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``frf`` subcommand."""
    p = sub.add_parser(
        "frf", help="measured frequency response at the forcing frequencies (multisine data)",
        description="Nonparametric pilot frequency response H(jw_k) = U(w_k)/E(w_k) at the forcing "
                    "frequencies of multisine tracking recordings (every sine on whole periods of the "
                    "record), averaged over the runs, with its variance from the remnant at the "
                    "neighbouring frequencies. The frequencies come from a forcing column (target or "
                    "disturbance signal) or from the input's line spectrum.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC",
                   help="recording files (CSV, X-Plane Data.txt, .mat)")
    p.add_argument("--format", choices=("csv", "xplane", "mat"), default=None,
                   help="file format (default: from the extension and content)")
    p.add_argument("--time-col", default=None, help="time column / variable (default: per format)")
    p.add_argument("--input-col", default=None, help="the pilot's input column (e.g. the tracking error e)")
    p.add_argument("--output-col", default=None, help="the pilot's output column (e.g. the control u)")
    p.add_argument("--forcing-col", default=None,
                   help="a forcing signal's column (ft or fd) whose lines give the frequencies "
                        "(default: the input's line spectrum)")
    add_run_option(p)
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", metavar="FRF.json", help="write the result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read, measure, print."""
    from .._json import dumps
    from ..identify.frf import measure_frf
    recs = read_recordings(args, args.recordings)
    frf = measure_frf(recs, forcing=args.forcing_col, input_name=args.input_col or "input",
                      output_name=args.output_col or "output")
    if args.out:
        atomic_write_text(args.out, dumps(frf.to_dict()) + "\n")
    if args.json:
        print_json(frf.to_dict())
    else:
        print(frf.summary())
    return 0
