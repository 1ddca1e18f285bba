"""ExperimentSpec, AltitudeEvent and ParamDrift: validation, derived values, drift."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from pilotmodel.errors import ParameterError
from pilotmodel.flightsim import AltitudeEvent, ExperimentSpec, ParamDrift, pilot_population
from tests.conftest import PAPER_PARAMS as PAPER


def test_defaults_are_the_paper_protocol() -> None:
    s = ExperimentSpec()
    assert (s.aircraft, s.altitude_ft, s.speed_kcas, s.drop_ft, s.rate_hz, s.input_scale_ft) == \
        ("c172p", 3000.0, 100.0, -100.0, 50.0, 100.0)
    assert s.fdm_substeps == 3 and s.fdm_rate_hz == 150.0       # >= 120 Hz, a multiple of 50 Hz
    assert ExperimentSpec(rate_hz=120).fdm_substeps == 1
    assert ExperimentSpec(rate_hz=30).fdm_rate_hz == 120.0
    assert s.n_samples == 3001                                   # 60 s at 50 Hz, t = 0 included
    assert s.effective_yoke_limit == pytest.approx(5.0)          # full elevator command at gain 0.2
    assert ExperimentSpec(yoke_limit=1.0).effective_yoke_limit == 1.0


def test_events_sorted_and_json() -> None:
    s = ExperimentSpec(further_events=(AltitudeEvent(time_s=40, delta_ft=50),
                                       AltitudeEvent(time_s=2, delta_ft=-20)))
    assert [(e.time_s, e.delta_ft) for e in s.events] == [(2.0, -20.0), (5.0, -100.0), (40.0, 50.0)]
    d = json.loads(json.dumps(s.to_dict()))
    assert d["events"][1] == {"time_s": 5.0, "delta_ft": -100.0}
    assert d["drift"]["tau_s"] == 0.0


@pytest.mark.parametrize(("kw", "name"), [
    ({"altitude_ft": -5}, "altitude_ft"), ({"speed_kcas": 0}, "speed_kcas"), ({"drop_ft": 0}, "drop_ft"),
    ({"rate_hz": float("nan")}, "rate_hz"), ({"n_trials": 0}, "n_trials"), ({"n_pilots": 2.5}, "n_pilots"),
    ({"remnant": -0.1}, "remnant"), ({"remnant_cutoff_hz": 30.0}, "remnant_cutoff_hz"),
    ({"yoke_limit": 0}, "yoke_limit"), ({"pitch_gain_per_deg": -1}, "pitch_gain_per_deg"),
    ({"seed": -1}, "seed"), ({"aircraft": ""}, "aircraft"), ({"event_time_s": 61.0}, "outside the trial"),
    ({"latitude_deg": 95}, "latitude_deg"), ({"sensor_noise_ft": -1}, "sensor_noise_ft"),
    ({"abort_deviation_ft": 0}, "abort_deviation_ft"), ({"drift": "fast"}, "drift"),
])
def test_bad_settings_name_the_parameter(kw: dict[str, object], name: str) -> None:
    with pytest.raises(ParameterError, match=name):
        ExperimentSpec(**kw)  # type: ignore[arg-type]


def test_replace_revalidates() -> None:
    s = ExperimentSpec()
    assert dataclasses.replace(s, n_trials=2).n_trials == 2
    with pytest.raises(ParameterError, match="n_trials"):
        dataclasses.replace(s, n_trials=-1)


def test_drift_learning_and_fatigue() -> None:
    d = ParamDrift(K_rel=-0.1, T1_rel=0.05, tau_s=-0.02)
    p0 = d.apply(PAPER, 0)
    assert p0 == PAPER
    p3 = d.apply(PAPER, 3)
    assert math.isclose(p3.K, PAPER.K * 0.9 ** 3)
    assert math.isclose(p3.T1, PAPER.T1 * 1.05 ** 3)
    assert p3.T2 == PAPER.T2 and p3.T3 == PAPER.T3
    assert math.isclose(p3.tau, PAPER.tau - 0.06)
    with pytest.raises(ParameterError, match="trial 40"):
        d.apply(PAPER, 39)                      # tau would go below 0
    with pytest.raises(ParameterError, match="T2_rel"):
        ParamDrift(T2_rel=-1.0)
    assert ParamDrift().is_zero and not d.is_zero


def test_event_validation() -> None:
    with pytest.raises(ParameterError, match="time_s"):
        AltitudeEvent(time_s=0, delta_ft=10)
    with pytest.raises(ParameterError, match="delta_ft"):
        AltitudeEvent(time_s=3, delta_ft=0)
    with pytest.raises(ParameterError, match="AltitudeEvent"):
        ExperimentSpec(further_events=((3, 4),))  # type: ignore[arg-type]


def test_pilot_population() -> None:
    one = pilot_population(ExperimentSpec(), PAPER)
    assert one == (PAPER,)
    many = pilot_population(ExperimentSpec(n_pilots=6, pilot_spread=0.2, seed=4), PAPER)
    assert many[0] == PAPER and len(set(many)) == 6
    assert all(p.T1 >= p.T2 and p.K > 0 for p in many)
    assert many == pilot_population(ExperimentSpec(n_pilots=6, pilot_spread=0.2, seed=4), PAPER)
    flat = pilot_population(ExperimentSpec(n_pilots=3, pilot_spread=0.0), PAPER)
    assert all(p == PAPER for p in flat)
