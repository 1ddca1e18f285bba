"""Synthetic studies: folders of simulated pilot recordings with known parameters and trends.

For testing a study pipeline end to end and for planning one (how many pilots and trials does it
take to detect a learning effect of a given size?).  Each recording is the exact response of
F(s) = K (T3 s + 1)/((T1 s + 1)(T2 s + 1)) e^(-τ s) (:func:`pilotmodel.simulate`) to an
altitude-recovery input, with white measurement noise added to the output.

The input imitates the altitude-step test of the paper: the altitude drops by 100 ft (input -1)
within about a second, and the pilot's recovery makes it overshoot and settle as a damped
oscillation; a "double" trial has a second, smaller disturbance later on.  A slow random drift
(turbulence) is added so the input is never perfectly clean.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from ..errors import ParameterError
from ..io import write_csv
from ..model import PilotParams
from ..signals import Provenance, Recording
from ..simulation import simulate
from .table import ResultsTable, empty_row

__all__ = ["InputKind", "SyntheticStudy", "SyntheticTrial", "altitude_input", "example_table", "make_study",
           "simulate_trial"]

#: The altitude commands of a synthetic trial: one step, or a step and a second one.
InputKind = Literal["step", "double"]

#: Ranges of the pilots' base parameters (uniform), like the paper's pilot (K 0.73, T1 0.7 s,
#: T2 0.2 s, T3 1.37 s, τ 0.67 s) and the public studies data.
BASE_RANGES: Mapping[str, tuple[float, float]] = {
    "K": (0.5, 1.5), "T1": (0.7, 1.4), "T2": (0.08, 0.22), "T3": (1.4, 2.4), "tau": (0.4, 0.65),
}


@dataclass(frozen=True, kw_only=True, slots=True)
class SyntheticTrial:
    """One simulated recording and the truth behind it.

    Examples
    --------
    >>> import tempfile
    >>> study = make_study(tempfile.mkdtemp(), n_pilots=1, n_trials=1, duration_s=10.0, rate_hz=20.0)
    >>> trial = study.trials[0]
    >>> trial.pilot, trial.trial, type(trial.params).__name__
    ('p01', '01', 'PilotParams')
    """

    file: str
    pilot: str
    session: str
    trial: str
    params: PilotParams
    input_kind: InputKind


@dataclass(frozen=True, kw_only=True, slots=True)
class SyntheticStudy:
    """A folder of simulated recordings; ``trials`` holds the true parameters of each.

    Examples
    --------
    >>> import tempfile
    >>> st = make_study(tempfile.mkdtemp(), n_pilots=2, n_trials=2, duration_s=10.0, rate_hz=20.0)
    >>> len(st.trials), st.trials[0].pilot
    (4, 'p01')
    >>> st.truth(st.trials[0].file) == st.trials[0].params
    True
    """

    folder: str
    trials: tuple[SyntheticTrial, ...]
    trends: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def truth(self, file: str | os.PathLike[str]) -> PilotParams:
        """The true parameters of ``file``."""
        key = os.path.abspath(file)
        for t in self.trials:
            if t.file == key:
                return t.params
        raise KeyError(f"{file}: not a recording of this study")


def altitude_input(t: NDArray[np.float64], *, kind: InputKind = "step", rng: np.random.Generator,
                   onset_s: float | None = None) -> NDArray[np.float64]:
    """An altitude-recovery input on ``t`` (s): 0 before the drop, -1 = 100 ft below.

    Parameters
    ----------
    t : ndarray
        Uniform time grid starting at 0, s.
    kind : {"step", "double"}
        One drop, or a drop and a second disturbance of 50-80 % of it 13-17 s later.
    rng : numpy Generator
        Source of the random onset, recovery frequency, damping and drift.
    onset_s : float, optional
        Time of the drop, s (default: random in 1.5-3 s).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 30, 1 / 30)
    >>> u = altitude_input(t, rng=np.random.default_rng(0))
    >>> bool(u[0] == 0.0), round(float(u.min()), 1) <= -0.8
    (True, True)
    """
    if kind not in ("step", "double"):
        raise ParameterError(f"input kind must be 'step' or 'double', got {kind!r}")
    t0 = float(rng.uniform(1.5, 3.0)) if onset_s is None else float(onset_s)

    def drop(at: float, amp: float) -> NDArray[np.float64]:
        s = np.clip(t - at, 0.0, None)
        ramp = np.clip(s / 0.8, 0.0, 1.0)  # the drop takes about 0.8 s
        omega = rng.uniform(0.45, 0.7)  # rad/s: the recovery's oscillation
        zeta = rng.uniform(0.35, 0.6)
        wd = omega * np.sqrt(1 - zeta**2)
        env = np.exp(-zeta * omega * s) * (np.cos(wd * s) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * s))
        return -amp * ramp * env

    u = drop(t0, 1.0)
    if kind == "double":
        u = u + drop(t0 + float(rng.uniform(13.0, 17.0)), float(rng.uniform(0.5, 0.8)))
    # slow drift: white noise through a 2 s first-order lag, 2-3 % of the step
    dt = float(t[1] - t[0])
    a = np.exp(-dt / 2.0)
    w = rng.standard_normal(t.size) * np.sqrt(1 - a**2) * 0.025
    drift = lfilter([1.0], [1.0, -a], w)
    u = u + drift - drift[0]
    u[0] = 0.0
    return np.asarray(u, dtype=np.float64)


def simulate_trial(params: PilotParams, t: NDArray[np.float64], u: NDArray[np.float64], *,
                   noise: float, rng: np.random.Generator) -> NDArray[np.float64]:
    """The pilot's output to ``u``: exact response plus white noise of ``noise`` × its SD.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(0.0, 20.0, 0.05)
    >>> u = np.where(t >= 1.0, -1.0, 0.0)
    >>> y = simulate_trial(p, t, u, noise=0.0, rng=np.random.default_rng(0))
    >>> round(float(y[-1]), 3)                         # K times the step
    -0.733
    """
    y = simulate(params, t, u).y
    return np.asarray(y + noise * float(np.std(y)) * rng.standard_normal(y.size), dtype=np.float64)


def make_study(folder: str | os.PathLike[str], *, n_pilots: int = 5, n_trials: int = 6,
               duration_s: float = 30.0, rate_hz: float = 30.0, noise: float = 0.05,
               trial_sd: float = 0.02, trends: Mapping[str, Mapping[str, float]] | None = None,
               seed: int = 0, name: str = "p{pilot:02d}_trial{trial:02d}.csv") -> SyntheticStudy:
    """Write a synthetic study: ``n_pilots`` × ``n_trials`` recordings (CSV) into ``folder``.

    Parameters
    ----------
    folder : path
        Output folder (created).
    n_pilots, n_trials : int
        Study size.
    duration_s, rate_hz : float
        Length (s) and sampling rate (Hz) of each recording.
    noise : float
        Output noise SD as a fraction of the clean output's SD.
    trial_sd : float
        Trial-to-trial variation of each parameter, relative (τ: × 0.5 s).
    trends : mapping, optional
        Planted trends: ``{"p01": {"tau": -0.04}}`` changes p01's τ by -0.04 s per trial
        (learning); any parameter may have a trend (units per trial).
    seed : int
        Seed of everything random.
    name : str
        File-name template with ``{pilot}`` and ``{trial}`` (integers).

    Returns
    -------
    SyntheticStudy

    Examples
    --------
    >>> import tempfile
    >>> st = make_study(tempfile.mkdtemp(), n_pilots=2, n_trials=3, trends={"p01": {"tau": -0.04}})
    >>> len(st.trials), st.trials[0].pilot, os.path.basename(st.trials[2].file)
    (6, 'p01', 'p01_trial03.csv')
    >>> round(st.trials[0].params.tau - st.trials[2].params.tau, 2) > 0.03
    True
    """
    if n_pilots < 1 or n_trials < 1:
        raise ParameterError(f"n_pilots and n_trials must be >= 1, got {n_pilots}, {n_trials}")
    trends = dict(trends or {})
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    trials = []
    for p in range(1, n_pilots + 1):
        pilot = f"p{p:02d}"
        base = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in BASE_RANGES.items()}
        for k in range(1, n_trials + 1):
            vals = {}
            for key, b in base.items():
                jitter = trial_sd * (0.5 if key == "tau" else b) * float(rng.standard_normal())
                vals[key] = b + jitter + trends.get(pilot, {}).get(key, 0.0) * (k - 1)
            if vals["T2"] > vals["T1"]:
                vals["T1"], vals["T2"] = vals["T2"], vals["T1"]
            params = PilotParams(**vals)
            kind: InputKind = "double" if k % 3 == 0 else "step"
            u = altitude_input(t, kind=kind, rng=rng)
            y = simulate_trial(params, t, u, noise=noise, rng=rng)
            path = os.path.abspath(out / name.format(pilot=p, trial=k))
            write_csv(path, Recording(t=t, u=u, y=y, provenance=Provenance(
                file=path, pilot=pilot, trial=str(k), fmt="memory", notes=("synthetic",))))
            trials.append(SyntheticTrial(file=path, pilot=pilot, session="", trial=f"{k:02d}",
                                         params=params, input_kind=kind))
    return SyntheticStudy(folder=str(out), trials=tuple(trials), trends=trends)


def example_table() -> ResultsTable:
    """A small results table for examples: two pilots, five trials each, every fit "ok".

    Pilot ``a``'s delay falls by 0.05 s a trial (with a ±0.002 s zig-zag), pilot ``b``'s stays near
    0.4 s; ``b``'s gain creeps up by 0.01 a trial and jumps by 2 at trial 5 (an outlier).  The other
    parameters are constant (T1 0.7 s, T2 0.2 s, T3 1.3 s), the fit 90 %, each delay's standard
    error 0.01 s.

    Examples
    --------
    >>> table = example_table()
    >>> table.n_rows, sorted({r["pilot"] for r in table.rows})
    (10, ['a', 'b'])
    """
    def row(pilot: str, i: int, tau: float, gain: float = 1.0) -> dict[str, object]:
        return empty_row() | {"file": f"{pilot}_{i}.csv", "pilot": pilot, "trial": str(i), "status": "ok",
                              "K": gain, "T1": 0.7, "T2": 0.2, "T3": 1.3, "tau": tau, "tau_std": 0.01,
                              "fit_percent": 90.0}

    rows = [row("a", i, 0.5 - 0.05 * i + 0.002 * (-1) ** i) for i in range(1, 6)]
    rows += [row("b", i, 0.4 + 0.003 * (-1) ** i, 1.0 + 0.01 * i * (i < 5) + 2.0 * (i == 5))
             for i in range(1, 6)]
    return ResultsTable(rows=tuple(rows))
