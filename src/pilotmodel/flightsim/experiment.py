"""The paper's pilot response test flown in JSBSim by a modelled pilot.

One trial, sample by sample at ``rate_hz`` (``t_k = k/rate_hz``):

1. an instructor's event due at ``t_k`` shifts the altitude (velocities kept);
2. the pilot perceives the altitude (plus sensor noise) and forms its input
   ``u_k = (h_ref - h_perceived)/input_scale_ft``, positive below the reference;
3. the pilot model gives its exact output ``y_k`` (:class:`OnlinePilot`: exact
   first-order-hold discretization, exact fractional delay), the remnant is
   added and the yoke clipped to its travel: ``yoke_k``;
4. JSBSim runs ``fdm_substeps`` steps to ``t_(k+1)``.  During them the yoke moves
   linearly from ``yoke_k`` to ``yoke_(k+1)`` (known in advance whenever
   ``tau > dt``, since the pilot's output then depends on input up to
   ``t_(k+1) - tau <= t_k`` only; held at ``yoke_k`` otherwise) and the elevator
   command is ``-yoke_gain yoke + pitch_gain_per_deg (theta - theta_trim)``,
   the attitude term read at every JSBSim step.

The recording's ``u`` is exactly the sequence the pilot model received and its
``y`` exactly the yoke, so ``pilotmodel.simulate(params, t, u)`` reproduces
``y - remnant`` to rounding whenever the yoke did not reach its limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import ConvergenceError, ParameterError
from ..model import PilotParams, StructureModel
from ..progress import Progress
from ..signals import Provenance, Recording
from ._jsbsim import Aircraft, TrimPoint, jsbsim_version
from .online_pilot import OnlinePilot, colored_noise
from .spec import AltitudeEvent, ExperimentSpec
from .tracking import LinearPilot

__all__ = ["CHANNELS", "Experiment", "Trial", "pilot_population", "run_experiment", "run_trial"]

#: The recorded channels, in file order (after time, input, output).
CHANNELS = ("altitude_ft", "altitude_dev_ft", "yoke", "elevator_deg", "pitch_deg", "airspeed_kt",
            "vertical_speed_fpm", "event_ft")
#: The channel holding the external signal: the instructor's altitude events applied so far, ft
#: (0 before the first; the closed-loop fit uses it as the excitation the remnant cannot move).
EXTERNAL_CHANNEL = "event_ft"


@dataclass(frozen=True, kw_only=True, slots=True)
class Trial:
    """One trial of one pilot.

    Attributes
    ----------
    pilot_id : int
        Pilot number, from 1.
    trial_index : int
        Trial number of this pilot, from 1.
    params : PilotParams or StructureModel
        The pilot's true parameters in this trial (after drift): the paper's structure, or a
        pilot of any other (precision, gain-nm, lead-nm, coeffs).
    recording : Recording
        ``u``: what the pilot model saw, ``(h_ref - h_perceived)/input_scale_ft``;
        ``y``: the yoke (pull positive); channels :data:`CHANNELS`.
    events : tuple of AltitudeEvent
        The events as applied (times on the recording grid).
    n_clipped : int
        Samples at which the yoke sat at its travel limit.
    remnant_rms : float
        RMS of the remnant added to the pilot model's output, yoke units.
    trim : TrimPoint
        The trimmed condition the trial started from.
    """

    pilot_id: int
    trial_index: int
    params: PilotParams | StructureModel
    recording: Recording
    events: tuple[AltitudeEvent, ...]
    n_clipped: int
    remnant_rms: float
    trim: TrimPoint

    @property
    def name(self) -> str:
        """File stem of the trial, e.g. ``p01_trial03``."""
        return f"p{self.pilot_id:02d}_trial{self.trial_index:02d}"

    def metrics(self, *, band_ft: float = 10.0) -> dict[str, Any]:
        """How the manoeuvre went: the drop's depth and the return into ``±band_ft``.

        ``return_time_s`` is the time from the first event to the first sample after
        the deepest point that lies within ``band_ft`` of the reference (None if never);
        ``settled_time_s`` the time from the first event after which the aircraft stays
        within the band to the end of the trial (None if it does not).
        """
        rec = self.recording
        dev = np.asarray(rec.channels["altitude_dev_ft"])
        t = rec.t
        t0 = self.events[0].time_s if self.events else 0.0
        after = t >= t0 - 1e-9
        i_min = int(np.flatnonzero(after)[0] + np.argmax(np.abs(dev[after])))
        inside = np.abs(dev) <= band_ft
        back = np.flatnonzero(inside & (np.arange(t.size) > i_min))
        outside = np.flatnonzero(~inside & after)
        settled: float | None
        if not inside[-1]:
            settled = None
        elif outside.size == 0:
            settled = 0.0
        else:
            settled = float(t[outside[-1] + 1] - t0)
        return {
            "peak_dev_ft": float(dev[i_min]), "peak_time_s": float(t[i_min]),
            "return_time_s": float(t[back[0]] - t0) if back.size else None,
            "settled_time_s": settled, "final_dev_ft": float(dev[-1]),
            "max_abs_yoke": float(np.max(np.abs(rec.y))), "yoke_clipped_samples": self.n_clipped,
            "min_airspeed_kt": float(np.min(rec.channels["airspeed_kt"])),
        }

    def truth(self) -> dict[str, Any]:
        """The trial's true parameters and what was done to it (JSON-ready)."""
        return {"pilot_id": self.pilot_id, "trial_index": self.trial_index, **self.params.to_dict(),
                "events": [{"time_s": e.time_s, "delta_ft": e.delta_ft} for e in self.events],
                "yoke_clipped_samples": self.n_clipped, "remnant_rms": self.remnant_rms}


