"""Pilot response tests in JSBSim, with the pilot model in the loop.

The paper's protocol (section III) on an open flight dynamics model: trimmed
straight and level flight, an instructor's 100 ft altitude drop, a modelled
pilot (any :class:`~pilotmodel.model.PilotParams`) flying the elevator back to
the reference altitude, recorded like a real test.  Also the pilot-aircraft
loop's stability from JSBSim's own linearization: margins, critical gain and
critical delay.

``jsbsim`` is an optional dependency (extra ``flightsim``); it is imported only
in :mod:`pilotmodel.flightsim._jsbsim`.

Modules: ``spec`` (the test's settings), ``experiment`` (flying the trials), ``online_pilot``
(the pilot model stepped sample by sample, and its remnant), ``loop_margins`` (margins of any
pilot-plant loop with the delay exact), ``aircraft_stability`` (that loop with JSBSim's
linearization of the aircraft), ``_jsbsim`` (the engine).
"""

from ._jsbsim import Aircraft, AircraftLinearization, TrimPoint, available_aircraft, jsbsim_version
from .aircraft_stability import (
    StabilityBoundary,
    StabilityResult,
    linearize,
    loop_plant,
    stability,
    stability_boundary,
    stability_for,
)
from .experiment import CHANNELS, Experiment, Trial, pilot_population, run_experiment, run_trial
from .loop_margins import LinearPlant, LoopAnalysis, analyze_loop, closed_loop_unstable_count
from .online_pilot import OnlinePilot, colored_noise
from .spec import AltitudeEvent, ExperimentSpec, ParamDrift

__all__ = [
    "CHANNELS",
    "Aircraft",
    "AircraftLinearization",
    "AltitudeEvent",
    "Experiment",
    "ExperimentSpec",
    "LinearPlant",
    "LoopAnalysis",
    "OnlinePilot",
    "ParamDrift",
    "StabilityBoundary",
    "StabilityResult",
    "Trial",
    "TrimPoint",
    "analyze_loop",
    "available_aircraft",
    "closed_loop_unstable_count",
    "colored_noise",
    "jsbsim_version",
    "linearize",
    "loop_plant",
    "pilot_population",
    "run_experiment",
    "run_trial",
    "stability",
    "stability_boundary",
    "stability_for",
]
