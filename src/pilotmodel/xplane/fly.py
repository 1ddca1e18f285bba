"""The model pilot flies X-Plane: altitude in over UDP, yoke out by DREF.

For each row of the session (see :mod:`pilotmodel.xplane.session`) the pilot's input ``u =
(reference - altitude)/input_scale_ft`` is put on a uniform grid ``t_k = k/rate_hz`` (linear
interpolation between rows, so X-Plane's frame jitter and a lost packet do not bend the grid),
and the model is advanced on that grid by :class:`pilotmodel.flightsim.OnlinePilot` — the same
exact online stepper the JSBSim experiment uses (exact first-order-hold discretization, exact
fractional delay, at rest before the first sample); a model of another structure by
:class:`pilotmodel.flightsim.tracking.LinearPilot`, the same scheme for any order, which the
JSBSim tracking task steps its pilot with. The yoke recorded at row time ``t`` is the model
output interpolated between ``t_k <= t`` and ``t_(k+1)`` (known ahead whenever ``tau > dt``),
times ``yoke_gain``, clipped to X-Plane's -1..+1; the yoke *written* is the output at
``t_(k+1)``, because X-Plane applies a write at its next frame (``lead``; the output at ``t``
when ``tau <= dt``), so the loop gets no frame of transport delay beyond ``tau``.

Writes (datarefs from X-Plane 10.41 and 12.1 DataRefs.txt): ``sim/operation/override/
override_joystick_pitch`` = 1 at the start and again every second (so a restarted
X-Plane picks it up), ``sim/joystick/yoke_pitch_ratio`` every row, and at the end the
yoke back to 0 and the override released.
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import ParameterError
from ..flightsim import OnlinePilot
from ..flightsim.tracking import LinearPilot
from .channels import OVERRIDE_PITCH, YOKE_PITCH
from .protocol import encode_dref

__all__ = ["PilotController"]

#: The override is written again this often (wall clock), s.
OVERRIDE_EVERY_S = 1.0
#: A grid time within this fraction of a step after a row counts as reached (X-Plane's times are
#: float32: 30 s is resolved to 2e-6 s).
_SNAP = 1e-3


def _stepper(model: Any, *, dt: float, n_samples: int) -> OnlinePilot | LinearPilot:
    """OnlinePilot for the paper's structure (the stepper of the JSBSim experiment), else LinearPilot
    (the tracking task's stepper for any num/den/tau)."""
    if hasattr(model, "to_coeffs"):
        return OnlinePilot(model, dt=dt, n_samples=n_samples)
    if not all(hasattr(model, name) for name in ("num", "den", "tau")):
        raise ParameterError(f"xplane fly: the pilot model ({type(model).__name__}) has no num, den and tau")
    return LinearPilot(model, dt=dt, n_samples=n_samples)


class PilotController:
    """A pilot model closing the loop through a session (the ``Controller`` protocol).

    Parameters
    ----------
    model : PilotParams, PilotCoeffs or any model with ``num``, ``den``, ``tau``
        The pilot: the paper's structure is stepped by :class:`~pilotmodel.flightsim.OnlinePilot`
        (as in the JSBSim experiment), any other proper ``num/den`` by
        :class:`~pilotmodel.flightsim.tracking.LinearPilot` (as in the tracking task).
    rate_hz : float
        Grid rate of the online stepper.
    duration_s : float
        Longest flight, s (sizes the stepper's history).
    yoke_gain : float
        Yoke ratio per unit of model output.
    lead : bool
        Send the output one grid step ahead (see :meth:`step`).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> c = PilotController(PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667), rate_hz=50,
    ...                     duration_s=10)
    >>> ys = [c.step(k / 50, 0.0 if k == 0 else 1.0, 0.0)[0] for k in range(500)]
    >>> ys[33], ys[34] > 0.0, round(ys[-1], 4)    # nothing before tau = 33.3 samples; then K
    (0.0, True, 0.7333)
    """

    def __init__(self, model: Any, *, rate_hz: float = 50.0, duration_s: float = 3600.0,
                 yoke_gain: float = 1.0, lead: bool = True) -> None:
        for name, v in (("rate_hz", rate_hz), ("duration_s", duration_s)):
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")
        if not (math.isfinite(yoke_gain) and yoke_gain != 0):
            raise ParameterError(f"--yoke-gain must be a finite non-zero number, got {yoke_gain!r}")
        self.dt = 1.0 / float(rate_hz)
        self.n = math.ceil(duration_s * rate_hz) + 2
        self.pilot = _stepper(model, dt=self.dt, n_samples=self.n)
        self.gain = float(yoke_gain)
        self.lead = bool(lead)
        self.k = -1                       # last grid sample pushed
        self.y_k = 0.0
        self.prev: tuple[float, float] | None = None
        self.last_override = -math.inf
        self.clipped = 0
        self.full = False
        self.model_output = 0.0

    def start(self) -> list[bytes]:
        """Take the pitch axis."""
        return [encode_dref(OVERRIDE_PITCH, 1.0)]

    def stop(self) -> list[bytes]:
        """Centre the yoke and give the pitch axis back."""
        return [encode_dref(YOKE_PITCH, 0.0), encode_dref(OVERRIDE_PITCH, 0.0)]

    def step(self, t: float, u: float, now: float) -> tuple[float, list[bytes]]:
        """Advance the grid to ``t``; return the yoke ratio at ``t`` (recorded) and the packets.

        With ``lead`` the DREF carries the output at the next grid time when it is already
        determined (``tau > dt``): X-Plane applies a write at its next frame, so the yoke it
        holds at each frame is then the model's output there, with no frame of latency added.
        """
        if self.prev is None:
            self.prev = (t, u)
        t0, u0 = self.prev
        while not self.full and (self.k + 1) * self.dt <= t + _SNAP * self.dt:
            tk = (self.k + 1) * self.dt
            uk = u if t <= t0 else u0 + (u - u0) * (tk - t0) / (t - t0)
            if self.k + 1 >= self.n:
                self.full = True
                break
            self.y_k = self.pilot.push(uk)
            self.k += 1
        self.prev = (t, u)
        y = self.y_k
        nxt = self.pilot.next_output() if not self.full and self.k + 1 < self.n else None
        if nxt is not None:
            frac = min(max((t - self.k * self.dt) / self.dt, 0.0), 1.0)
            y = self.y_k + (nxt - self.y_k) * frac
        self.model_output = y
        ratio = self._clip(self.gain * y)
        if abs(self.gain * y) > 1.0:
            self.clipped += 1
        send = self._clip(self.gain * nxt) if self.lead and nxt is not None else ratio
        packets = []
        if now - self.last_override >= OVERRIDE_EVERY_S:
            packets.append(encode_dref(OVERRIDE_PITCH, 1.0))
            self.last_override = now
        packets.append(encode_dref(YOKE_PITCH, send))
        return ratio, packets

    @staticmethod
    def _clip(v: float) -> float:
        return v if -1.0 <= v <= 1.0 else math.copysign(1.0, v)
