"""The curated public API is pinned: a change to it is a deliberate, reviewed change."""

from __future__ import annotations

import pilotmodel

PUBLIC = [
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


def test_all_is_pinned_and_sorted() -> None:
    assert pilotmodel.__all__ == sorted(pilotmodel.__all__)
    assert pilotmodel.__all__ == PUBLIC
    for name in PUBLIC:
        assert hasattr(pilotmodel, name), name


def test_simulate_is_the_function() -> None:
    assert callable(pilotmodel.simulate) and pilotmodel.simulate.__module__ == "pilotmodel.simulation.exact"


def test_import_pilotmodel_stays_light() -> None:
    """The heavy layers (matplotlib, jsbsim, the circuits) load only when used."""
    import subprocess
    import sys

    code = ("import sys, pilotmodel; heavy = [m for m in ('matplotlib', 'jsbsim', 'pilotmodel.circuits', "
            "'pilotmodel.report', 'pilotmodel.flightsim', 'pilotmodel.identify') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == ""
