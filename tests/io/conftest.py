"""Fixtures for the io tests: small synthetic recordings like the pilot test's."""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.signals import Provenance, Recording


@pytest.fixture
def step_recording() -> Recording:
    """A 100 ft altitude drop at t = 5 s and a yoke reaction, 30 Hz, with flightsim-like channels."""
    t = np.arange(0, 20, 1 / 30)
    dev = np.where(t >= 5.0, -100.0 * np.exp(-np.maximum(t - 5.0, 0) / 4.0), 0.0)
    yoke = np.where(t >= 5.6, 0.3 * (1 - np.exp(-np.maximum(t - 5.6, 0) / 0.5)), 0.0)
    chans = {
        "altitude_ft": 3000.0 + dev,
        "altitude_dev_ft": dev,
        "yoke": yoke,
        "elevator_deg": -20.0 * yoke,
        "pitch_deg": 2.0 + 5 * yoke,
        "airspeed_kt": 100.0 - 3 * yoke,
        "vertical_speed_fpm": np.gradient(dev, t) * 60,
    }
    return Recording(t=t, u=-dev / 100.0, y=yoke, input_unit="1/100 ft", output_unit="ratio",
                     channels=chans, provenance=Provenance(pilot="p01", trial="1"))
