"""The curated public API is pinned: a change to it is a deliberate, reviewed change."""

from __future__ import annotations

import pilotmodel

PUBLIC = [
    "Decomposition",
    "PilotCoeffs",
    "PilotModel",
    "PilotModelError",
    "PilotModelWarning",
    "PilotParams",
    "Provenance",
    "Recording",
    "TimeResponse",
    "__version__",
    "impulse_response",
    "model_from_dict",
    "simulate",
    "simulate_tf",
    "step_response",
]


def test_all_is_pinned_and_sorted() -> None:
    assert pilotmodel.__all__ == sorted(pilotmodel.__all__)
    assert pilotmodel.__all__ == PUBLIC
    for name in PUBLIC:
        assert hasattr(pilotmodel, name), name


def test_simulate_is_the_function() -> None:
    assert callable(pilotmodel.simulate) and pilotmodel.simulate.__module__ == "pilotmodel.simulation.exact"
