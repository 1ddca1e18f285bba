"""``pilotmodel simulate``: the model's exact response to a recorded input."""

from __future__ import annotations

import argparse
import io as _io
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import atomic_write, writable_target
from ..errors import DataError, ParameterError
from ._common import check_files, print_json

if TYPE_CHECKING:
    from ..signals import Recording

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``simulate`` subcommand."""
    p = sub.add_parser(
        "simulate", help="simulate a model exactly (with its delay) on a recorded input",
        description="Simulate the pilot model exactly, transport delay included, on the input "
                    "column of a recording, and write time,input,output as CSV. The input is read "
                    "piecewise-linear between samples (--hold linear) or held (--hold zero); the "
                    "system starts at rest with zero input before the first sample (--initial rest) "
                    "or at the steady state of the first sample (--initial steady).",
    )
    p.add_argument("--model", required=True, metavar="MODEL.json",
                   help="model JSON of any structure (paper, coeffs, precision, gain-nm, lead-nm)")
    p.add_argument("--input", required=True, metavar="REC", help="recording (CSV, X-Plane Data.txt, .mat)")
    p.add_argument("--format", choices=["csv", "xplane", "mat"], default=None,
                   help="file format (default: detected)")
    p.add_argument("--time-col", default=None, metavar="NAME", help="time column (default: time)")
    p.add_argument("--input-col", default=None, metavar="NAME", help="input column (default: input)")
    p.add_argument("--hold", choices=["linear", "zero"], default="linear",
                   help="reading of the samples (default: linear)")
    p.add_argument("--initial", choices=["rest", "steady"], default="rest",
                   help="initial condition (default: rest)")
    p.add_argument("--resample", action="store_true",
                   help="resample a non-uniform time vector instead of refusing it (reported)")
    p.add_argument("--out", required=True, metavar="OUT.csv", help="output CSV: time,input,output")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(func=run)


def _read_input(args: argparse.Namespace) -> Recording:
    from ..io import ReadSpec, detect_format, read_csv, read_recording

    spec = ReadSpec(time_col=args.time_col, input_col=args.input_col, resample=args.resample)
    fmt = args.format or detect_format(args.input)
    if fmt == "csv":
        return read_csv(args.input, spec, require_output=False)
    return read_recording(args.input, spec, fmt=fmt)


def run(args: argparse.Namespace) -> int:
    """Simulate and write the CSV (atomically: no file is left on error)."""
    check_files(args.model, args.input)
    import numpy as np

    from ..io import read_transfer_model

    model = read_transfer_model(args.model)   # any structure (paper, coeffs, precision, ...)
    rec = _read_input(args)
    from ..simulation import simulate  # after the files: a bad one is refused before scipy loads

    if Path(args.out).is_dir():
        raise ParameterError(f"--out {args.out} is a folder; give a CSV file name")
    writable_target(args.out)  # a FIFO or a device is refused before the work, not after
    res = simulate(model, rec.t, rec.u, hold=args.hold, initial=args.initial)
    y = np.asarray(res.y)
    if not np.all(np.isfinite(y)):  # never write NaN or inf with exit 0
        i = int(np.flatnonzero(~np.isfinite(y))[0])
        raise DataError(
            f"{args.input}: the simulated output leaves the float range at sample {i} "
            f"(t = {float(res.t[i]):.6g} s, {y[i]!r}): the model's gain times the input is too large")
    buf = _io.StringIO()
    buf.write("time,input,output\n")
    for t, u, y in zip(res.t.tolist(), res.u.tolist(), np.asarray(res.y).tolist(), strict=True):
        buf.write(f"{t!r},{u!r},{y!r}\n")
    with atomic_write(args.out) as fh:
        fh.write(buf.getvalue())
    summary = {"out": str(args.out), "n_samples": rec.n_samples, "dt": rec.dt, "hold": args.hold,
               "initial": args.initial, "tau": float(model.tau),
               "output_min": float(np.min(res.y)), "output_max": float(np.max(res.y)),
               "notes": list(rec.provenance.notes) + list(res.notes)}
    if args.json:
        print_json(summary)
    return 0
