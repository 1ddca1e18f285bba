"""A compensatory tracking task flown in JSBSim by a modelled pilot.

The loop of the human-operator labs (McRuer; TU Delft's pitch and altitude tracking tasks):
the pilot sees only the error ``e = f_t - y`` between a target ``f_t`` and the controlled
variable ``y`` (pitch attitude, deg, or altitude deviation, in ``input_scale_ft`` units), and
moves the yoke ``u = H_p e + n`` (any model with ``num``/``den``/``tau``, plus remnant ``n``);
a disturbance ``f_d`` is added to the yoke before the aircraft: the elevator command is
``-yoke_gain (u + f_d) + pitch_gain_per_deg (theta - theta_trim)``.

Both forcing functions are multisines on whole periods of the measurement window
(:mod:`pilotmodel.flightsim.multisine`): default 81.92 s at 100 Hz (8192 samples) after a run-in
of 8.08 s, during which the forcing fades in over its first half.  Only the window is recorded.

The remnant is white noise through a first-order low-pass, scaled so that it carries
``remnant_fraction`` of the control variance: each trial is flown once with the forcing only and
once with unit remnant only; since the loop is nearly linear about the trim, the scale follows
from the two control variances.  The trial is then flown with both, and the fraction achieved
(the control's change from the forcing-only flight) is recorded in the truth.

Sample by sample at ``t_k`` (``k`` from the start of the run-in): read the aircraft, form
``e_k``, step the pilot exactly (:class:`LinearPilot`: first-order hold, exact fractional delay,
the project's one discretization), add the remnant, clip to the yoke travel, then run JSBSim's
sub-steps with the yoke and the disturbance moving linearly to their next values (the pilot's
next output is known in advance when ``tau > dt``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._validate import as_float, check_nonnegative, check_positive
from .._version import __version__
from ..errors import ConvergenceError, DataError, ParameterError
from ..progress import Progress
from ..signals import Provenance, Recording
from ..simulation.discretize import delayed_readout, split_delay, step_matrices, tf2ss
from ._jsbsim import Aircraft, TrimPoint, jsbsim_version
from .multisine import Multisine, interleaved_bins, multisine
from .online_pilot import colored_noise

__all__ = ["TRACKING_CHANNELS", "LinearPilot", "TrackingExperiment", "TrackingSpec", "TrackingTrial",
           "default_tracking_pilot", "run_tracking", "run_tracking_trial"]

Track = Literal["pitch", "altitude"]

#: The recorded channels, in file order (after time, input, output).
TRACKING_CHANNELS = ("target", "disturbance", "altitude_ft", "altitude_dev_ft", "yoke", "elevator_deg",
                     "pitch_deg", "airspeed_kt", "vertical_speed_fpm")


class LinearPilot:
    """Any rational model times a delay, ``num(s)/den(s) e^(-tau s)``, stepped sample by sample.

    Exact for an input linear between samples (first-order hold), with the exact fractional
    delay, from rest with zero input before the first sample: the same reading as
    :func:`pilotmodel.simulate`.

    Parameters
    ----------
    model : object with ``num``, ``den``, ``tau``
        Proper (``len(num) <= len(den)``).
    dt : float
        Sampling step, s.
    n_samples : int
        How many samples will be pushed.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import get_structure
    >>> from pilotmodel.simulation import simulate
    >>> m = get_structure("precision").model(K=0.4, TL=0.5, TI=1.0, omega_nm=12, zeta_nm=0.3, tau=0.205)
    >>> t = np.arange(500) * 0.01
    >>> u = np.sin(2 * t) * t
    >>> p = LinearPilot(m, dt=0.01, n_samples=500)
    >>> y = np.array([p.push(v) for v in u])
    >>> bool(np.max(np.abs(y - simulate(m, t, u).y)) < 1e-12)
    True
    """

    __slots__ = ("_c", "_g0", "_g1", "_ga", "_gb", "_k", "_n", "_need_next", "_phi", "_shift", "_u", "_x")

    def __init__(self, model: Any, *, dt: float, n_samples: int) -> None:
        h = check_positive("dt", dt)
        num = np.atleast_1d(np.asarray(model.num, dtype=np.float64))
        den = np.atleast_1d(np.asarray(model.den, dtype=np.float64))
        tau = check_nonnegative("tau", float(model.tau))
        if num.size > den.size:
            raise ParameterError(f"the pilot model must be proper: numerator of degree {num.size - 1} over "
                                 f"denominator of degree {den.size - 1}")
        A, B, C, D = tf2ss(num, den)
        sm = step_matrices(A, B, h, hold="linear")
        split = split_delay(tau, h)
        if split.fractional:
            ro = delayed_readout(A, B, C, float(np.asarray(D).ravel()[0]), h, split.theta)
            self._c, self._g0, self._g1 = np.asarray(ro.C).ravel(), float(ro.g0), float(ro.g1)
            self._shift = int(split.shift)
        else:
            self._c, self._g0, self._g1 = np.asarray(C, dtype=np.float64).ravel(), \
                float(np.asarray(D).ravel()[0]), 0.0
            self._shift = int(split.whole)
        self._need_next = 1 if split.fractional else 0
        self._phi = np.asarray(sm.Phi)
        self._ga = np.asarray(sm.Ga).ravel()
        self._gb = np.asarray(sm.Gb).ravel()
        self._n = int(n_samples)
        if self._n < 1:
            raise ParameterError(f"n_samples must be >= 1, got {n_samples!r}")
        self._x = np.zeros((self._n, self._phi.shape[0]))
        self._u = np.zeros(self._n)
        self._k = -1

    def push(self, u: float) -> float:
        """Take the input at the next sample; return the output there."""
        k = self._k + 1
        if k >= self._n:
            raise DataError(f"LinearPilot holds {self._n} samples; sample {k} is one too many")
        uk = float(u)
        if not math.isfinite(uk):
            raise DataError(f"pilot input must be finite, got {uk!r} at sample {k}")
        self._u[k] = uk
        if k > 0:
            self._x[k] = self._phi @ self._x[k - 1] + self._ga * self._u[k - 1] + self._gb * uk
        self._k = k
        return self._output(k)

    def next_output(self) -> float | None:
        """The output at the next sample when it is already determined (``tau > dt``), else None."""
        k = self._k + 1
        j = k - self._shift
        if j < 0:
            return 0.0
        if j + self._need_next > self._k:
            return None
        return self._output(k)

    def _output(self, k: int) -> float:
        j = k - self._shift
        if j < 0:
            return 0.0
        y = float(self._c @ self._x[j]) + self._g0 * self._u[j]
        if self._need_next:
            y += self._g1 * self._u[j + 1]
        return y


def default_tracking_pilot(track: Track = "pitch") -> Any:
    """The default pilot: a precision model with neuromuscular dynamics, for each track.

    Pitch (input deg, output yoke): ``K = 0.42, TL = 0.5 s, TI = 1.0 s``; altitude (input
    100 ft, output yoke): lead, ``K = 1.5, TL = 2.0 s, TI = 0.3 s``; both ``omega_nm = 12 rad/s,
    zeta_nm = 0.3, tau = 0.22 s`` (within the ranges reported for compensatory tracking).
    Crossover about 2.5 rad/s (pitch) and 0.7 rad/s (altitude) with the c172p at 100 KCAS.

    Examples
    --------
    >>> p = default_tracking_pilot("pitch")
    >>> p.structure.name, p["K"], p.tau
    ('precision', 0.42, 0.22)
    """
    from ..model import get_structure

    st = get_structure("precision")
    if track == "pitch":
        return st.model(K=0.42, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.22)
    if track == "altitude":
        return st.model(K=1.5, TL=2.0, TI=0.3, omega_nm=12.0, zeta_nm=0.3, tau=0.22)
    raise ParameterError(f"track must be 'pitch' or 'altitude', got {track!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackingSpec:
    """Settings of a compensatory tracking task in JSBSim.

    Parameters
    ----------
    track : {"pitch", "altitude"}
        The controlled variable: pitch attitude (deg from trim) or altitude deviation
        (``input_scale_ft`` units).
    window_s : float
        Measurement window, s (recorded; whole periods of every sine).
    rate_hz : float
        Recording and pilot rate, Hz (``window_s rate_hz`` samples in the window).
    run_in_s : float
        Flown before the window and discarded (the forcing fades in over its first half).
    n_sines : int
        Sines per forcing function (target and disturbance each).
    w_lo, w_hi : float
        Nominal frequency range of the forcing, rad/s.
    target_rms : float
        RMS of the target (deg for pitch, ``input_scale_ft`` units for altitude).
    disturbance_rms : float
        RMS of the disturbance (equal amplitudes on its bins), yoke units (default 0.1 for pitch,
        0.3 for altitude: the altitude responds little to the yoke above a few rad/s, and at 0.05
        the remnant swamped the error at the disturbance's bins).
    remnant_fraction : float
        Share of the control variance carried by the remnant, in [0, 0.9].
    remnant_cutoff_hz : float
        Corner of the remnant's first-order filter, Hz.
    aircraft, altitude_ft, speed_kcas : str, float, float
        The trimmed flight condition.
    yoke_gain, pitch_gain_per_deg : float
        Elevator command per yoke unit, and the inner attitude damper (0 for pitch tracking by
        default: the pilot closes that loop; 0.01 for altitude).
    yoke_limit : float
        Yoke travel, yoke units.
    input_scale_ft : float
        Altitude unit of the pilot's input in the altitude task, ft.
    min_fdm_rate_hz : float
        JSBSim integrates at the smallest whole multiple of ``rate_hz`` at least this rate.
    n_trials : int
        Runs (each with its own phases and remnant).
    seed : int
        Seed of every random draw.
    phase_candidates : int
        Phase sets drawn per forcing function and run; the lowest crest factor is kept.

    Examples
    --------
    >>> s = TrackingSpec(window_s=20.48)
    >>> s.n_window, s.n_run_in, s.fdm_substeps
    (2048, 808, 2)
    """

    track: Track = "pitch"
    window_s: float = 81.92
    rate_hz: float = 100.0
    run_in_s: float = 8.08
    n_sines: int = 10
    w_lo: float = 0.38
    w_hi: float = 17.5
    target_rms: float | None = None
    disturbance_rms: float | None = None
    remnant_fraction: float = 0.2
    remnant_cutoff_hz: float = 0.8
    aircraft: str = "c172p"
    altitude_ft: float = 3000.0
    speed_kcas: float = 100.0
    yoke_gain: float = 0.2
    pitch_gain_per_deg: float | None = None
    yoke_limit: float = 5.0
    input_scale_ft: float = 100.0
    min_fdm_rate_hz: float = 120.0
    n_trials: int = 1
    seed: int = 1
    phase_candidates: int = 100

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.track not in ("pitch", "altitude"):
            raise ParameterError(f"track must be 'pitch' or 'altitude', got {self.track!r}")
        for name in ("window_s", "rate_hz", "w_lo", "w_hi", "remnant_cutoff_hz", "altitude_ft", "speed_kcas",
                     "yoke_gain", "yoke_limit", "input_scale_ft", "min_fdm_rate_hz"):
            set_(self, name, check_positive(name, getattr(self, name)))
        set_(self, "run_in_s", check_nonnegative("run_in_s", self.run_in_s))
        frac = as_float("remnant_fraction", self.remnant_fraction)
        if not 0.0 <= frac <= 0.9:
            raise ParameterError(f"remnant_fraction must be within [0, 0.9] (a share of the control "
                                 f"variance), got {frac!r}")
        set_(self, "remnant_fraction", frac)
        if self.remnant_cutoff_hz >= self.rate_hz / 2:
            raise ParameterError(f"remnant_cutoff_hz must be below the Nyquist frequency "
                                 f"{self.rate_hz / 2:g} Hz, got {self.remnant_cutoff_hz!r}")
        if self.target_rms is None:
            set_(self, "target_rms", 1.0 if self.track == "pitch" else 0.2)
        if self.disturbance_rms is None:
            set_(self, "disturbance_rms", 0.1 if self.track == "pitch" else 0.3)
        set_(self, "target_rms", check_positive("target_rms", self.target_rms))
        set_(self, "disturbance_rms", check_nonnegative("disturbance_rms", self.disturbance_rms))
        if self.pitch_gain_per_deg is None:
            set_(self, "pitch_gain_per_deg", 0.0 if self.track == "pitch" else 0.01)
        set_(self, "pitch_gain_per_deg", check_nonnegative("pitch_gain_per_deg", self.pitch_gain_per_deg))
        for name in ("n_trials", "n_sines", "phase_candidates"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or int(v) < 1:
                raise ParameterError(f"{name} must be a whole number >= 1, got {v!r}")
            set_(self, name, int(v))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or int(self.seed) < 0:
            raise ParameterError(f"seed must be a whole number >= 0, got {self.seed!r}")
        set_(self, "seed", int(self.seed))
        n = self.n_window
        if abs(n - self.window_s * self.rate_hz) > 1e-6 * n or n < 64:
            raise ParameterError(f"window_s x rate_hz must be a whole number of samples >= 64, got "
                                 f"{self.window_s!r} s x {self.rate_hz!r} Hz")
        if self.n_trials * (n + self.n_run_in) > 5_000_000:
            raise ParameterError(f"{self.n_trials} trial(s) of {n + self.n_run_in} samples exceed 5,000,000 "
                                 "samples; split the campaign")
        interleaved_bins(n, self.dt, n_sines=self.n_sines, w_lo=self.w_lo, w_hi=self.w_hi)

    @property
    def dt(self) -> float:
        """Recording step, s."""
        return 1.0 / self.rate_hz

    @property
    def n_window(self) -> int:
        """Samples in the measurement window."""
        return round(self.window_s * self.rate_hz)

    @property
    def n_run_in(self) -> int:
        """Samples of the run-in (flown, not recorded)."""
        return round(self.run_in_s * self.rate_hz)

    @property
    def fdm_substeps(self) -> int:
        """JSBSim steps per recording step."""
        return max(1, math.ceil(self.min_fdm_rate_hz / self.rate_hz - 1e-9))

    @property
    def bins(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(target bins, disturbance bins) of the window."""
        return interleaved_bins(self.n_window, self.dt, n_sines=self.n_sines, w_lo=self.w_lo, w_hi=self.w_hi)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings, derived values included."""
        out = asdict(self)
        ft, fd = self.bins
        out.update(n_window=self.n_window, n_run_in=self.n_run_in,
                   fdm_rate_hz=self.rate_hz * self.fdm_substeps, target_bins=ft.tolist(),
                   disturbance_bins=fd.tolist())
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackingTrial:
    """One run of the tracking task.

    Attributes
    ----------
    trial_index : int
        From 1.
    recording : Recording
        ``u`` the error e, ``y`` the control u (yoke, remnant included); channels
        :data:`TRACKING_CHANNELS`.
    target, disturbance : Multisine
        The forcing functions of this run (their phases are this run's).
    remnant_scale : float
        Standard deviation of the remnant filter's output, yoke units.
    remnant_fraction : float
        The share of the control variance the remnant carried in the window (measured).
    n_clipped : int
        Samples at which the yoke sat at its limit.
    trim : TrimPoint
    """

    trial_index: int
    recording: Recording
    target: Multisine
    disturbance: Multisine
    remnant_scale: float
    remnant_fraction: float
    n_clipped: int
    trim: TrimPoint

    @property
    def name(self) -> str:
        """File stem, e.g. ``track01``."""
        return f"track{self.trial_index:02d}"


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackingExperiment:
    """Every run of a tracking campaign with its settings and pilot."""

    spec: TrackingSpec
    pilot: Any
    trials: tuple[TrackingTrial, ...]

    def truth(self) -> dict[str, Any]:
        """The truth file's content (JSON-ready): the pilot's structure and parameters, the
        forcing functions of every run, the remnant and the settings."""
        s = self.spec
        p = self.pilot
        name = getattr(getattr(p, "structure", None), "name", None) or getattr(p, "structure", None)
        values = dict(p.values) if hasattr(p, "values") else (p.to_dict() if hasattr(p, "to_dict") else {})
        unit = "deg of pitch attitude from trim" if s.track == "pitch" else \
            f"{s.input_scale_ft:g} ft of altitude (deviation from the trim altitude)"
        return {
            "description": f"JSBSim compensatory {s.track} tracking task: true pilot and forcing functions",
            "task": "tracking", "track": s.track,
            "input": f"tracking error e = target - {s.track}, in {unit}",
            "output": "control u: yoke, pull positive (pilot model output plus remnant, clipped)",
            "external": ["target", "disturbance"],
            "structure": name if isinstance(name, str) else None,
            "params": {k: float(v) for k, v in values.items()},
            "num": np.asarray(p.num, dtype=float).tolist(), "den": np.asarray(p.den, dtype=float).tolist(),
            "tau": float(p.tau),
            "trials": {t.name: {"target": t.target.to_dict(s.dt), "disturbance": t.disturbance.to_dict(s.dt),
                                "remnant_scale": t.remnant_scale, "remnant_fraction": t.remnant_fraction,
                                "yoke_clipped_samples": t.n_clipped} for t in self.trials},
            "settings": s.to_dict(),
            "trim": self.trials[0].trim.to_dict() if self.trials else None,
            "jsbsim_version": jsbsim_version(), "pilotmodel_version": __version__,
        }


def run_tracking(spec: TrackingSpec, pilot: Any | None = None, *,
                 progress: Progress | None = None) -> TrackingExperiment:
    """Fly every run of the tracking task.

    Parameters
    ----------
    spec : TrackingSpec
    pilot : object with ``num``, ``den``, ``tau``, optional
        Default :func:`default_tracking_pilot` for ``spec.track``.
    progress : callable, optional
        A :class:`~pilotmodel.progress.Progress`: ``progress(done, total, message)`` after each run.

    Examples
    --------
    >>> exp = run_tracking(TrackingSpec(window_s=10.24, run_in_s=4.0, n_sines=4, w_lo=1.0, w_hi=8.0))
    >>> rec = exp.trials[0].recording
    >>> rec.n_samples, sorted(rec.channels)[:3]
    (1024, ['airspeed_kt', 'altitude_dev_ft', 'altitude_ft'])
    """
    p = default_tracking_pilot(spec.track) if pilot is None else pilot
    for attr in ("num", "den", "tau"):
        if not hasattr(p, attr):
            raise ParameterError(f"pilot must have num, den and tau, got {type(p).__name__} without {attr!r}")
    trials = []
    for i in range(1, spec.n_trials + 1):
        trials.append(run_tracking_trial(spec, p, trial_index=i))
        if progress is not None:
            progress(i, spec.n_trials, "runs flown")
    return TrackingExperiment(spec=spec, pilot=p, trials=tuple(trials))


@dataclass(frozen=True, kw_only=True, slots=True)
class _Flight:
    e: NDArray[np.float64]
    u: NDArray[np.float64]
    chans: dict[str, NDArray[np.float64]]
    n_clipped: int
    trim: TrimPoint


def _fly(spec: TrackingSpec, pilot: Any, ft: NDArray[np.float64], fd: NDArray[np.float64],
         rem: NDArray[np.float64], label: str) -> _Flight:
    n = ft.size
    dt = spec.dt
    sub = spec.fdm_substeps
    fracs = [m / sub for m in range(sub)]
    lim = spec.yoke_limit
    gy, gp = spec.yoke_gain, float(spec.pitch_gain_per_deg or 0.0)
    scale = spec.input_scale_ft
    pitch = spec.track == "pitch"
    hp = LinearPilot(pilot, dt=dt, n_samples=n)
    e_a, u_a, h_a, th_a = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    el_a, vc_a, hd_a = np.empty(n), np.empty(n), np.empty(n)
    n_clipped = 0
    ftl, fdl, reml = ft.tolist(), fd.tolist(), rem.tolist()

    def clip(v: float) -> float:
        return lim if v > lim else (-lim if v < -lim else v)

    with Aircraft(spec.aircraft, altitude_ft=spec.altitude_ft, speed_kcas=spec.speed_kcas,
                  dt=1.0 / (spec.rate_hz * sub)) as ac, ac.captured():
        trim = ac.trim
        h_ref, th0 = trim.altitude_ft, trim.theta_deg
        nodes = ac.nodes
        get_h, get_th = nodes["h"].get_double_value, nodes["theta"].get_double_value
        get_el, get_vc, get_hd = nodes["elev"].get_double_value, nodes["vc"].get_double_value, \
            nodes["hdot"].get_double_value
        get_agl = nodes["agl"].get_double_value
        set_cmd = ac.elevator_cmd.set_double_value
        run = ac.fdm.run
        for k in range(n):
            h, th = get_h(), get_th()
            if not (math.isfinite(h) and math.isfinite(th)) or abs(h - h_ref) > 2000.0 or get_agl() <= 0.0:
                raise ConvergenceError(
                    f"{label}: the tracking loop diverged at t = {k * dt:.2f} s of the run (altitude "
                    f"{h:.6g} ft, pitch {th:.6g} deg); lower the pilot's gain or the forcing")
            yv = (th - th0) if pitch else (h - h_ref) / scale
            ek = ftl[k] - yv
            uk = hp.push(ek) + reml[k]
            yoke = clip(uk)
            if yoke != uk:
                n_clipped += 1
            e_a[k], u_a[k], h_a[k], th_a[k] = ek, yoke, h, th
            el_a[k], vc_a[k], hd_a[k] = get_el(), get_vc(), get_hd()
            if k == n - 1:
                break
            nxt = hp.next_output()
            y_next = yoke if nxt is None else clip(nxt + reml[k + 1])
            dy = y_next - yoke
            d0, dd = fdl[k], fdl[k + 1] - fdl[k]
            for m, f in enumerate(fracs):
                tm = th if m == 0 else get_th()
                set_cmd(-gy * (yoke + dy * f + d0 + dd * f) + gp * (tm - th0))
                run()
    chans = {"altitude_ft": h_a, "altitude_dev_ft": h_a - h_ref, "yoke": u_a.copy(), "elevator_deg": el_a,
             "pitch_deg": th_a, "airspeed_kt": vc_a, "vertical_speed_fpm": 60.0 * hd_a}
    return _Flight(e=e_a, u=u_a, chans=chans, n_clipped=n_clipped, trim=trim)


def run_tracking_trial(spec: TrackingSpec, pilot: Any, *, trial_index: int = 1) -> TrackingTrial:
    """Fly one run (see the module notes); reproducible from ``(spec.seed, trial_index)`` alone."""
    if trial_index < 1:
        raise ParameterError(f"trial_index counts from 1, got {trial_index!r}")
    nw, nr, dt = spec.n_window, spec.n_run_in, spec.dt
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(trial_index,)))
    kt, kd = spec.bins
    target = multisine(kt, n_samples=nw, dt=dt, rms=float(spec.target_rms or 0.0), rng=rng,
                       candidates=spec.phase_candidates)
    dist = multisine(kd, n_samples=nw, dt=dt, rms=max(float(spec.disturbance_rms or 0.0), 1e-300), rng=rng,
                     candidates=spec.phase_candidates, shape="flat")
    n = nr + nw
    t_run = (np.arange(n) - nr) * dt             # the window starts at t = 0
    fade = np.clip(np.arange(n) / max(nr / 2.0, 1.0), 0.0, 1.0) if nr else np.ones(n)
    fade = 0.5 - 0.5 * np.cos(np.pi * fade)       # smooth fade-in over the first half of the run-in
    ft = target(t_run) * fade
    fd = dist(t_run) * fade if spec.disturbance_rms else np.zeros(n)
    white = colored_noise(rng, n, std=1.0, dt=dt, cutoff_hz=spec.remnant_cutoff_hz)
    label = f"track{trial_index:02d}"
    frac = spec.remnant_fraction
    base = _fly(spec, pilot, ft, fd, np.zeros(n), label)
    if frac > 0.0:
        unit = _fly(spec, pilot, np.zeros(n), np.zeros(n), white, label)
        vf = float(np.var(base.u[nr:]))
        vn = float(np.var(unit.u[nr:]))
        g = math.sqrt(frac / (1.0 - frac) * vf / vn) if vn > 0 else 0.0
        fl = _fly(spec, pilot, ft, fd, g * white, label)
        achieved = float(np.var(fl.u[nr:] - base.u[nr:]) / np.var(fl.u[nr:]))
    else:
        g, fl, achieved = 0.0, base, 0.0
    w = slice(nr, n)
    t = np.arange(nw, dtype=np.float64) * dt
    unit_in = "deg (target - pitch attitude from trim)" if spec.track == "pitch" else \
        f"{spec.input_scale_ft:g} ft (target - altitude deviation)"
    chans = {"target": ft[w], "disturbance": fd[w], **{k: v[w] for k, v in fl.chans.items()}}
    rec = Recording(
        t=t, u=fl.e[w], y=fl.u[w], input_unit=unit_in, output_unit="yoke (pull positive)",
        input_name="e", output_name="u",
        channels={k: chans[k] for k in TRACKING_CHANNELS},
        provenance=Provenance(
            pilot="p01", session=f"seed {spec.seed}", trial=f"{trial_index:02d}", fmt="jsbsim",
            notes=(f"JSBSim {jsbsim_version()} {spec.aircraft} {spec.track} tracking, trimmed at "
                   f"{fl.trim.altitude_ft:.1f} ft, {fl.trim.airspeed_kcas:.2f} KCAS",
                   f"window {spec.window_s:g} s at {spec.rate_hz:g} Hz after a run-in of {spec.run_in_s:g} s",
                   f"remnant {100 * achieved:.1f} % of the control variance")),
    )
    return TrackingTrial(trial_index=trial_index, recording=rec, target=target, disturbance=dist,
                         remnant_scale=g, remnant_fraction=achieved, n_clipped=fl.n_clipped, trim=fl.trim)
