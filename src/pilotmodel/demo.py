"""The whole research system in one call: JSBSim tests → identification → realizations → report.

This module sits above :mod:`pilotmodel.report` and :mod:`pilotmodel.flightsim`: it is the
pipeline that joins them (the report itself knows nothing of flight tests).

:func:`run_demo` flies the paper's protocol in JSBSim with the paper's pilot as
the hidden truth (remnant on, a few trials), writes the recordings, fits the
model to them, checks the state-space realization against the ideal transfer
function, synthesizes the ARC circuit with E-series parts, verifies it in
ngspice with a macromodel op-amp, and writes ``report.html`` and
``results.json``, with the recovered parameters against the truth and the model-selection
table (the paper's two forms fitted to all trials but the last, validated on the last).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ._files import atomic_write_text
from ._json import dumps
from .errors import ParameterError
from .flightsim import AltitudeEvent, ExperimentSpec, run_experiment
from .flightsim.spec import REMNANT
from .io import write_csv
from .model import PilotParams
from .progress import Progress, as_progress
from .report.facts import PARAM_NAMES
from .report.pipeline import ReportFiles, ReportSpec, make_report, write_report

__all__ = ["PAPER_PILOT", "DemoOutcome", "DemoSpec", "run_demo"]

#: The paper's pilot (section IV: A1 = 6.4286, A2 = 7.1429, A3 = 7.1587, A4 = 5.2381, tau = 0.66667 s),
#: in time-constant form: K 0.7333, T1 0.7 s, T2 0.2 s, T3 1.3667 s.
PAPER_PILOT = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)


@dataclass(frozen=True, kw_only=True, slots=True)
class DemoSpec:
    """Settings of the demo.

    Attributes
    ----------
    trials : int
        Pilot response tests flown (>= 1).
    quick : bool
        A shorter run: shorter trials, fewer Monte Carlo runs (for tests).
    seed : int
        Seed of the flight tests (remnant); equal seeds give identical recordings.
    remnant : float
        Pilot remnant (yoke units, RMS; coloured, the flight simulator's default 1.6 Hz corner);
        default the flight simulator's own, ``pilotmodel.flightsim.spec.REMNANT`` (0.05).
        The remnant acts inside the pilot-aircraft loop; the recordings carry the instructor's
        altitude events, so the report fits them in closed loop (maximum likelihood with the
        re-flown loops' 95 % intervals, as ``pilotmodel fit`` does).
    second_disturbance_ft : float
        A further altitude change (ft) half-way through each trial (0: none), which excites
        the pilot a second time, as in the identification issue's recordings.
    duration_s : float, optional
        Length of each trial, s (default 60 s; 30 s when ``quick``).
    monte_carlo : int, optional
        Monte Carlo runs of the circuit over tolerances (default 200; 20 when ``quick``).
    pilot : PilotParams
        The hidden truth (default: the paper's pilot).
    """

    trials: int = 3
    quick: bool = False
    seed: int = 1
    remnant: float = REMNANT
    second_disturbance_ft: float = 60.0
    duration_s: float | None = None
    monte_carlo: int | None = None
    pilot: PilotParams = PAPER_PILOT

    def __post_init__(self) -> None:
        if isinstance(self.trials, bool) or int(self.trials) < 1:
            raise ParameterError(f"trials must be an integer >= 1, got {self.trials!r}")
        if self.monte_carlo is not None and int(self.monte_carlo) < 0:
            raise ParameterError(f"monte_carlo must be >= 0, got {self.monte_carlo!r}")
        if self.duration_s is not None and not self.duration_s >= 15.0:
            raise ParameterError(f"duration_s must be >= 15 s (the drop and its recovery), "
                                 f"got {self.duration_s!r}")

    @property
    def trial_seconds(self) -> float:
        """Length of each trial, s."""
        if self.duration_s is not None:
            return float(self.duration_s)
        return 30.0 if self.quick else 60.0

    @property
    def monte_carlo_runs(self) -> int:
        """Monte Carlo runs of the circuit."""
        if self.monte_carlo is not None:
            return int(self.monte_carlo)
        return 20 if self.quick else 200


@dataclass(frozen=True, kw_only=True, slots=True)
class DemoOutcome:
    """What the demo made.

    Attributes
    ----------
    files : ReportFiles
        The report, results.json, figures and circuit files.
    recordings : tuple of Path
        The trial recordings (CSV) and ``truth.json``.
    truth, recovered : dict
        The hidden and the recovered K, T1, T2, T3, tau.
    errors : dict
        Recovery errors: relative for K…T3, seconds for tau.
    within_tolerance : bool
        Every error within the identification tolerances.
    ci95 : dict
        The fit's 95 % interval of each parameter (``(low, high)``).
    truth_inside_ci95 : dict
        Whether each interval holds the hidden truth (what an honest estimate promises: a
        95 % interval misses the truth in one test in twenty).
    run_s : float
        Wall time of the demo, s.
    stage_s : dict
        Wall time of each stage, s.
    """

    files: ReportFiles
    recordings: tuple[Path, ...]
    truth: dict[str, float]
    recovered: dict[str, float]
    errors: dict[str, float]
    within_tolerance: bool
    ci95: dict[str, tuple[float, float]]
    truth_inside_ci95: dict[str, bool]
    run_s: float
    stage_s: dict[str, float]


def run_demo(out_dir: str | os.PathLike[str], spec: DemoSpec | None = None, *,
             progress: Progress | None = None, setup_s: float | None = None) -> DemoOutcome:
    """Run the whole chain and write the report to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder: ``report.html``, ``results.json``, ``figures/``, ``circuit/``,
        ``recordings/`` (the flight tests and their ``truth.json``).
    spec : DemoSpec, optional
    progress : Progress, optional
        ``progress(done, total, message)``: each stage (``total`` None) and each flight test.
    setup_s : float, optional
        Set-up time measured by the caller (``make``), recorded in results.json; finite and >= 0
        (checked before anything is written).

    Returns
    -------
    DemoOutcome
    """
    spec = spec or DemoSpec()
    if setup_s is not None and (isinstance(setup_s, bool) or not math.isfinite(float(setup_s))
                                or float(setup_s) < 0.0):
        raise ParameterError(f"setup_s must be a finite number of seconds >= 0, got {setup_s!r}")
    show = as_progress(progress)
    n_said = 0

    def say(text: str) -> None:
        nonlocal n_said
        show(n_said, None, text)
        n_said += 1

    out = Path(out_dir)
    t_start = time.perf_counter()
    stage_s: dict[str, float] = {}

    say(f"flight tests: {spec.trials} trial(s) of the paper's protocol in JSBSim (c172p, 100 ft drop, "
        f"remnant {spec.remnant:g})")
    t0 = time.perf_counter()
    events: tuple[AltitudeEvent, ...] = ()
    if spec.second_disturbance_ft:
        events = (AltitudeEvent(time_s=spec.trial_seconds / 2.0 + 2.0, delta_ft=spec.second_disturbance_ft),)
    xspec = ExperimentSpec(n_trials=int(spec.trials), duration_s=spec.trial_seconds, remnant=spec.remnant,
                           seed=int(spec.seed), further_events=events)
    def flown(done: int, total: int | None, message: str = "") -> None:
        say(f"flight test {done}/{total} flown")

    experiment = run_experiment(xspec, spec.pilot, progress=flown)
    stage_s["flight_tests_s"] = time.perf_counter() - t0
    rec_dir = out / "recordings"
    paths = []
    recordings = []
    for trial in experiment.trials:
        path = rec_dir / f"trial_{trial.trial_index:02d}.csv"
        write_csv(path, trial.recording)
        paths.append(path)
        prov = replace(trial.recording.provenance, file=str(path), trial=str(trial.trial_index))
        recordings.append(trial.recording.replace(provenance=prov))
    truth_path = rec_dir / "truth.json"
    atomic_write_text(truth_path, dumps(experiment.truth(), indent=2) + "\n")
    paths.append(truth_path)

    rspec = ReportSpec(realize=True, spice=True, monte_carlo=spec.monte_carlo_runs, circuit_window_s=30.0,
                       title="pilotmodel demo: from pilot response tests to an analog circuit")
    demo_info: dict[str, Any] = {
        "trials": int(spec.trials), "quick": bool(spec.quick), "seed": int(spec.seed),
        "remnant": float(spec.remnant), "trial_duration_s": spec.trial_seconds,
        "aircraft": xspec.aircraft, "drop_ft": xspec.drop_ft,
        "second_disturbance_ft": float(spec.second_disturbance_ft),
        "recordings": [str(p.relative_to(out)) for p in paths],
    }
    # the model-selection table: the structures fitted to all trials but the last, validated on the last
    held_out = range(len(recordings) - 1) if len(recordings) > 1 else None
    report = make_report(recordings, spec=rspec, truth=spec.pilot, compare_on=held_out,
                         progress=lambda done, total, message="": say(message),
                         extra={"demo": demo_info},
                         meta=(("flight tests", f"JSBSim {xspec.aircraft}"),
                               ("hidden truth", "the paper's pilot")))
    stage_s.update({k: float(v) for k, v in report.results["timings"].items()})
    run_s = time.perf_counter() - t_start
    timings = dict(report.results["timings"])
    timings.update(stage_s)
    timings["demo_run_s"] = run_s
    if setup_s is not None:
        timings["setup_s"] = float(setup_s)
    results = {**report.results, "timings": timings}
    report = replace(report, results=results)
    say("writing the report")
    files = write_report(report, out)
    truth = spec.pilot.to_dict()
    content = report.content
    assert content is not None and content.recovery is not None and content.params is not None
    recovered = {k: float(getattr(content.params, k)) for k in PARAM_NAMES}
    errors = {k: float(content.recovery.errors[k]) for k in PARAM_NAMES}
    assert report.fit is not None
    ci95 = {k: (float(report.fit.ci95[k][0]), float(report.fit.ci95[k][1])) for k in PARAM_NAMES}
    inside = {k: bool(ci95[k][0] <= truth[k] <= ci95[k][1]) for k in PARAM_NAMES}
    return DemoOutcome(files=files, recordings=tuple(paths), truth=truth, recovered=recovered, errors=errors,
                       within_tolerance=content.recovery.within_tolerance, ci95=ci95,
                       truth_inside_ci95=inside, run_s=time.perf_counter() - t_start, stage_s=stage_s)
