"""``pilotmodel experiment``: fly the paper's pilot response test in JSBSim and record it."""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import atomic_write_text
from ..errors import ParameterError
from ._common import json_text, print_json
from ._experiment_tracking import add_tracking_options, run_tracking_task

if TYPE_CHECKING:
    from ..flightsim import AltitudeEvent, Experiment, ExperimentSpec
    from ..model import PilotParams

__all__ = ["PAPER_PILOT", "register", "write_experiment"]

#: The paper's pilot (Boril et al., section IV: A1..A4 and tau converted to time constants);
#: ``PAPER_PILOT`` is this as a PilotParams, built on first use (the CLI imports no model at start-up).
_PAPER_PILOT = {"K": 0.7333, "T1": 0.7, "T2": 0.2, "T3": 1.3667, "tau": 0.66667}
PAPER_PILOT: PilotParams  # declared for the type checkers; the value comes from __getattr__ below


def _paper_pilot() -> PilotParams:
    from ..model import PilotParams

    return PilotParams(**_PAPER_PILOT)


def __getattr__(name: str) -> Any:
    if name == "PAPER_PILOT":
        return _paper_pilot()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def write_experiment(experiment: Experiment, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write every trial and the truth into ``out_dir``; return the paths written.

    Per trial ``<name>.csv`` (``time,input,output`` then the channels, exact
    round trip) and ``<name>.txt`` (X-Plane ``Data.txt`` style), where ``name``
    is e.g. ``p01_trial01``; then ``truth.json``.  Every file is written
    atomically, and if any write fails the files this call wrote are removed
    again, so no half-written trial set is left behind.
    """
    from ..io import write_csv, write_xplane

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    try:
        for trial in experiment.trials:
            csv_path = out / f"{trial.name}.csv"
            write_csv(csv_path, trial.recording)
            written.append(csv_path)
            txt_path = out / f"{trial.name}.txt"
            write_xplane(txt_path, trial.recording, altitude_ref_ft=trial.trim.altitude_ft)
            written.append(txt_path)
        truth = experiment.truth()
        truth["files"] = {t.name: {"csv": f"{t.name}.csv", "xplane": f"{t.name}.txt"}
                          for t in experiment.trials}
        truth["xplane_note"] = ("the .txt files hold the altitude in ft MSL (__alt,ftmsl) and the yoke in "
                                "pilot-model units (_elev,yoke1); the CSV 'input' is "
                                f"(reference - altitude)/{experiment.spec.input_scale_ft:g} ft")
        truth_path = out / "truth.json"
        atomic_write_text(truth_path, json_text(truth))
        written.append(truth_path)
    except BaseException:
        for p in written:
            with contextlib.suppress(OSError):
                p.unlink()
        raise
    return written


def _event(text: str) -> AltitudeEvent:
    from ..flightsim import AltitudeEvent

    try:
        t, d = text.split(":")
        return AltitudeEvent(time_s=float(t), delta_ft=float(d))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--event takes TIME_S:DELTA_FT, e.g. 30:-50, got {text!r} ({exc})") from None


def register(sub: Any) -> None:
    """Add the ``experiment`` subcommand."""
    p = sub.add_parser(
        "experiment", help="fly the paper's altitude-drop test in JSBSim with a modelled pilot",
        description="Trim the aircraft in straight and level flight (throttle held), drop it by 100 ft "
                    "and let the pilot model fly it back with the elevator; record each trial as CSV "
                    "(time,input,output,altitude_ft,altitude_dev_ft,yoke,elevator_deg,pitch_deg,"
                    "airspeed_kt,vertical_speed_fpm) and X-Plane Data.txt, with truth.json holding the "
                    "true parameters. 'input' is (reference - altitude)/100 ft, positive below the "
                    "reference; 'output' is the yoke, pull positive.",
    )
    p.add_argument("--pilot", metavar="MODEL.json", default=None,
                   help="pilot model JSON of any structure (paper, coeffs, precision, gain-nm, lead-nm; "
                        "default: the paper's pilot)")
    p.add_argument("--aircraft", default="c172p", help="JSBSim aircraft (default: c172p)")
    p.add_argument("--trials", type=int, default=5, help="trials per pilot (default: 5)")
    p.add_argument("--pilots", type=int, default=1,
                   help="pilots (default: 1; pilots 2.. drawn around --pilot)")
    p.add_argument("--pilot-spread", type=float, default=0.1,
                   help="between-pilot relative spread of K, T1, T2, T3, tau (default: 0.1)")
    p.add_argument("--remnant", type=float, default=0.05,
                   help="pilot remnant: std of filtered noise on the yoke, yoke units (default: 0.05)")
    p.add_argument("--remnant-cutoff", type=float, default=1.6, metavar="HZ",
                   help="remnant first-order filter corner, Hz (default: 1.6, i.e. 10 rad/s)")
    p.add_argument("--sensor-noise", type=float, default=0.0, metavar="FT",
                   help="std of white noise on the perceived altitude, ft (default: 0)")
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="recording rate, Hz (default: 50)")
    p.add_argument("--duration", type=float, default=60.0, metavar="S", help="trial length, s (default: 60)")
    p.add_argument("--altitude", type=float, default=3000.0, metavar="FT", help="trim altitude, ft (3000)")
    p.add_argument("--speed", type=float, default=100.0, metavar="KCAS", help="trim airspeed, KCAS (100)")
    p.add_argument("--drop", type=float, default=-100.0, metavar="FT",
                   help="altitude change of the event, ft; negative lowers the aircraft (default: -100)")
    p.add_argument("--event-time", type=float, default=5.0, metavar="S", help="time of the drop, s (5)")
    p.add_argument("--event", type=_event, action="append", default=[], metavar="T:DFT",
                   help="a further altitude event at T s of DFT ft (repeatable), e.g. --event 30:50")
    p.add_argument("--yoke-gain", type=float, default=0.2,
                   help="elevator command (-1..1) per yoke unit (default: 0.2)")
    p.add_argument("--yoke-limit", type=float, default=None,
                   help="yoke travel limit, yoke units (default: 1/yoke-gain, full elevator)")
    p.add_argument("--pitch-gain", type=float, default=0.01, metavar="PER_DEG",
                   help="inner pitch-attitude loop, elevator command per deg (default: 0.01; 0 = off)")
    for name, unit in (("tau", "s per trial"), ("K", "relative per trial"), ("T1", "relative per trial"),
                       ("T2", "relative per trial"), ("T3", "relative per trial")):
        p.add_argument(f"--drift-{name}", type=float, default=0.0, metavar="D",
                       help=f"trial-to-trial change of {name}, {unit} (learning < 0, fatigue > 0)")
    p.add_argument("--abort-deviation", type=float, default=1000.0, metavar="FT",
                   help="stop (exit 2) when the altitude leaves the reference by more than this: the "
                        "loop diverged (default: 1000; 0 = only on NaN or ground contact)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default: 1); equal seeds, equal files")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    add_tracking_options(p)
    p.set_defaults(func=run)


def spec_from_args(args: argparse.Namespace) -> ExperimentSpec:
    """Build the :class:`ExperimentSpec` named by the command-line options."""
    from ..flightsim import ExperimentSpec, ParamDrift

    drift = ParamDrift(K_rel=args.drift_K, T1_rel=args.drift_T1, T2_rel=args.drift_T2,
                       T3_rel=args.drift_T3, tau_s=args.drift_tau)
    return ExperimentSpec(
        aircraft=args.aircraft, altitude_ft=args.altitude, speed_kcas=args.speed, drop_ft=args.drop,
        event_time_s=args.event_time, further_events=tuple(args.event), duration_s=args.duration,
        rate_hz=args.rate, yoke_gain=args.yoke_gain, yoke_limit=args.yoke_limit,
        pitch_gain_per_deg=args.pitch_gain, remnant=args.remnant, remnant_cutoff_hz=args.remnant_cutoff,
        sensor_noise_ft=args.sensor_noise, n_trials=args.trials, n_pilots=args.pilots,
        pilot_spread=args.pilot_spread, drift=drift, seed=args.seed,
        abort_deviation_ft=args.abort_deviation if args.abort_deviation else None,
    )


def run(args: argparse.Namespace) -> int:
    """Run the campaign, write the files, print a summary."""
    if getattr(args, "task", "drop") == "tracking":
        return run_tracking_task(args)
    from ..errors import RealizabilityError
    from ..flightsim import run_experiment
    from ..io import read_transfer_model
    from ..model import PilotCoeffs, StructureModel, as_structure_model
    from ..progress import TerminalProgress

    spec = spec_from_args(args)
    pilot: PilotParams | StructureModel
    if args.pilot is None:
        pilot = _paper_pilot()
    else:
        model = read_transfer_model(args.pilot)
        if isinstance(model, PilotCoeffs):
            try:                # real lags: the paper's structure; complex poles: flown as coefficients
                pilot = model.to_params()
            except RealizabilityError:
                pilot = as_structure_model(model)
        else:
            pilot = model
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} exists and is not a folder")
    total = spec.n_pilots * spec.n_trials
    bar = TerminalProgress("experiment", force=True, quiet=args.quiet)
    exp = run_experiment(spec, pilot, progress=lambda done, _total, message="": bar(done, total))
    files = write_experiment(exp, out)
    rows = []
    for t in exp.trials:
        rows.append({"name": t.name, "pilot_id": t.pilot_id, "trial_index": t.trial_index,
                     **t.params.to_dict(), **t.metrics()})
    if args.json:
        print_json({"out": str(out), "files": [str(f) for f in files], "trials": rows,
                    "settings": spec.to_dict()})
        return 0
    print(f"{spec.aircraft} at {spec.altitude_ft:g} ft, {spec.speed_kcas:g} KCAS, {spec.n_pilots} pilot(s) x "
          f"{spec.n_trials} trial(s) of {spec.duration_s:g} s at {spec.rate_hz:g} Hz "
          f"(JSBSim at {spec.fdm_rate_hz:g} Hz); wrote {len(files)} files to {out}")
    print(f"{'trial':<13} {'K':>7} {'tau':>6} {'peak ft':>8} {'back in 10 ft':>14} {'final ft':>9} "
          f"{'max yoke':>9} {'clipped':>8}")
    for r, t in zip(rows, exp.trials, strict=True):
        back = "never" if r["return_time_s"] is None else f"{r['return_time_s']:.1f} s"
        print(f"{r['name']:<13} {t.params.dc_gain:7.4g} {r['tau']:6.3g} {r['peak_dev_ft']:8.1f} {back:>14} "
              f"{r['final_dev_ft']:9.1f} {r['max_abs_yoke']:9.3f} {r['yoke_clipped_samples']:8d}")
    return 0