@dataclass(frozen=True, kw_only=True, slots=True)
class Experiment:
    """Every trial of a test campaign, with the settings that produced it.

    Attributes
    ----------
    spec : ExperimentSpec
    pilot : PilotParams or StructureModel
        The nominal pilot (pilot 1, first trial).
    trials : tuple of Trial
        Pilot by pilot, trial by trial.
    """

    spec: ExperimentSpec
    pilot: PilotParams | StructureModel
    trials: tuple[Trial, ...]

    def truth(self) -> dict[str, Any]:
        """The truth file's content: the true K, T1, T2, T3, tau of every trial,
        the input scale and the test settings (JSON-ready)."""
        s = self.spec
        return {
            "description": "JSBSim pilot response test: true pilot parameters per trial",
            "model": _formula(self.pilot),
            "input": f"(reference altitude - perceived altitude) / {s.input_scale_ft:g} ft, "
                     "positive below the reference",
            "output": "yoke, pull positive (pilot-model output plus remnant, clipped to the travel)",
            "input_scale_ft": s.input_scale_ft,
            "pilot": self.pilot.to_dict(),
            "trials": {t.name: t.truth() for t in self.trials},
            "settings": s.to_dict(),
            "trim": self.trials[0].trim.to_dict() if self.trials else None,
            "jsbsim_version": jsbsim_version(),
            "pilotmodel_version": __version__,
        }


def _formula(pilot: PilotParams | StructureModel) -> str:
    """The pilot's transfer function in words (the truth file's ``model``)."""
    if isinstance(pilot, StructureModel):
        return f"F(s) = {pilot.structure.formula} ({pilot.name})"
    return "F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)"


def _describe(params: PilotParams | StructureModel) -> str:
    """The pilot's parameters for messages and provenance notes."""
    vals = params.values if isinstance(params, StructureModel) else params.to_dict()
    head = f"{params.name} " if isinstance(params, StructureModel) else ""
    return head + " ".join(f"{k}={float(v):.6g}" for k, v in vals.items())


def pilot_population(spec: ExperimentSpec, pilot: PilotParams | StructureModel
                     ) -> tuple[PilotParams | StructureModel, ...]:
    """The pilots of a campaign: pilot 1 is ``pilot``, the others drawn around it.

    Pilots 2..N multiply K, T1, T2, T3 and tau by independent log-normal factors
    ``exp(pilot_spread z)``, z standard normal (seeded by ``spec.seed``), so signs
    and positivity are kept; the lags are then put in the order T1 >= T2.  A pilot of another
    structure has every one of its parameters multiplied so (the paper's draws are unchanged).
    """
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(0,)))
    out: list[PilotParams | StructureModel] = [pilot]
    for _ in range(1, spec.n_pilots):
        if isinstance(pilot, StructureModel):
            names = pilot.structure.names
            f = np.exp(spec.pilot_spread * rng.standard_normal(len(names)))
            out.append(pilot.with_(**{k: pilot[k] * float(fk) for k, fk in zip(names, f, strict=True)}))
            continue
        f = np.exp(spec.pilot_spread * rng.standard_normal(5))
        out.append(PilotParams(K=pilot.K * f[0], T1=pilot.T1 * f[1], T2=pilot.T2 * f[2],
                               T3=pilot.T3 * f[3], tau=pilot.tau * f[4]).canonical())
    return tuple(out)


