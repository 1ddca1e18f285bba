"""``pilotmodel export``: the model as C code, an FMI co-simulation FMU or a MATLAB/Octave script."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import ParameterError
from ..progress import TerminalProgress
from ._common import print_json

__all__ = ["register"]

#: Copies of the choices in pilotmodel.export (kept light here; a test pins them).
TARGETS = ("c", "fmu", "octave")
PRECISIONS = ("double", "float", "q15", "q31")


def register(sub: Any) -> None:
    """Add the ``export`` subcommand."""
    p = sub.add_parser(
        "export", help="export the model as C code, an FMU or a MATLAB/Octave script",
        description="Export the model (any structure) as its exact discrete filter at a sampling "
                    "rate: the delay as whole samples plus an exact fractional part, the input "
                    "read piecewise linear between samples (--hold linear) or held (--hold zero), "
                    "at rest before the first sample, as 'pilotmodel simulate' computes it. "
                    "--to c writes pilot_filter.h/.c (C99, no heap, no libm in the step; double, "
                    "float, or Q15/Q31 fixed point scaled so that no overflow occurs for "
                    "--input-range, with the error bound reported); --to fmu an FMI 2.0 "
                    "co-simulation FMU built here (--fmi 3.0: FMI 3.0); --to octave a .m script "
                    "for MATLAB and GNU "
                    "Octave. With --check RECORDING the export is compiled or run on the "
                    "recording's input and compared with the exact simulation.",
    )
    p.add_argument("model", metavar="MODEL.json", help="model JSON (any structure)")
    p.add_argument("--to", required=True, choices=TARGETS, help="what to export")
    p.add_argument("--rate", required=True, type=float, metavar="HZ", help="sampling rate, Hz")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--precision", choices=PRECISIONS, default="double",
                   help="arithmetic of the C code (default: double)")
    p.add_argument("--input-range", default="-1:1", metavar="LO:HI",
                   help="fixed point: input range the scaling guarantees (default: -1:1; "
                        "write --input-range=-2:2 when LO is negative)")
    p.add_argument("--hold", choices=["linear", "zero"], default="linear",
                   help="reading of the input samples (default: linear)")
    p.add_argument("--fmi", choices=["2.0", "3.0"], default="2.0",
                   help="FMI version of the FMU (default: 2.0)")
    p.add_argument("--name", default="pilot_model", metavar="ID",
                   help="FMU model identifier and script name (default: pilot_model)")
    p.add_argument("--check", metavar="RECORDING", default=None,
                   help="run the export on this recording's input and report the difference "
                        "from the exact simulation and the cost")
    p.add_argument("--input-col", default=None, metavar="NAME",
                   help="input column of the recording (default: input)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def _parse_range(text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(f"--input-range must be LO:HI (two numbers), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--input-range must be LO:HI with finite LO < HI, got {text!r}")
    return lo, hi


def run(args: argparse.Namespace) -> int:
    """Build, optionally check, then write the files (nothing is written on an error)."""
    # Heavy imports here, inside the function: start-up time (see the cli package docstring).
    from ..export import check_export, export_files, write_export
    from ..io import ReadSpec, detect_format, read_csv, read_recording, read_transfer_model

    input_range = _parse_range(args.input_range)
    if not math.isfinite(args.rate) or args.rate <= 0:
        raise ParameterError(f"--rate must be a positive number of Hz, got {args.rate:g}")
    show = TerminalProgress("export", quiet=args.quiet)
    model = read_transfer_model(args.model)
    show(0, None, f"building the {args.to} export at {args.rate:g} Hz")
    e = export_files(model, to=args.to, rate_hz=args.rate, precision=args.precision,
                     input_range=input_range, hold=args.hold, name=args.name,
                     fmi_version=args.fmi)
    check = None
    if args.check:
        fmt = detect_format(args.check)
        if fmt == "csv":
            rec = read_csv(args.check, ReadSpec(input_col=args.input_col), require_output=False)
        else:
            rec = read_recording(args.check, ReadSpec(input_col=args.input_col), fmt=fmt)
        show(1, None, f"checking it on {args.check} ({rec.n_samples} samples)")
        check = check_export(e, rec.t, rec.u)
    written = write_export(e, args.out)
    summary: dict[str, Any] = {"out": str(args.out), "files": [str(p) for p in written],
                               **{k: v for k, v in e.summary.items() if k != "files"}}
    if check is not None:
        summary["check"] = check.to_dict()
    if args.json:
        print_json(summary)
    else:
        print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
        print(f"  {e.filter.order} states, delay {e.filter.delay_samples} whole samples"
              + (" + exact fraction" if e.filter.lag else "") + f" at {args.rate:g} Hz")
        if e.fixed is not None:
            fd = e.fixed
            print(f"  {fd.precision}: input range {fd.input_range[0]:g}:{fd.input_range[1]:g}, "
                  f"error bound {fd.error_bound_double:.3g} (peak state "
                  f"{max(fd.state_bound.tolist(), default=0.0):.3f} of full scale)")
        if check is not None:
            c = check
            cost = (f"; {c.ns_per_step:.3g} ns/step compiled vs {c.simulate_ns_per_sample:.3g} ns "
                    f"per sample for pilotmodel.simulate ({c.python_step_ns:.3g} ns stepping in "
                    "Python)" if c.ns_per_step is not None else
                    f"; pilotmodel.simulate {c.simulate_ns_per_sample:.3g} ns per sample")
            print(f"  check on {c.n_samples} samples: max |diff| {c.max_abs_diff:.3g} "
                  f"({c.max_rel_diff:.3g} of the output scale; promised {c.tolerance:.3g}) "
                  + ("PASS" if c.passed else "FAIL") + cost)
    if check is not None and not check.passed:
        return 1
    return 0
