"""``pilotmodel fit``: identify the pilot model from recordings (argument parsing only)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import atomic_write_text
from ..errors import ParameterError
from ._common import check_files, json_text, print_json

if TYPE_CHECKING:
    from ..identify import FitResult, FitSpec
    from ..signals import Recording

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``fit`` subcommand."""
    p = sub.add_parser(
        "fit", help="fit the pilot model to recordings",
        description="Fit a model structure (default paper: F(s) = K (T3 s + 1)/((T1 s + 1)(T2 s + 1)) "
                    "e^(-tau s); also coeffs, precision, gain-nm, lead-nm, or auto: all, lowest BIC chosen) "
                    "to one or several recordings of one pilot (shared parameters; --per-trial fits each "
                    "alone). Output error, global search over the denominator and the delay (no start "
                    "needed), joint refinement, standard errors and 95 % intervals honest under coloured "
                    "residuals. --domain frequency fits the measured frequency response instead.",
    )
    p.add_argument("recordings", nargs="+", metavar="REC",
                   help="recording files (CSV, X-Plane Data.txt, .mat)")
    p.add_argument("--format", choices=("csv", "xplane", "mat"), default=None,
                   help="file format (default: from the extension and content)")
    p.add_argument("--time-col", default=None, help="time column / variable (default: per format)")
    p.add_argument("--input-col", default=None, help="input column (default 'input'; X-Plane '__alt,ftmsl')")
    p.add_argument("--output-col", default=None,
                   help="output column (default 'output'; X-Plane '_elev,yoke1')")
    p.add_argument("--nan-policy", choices=("refuse", "drop", "interpolate"), default="refuse",
                   help="missing values: refuse (default), drop the rows, or interpolate")
    p.add_argument("--resample", action="store_true", help="resample non-uniform time stamps (reported)")
    p.add_argument("--step-trial", action="store_true",
                   help="cut each recording around its altitude step (onset, window, pre-step offsets "
                        "removed); a recording without a step is refused")
    p.add_argument("--pre", type=float, default=1.0, help="with --step-trial: seconds kept before the onset")
    add_run_option(p)
    add_fit_options(p)
    p.add_argument("--structure", default="paper", metavar="NAME",
                   help="model structure: paper (default), coeffs, precision, gain-nm, lead-nm, or auto "
                        "(every structure fitted, the lowest BIC chosen, the table of all printed)")
    p.add_argument("--domain", choices=("time", "frequency"), default="time",
                   help="time (default): output error on the samples; frequency: fit the measured "
                        "frequency response at the forcing frequencies (multisine data; see 'frf')")
    p.add_argument("--forcing-col", default=None,
                   help="with --domain frequency: the forcing signal's column (default: the input's "
                        "line spectrum)")
    p.add_argument("--per-trial", action="store_true", help="fit each recording on its own")
    p.add_argument("--external-col", default=None, metavar="NAME[,NAME]",
                   help="closed loop: the external signal's column(s) (events, target, disturbance); "
                        "default: used automatically when the recording has event_ft or target and "
                        "disturbance (pilotmodel experiment writes them): for multisine forcing on whole "
                        "periods the two-stage fit on the forcing lines, else a prediction-error fit "
                        "with an AR remnant model (for the paper's drops its maximum likelihood)")
    p.add_argument("--direct", action="store_true",
                   help="fit directly (output error) even when the recording carries an external signal")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", metavar="MODEL.json",
                   help="write the fitted model JSON (with std, ci95, metrics); with --per-trial a folder")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def _pairs(items: list[str], flag: str) -> dict[str, str]:
    from ..model import PARAMETERS

    out: dict[str, str] = {}
    for item in items:
        for part in item.split(","):
            name, sep, val = part.partition("=")
            name = name.strip()
            if not sep or name not in PARAMETERS or not val.strip():
                raise ParameterError(f"{flag} {part!r}: expected NAME=VALUE with NAME a parameter of the "
                                     f"structure ({', '.join(PARAMETERS)})")
            out[name] = val.strip()
    return out


