"""Shared pieces of the export tests: the models every target must realize, and recordings."""

from __future__ import annotations

import csv
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pilotmodel.model import PilotCoeffs, PilotParams, get_structure

from ..conftest import DATA

#: The paper's pilot (real poles), a coefficient model with complex poles and a delay of two
#: samples at 50 Hz, a third-order precision model K (TL s + 1)/(TI s + 1) wn^2/(s^2 + ...), and
#: a bare object with num, den and tau only (fourth order, den not monic): the precision model
#: with an extra 50 ms lag, as anyone's TransferModel would come.
_P = get_structure("precision").model(K=3.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2)
MODELS = {
    "paper": PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667),
    "complex": PilotCoeffs(A1=2.0, A2=9.0, A3=2.0, A4=5.0, tau=0.04),
    "precision": _P,
    "raw4": SimpleNamespace(num=2.0 * _P.num, den=2.0 * np.polymul(_P.den, [0.05, 1.0]),
                            tau=0.113),
}


def read_recording(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """time and input columns of a CSV recording."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return (np.array([float(r["time"]) for r in rows]), np.array([float(r["input"]) for r in rows]))


@pytest.fixture(scope="session")
def step_recording() -> tuple[np.ndarray, np.ndarray]:
    """The suite's 50 Hz altitude-step recording (tests/data/circuits/recording.csv)."""
    return read_recording(DATA / "circuits" / "recording.csv")


def walk(n: int = 1500, seed: int = 7, start: float = 0.3) -> np.ndarray:
    """A random-walk input within [-1, 1] that starts away from zero (a jump at t0)."""
    rng = np.random.default_rng(seed)
    u = np.cumsum(rng.normal(scale=0.03, size=n))
    u[0] = start
    return np.clip(u, -1.0, 1.0)
