"""``pilotmodel compare``: every model structure fitted to the same recordings, one table (parsing only)."""

from __future__ import annotations

import argparse
from typing import Any

from .._files import atomic_write_text
from ..errors import ParameterError
from ._common import print_json
from ._fit import add_fit_options, add_run_option, read_recordings, spec_from_args

__all__ = ["register"]

#: The structure names (a copy of pilotmodel.model.STRUCTURE_NAMES, kept light; a test checks it).
STRUCTURES = ("paper", "coeffs", "precision", "gain-nm", "lead-nm")


def register(sub: Any) -> None:
    """Add the ``compare`` subcommand."""
    p = sub.add_parser(
        "compare", help="fit every model structure and choose one (BIC), with validation",
        description="Fit every model structure (paper, coeffs, precision, gain-nm, lead-nm) to the "
                    "recordings and print one table: parameters with 95 % intervals, log-likelihood, "
                    "AIC, BIC, VAF on the identification data and on validation recordings, and the "
                    "median miss in dB of the measured frequency response where the recordings have "
                    "multisine forcing; then the choice (lowest BIC) and its reason.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC", help="identification recordings")
    p.add_argument("--validate", nargs="+", default=[], metavar="REC",
                   help="validation recordings (not used in the fit)")
    p.add_argument("--structures", default=None, metavar="a,b,...",
                   help="structures to compare (default: all)")
    p.add_argument("--format", choices=("csv", "xplane", "mat"), default=None,
                   help="file format (default: from the extension and content)")
    p.add_argument("--time-col", default=None, help="time column / variable (default: per format)")
    p.add_argument("--input-col", default=None, help="the pilot's input column (e.g. the tracking error)")
    p.add_argument("--output-col", default=None, help="the pilot's output column (e.g. the control)")
    p.add_argument("--forcing-col", default=None,
                   help="forcing signal column for the frequency response (default: the input's lines)")
    add_fit_options(p, bootstrap=False)      # --fix, --bound, --initial, --noise as in 'fit'
    p.set_defaults(structure="auto")         # --fix/--bound: each structure takes the parameters it has
    add_run_option(p)
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", metavar="COMPARE.json", help="write the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Read, fit every structure, print the table."""
    from .._json import dumps
    from ..identify.compare import compare
    from ..progress import TerminalProgress

    names = None
    if args.structures:
        names = [n.strip() for n in args.structures.split(",") if n.strip()]
        bad = [n for n in names if n not in STRUCTURES]
        if bad or not names:
            what = ", ".join(bad) or "empty list"
            raise ParameterError(f"--structures {args.structures!r}: unknown {what} "
                                 f"(expected names from {', '.join(STRUCTURES)})")

    recs = read_recordings(args, args.recordings)
    val = read_recordings(args, args.validate)
    show = TerminalProgress("compare", quiet=args.quiet)
    res = compare(recs, validate=val, structures=names, spec=spec_from_args(args),
                  forcing=args.forcing_col, progress=show)
    if args.out:
        atomic_write_text(args.out, dumps(res.to_dict()) + "\n")
    if args.json:
        print_json(res.to_dict())
    else:
        print(res.summary())
    return 0
