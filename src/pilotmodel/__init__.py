"""pilotmodel: the human-pilot model from flight-simulator tests to working hardware.

The pilot is modelled as (Boril, Zaplatilek, Jalovecky, eq. 1-2)::

    F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)
         = (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)

Examples
--------
>>> import numpy as np, pilotmodel as pm
>>> c = pm.PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
>>> p = c.to_params()
>>> round(p.K, 4), round(p.T1, 3), round(p.T2, 3), round(p.T3, 4)
(0.7333, 0.7, 0.2, 1.3667)
>>> t = np.arange(0.0, 20.0, 0.01)
>>> r = pm.simulate(p, t, np.where(t >= 1.0, -1.0, 0.0))
>>> round(float(r.y[-1]), 3)
-0.733
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .errors import PilotModelError, PilotModelWarning

# Every export loads on first use (PEP 562): `import pilotmodel` imports neither numpy nor scipy,
# so the command line and programs that need one corner start fast.  name -> (module, attribute).
_LAZY = {
    "Decomposition": ("pilotmodel.model", "Decomposition"),
    "PilotCoeffs": ("pilotmodel.model", "PilotCoeffs"),
    "PilotModel": ("pilotmodel.model", "PilotModel"),
    "PilotParams": ("pilotmodel.model", "PilotParams"),
    "impulse_response": ("pilotmodel.model", "impulse_response"),
    "model_from_dict": ("pilotmodel.model", "model_from_dict"),
    "step_response": ("pilotmodel.model", "step_response"),
    "Provenance": ("pilotmodel.signals", "Provenance"),
    "Recording": ("pilotmodel.signals", "Recording"),
    "TimeResponse": ("pilotmodel.signals", "TimeResponse"),
    "read_model": ("pilotmodel.io", "read_model"),
    "read_recording": ("pilotmodel.io", "read_recording"),
    "write_csv": ("pilotmodel.io", "write_csv"),
    "write_model": ("pilotmodel.io", "write_model"),
    "write_xplane": ("pilotmodel.io", "write_xplane"),
    "simulate": ("pilotmodel.simulation", "simulate"),
    "simulate_tf": ("pilotmodel.simulation", "simulate_tf"),
    "FitResult": ("pilotmodel.identify", "FitResult"),
    "FitSpec": ("pilotmodel.identify", "FitSpec"),
    "fit": ("pilotmodel.identify", "fit"),
    "fit_trials": ("pilotmodel.identify", "fit_trials"),
    "prepare_step_trial": ("pilotmodel.io", "prepare_step_trial"),
    "SynthesisSpec": ("pilotmodel.circuits", "SynthesisSpec"),
    "Realization": ("pilotmodel.circuits", "Realization"),
    "realize_circuit": ("pilotmodel.circuits", "realize"),
    "write_realization": ("pilotmodel.circuits", "write_realization"),
    "NgspiceRunner": ("pilotmodel.circuits", "NgspiceRunner"),
    "choose_delay": ("pilotmodel.delay", "choose_delay"),
    "pade_approximation": ("pilotmodel.delay", "pade_approximation"),
    "allpass_cascade": ("pilotmodel.delay", "allpass_cascade"),
    "realize_state_space": ("pilotmodel.simulation", "realize"),
    "verify": ("pilotmodel.simulation", "verify"),
    "ExperimentSpec": ("pilotmodel.flightsim", "ExperimentSpec"),
    "Experiment": ("pilotmodel.flightsim", "Experiment"),
    "run_experiment": ("pilotmodel.flightsim", "run_experiment"),
    "stability": ("pilotmodel.flightsim", "stability"),
    "ReportSpec": ("pilotmodel.report.pipeline", "ReportSpec"),
    "Report": ("pilotmodel.report.pipeline", "Report"),
    "make_report": ("pilotmodel.report.pipeline", "make_report"),
    "write_report": ("pilotmodel.report.pipeline", "write_report"),
    "check_report": ("pilotmodel.report.check", "check_report"),
    "DemoSpec": ("pilotmodel.demo", "DemoSpec"),
    "run_demo": ("pilotmodel.demo", "run_demo"),
    "BatchSpec": ("pilotmodel.studies", "BatchSpec"),
    "run_batch": ("pilotmodel.studies", "run_batch"),
    "analyze_study": ("pilotmodel.studies", "analyze"),
}

#: Subpackages reachable as attributes (``pilotmodel.io.read_csv`` after ``import pilotmodel``).
_SUBMODULES = frozenset({
    "circuits", "cli", "data", "delay", "errors", "flightsim", "identify", "io", "model", "report",
    "signals", "simulation", "studies",
})

if TYPE_CHECKING:  # what the type checkers (and IDEs) see: the same names, imported eagerly
    from .circuits import NgspiceRunner, Realization, SynthesisSpec, write_realization
    from .circuits import realize as realize_circuit
    from .delay import allpass_cascade, choose_delay, pade_approximation
    from .demo import DemoSpec, run_demo
    from .flightsim import Experiment, ExperimentSpec, run_experiment, stability
    from .identify import FitResult, FitSpec, fit, fit_trials
    from .io import prepare_step_trial, read_model, read_recording, write_csv, write_model, write_xplane
    from .model import (
        Decomposition,
        PilotCoeffs,
        PilotModel,
        PilotParams,
        impulse_response,
        model_from_dict,
        step_response,
    )
    from .report.check import check_report
    from .report.pipeline import Report, ReportSpec, make_report, write_report
    from .signals import Provenance, Recording, TimeResponse
    from .simulation import realize as realize_state_space
    from .simulation import simulate, simulate_tf, verify
    from .studies import BatchSpec, run_batch
    from .studies import analyze as analyze_study


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return import_module(f"pilotmodel.{name}")
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'pilotmodel' has no attribute {name!r}") from None
    value = getattr(import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "BatchSpec",
    "Decomposition",
    "DemoSpec",
    "Experiment",
    "ExperimentSpec",
    "FitResult",
    "FitSpec",
    "NgspiceRunner",
    "PilotCoeffs",
    "PilotModel",
    "PilotModelError",
    "PilotModelWarning",
    "PilotParams",
    "Provenance",
    "Realization",
    "Recording",
    "Report",
    "ReportSpec",
    "SynthesisSpec",
    "TimeResponse",
    "__version__",
    "allpass_cascade",
    "analyze_study",
    "check_report",
    "choose_delay",
    "fit",
    "fit_trials",
    "impulse_response",
    "make_report",
    "model_from_dict",
    "pade_approximation",
    "prepare_step_trial",
    "read_model",
    "read_recording",
    "realize_circuit",
    "realize_state_space",
    "run_batch",
    "run_demo",
    "run_experiment",
    "simulate",
    "simulate_tf",
    "stability",
    "step_response",
    "verify",
    "write_csv",
    "write_model",
    "write_realization",
    "write_report",
    "write_xplane",
]
