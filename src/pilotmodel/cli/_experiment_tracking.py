"""``pilotmodel experiment --task tracking``: the compensatory tracking task's options and run.

Kept apart from ``cli/_experiment.py`` (the paper's altitude-drop protocol), which adds these
options and hands ``--task tracking`` over to :func:`run_tracking_task`.  Light at import time:
the implementation is imported inside the functions.
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import atomic_write_text
from .._json import dumps
from ..errors import ParameterError
from ._common import print_json

if TYPE_CHECKING:
    from ..flightsim.tracking import TrackingExperiment, TrackingSpec

__all__ = ["add_tracking_options", "run_tracking_task", "tracking_spec_from_args", "write_tracking"]


def add_tracking_options(p: argparse.ArgumentParser) -> None:
    """Add ``--task`` and the tracking task's own options to the ``experiment`` parser."""
    g = p.add_argument_group("tracking task (--task tracking)")
    g.add_argument("--task", choices=("drop", "tracking"), default="drop",
                   help="drop: the paper's altitude-drop test (default); tracking: a compensatory tracking "
                        "task with multisine target and disturbance")
    g.add_argument("--track", choices=("pitch", "altitude"), default="pitch",
                   help="tracking: the controlled variable (default: pitch)")
    g.add_argument("--remnant-fraction", type=float, default=0.2, metavar="F",
                   help="tracking: share of the control variance carried by the remnant (default: 0.2)")
    g.add_argument("--window", type=float, default=81.92, metavar="S",
                   help="tracking: measurement window, s (default: 81.92; whole periods of every sine)")
    g.add_argument("--run-in", type=float, default=8.08, metavar="S",
                   help="tracking: run-in flown before the window and not recorded, s (default: 8.08)")
    g.add_argument("--tracking-rate", type=float, default=100.0, metavar="HZ",
                   help="tracking: recording and pilot rate, Hz (default: 100)")
    g.add_argument("--sines", type=int, default=10, metavar="N",
                   help="tracking: sines per forcing function (default: 10)")
    g.add_argument("--target-rms", type=float, default=None, metavar="X",
                   help="tracking: target rms, deg (pitch; default 1) or 100 ft (altitude; default 0.2)")
    g.add_argument("--disturbance-rms", type=float, default=None, metavar="X",
                   help="tracking: disturbance rms on the yoke, yoke units (default 0.1 pitch, "
                        "0.3 altitude)")


def tracking_spec_from_args(args: argparse.Namespace) -> TrackingSpec:
    """The :class:`~pilotmodel.flightsim.tracking.TrackingSpec` named by the options."""
    from ..flightsim.tracking import TrackingSpec

    return TrackingSpec(
        track=args.track, window_s=args.window, rate_hz=args.tracking_rate, run_in_s=args.run_in,
        n_sines=args.sines, target_rms=args.target_rms, disturbance_rms=args.disturbance_rms,
        remnant_fraction=args.remnant_fraction, remnant_cutoff_hz=args.remnant_cutoff,
        aircraft=args.aircraft, altitude_ft=args.altitude, speed_kcas=args.speed, yoke_gain=args.yoke_gain,
        n_trials=args.trials, seed=args.seed)


def write_tracking(experiment: TrackingExperiment, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``trackNN.csv`` per run, ``pilot.json`` (the true model) and ``truth.json``.

    All files or none: a failed write removes what this call wrote.
    """
    from ..io import write_csv, write_model
    from ..model import StructureModel

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    try:
        for tr in experiment.trials:
            path = out / f"{tr.name}.csv"
            write_csv(path, tr.recording)
            written.append(path)
        pilot = experiment.pilot
        if isinstance(pilot, StructureModel) or hasattr(pilot, "to_dict"):
            path = out / "pilot.json"
            write_model(path, pilot)
            written.append(path)
        truth = experiment.truth()
        truth["files"] = {t.name: f"{t.name}.csv" for t in experiment.trials}
        path = out / "truth.json"
        atomic_write_text(path, dumps(truth) + "\n")
        written.append(path)
    except BaseException:
        for p in written:
            with contextlib.suppress(OSError):
                p.unlink()
        raise
    return written


def run_tracking_task(args: argparse.Namespace) -> int:
    """Fly the tracking campaign named by ``args``, write it, print a summary."""
    from ..progress import TerminalProgress

    spec = tracking_spec_from_args(args)
    pilot: Any = None
    if args.pilot is not None:
        from ..io import read_transfer_model

        pilot = read_transfer_model(args.pilot)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} exists and is not a folder")
    from ..flightsim.tracking import run_tracking

    show = TerminalProgress("experiment", force=True, quiet=args.quiet)
    exp = run_tracking(spec, pilot, progress=lambda done, total, message="": show(done, total, "runs"))
    files = write_tracking(exp, out)
    rows: list[dict[str, Any]] = [
            {"name": t.name, "remnant_fraction": t.remnant_fraction, "remnant_scale": t.remnant_scale,
             "error_rms": float(t.recording.u.std()), "control_rms": float(t.recording.y.std()),
             "target_crest_factor": t.target.crest_factor(spec.dt),
             "disturbance_crest_factor": t.disturbance.crest_factor(spec.dt),
             "yoke_clipped_samples": t.n_clipped} for t in exp.trials]
    if args.json:
        print_json({"out": str(out), "files": [str(f) for f in files], "trials": rows,
                    "settings": spec.to_dict()})
        return 0
    print(f"{spec.aircraft} {spec.track} tracking, {spec.n_trials} run(s) of {spec.window_s:g} s at "
          f"{spec.rate_hz:g} Hz after {spec.run_in_s:g} s run-in; wrote {len(files)} files to {out}")
    print(f"{'run':<8} {'remnant %':>9} {'e rms':>8} {'u rms':>8} {'crest ft':>9} {'crest fd':>9} "
          f"{'clipped':>8}")
    for r in rows:
        print(f"{r['name']:<8} {100 * float(r['remnant_fraction']):9.1f} {r['error_rms']:8.4g} "
              f"{r['control_rms']:8.4g} "
              f"{r['target_crest_factor']:9.2f} {r['disturbance_crest_factor']:9.2f} "
              f"{r['yoke_clipped_samples']:8d}")
    return 0