def add_fit_options(p: argparse.ArgumentParser, *, seed_flag: str = "--seed",
                    noise_choices: tuple[str, ...] = ("sandwich", "ar", "white"),
                    bootstrap: bool = True) -> None:
    """Add the fit options that :func:`spec_from_args` reads (fit, batch, report and compare share
    them; ``bootstrap`` False: no ``--bootstrap``/seed options, for a command that makes none)."""
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a parameter, e.g. --fix tau=0.2 (repeatable; any parameter of the structure, "
                        "e.g. K, T1, tau, omega_nm)")
    p.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI",
                   help="search bounds, e.g. --bound tau=0:1 (repeatable; any parameter of the structure; "
                        "paper's defaults: tau 0-1.5 s, T 0.01-10 s)")
    p.add_argument("--no-offsets", action="store_true", help="do not estimate input/output offsets")
    p.add_argument("--initial", choices=("estimate", "rest", "window"), default="estimate",
                   help="initial state: estimate it, the input held at its first value before the record "
                        "(default); 'rest': at rest; 'window': the recording is a window of a running "
                        "experiment, nothing assumed about the input before it (the output over the delay's "
                        "upper bound at the start is left out of the fit: narrow it with --bound tau=0:0.5)")
    if bootstrap:
        p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                       help="N moving-block bootstrap refits for the standard errors and intervals")
        p.add_argument(seed_flag, dest="seed", type=int, default=0, help="bootstrap seed")
    else:
        p.set_defaults(bootstrap=0, seed=0)
    default = "sandwich" if "sandwich" in noise_choices else noise_choices[0]
    p.add_argument("--noise", choices=noise_choices, default=default,
                   help="noise model: sandwich (default when offered; output error, intervals from the "
                        "AR sandwich covariance, honest under coloured remnant), ar (AR noise model, "
                        "prediction-error refinement when the residuals are coloured), white")


def spec_from_args(args: argparse.Namespace) -> FitSpec:
    """Build the FitSpec named by the options."""
    from ..identify import FitSpec

    fixed = {}
    for k, v in _pairs(args.fix, "--fix").items():
        try:
            fixed[k] = float(v)
        except ValueError:
            raise ParameterError(f"--fix {k}={v!r}: not a number") from None
    bounds = {}
    for k, v in _pairs(args.bound, "--bound").items():
        lo, sep, hi = v.partition(":")
        try:
            bounds[k] = (float(lo), float(hi))
        except ValueError:
            raise ParameterError(f"--bound {k}={v!r}: expected LO:HI numbers") from None
        if not sep:
            raise ParameterError(f"--bound {k}={v!r}: expected LO:HI")
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0 (a bootstrap seed), got {args.seed}")
    return FitSpec(fixed=fixed, bounds=bounds, offsets=not args.no_offsets, initial=args.initial,
                   bootstrap=args.bootstrap, seed=args.seed, noise=args.noise,
                   structure=getattr(args, "structure", "paper"))


def add_run_option(p: argparse.ArgumentParser) -> None:
    """``--run K``: one run of .mat files that keep runs as samples x runs matrices."""
    p.add_argument("--run", type=int, default=None, metavar="K",
                   help=".mat files with samples x runs variables: read run K only (0-based; default: "
                        "every run, as separate recordings)")


def read_recordings(args: argparse.Namespace, paths: list[str]) -> list[Recording]:
    """Read the recordings named on the command line; a .mat file of samples x runs matrices
    gives one recording per run (or the one ``--run`` names)."""
    from ..io import ReadSpec, detect_format, read_recording
    from ..io.matlab import read_mat, read_mat_runs

    run = getattr(args, "run", None)
    if run is not None and run < 0:
        raise ParameterError(f"--run must be >= 0, got {run}")
    spec = ReadSpec(time_col=args.time_col, input_col=args.input_col, output_col=args.output_col,
                    nan_policy=getattr(args, "nan_policy", "refuse"),
                    resample=getattr(args, "resample", False))
    recs: list[Recording] = []
    for path in paths:
        fmt = args.format or detect_format(path)
        if fmt == "mat":
            recs += [read_mat(path, spec, run=run)] if run is not None else read_mat_runs(path, spec)
        elif run is not None:
            raise ParameterError(f"--run picks one run of a .mat file's samples x runs variables; {path} "
                                 f"is a {fmt} recording (one run), got --run {run}")
        else:
            recs.append(read_recording(path, spec, fmt=args.format))
    return recs