def run_experiment(spec: ExperimentSpec, pilot: PilotParams | StructureModel, *,
                   progress: Progress | None = None) -> Experiment:
    """Fly the whole campaign: ``n_pilots`` pilots × ``n_trials`` trials.

    Parameters
    ----------
    spec : ExperimentSpec
        The protocol.
    pilot : PilotParams or StructureModel
        The nominal pilot (pilot 1): the paper's structure, or a pilot of any other (stepped
        exactly as the tracking task steps it, :class:`~pilotmodel.flightsim.tracking.LinearPilot`).
    progress : callable, optional
        A :class:`~pilotmodel.progress.Progress`, called as ``progress(done, total, message)``
        after each trial.

    Returns
    -------
    Experiment

    Raises
    ------
    ParameterError
        Unknown aircraft, bad settings.
    ConvergenceError
        Trim failure, or a loop that diverged (non-finite state, ground contact).

    Examples
    --------
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> exp = run_experiment(ExperimentSpec(n_trials=1, duration_s=25.0, remnant=0.0), p)
    >>> rec = exp.trials[0].recording
    >>> rec.n_samples, round(float(rec.channels["altitude_dev_ft"].min()))
    (1251, -100)
    >>> exp.trials[0].metrics()["return_time_s"] < 20.0       # back within 10 ft
    True
    """
    if not isinstance(pilot, (PilotParams, StructureModel)):
        raise ParameterError(f"pilot must be a PilotParams or a StructureModel, got {type(pilot).__name__}")
    pilots = pilot_population(spec, pilot)
    total = spec.n_pilots * spec.n_trials
    # every trial's pilot first: a drift that goes out of range is refused before any flying
    plan: list[tuple[int, int, PilotParams | StructureModel]] = []
    for pid, base in enumerate(pilots, start=1):
        for ti in range(1, spec.n_trials + 1):
            params = spec.drift.apply(base, ti - 1)
            if params.tau >= spec.duration_s:
                raise ParameterError(
                    f"pilot {pid} trial {ti}: the delay tau = {params.tau:.6g} s is not shorter than the "
                    f"trial ({spec.duration_s:g} s): the pilot would never act")
            plan.append((pid, ti, params))
    trials: list[Trial] = []
    for pid, ti, params in plan:
        trials.append(run_trial(spec, params, pilot_id=pid, trial_index=ti))
        if progress is not None:
            progress(len(trials), total, "trials flown")
    return Experiment(spec=spec, pilot=pilot, trials=tuple(trials))


def _event_signal(n: int, shifts: dict[int, float]) -> np.ndarray:
    """The sum of the altitude events applied up to each sample, ft."""
    ev = np.zeros(n)
    for k, d in shifts.items():
        ev[k] += d
    return np.cumsum(ev)


