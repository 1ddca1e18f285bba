"""``pilotmodel batch``: fit every recording of a study into one resumable results table."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ._common import print_json
from ._fit import add_fit_options, spec_from_args

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``batch`` subcommand."""
    p = sub.add_parser(
        "batch", help="fit every recording of a study (resumable, parallel, Dask)",
        description="Fit every recording found in a folder (recursively) or matched by a glob, one row "
                    "per recording in a results table (.csv or .parquet). Rows are appended as fits "
                    "finish, so Ctrl-C or a crash loses no finished fit; running the same command again "
                    "skips what is done. A file that cannot be read or fitted gets an error row with the "
                    "reason. --structure picks the model structure (default paper; or auto: each "
                    "recording its lowest-BIC structure, named in the 'structure' column); the table's "
                    "columns are that structure's parameters with their _std, _lo and _hi, and a table "
                    "written with another --structure is refused. Exit status: 0 all fitted, 1 some "
                    "error rows, 2 bad arguments, 130 interrupted.",
    )
    p.add_argument("source", nargs="?", metavar="DIR_OR_GLOB",
                   help="folder of recordings (searched recursively), a file, or a glob such as "
                        "'data/**/*.csv'; may be left out with --manifest")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--pattern", metavar="PATTERN",
                     help="file-name pattern giving pilot, session and trial, e.g. '{pilot}_trial{trial}' "
                          "or '{pilot}/{session}/run{trial}' (matched against the name without extension, "
                          "or the path below DIR when it holds '/'); default: try "
                          "'{pilot}_session{session}_trial{trial}', '{pilot}_s{session}_trial{trial}', "
                          "'{pilot}_trial{trial}', else the file name is the pilot")
    who.add_argument("--manifest", metavar="FILE.csv",
                     help="CSV with a 'file' column (paths relative to the manifest) and 'pilot', "
                          "'session', 'trial' columns")
    p.add_argument("--input-format", choices=("csv", "xplane", "mat"), default=None,
                   help="recording format (default: from each file's extension and content)")
    p.add_argument("--time-col", metavar="C", default=None, help="time column (default: the reader's)")
    p.add_argument("--input-col", metavar="C", default=None, help="input column (default: the reader's)")
    p.add_argument("--output-col", metavar="C", default=None, help="output column (default: the reader's)")
    p.add_argument("--nan-policy", choices=("refuse", "drop", "interpolate"), default="refuse",
                   help="missing values in a recording: refuse the file (an error row; default), drop the "
                        "rows, or interpolate")
    p.add_argument("--resample", action="store_true",
                   help="resample slightly non-uniform time stamps instead of refusing the file")
    p.add_argument("--step-trial", action="store_true",
                   help="cut each recording around its altitude step first; one without a step becomes "
                        "an error row")
    p.add_argument("--pre", type=float, default=1.0, help="with --step-trial: seconds kept before the onset")
    p.add_argument("--structure", default="paper", metavar="NAME",
                   help="model structure fitted to every recording: paper (default; the table has K, T1, "
                        "T2, T3, tau, as always), coeffs, precision, gain-nm, lead-nm, or auto (every "
                        "structure fitted, the lowest BIC kept per recording; the table then has every "
                        "structure's parameter columns, empty where a row's structure lacks one). "
                        "Resuming a table takes the --structure it was written with")
    add_fit_options(p)       # the fit's own options and defaults (noise: sandwich, as fit and the API)
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: the usable CPU cores; 1 runs in this process)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                   help="run the fits on this Dask distributed scheduler instead (the 'dask' extra); the "
                        "workers must see the files at the same paths")
    p.add_argument("--ship-data", action="store_true",
                   help="with --scheduler: send each recording's bytes with its task, for workers that do "
                        "not share this machine's file system (default: tasks carry paths)")
    p.add_argument("--joint", action="store_true",
                   help="also fit each pilot's recordings jointly (shared parameters) into "
                        "RESULTS_joint.csv / .parquet")
    p.add_argument("--format", dest="fmt", choices=("csv", "parquet"), default=None,
                   help="results format (default: from the extension of --out). Parquet (the 'parquet' "
                        "extra) cannot be appended to, so rows go to the hidden journal "
                        ".RESULTS.journal.csv beside it, fsynced row by row, and are merged into the "
                        "Parquet file when the batch ends or is interrupted (after a crash, by the next "
                        "batch or 'study')")
    p.add_argument("--retry-errors", action="store_true",
                   help="drop the table's error rows first so those files are tried again")
    p.add_argument("--out", required=True, metavar="RESULTS",
                   help="results table, .csv or .parquet (appended to; created if missing)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the batch and report."""
    from ..errors import ParameterError
    from ..progress import TerminalProgress
    from ..studies.batch_driver import run_batch
    from ..studies.fit_task import BatchSpec
    from ..studies.table import LAYOUT_CHOICES

    if args.structure not in LAYOUT_CHOICES:
        raise ParameterError(f"--structure {args.structure!r}: expected one of {', '.join(LAYOUT_CHOICES)}")
    spec = BatchSpec(input_format=args.input_format, time_col=args.time_col, input_col=args.input_col,
                     output_col=args.output_col, nan_policy=args.nan_policy, resample=args.resample,
                     step_trial=args.step_trial, pre_s=args.pre, fit_spec=spec_from_args(args))
    res = run_batch(args.source, out=args.out, pattern=args.pattern, manifest=args.manifest, spec=spec,
                    workers=args.workers, scheduler=args.scheduler, ship_data=args.ship_data,
                    joint=args.joint, fmt=args.fmt, retry_errors=args.retry_errors,
                    progress=TerminalProgress("batch", force=True, quiet=args.quiet))
    if args.json:
        print_json(res.to_dict())
    if res.interrupted:
        print(f"pilotmodel batch: {res.reason}: {res.n_fitted} row(s) written this run to {res.path}; "
              "run the same command again to resume", file=sys.stderr)
        return 130
    if not args.json:
        print(f"{res.n_files} recording(s): {res.n_ok} fitted, {res.n_error} error row(s)"
              + (f", {res.n_skipped} already done" if res.n_skipped else "")
              + f"  [{res.backend}, {res.workers} worker(s), {res.wall_s:.1f} s]")
        if res.structure != "paper":
            print(f"structure: {res.structure}")
        print(f"results: {res.path}" + (f"\njoint fits: {res.joint_path}" if res.joint_path else ""))
        for f in res.error_files[:10]:
            print(f"  error row: {f}")
        if len(res.error_files) > 10:
            print(f"  … and {len(res.error_files) - 10} more (status 'error' in the table)")
    return 1 if res.n_error else 0