def _read(args: argparse.Namespace) -> list[Recording]:
    from ..io import prepare_step_trial

    recs = read_recordings(args, args.recordings)
    if args.step_trial:
        recs = [prepare_step_trial(rec, pre=args.pre) for rec in recs]
    return recs


def _model_json(res: FitResult) -> str:
    data = res.to_dict()
    data["files"] = [r.file for r in res.recordings]
    return json_text(data)


def run(args: argparse.Namespace) -> int:
    """Read, fit, print (and write the model)."""
    check_files(*args.recordings)
    recs = _read(args)  # the files first: a bad one is refused before the fit's heavy imports
    from ..identify.closed_loop import fit_recordings
    from ..identify.spec import STRUCTURE_CHOICES
    from ..progress import TerminalProgress

    if args.structure not in STRUCTURE_CHOICES:
        raise ParameterError(f"--structure {args.structure!r}: expected one of "
                             f"{', '.join(STRUCTURE_CHOICES)}")
    spec = spec_from_args(args)
    if args.bootstrap < 0:
        raise ParameterError(f"--bootstrap must be >= 0, got {args.bootstrap}")
    if args.domain == "frequency":
        return _run_frequency(args, recs, spec)
    quiet = args.quiet
    if args.per_trial:
        prog = TerminalProgress("fit", force=True, quiet=quiet or len(recs) < 2)
        results = []
        for rec in recs:
            results.append(fit_recordings([rec], spec, external_col=args.external_col,
                                          closed_loop=False if args.direct else None))
            prog(len(results), len(recs), Path(rec.provenance.file).name)
        if args.out:
            folder = Path(args.out)
            for rec, res in zip(recs, results, strict=True):
                name = f"{Path(rec.provenance.file).stem or 'trial'}.json"
                atomic_write_text(folder / name, _model_json(res))
        if args.json:
            print_json({"trials": [dict(r.to_dict(), file=r.recordings[0].file) for r in results]})
        else:
            print("\n\n".join(r.summary() for r in results))
        return 0
    prog = TerminalProgress("bootstrap", force=True, quiet=quiet or spec.bootstrap == 0)
    res = fit_recordings(recs, spec, external_col=args.external_col,
                         closed_loop=False if args.direct else None, progress=prog)
    if args.out:
        atomic_write_text(args.out, _model_json(res))
    if args.json:
        out = res.to_dict()
        out["files"] = [r.file for r in res.recordings]
        print_json(out)
    else:
        print(res.summary())
    return 0


def _run_frequency(args: argparse.Namespace, recs: list[Recording], spec: FitSpec) -> int:
    """``fit --domain frequency``: the measured frequency response, then each structure fitted to it."""
    from ..identify.frf import fit_frf, measure_frf

    if spec.bootstrap:
        raise ParameterError(f"--bootstrap {spec.bootstrap} with --domain frequency: the frequency-domain "
                             "fit has no bootstrap (its intervals come from the measured response's "
                             "variance); drop --bootstrap")
    frf = measure_frf(recs, forcing=args.forcing_col, input_name=args.input_col or "input",
                      output_name=args.output_col or "output")
    res = fit_frf(frf, spec)
    if args.out:
        from .._json import dumps
        atomic_write_text(args.out, dumps(res.to_dict()) + "\n")
    if args.json:
        print_json(res.to_dict())
    else:
        print(res.summary())
    return 0
