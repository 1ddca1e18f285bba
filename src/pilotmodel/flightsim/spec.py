"""The test protocol as a value: :class:`ExperimentSpec` and its parts.

The protocol is the paper's (section III): trimmed straight and level flight
with the throttle fixed at its trim value, an instructor's event that lowers
the aircraft by 100 ft (velocities kept), and a pilot who returns to the
reference altitude with the elevator only.  Everything that the paper leaves
open (yoke gearing and travel, an inner pitch-attitude loop, remnant, sensor
noise, repetitions, learning or fatigue) is an explicit, documented field.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .._validate import as_float, check_nonnegative, check_positive
from ..errors import ParameterError
from ..model import PilotParams, StructureModel

__all__ = ["MAX_DELAY_DRIFT_S", "MAX_DURATION_S", "MAX_PILOT_SPREAD", "MAX_RELATIVE_DRIFT",
           "MAX_SENSOR_NOISE_FT", "MAX_TOTAL_SAMPLES", "REMNANT", "AltitudeEvent", "ExperimentSpec",
           "ParamDrift"]

#: The pilot remnant of a test when none is set: standard deviation of the coloured noise on the
#: yoke, yoke units (about a fifth of the yoke's RMS in the demo's 30 s trials).
REMNANT = 0.05

#: The longest trial, s (an hour: the test's trials last about a minute).
MAX_DURATION_S = 3600.0
#: Bounds of the settings that shape the pilots (beyond them the numbers overflow or the pilot
#: never acts): between-pilot log-normal spread, drift per trial, perceived-altitude noise.
MAX_PILOT_SPREAD = 3.0
MAX_RELATIVE_DRIFT = 1.0
MAX_DELAY_DRIFT_S = 1.0
MAX_SENSOR_NOISE_FT = 1e5
#: The most samples one campaign records over all its pilots and trials (about 10 channels
#: each: 5e6 samples hold some 400 MB and take JSBSim about ten minutes to fly).
MAX_TOTAL_SAMPLES = 5_000_000


@dataclass(frozen=True, kw_only=True, slots=True)
class AltitudeEvent:
    """An instructor's event: the aircraft's altitude is changed at once, velocities kept.

    Parameters
    ----------
    time_s : float
        When, in seconds from the start of the trial (> 0).  It acts at the
        nearest recording sample.
    delta_ft : float
        The change of altitude, ft (negative lowers the aircraft).
    """

    time_s: float
    delta_ft: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", check_positive("event time_s", self.time_s))
        d = as_float("event delta_ft", self.delta_ft)
        if d == 0.0:
            raise ParameterError("event delta_ft must be non-zero, got 0.0")
        object.__setattr__(self, "delta_ft", d)


@dataclass(frozen=True, kw_only=True, slots=True)
class ParamDrift:
    """Trial-to-trial change of the pilot's parameters (learning or fatigue).

    Trial ``i`` (counted from 0) of a pilot uses ``K (1 + K_rel)^i``,
    ``T1 (1 + T1_rel)^i``, ``T2 (1 + T2_rel)^i``, ``T3 (1 + T3_rel)^i`` and
    ``tau + i tau_s``.  The paper notes that its pilots improved as the tests
    went on: learning is e.g. ``ParamDrift(tau_s=-0.02, T1_rel=-0.03)``; fatigue
    lengthens the delay, ``ParamDrift(tau_s=+0.03)``.

    Parameters
    ----------
    K_rel, T1_rel, T2_rel, T3_rel : float
        Relative change per trial (> -1), e.g. -0.05 for 5 % less each trial.
    tau_s : float
        Change of the transport delay per trial, s.
    """

    K_rel: float = 0.0
    T1_rel: float = 0.0
    T2_rel: float = 0.0
    T3_rel: float = 0.0
    tau_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("K_rel", "T1_rel", "T2_rel", "T3_rel"):
            v = as_float(f"drift {name}", getattr(self, name))
            if v <= -1.0:
                raise ParameterError(f"drift {name} must be > -1 (a relative change per trial), got {v!r}")
            if v > MAX_RELATIVE_DRIFT:
                raise ParameterError(f"drift {name} must be <= {MAX_RELATIVE_DRIFT:g} (a relative change per "
                                     f"trial: 1 doubles the parameter every trial), got {v!r}")
            object.__setattr__(self, name, v)
        tau_s = as_float("drift tau_s", self.tau_s)
        if abs(tau_s) > MAX_DELAY_DRIFT_S:
            raise ParameterError(f"drift tau_s must be within +-{MAX_DELAY_DRIFT_S:g} s per trial, "
                                 f"got {tau_s!r}")
        object.__setattr__(self, "tau_s", tau_s)

    @property
    def is_zero(self) -> bool:
        """True when no parameter changes between trials."""
        return not any((self.K_rel, self.T1_rel, self.T2_rel, self.T3_rel, self.tau_s))

    def apply(self, params: PilotParams | StructureModel, trial: int) -> PilotParams | StructureModel:
        """The parameters of trial ``trial`` (0 = the first trial, unchanged).

        A pilot of another structure (a :class:`~pilotmodel.model.StructureModel`) drifts in its
        gain ``K`` and its delay; the lags' drifts (``T1_rel``, ``T2_rel``, ``T3_rel``) are the
        paper structure's and are refused for it.

        Raises
        ------
        ParameterError
            When the drift takes tau below 0 (the message names the trial), or names a lag the
            structure does not have.
        """
        i = int(trial)
        tau = params.tau + i * self.tau_s
        if tau < 0.0:
            raise ParameterError(
                f"drift tau_s={self.tau_s!r} s per trial takes tau below 0 at trial {i + 1} "
                f"(tau {params.tau!r} s + {i} x {self.tau_s!r} s = {tau:.6g} s)"
            )
        if isinstance(params, StructureModel):
            lags = [n for n in ("T1_rel", "T2_rel", "T3_rel") if getattr(self, n)]
            if lags:
                raise ParameterError(f"drift {', '.join(lags)}: the paper structure's lags; a "
                                     f"{params.name!r} pilot drifts in K_rel and tau_s only")
            changes = {"tau": tau}
            if "K" in params.structure.names:
                changes["K"] = params["K"] * (1.0 + self.K_rel) ** i
            elif self.K_rel:
                raise ParameterError(f"drift K_rel: a {params.name!r} pilot has no gain K")
            try:
                return params.with_(**changes)
            except (ParameterError, OverflowError) as exc:
                raise ParameterError(f"the drift takes the pilot out of range at trial {i + 1}: "
                                     f"{exc if isinstance(exc, ParameterError) else 'a parameter overflows'}"
                                     ) from None
        try:
            return PilotParams(K=params.K * (1.0 + self.K_rel) ** i,
                               T1=params.T1 * (1.0 + self.T1_rel) ** i,
                               T2=params.T2 * (1.0 + self.T2_rel) ** i,
                               T3=params.T3 * (1.0 + self.T3_rel) ** i, tau=tau)
        except (ParameterError, OverflowError) as exc:
            raise ParameterError(f"the drift takes the pilot out of range at trial {i + 1}: "
                                 f"{exc if isinstance(exc, ParameterError) else 'a parameter overflows'}"
                                 ) from None


@dataclass(frozen=True, kw_only=True, slots=True)
class ExperimentSpec:
    """Settings of a pilot response test in JSBSim (defaults: the paper's protocol).

    Parameters
    ----------
    aircraft : str
        A JSBSim aircraft shipped with the ``jsbsim`` package (default "c172p",
        the nearest to the paper's Cessna 152; "c172r" and "c182" also work).
    altitude_ft : float
        Trim altitude above sea level, ft; also the pilot's reference altitude.
    speed_kcas : float
        Trim calibrated airspeed, kt.  The throttle is held at its trim value.
    latitude_deg, longitude_deg : float
        Position of the test (set before the airspeed: set after it, JSBSim changes the trim airspeed).
    drop_ft : float
        The instructor's altitude change, ft; negative lowers the aircraft (the
        paper: -100).  Positive raises it.
    event_time_s : float
        When the drop happens, s from the start of the trial.
    further_events : tuple of AltitudeEvent
        Optional further altitude changes in the same trial.
    duration_s : float
        Length of each trial, s.
    rate_hz : float
        Recording rate, Hz; the pilot model is stepped at this rate.
    min_fdm_rate_hz : float
        JSBSim integrates at the smallest whole multiple of ``rate_hz`` that is
        at least this rate (120 Hz, JSBSim's usual rate, by default).
    input_scale_ft : float
        The pilot's input is ``(reference - altitude)/input_scale_ft``, so one
        unit is 100 ft by default and the input is positive below the reference.
    yoke_gain : float
        Elevator command (``fcs/elevator-cmd-norm``, -1..1) per unit of yoke
        (pull positive); the elevator command is ``-yoke_gain yoke`` because
        JSBSim's command is positive nose down.
    yoke_limit : float or None
        Yoke travel limit (|yoke| <= limit, in pilot-output units).  None gives
        ``1/yoke_gain``: the travel that spans the elevator command's full range.
    pitch_gain_per_deg : float
        Inner pitch-attitude loop: ``+pitch_gain_per_deg (theta - theta_trim)``
        is added to the elevator command (0 switches it off).  It acts after the
        yoke, like a pitch damper, so the recorded yoke stays the pilot model's
        output and fitting input -> output still aims at the true parameters.
    remnant : float
        Pilot remnant: standard deviation of coloured noise added to the pilot
        model's output (the yoke), in yoke units.
    remnant_cutoff_hz : float or None
        Corner of the remnant's first-order filter, Hz (None: white).  Default
        1.6 Hz (10 rad/s), the order of the neuromuscular bandwidth through which
        motor noise passes in manual-control models; the paper gives no remnant.
        A lower corner puts more remnant where the closed loop feeds it back into
        the input, which biases the fitted lead-lag pair (T1, T3) more (see
        BENCHMARKS.md, flightsim).
    sensor_noise_ft : float
        Standard deviation of white noise on the altitude the pilot perceives, ft.
    n_trials : int
        Trials per pilot.
    n_pilots : int
        Pilots.  Pilot 1 flies the given parameters; pilots 2..N are drawn around
        them with ``pilot_spread``.
    pilot_spread : float
        Between-pilot spread: relative (log-normal) standard deviation of K, T1,
        T2, T3 and tau for pilots 2..N.
    drift : ParamDrift
        Trial-to-trial change of the parameters (learning, fatigue).
    seed : int
        Seed of every random draw; equal seeds give bit-identical trials.
    abort_deviation_ft : float or None
        A trial is stopped with :class:`~pilotmodel.errors.ConvergenceError` when
        the altitude leaves the reference by more than this (the loop diverged);
        None stops it only on a non-finite state or ground contact.

    Examples
    --------
    >>> spec = ExperimentSpec(n_trials=2, remnant=0.0)
    >>> spec.fdm_substeps, spec.fdm_rate_hz, spec.effective_yoke_limit
    (3, 150.0, 5.0)
    >>> [(e.time_s, e.delta_ft) for e in spec.events]
    [(5.0, -100.0)]
    """

    aircraft: str = "c172p"
    altitude_ft: float = 3000.0
    speed_kcas: float = 100.0
    latitude_deg: float = 47.0
    longitude_deg: float = -122.0
    drop_ft: float = -100.0
    event_time_s: float = 5.0
    further_events: tuple[AltitudeEvent, ...] = ()
    duration_s: float = 60.0
    rate_hz: float = 50.0
    min_fdm_rate_hz: float = 120.0
    input_scale_ft: float = 100.0
    yoke_gain: float = 0.2
    yoke_limit: float | None = None
    pitch_gain_per_deg: float = 0.01
    remnant: float = REMNANT
    remnant_cutoff_hz: float | None = 1.6
    sensor_noise_ft: float = 0.0
    n_trials: int = 5
    n_pilots: int = 1
    pilot_spread: float = 0.1
    drift: ParamDrift = field(default_factory=ParamDrift)
    seed: int = 1
    abort_deviation_ft: float | None = 1000.0

    def __post_init__(self) -> None:
        if not isinstance(self.aircraft, str) or not self.aircraft.strip():
            raise ParameterError(f"aircraft must be a JSBSim aircraft name, got {self.aircraft!r}")
        set_ = object.__setattr__
        set_(self, "altitude_ft", check_positive("altitude_ft", self.altitude_ft))
        set_(self, "speed_kcas", check_positive("speed_kcas", self.speed_kcas))
        lat = as_float("latitude_deg", self.latitude_deg)
        if abs(lat) >= 90.0:
            raise ParameterError(f"latitude_deg must be within (-90, 90), got {lat!r}")
        set_(self, "latitude_deg", lat)
        set_(self, "longitude_deg", as_float("longitude_deg", self.longitude_deg))
        if as_float("drop_ft", self.drop_ft) == 0.0:
            raise ParameterError("drop_ft must be non-zero (negative lowers the aircraft), got 0.0")
        set_(self, "drop_ft", float(self.drop_ft))
        set_(self, "event_time_s", check_positive("event_time_s", self.event_time_s))
        events = tuple(self.further_events)
        for ev in events:
            if not isinstance(ev, AltitudeEvent):
                raise ParameterError(f"further_events must hold AltitudeEvent values, got {ev!r}")
        set_(self, "further_events", events)
        set_(self, "duration_s", check_positive("duration_s", self.duration_s))
        if self.duration_s > MAX_DURATION_S:
            raise ParameterError(f"duration_s must be <= {MAX_DURATION_S:g} s (one trial), got "
                                 f"{self.duration_s!r}")
        set_(self, "rate_hz", check_positive("rate_hz", self.rate_hz))
        set_(self, "min_fdm_rate_hz", check_positive("min_fdm_rate_hz", self.min_fdm_rate_hz))
        if self.rate_hz > 2000.0:
            raise ParameterError(f"rate_hz must be <= 2000 Hz, got {self.rate_hz!r}")
        set_(self, "input_scale_ft", check_positive("input_scale_ft", self.input_scale_ft))
        set_(self, "yoke_gain", check_positive("yoke_gain", self.yoke_gain))
        if self.yoke_limit is not None:
            set_(self, "yoke_limit", check_positive("yoke_limit", self.yoke_limit))
        set_(self, "pitch_gain_per_deg", check_nonnegative("pitch_gain_per_deg", self.pitch_gain_per_deg))
        set_(self, "remnant", check_nonnegative("remnant", self.remnant))
        if self.remnant > 10.0 * self.effective_yoke_limit:
            raise ParameterError(f"remnant must be <= 10 yoke limits ({10.0 * self.effective_yoke_limit:g} "
                                 f"yoke units; the yoke saturates long before), got {self.remnant!r}")
        if self.remnant_cutoff_hz is not None:
            fc = check_positive("remnant_cutoff_hz", self.remnant_cutoff_hz)
            if fc >= self.rate_hz / 2.0:
                raise ParameterError(
                    f"remnant_cutoff_hz must be below the Nyquist frequency {self.rate_hz / 2:g} Hz, "
                    f"got {fc!r}")
            set_(self, "remnant_cutoff_hz", fc)
        set_(self, "sensor_noise_ft", check_nonnegative("sensor_noise_ft", self.sensor_noise_ft))
        if self.sensor_noise_ft > MAX_SENSOR_NOISE_FT:
            raise ParameterError(f"sensor_noise_ft must be <= {MAX_SENSOR_NOISE_FT:g} ft, got "
                                 f"{self.sensor_noise_ft!r}")
        for name in ("n_trials", "n_pilots"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or int(v) < 1:
                raise ParameterError(f"{name} must be a whole number >= 1, got {v!r}")
            set_(self, name, int(v))
        total = self.n_trials * self.n_pilots * (round(self.duration_s * self.rate_hz) + 1)
        if total > MAX_TOTAL_SAMPLES:
            raise ParameterError(
                f"{self.n_pilots} pilot(s) x {self.n_trials} trial(s) x {self.duration_s:g} s at "
                f"{self.rate_hz:g} Hz is {total:,} samples; a campaign may record at most "
                f"{MAX_TOTAL_SAMPLES:,} (split it into several runs)")
        set_(self, "pilot_spread", check_nonnegative("pilot_spread", self.pilot_spread))
        if self.pilot_spread > MAX_PILOT_SPREAD:
            raise ParameterError(f"pilot_spread must be <= {MAX_PILOT_SPREAD:g} (a log-normal spread: "
                                 f"{MAX_PILOT_SPREAD:g} is a factor e^{MAX_PILOT_SPREAD:g} per standard "
                                 f"deviation), got {self.pilot_spread!r}")
        if not isinstance(self.drift, ParamDrift):
            raise ParameterError(f"drift must be a ParamDrift, got {self.drift!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or int(self.seed) < 0:
            raise ParameterError(f"seed must be a whole number >= 0, got {self.seed!r}")
        set_(self, "seed", int(self.seed))
        if self.abort_deviation_ft is not None:
            set_(self, "abort_deviation_ft", check_positive("abort_deviation_ft", self.abort_deviation_ft))
        last = self.n_samples - 1
        for ev in self.events:
            k = self.sample_of(ev.time_s)
            if not 0 < k <= last:
                raise ParameterError(
                    f"event at {ev.time_s!r} s is outside the trial (0, {self.duration_s:g}] s "
                    f"at {self.rate_hz:g} Hz")

    # -- derived values ----------------------------------------------------
    @property
    def events(self) -> tuple[AltitudeEvent, ...]:
        """The drop followed by the further events, sorted by time."""
        first = AltitudeEvent(time_s=self.event_time_s, delta_ft=self.drop_ft)
        return tuple(sorted((first, *self.further_events), key=lambda e: e.time_s))

    @property
    def dt(self) -> float:
        """Recording (and pilot) step, s."""
        return 1.0 / self.rate_hz

    @property
    def n_samples(self) -> int:
        """Samples per trial: ``round(duration_s rate_hz) + 1`` (t = 0 included)."""
        return round(self.duration_s * self.rate_hz) + 1

    @property
    def fdm_substeps(self) -> int:
        """JSBSim steps per recording step."""
        return max(1, math.ceil(self.min_fdm_rate_hz / self.rate_hz - 1e-9))

    @property
    def fdm_rate_hz(self) -> float:
        """JSBSim's integration rate, Hz."""
        return self.rate_hz * self.fdm_substeps

    @property
    def effective_yoke_limit(self) -> float:
        """The yoke travel limit in force (``1/yoke_gain`` when ``yoke_limit`` is None)."""
        return 1.0 / self.yoke_gain if self.yoke_limit is None else float(self.yoke_limit)

    def sample_of(self, time_s: float) -> int:
        """The recording sample nearest to ``time_s``."""
        return round(time_s * self.rate_hz)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict (derived rates and limits included)."""
        out = asdict(self)
        out["further_events"] = [asdict(e) for e in self.further_events]
        out["events"] = [{"time_s": self.sample_of(e.time_s) / self.rate_hz, "delta_ft": e.delta_ft}
                         for e in self.events]
        out["fdm_rate_hz"] = self.fdm_rate_hz
        out["effective_yoke_limit"] = self.effective_yoke_limit
        out["n_samples"] = self.n_samples
        return out
