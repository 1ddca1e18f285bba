"""Synthetic pilot recordings for the identification tests, simulated with the core's exact simulator."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from numpy.typing import NDArray
from tests.conftest import PAPER_PARAMS as PAPER

import pilotmodel as pm
from pilotmodel.model import PilotParams
from pilotmodel.signals import Provenance, Recording


@pytest.fixture(autouse=True, scope="session")
def _one_blas_thread() -> Iterator[None]:
    """One BLAS thread, as the command line runs (tiny matrices: threads only cost time)."""
    from pilotmodel._blas import blas_limits
    with blas_limits(1):
        yield


def make_input(kind: str, t: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.float64]:
    """Altitude-recovery-like inputs (a step then a damped return, optionally a second one) or a multisine."""
    t0 = 2.0 + rng.uniform(0, 1)
    if kind in ("step", "double"):
        w = rng.uniform(0.3, 0.8)
        zeta = rng.uniform(0.4, 0.9)
        tt = np.maximum(t - t0, 0.0)
        u = np.where(t >= t0, -np.exp(-zeta * w * tt) * np.cos(w * np.sqrt(1 - zeta ** 2) * tt), 0.0)
        if kind == "double":
            t1 = t0 + (t[-1] - t0) * rng.uniform(0.4, 0.6)
            t2 = np.maximum(t - t1, 0.0)
            u = u + np.where(t >= t1, 0.6 * np.exp(-zeta * w * t2) * np.cos(w * t2), 0.0)
        return u
    freqs = np.geomspace(0.1, 2.5, 8) * 2 * np.pi
    ph = rng.uniform(0, 2 * np.pi, freqs.size)
    u = np.sum(np.sin(freqs[:, None] * t[None, :] + ph[:, None]) / (1 + freqs[:, None]), axis=0)
    ramp = np.clip(t / 2.0, 0, 1)
    return ramp * (u - u[0])


def make_recording(params: PilotParams = PAPER, *, kind: str = "double", fs: float = 50.0,
                   duration: float = 40.0, snr_db: float = 30.0, seed: int = 0, y_offset: float = 0.0,
                   u_offset: float = 0.0, skip: float = 0.0, colored_tc: float = 0.0,
                   name: str = "") -> Recording:
    """A recording of ``params``: exact response + noise of the given SNR.

    ``skip`` > 0 prepends ``skip`` seconds in which the pilot reacts to an earlier disturbance
    (a pulse of the input ending 1.5 s before the record), then drops them: the record starts
    with the state not at rest (a decaying output) while the input is level, as a lab's does;
    ``colored_tc`` > 0 passes the noise through a first-order lag with that time constant (s).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0, duration + skip, 1 / fs)
    u = make_input(kind, t - skip, rng) * (t >= skip)
    if skip > 0:
        u = u + np.where((t > 0.2 * skip) & (t < skip - 1.5), 0.7, 0.0)
    y = pm.simulate(params, t, u).y
    noise = rng.standard_normal(t.size)
    if colored_tc > 0:
        a = np.exp(-1 / (fs * colored_tc))
        from scipy.signal import lfilter
        noise = lfilter([1 - a], [1, -a], noise)
    keep = t >= skip - 1e-12
    y_clean = y[keep]
    noise = noise[keep] / np.std(noise[keep]) * np.sqrt(np.mean(y_clean ** 2)) / 10 ** (snr_db / 20)
    tt = t[keep] - t[keep][0]
    return Recording(t=tt, u=u[keep] + u_offset, y=y_clean + noise + y_offset,
                     provenance=Provenance(file=name))


TOL = {"K": 0.10, "T1": 0.15, "T2": 0.25, "T3": 0.15, "tau": 0.03}


def errors(est: PilotParams, truth: PilotParams) -> dict[str, float]:
    """Relative errors for K..T3, absolute (s) for tau."""
    return {k: (getattr(est, k) - getattr(truth, k)) / (1 if k == "tau" else abs(getattr(truth, k)))
            for k in TOL}