def run_trial(spec: ExperimentSpec, params: PilotParams | StructureModel, *, pilot_id: int = 1,
              trial_index: int = 1) -> Trial:
    """Fly one trial (see the module notes for the loop).

    The random draws (remnant, sensor noise) come from a stream keyed by
    ``(spec.seed, pilot_id, trial_index)``, so a trial is reproducible to the
    bit on its own, whatever else is run.
    """
    if pilot_id < 1 or trial_index < 1:
        raise ParameterError(f"pilot_id and trial_index count from 1, got {pilot_id!r}, {trial_index!r}")
    n = spec.n_samples
    dt = spec.dt
    sub = spec.fdm_substeps
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(pilot_id, trial_index)))
    remnant = colored_noise(rng, n, std=spec.remnant, dt=dt, cutoff_hz=spec.remnant_cutoff_hz).tolist()
    sensor = (rng.standard_normal(n) * spec.sensor_noise_ft).tolist()
    pilot = (OnlinePilot(params, dt=dt, n_samples=n) if isinstance(params, PilotParams)
             else LinearPilot(params, dt=dt, n_samples=n))
    shifts: dict[int, float] = {}
    for ev in spec.events:
        k = spec.sample_of(ev.time_s)
        shifts[k] = shifts.get(k, 0.0) + ev.delta_ft
    applied = tuple(AltitudeEvent(time_s=k * dt, delta_ft=d) for k, d in sorted(shifts.items()) if d != 0.0)
    name = f"p{pilot_id:02d}_trial{trial_index:02d}"
    who = f"with aircraft {spec.aircraft!r} and pilot " + (
        f"K={params.K:g}, tau={params.tau:g} s" if isinstance(params, PilotParams) else _describe(params))
    scale = spec.input_scale_ft
    lim = spec.effective_yoke_limit
    gy = spec.yoke_gain
    gp = spec.pitch_gain_per_deg
    fracs = [m / sub for m in range(sub)]
    abort = spec.abort_deviation_ft
    n_clipped = 0
    u_arr, y_arr, h_arr = np.empty(n), np.empty(n), np.empty(n)
    el_arr, th_arr, vc_arr, hd_arr = np.empty(n), np.empty(n), np.empty(n), np.empty(n)

    def clip(v: float) -> float:
        return lim if v > lim else (-lim if v < -lim else v)

    with Aircraft(spec.aircraft, altitude_ft=spec.altitude_ft, speed_kcas=spec.speed_kcas,
                  dt=1.0 / spec.fdm_rate_hz, latitude_deg=spec.latitude_deg,
                  longitude_deg=spec.longitude_deg) as ac, ac.captured():
        trim = ac.trim
        h_ref, theta0 = trim.altitude_ft, trim.theta_deg
        nodes = ac.nodes
        get_h = nodes["h"].get_double_value
        get_agl = nodes["agl"].get_double_value
        get_wow = nodes["wow"].get_double_value
        get_th = nodes["theta"].get_double_value
        get_el = nodes["elev"].get_double_value
        get_vc = nodes["vc"].get_double_value
        get_hd = nodes["hdot"].get_double_value
        set_cmd = ac.elevator_cmd.set_double_value
        run = ac.fdm.run
        for k in range(n):
            if k in shifts:
                ac.shift_altitude(shifts[k])
            h = get_h()
            th = get_th()
            if not (math.isfinite(h) and math.isfinite(th)):
                raise ConvergenceError(
                    f"{name}: the loop diverged: JSBSim's state became non-finite at t = {k * dt:.3f} s "
                    f"(altitude {h!r} ft, pitch {th!r} deg) {who}")
            if abort is not None and abs(h - h_ref) > abort:
                raise ConvergenceError(
                    f"{name}: the loop diverged: the altitude left the reference by {h - h_ref:+.0f} ft "
                    f"(abort_deviation_ft {abort:g}) at t = {k * dt:.3f} s {who}")
            if get_agl() <= 0.0 or get_wow() > 0.0:
                raise ConvergenceError(
                    f"{name}: the loop diverged: the aircraft reached the ground at t = {k * dt:.3f} s {who}")
            uk = (h_ref - (h + sensor[k])) / scale
            yk = pilot.push(uk) + remnant[k]
            yoke = clip(yk)
            if yoke != yk:
                n_clipped += 1
            u_arr[k] = uk
            y_arr[k] = yoke
            h_arr[k] = h
            th_arr[k] = th
            el_arr[k] = get_el()
            vc_arr[k] = get_vc()
            hd_arr[k] = get_hd()
            if k == n - 1:
                break
            nxt = pilot.next_output()
            yoke_next = yoke if nxt is None else clip(nxt + remnant[k + 1])
            dy = yoke_next - yoke
            for m, f in enumerate(fracs):
                ym = yoke + dy * f
                tm = th if m == 0 else get_th()
                set_cmd(-gy * ym + gp * (tm - theta0))
                run()

    t = np.arange(n, dtype=np.float64) * dt
    rec = Recording(
        t=t, u=u_arr, y=y_arr,
        input_unit=f"{scale:g} ft of altitude error (reference - altitude), positive below",
        output_unit="yoke (pull positive)",
        channels={
            "altitude_ft": h_arr, "altitude_dev_ft": h_arr - h_ref, "yoke": y_arr.copy(),
            "elevator_deg": el_arr, "pitch_deg": th_arr, "airspeed_kt": vc_arr,
            "vertical_speed_fpm": 60.0 * hd_arr,
            "event_ft": _event_signal(n, shifts),
        },
        provenance=Provenance(
            pilot=f"p{pilot_id:02d}", session=f"seed {spec.seed}", trial=f"{trial_index:02d}", fmt="jsbsim",
            notes=(f"JSBSim {jsbsim_version()} {spec.aircraft} trimmed at {h_ref:.1f} ft, "
                   f"{trim.airspeed_kcas:.2f} KCAS, throttle {trim.throttle:.4f} held",
                   f"pilot K={params.K:.6g} T1={params.T1:.6g} T2={params.T2:.6g} T3={params.T3:.6g} "
                   f"tau={params.tau:.6g}" if isinstance(params, PilotParams) else
                   f"pilot {_describe(params)}",
                   f"JSBSim at {spec.fdm_rate_hz:g} Hz, pilot and recording at {spec.rate_hz:g} Hz")),
    )
    rms = float(np.sqrt(np.mean(np.square(remnant))))
    return Trial(pilot_id=pilot_id, trial_index=trial_index, params=params, recording=rec,
                 events=applied, n_clipped=n_clipped, remnant_rms=rms, trim=trim)
