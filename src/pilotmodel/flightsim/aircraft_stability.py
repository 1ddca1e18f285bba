"""Stability of the pilot-aircraft loop from JSBSim's own linearization.

The aircraft is linearized about its trim by JSBSim itself
(``jsbsim.FGLinearization``: numerical derivatives of the full nonlinear model),
the longitudinal states are kept (``Vt, Alpha, Theta, Q``, the engine states
and ``Alt``; the lateral ones do not respond to the elevator in symmetric
flight), the inner pitch-attitude loop of the test is closed, and the loop is
completed with the pilot exactly as in :func:`~pilotmodel.flightsim.run_experiment`:

``u = -(h - h_ref)/input_scale_ft``,  ``yoke = F(s) u``,
``elevator_cmd = -yoke_gain yoke + pitch_gain_per_deg (theta - theta_trim)``.

The margins are then found with the delay exact (see :mod:`pilotmodel.flightsim.loop_margins`).
The paper's warning, in numbers: the critical gain ``K_critical`` (over-intervention)
and the critical delay ``tau_critical`` (fatigue) at which the loop becomes unstable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import check_nonnegative, check_positive
from ..model import StructureModel, as_structure_model
from ._jsbsim import Aircraft, AircraftLinearization, TrimPoint
from .loop_margins import AnyPilot, LinearPlant, LoopAnalysis, analyze_loop
from .spec import ExperimentSpec

__all__ = ["StabilityBoundary", "StabilityResult", "linearize", "loop_plant", "stability",
           "stability_boundary", "stability_for"]

_LATERAL = frozenset({"Beta", "Phi", "P", "Psi", "R", "Latitude", "Longitude"})


def linearize(*, aircraft: str = "c172p", altitude_ft: float = 3000.0, speed_kcas: float = 100.0,
              latitude_deg: float = 47.0, longitude_deg: float = -122.0,
              dt: float = 1.0 / 120.0) -> AircraftLinearization:
    """Trim the aircraft and return JSBSim's linear model about the trim.

    Examples
    --------
    >>> lin = linearize()
    >>> lin.u_names
    ('ThtlCmd', 'DaCmd', 'DeCmd', 'DrCmd')
    >>> "Alt" in lin.x_names and "Theta" in lin.x_names
    True
    """
    with Aircraft(aircraft, altitude_ft=altitude_ft, speed_kcas=speed_kcas, dt=dt,
                  latitude_deg=latitude_deg, longitude_deg=longitude_deg) as ac:
        return ac.linearize()


def loop_plant(lin: AircraftLinearization, *, yoke_gain: float = 0.2, pitch_gain_per_deg: float = 0.01,
               input_scale_ft: float = 100.0) -> LinearPlant:
    """The aircraft as the pilot sees it: from the yoke to the pilot's input ``u``.

    Longitudinal states of ``lin``, the attitude loop closed
    (``A + b_e (pitch_gain_per_deg 180/pi) e_theta^T``), input ``-yoke_gain b_e``
    (JSBSim's elevator command is positive nose down), output ``-Alt/input_scale_ft``.
    """
    gy = check_positive("yoke_gain", yoke_gain)
    gp = check_nonnegative("pitch_gain_per_deg", pitch_gain_per_deg)
    scale = check_positive("input_scale_ft", input_scale_ft)
    keep = [i for i, n in enumerate(lin.x_names) if n not in _LATERAL]
    names = tuple(lin.x_names[i] for i in keep)
    A = lin.A[np.ix_(keep, keep)]
    be = lin.B[keep, lin.index("DeCmd", kind="u")]
    th = names.index("Theta")
    alt = names.index("Alt")
    e_th = np.zeros(len(keep))
    e_th[th] = gp * 180.0 / math.pi            # Theta is in rad in JSBSim's model
    A_in = A + np.outer(be, e_th)
    c = np.zeros(len(keep))
    c[alt] = -1.0 / scale
    return LinearPlant(A=A_in, b=-gy * be, c=c, d=0.0, state_names=names)


@dataclass(frozen=True, kw_only=True, slots=True)
class StabilityResult:
    """Stability of the pilot-aircraft loop.

    Attributes
    ----------
    pilot : PilotParams, PilotCoeffs or StructureModel (any structure)
    aircraft : str
    trim : TrimPoint
    yoke_gain, pitch_gain_per_deg, input_scale_ft : float
        The loop's settings (as in :class:`ExperimentSpec`).
    analysis : LoopAnalysis
        Margins, crossovers and the stable gain range (factors on the gain).
    K_critical : float or None
        Pilot gain at which the loop becomes unstable (``K x gain_margin``).
    tau_critical : float or None
        Transport delay at which the loop becomes unstable (``tau + delay_margin``), s.
    aircraft_poles : ndarray of complex
        Eigenvalues of the aircraft with the attitude loop closed, 1/s.
    plant : LinearPlant
        From the yoke to the pilot's input.
    """

    pilot: AnyPilot
    aircraft: str
    trim: TrimPoint
    yoke_gain: float
    pitch_gain_per_deg: float
    input_scale_ft: float
    analysis: LoopAnalysis
    K_critical: float | None
    tau_critical: float | None
    aircraft_poles: NDArray[np.complex128]
    plant: LinearPlant

    @property
    def stable(self) -> bool:
        """True when the closed loop is stable."""
        return self.analysis.stable

    def loop_response(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Loop transfer ``L(j omega) = -F(j omega) P(j omega)`` (exact delay)."""
        w = np.asarray(omega, dtype=np.float64)
        return np.asarray(-self.pilot.freqresp(w) * self.plant.freqresp(1j * w), dtype=np.complex128)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        a = self.analysis
        gm_db = 20.0 * math.log10(a.gain_margin) if a.gain_margin else None
        params: dict[str, Any] = self.pilot.to_dict()
        return {
            "pilot": params, "aircraft": self.aircraft, "trim": self.trim.to_dict(),
            "settings": {"yoke_gain": self.yoke_gain, "pitch_gain_per_deg": self.pitch_gain_per_deg,
                         "input_scale_ft": self.input_scale_ft},
            "stable": a.stable, "unstable_closed_loop_roots": a.unstable_roots,
            "gain_margin": a.gain_margin, "gain_margin_db": gm_db, "lower_gain_margin": a.lower_gain_margin,
            "phase_crossover_rad_s": a.phase_crossover_rad_s,
            "phase_margin_deg": a.phase_margin_deg, "gain_crossover_rad_s": a.gain_crossover_rad_s,
            "delay_margin_s": a.delay_margin_s, "critical_frequency_rad_s": a.critical_frequency_rad_s,
            "K_critical": self.K_critical, "tau_critical": self.tau_critical,
            "stable_gain_range_K": (None if a.stable_gain_range is None else
                                    [a.stable_gain_range[0] * self.pilot.dc_gain,
                                     a.stable_gain_range[1] * self.pilot.dc_gain]),
            "aircraft_poles": [{"re": float(p.real), "im": float(p.imag)} for p in self.aircraft_poles],
        }

    def summary(self) -> str:
        """A few lines of text for people."""
        a = self.analysis

        def f(v: float | None, fmt: str, unit: str = "") -> str:
            return "—" if v is None else (f"{v:{fmt}}{unit}" if math.isfinite(v) else "∞")

        lines = [
            f"Pilot-aircraft loop: {self.aircraft} at {self.trim.altitude_ft:.0f} ft, "
            f"{self.trim.airspeed_kcas:.1f} KCAS; yoke gain {self.yoke_gain:g}, attitude loop "
            f"{self.pitch_gain_per_deg:g}/deg, input scale {self.input_scale_ft:g} ft",
            f"  closed loop: {'STABLE' if a.stable else f'UNSTABLE ({a.unstable_roots} roots in the RHP)'}",
            f"  gain margin   {f(a.gain_margin, '.4g', ' x')} at "
            f"{f(a.phase_crossover_rad_s, '.4g', ' rad/s')}"
            f"   ->  critical K   = {f(self.K_critical, '.4g')}",
            f"  phase margin  {f(a.phase_margin_deg, '.4g', ' deg')} at "
            f"{f(a.gain_crossover_rad_s, '.4g', ' rad/s')}",
            f"  delay margin  {f(a.delay_margin_s, '.4g', ' s')}"
            f"   ->  critical tau = {f(self.tau_critical, '.4g', ' s')}",
        ]
        if a.lower_gain_margin is not None:
            lines.append(f"  unstable below {a.lower_gain_margin:.4g} x K (conditionally stable)")
        if a.stable_gain_range is not None:
            k = self.pilot.dc_gain
            lo, hi = sorted((a.stable_gain_range[0] * k, a.stable_gain_range[1] * k))
            top = "∞" if math.isinf(hi) else f"{hi:.4g}"
            lines.append(f"  stable for pilot gains K in ({lo:.4g}, {top})")
        else:
            lines.append("  no pilot gain makes this loop stable")
        return "\n".join(lines)


def stability(pilot: AnyPilot, *, aircraft: str = "c172p", altitude_ft: float = 3000.0,
              speed_kcas: float = 100.0, yoke_gain: float = 0.2, pitch_gain_per_deg: float = 0.01,
              input_scale_ft: float = 100.0,
              linearization: AircraftLinearization | None = None) -> StabilityResult:
    """Closed-loop margins, critical gain and critical delay of a pilot flying the aircraft.

    Parameters
    ----------
    pilot : PilotParams, PilotCoeffs or StructureModel (any structure)
        The pilot, its delay exact in the frequency domain.
    aircraft, altitude_ft, speed_kcas : str, float, float
        The trim condition (ignored when ``linearization`` is given).
    yoke_gain, pitch_gain_per_deg, input_scale_ft : float
        The loop's settings, as in :class:`ExperimentSpec`.
    linearization : AircraftLinearization, optional
        Reuse a linear model from :func:`linearize` (saves the trim and the
        linearization, about half a second).

    Returns
    -------
    StabilityResult

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> paper = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> r = stability(paper)
    >>> r.stable, r.K_critical > paper.K, r.tau_critical > paper.tau
    (True, True, True)
    """
    lin = linearization if linearization is not None else linearize(
        aircraft=aircraft, altitude_ft=altitude_ft, speed_kcas=speed_kcas)
    plant = loop_plant(lin, yoke_gain=yoke_gain, pitch_gain_per_deg=pitch_gain_per_deg,
                       input_scale_ft=input_scale_ft)
    a = analyze_loop(pilot, plant)
    k_crit = None if a.gain_margin is None else pilot.dc_gain * a.gain_margin
    tau = as_structure_model(pilot).tau
    tau_crit = None if a.delay_margin_s is None else tau + a.delay_margin_s
    return StabilityResult(pilot=pilot, aircraft=lin.trim.aircraft, trim=lin.trim, yoke_gain=yoke_gain,
                           pitch_gain_per_deg=pitch_gain_per_deg, input_scale_ft=input_scale_ft, analysis=a,
                           K_critical=k_crit, tau_critical=tau_crit, aircraft_poles=plant.poles(),
                           plant=plant)


@dataclass(frozen=True, kw_only=True, slots=True)
class StabilityBoundary:
    """The critical pilot gain as a function of the transport delay.

    Attributes
    ----------
    tau : ndarray
        Transport delays, s.
    K_critical : ndarray
        Pilot gain at which the loop becomes unstable at each delay (NaN where
        the loop is unstable at every gain of the pilot's sign, ``inf`` where no
        gain destabilizes it).
    """

    tau: NDArray[np.float64]
    K_critical: NDArray[np.float64]

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready form."""
        return {"tau": self.tau.tolist(), "K_critical": self.K_critical.tolist()}


def stability_boundary(pilot: AnyPilot, tau: NDArray[np.float64] | list[float], *,
                       linearization: AircraftLinearization | None = None, aircraft: str = "c172p",
                       altitude_ft: float = 3000.0, speed_kcas: float = 100.0, yoke_gain: float = 0.2,
                       pitch_gain_per_deg: float = 0.01, input_scale_ft: float = 100.0) -> StabilityBoundary:
    """Critical gain versus delay: where over-intervention and fatigue meet.

    For each delay the pilot's other parameters are kept and the upper end of
    the stable gain range (the range that starts at small gains) is found as in
    :func:`stability`.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> paper = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> b = stability_boundary(paper, [0.3, 0.66667, 1.5])
    >>> bool(b.K_critical[0] > b.K_critical[1] > b.K_critical[2] > 0)
    True
    """
    lin = linearization if linearization is not None else linearize(
        aircraft=aircraft, altitude_ft=altitude_ft, speed_kcas=speed_kcas)
    plant = loop_plant(lin, yoke_gain=yoke_gain, pitch_gain_per_deg=pitch_gain_per_deg,
                       input_scale_ft=input_scale_ft)
    taus = np.asarray(tau, dtype=np.float64)
    models: list[AnyPilot]
    if isinstance(pilot, StructureModel):
        models, k0 = [pilot.with_(tau=float(t)) for t in taus], pilot.dc_gain
    else:
        c = pilot.to_coeffs()
        models, k0 = [replace(c, tau=float(t)) for t in taus], c.dc_gain
    out = np.empty(taus.size)
    for i, p in enumerate(models):
        rng = analyze_loop(p, plant).stable_gain_range
        out[i] = math.nan if rng is None or rng[0] > 0.0 else k0 * rng[1]
    taus.setflags(write=False)
    out.setflags(write=False)
    return StabilityBoundary(tau=taus, K_critical=out)


def stability_for(spec: ExperimentSpec, pilot: AnyPilot) -> StabilityResult:
    """:func:`stability` with the aircraft, trim and loop settings of an experiment."""
    lin = linearize(aircraft=spec.aircraft, altitude_ft=spec.altitude_ft, speed_kcas=spec.speed_kcas,
                    latitude_deg=spec.latitude_deg, longitude_deg=spec.longitude_deg,
                    dt=1.0 / spec.fdm_rate_hz)
    return stability(pilot, yoke_gain=spec.yoke_gain, pitch_gain_per_deg=spec.pitch_gain_per_deg,
                     input_scale_ft=spec.input_scale_ft, linearization=lin)
