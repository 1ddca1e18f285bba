"""The choice of a delay approximation by its simulated error.

Error tables of rational approximations of e^(-s tau) inside the whole model
(phase error at chosen frequencies; max and RMS error of the model's response
to a step and to a recording, both simulated exactly) and the choice of the
order from an error target (default: RMS step error <= 5 % of the step
response's peak).

The approximations themselves (Padé, cascades of all-pass sections, the split
into sections) live in :mod:`pilotmodel.allpass`, below the simulation; they
are re-exported here.  The series simulation of F(s) times the sections is
:func:`pilotmodel.simulation.series.simulate_factors`, also re-exported.

A delay below :data:`~pilotmodel.allpass.TAU_NEGLIGIBLE` is treated as zero
(the identity, order 0) by every function here, like ``tau = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import check_positive
from .allpass import (
    KINDS,
    MAX_ORDER,
    TAU_MAX,
    TAU_NEGLIGIBLE,
    DelayApproximation,
    DelayKind,
    allpass_cascade,
    allpass_sections,
    approximation,
    check_delay,
    check_kind,
    check_order,
    identity,
    pade,
    pade_approximation,
)
from .errors import ParameterError
from .model import TransferModel
from .signals import Recording
from .simulation import simulate
from .simulation.series import series_state_space, simulate_factors

__all__ = [
    "KINDS",
    "MAX_ORDER",
    "TAU_MAX",
    "TAU_NEGLIGIBLE",
    "DelayApproximation",
    "DelayChoice",
    "DelayErrorRow",
    "DelayKind",
    "allpass_cascade",
    "allpass_sections",
    "approximation",
    "choose_delay",
    "delay_error",
    "delay_error_table",
    "model_factors",
    "pade",
    "pade_approximation",
    "series_state_space",
    "simulate_factors",
    "step_window",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayErrorRow:
    """The error of one delay approximation inside the whole model F(s) P(s).

    Attributes
    ----------
    kind, order : str, int
    omega : tuple of float
        Frequencies of ``phase_error_deg``, rad/s.
    phase_error_deg : tuple of float
        Phase of P minus the exact -omega tau, degrees.
    step_max, step_rms : float
        Max and RMS of F P step response minus the exact delayed step response,
        over the step window (output units per unit step).
    step_peak : float
        Peak |y| of the exact step response (the normaliser).
    recording_max, recording_rms : float or None
        Same on the given recording, when one was given.
    recording_range : float or None
        Range (max - min) of the exact response to the recording.
    """

    kind: DelayKind
    order: int
    omega: tuple[float, ...]
    phase_error_deg: tuple[float, ...]
    step_max: float
    step_rms: float
    step_peak: float
    recording_max: float | None = None
    recording_rms: float | None = None
    recording_range: float | None = None

    @property
    def step_rms_rel(self) -> float:
        """RMS step error as a fraction of the step response's peak."""
        return self.step_rms / self.step_peak if self.step_peak > 0 else math.inf

    @property
    def step_max_rel(self) -> float:
        """Max step error as a fraction of the step response's peak."""
        return self.step_max / self.step_peak if self.step_peak > 0 else math.inf

    def to_dict(self) -> dict[str, object]:
        """JSON-ready row."""
        return {"kind": self.kind, "order": self.order,
                "phase_error_deg": {f"{w:g}": e for w, e in zip(self.omega, self.phase_error_deg,
                                                                 strict=True)},
                "step_max": self.step_max, "step_rms": self.step_rms, "step_peak": self.step_peak,
                "step_rms_rel": self.step_rms_rel, "step_max_rel": self.step_max_rel,
                "recording_max": self.recording_max, "recording_rms": self.recording_rms,
                "recording_range": self.recording_range}


def model_factors(model: TransferModel, approx: DelayApproximation
                  ) -> list[tuple[ArrayLike, ArrayLike]]:
    """F(s) (no delay) and the all-pass sections of ``approx``, as (num, den) factors.

    ``model`` is any :class:`~pilotmodel.model.TransferModel` (``num``, ``den``, ``tau``).
    """
    out: list[tuple[ArrayLike, ArrayLike]] = [(np.asarray(model.num, dtype=np.float64),
                                               np.asarray(model.den, dtype=np.float64))]
    for d in approx.sections:
        dd = np.asarray(d, dtype=np.float64)
        out.append((dd * (-1.0) ** np.arange(dd.size - 1, -1, -1), dd))
    return out


def _poles(model: TransferModel) -> NDArray[np.complex128]:
    poles = getattr(model, "poles", None)  # the model's own (careful) formula where it has one
    if callable(poles):
        return np.asarray(poles(), dtype=np.complex128)
    return np.asarray(np.roots(np.asarray(model.den, dtype=np.float64)), dtype=np.complex128)


def _tau(model: TransferModel) -> float:
    """The model's delay, checked; a delay below TAU_NEGLIGIBLE counts as 0."""
    tau = check_delay(model.tau)
    return 0.0 if tau < TAU_NEGLIGIBLE else tau


def step_window(model: TransferModel) -> NDArray[np.float64]:
    """Time grid of the step-error figures: 0 .. tau + 5 T_slow, 4001 points.

    T_slow = 1/min|Re p| is the slowest time constant of F (the response has
    settled to < 1 % by then), so the RMS is not diluted by a long flat tail.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> t = step_window(PilotParams(K=1.0, T1=0.7, T2=0.2, T3=1.0, tau=0.5))
    >>> t.size, round(float(t[-1]), 6)
    (4001, 4.0)
    """
    tau = check_delay(model.tau)
    if np.trim_zeros(np.asarray(model.den, dtype=np.float64), "f").size <= 1:
        return np.linspace(0.0, tau + 1.0, 4001)  # no dynamics: a 1 s window after the delay
    slow = float(np.min(np.abs(_poles(model).real)))
    with np.errstate(divide="ignore", over="ignore"):
        settle = 5.0 / slow if slow > 0.0 else math.inf
    if not math.isfinite(settle):
        raise ParameterError(f"the delay error is judged on a settled step response: the model's slowest "
                             f"pole must have a real part below 0, got {-slow:g} rad/s")
    return np.linspace(0.0, tau + settle, 4001)


def delay_error(model: TransferModel, approx: DelayApproximation, *,
                omega: ArrayLike = (1.0, 2.0, 5.0),
                recording: Recording | None = None) -> DelayErrorRow:
    """Error figures of ``approx`` for ``model``: phase error and time-domain error.

    Parameters
    ----------
    model : TransferModel
        PilotParams, PilotCoeffs or any model with ``num``, ``den``, ``tau``.
    approx : DelayApproximation
        For ``model.tau``.
    omega : array_like
        Frequencies for the phase error, rad/s.
    recording : Recording, optional
        A recorded input: the error of the whole model's response to its ``u`` is added
        (piecewise-linear input, at rest before ``t[0]``).

    Returns
    -------
    DelayErrorRow

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> row = delay_error(m, pade_approximation(m.tau, 2))
    >>> round(row.step_max, 2)
    0.4
    """
    c = model
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    factors = model_factors(c, approx)
    t = step_window(c)
    one = np.ones_like(t)
    y_exact = simulate(c, t, one).y
    e = simulate_factors(factors, t, one) - y_exact
    rec_max = rec_rms = rec_range = None
    if recording is not None:
        rt, ru = recording.t, recording.u
        yr = simulate(c, rt, ru).y
        er = simulate_factors(factors, rt, ru) - yr
        rec_max = float(np.max(np.abs(er)))
        rec_rms = float(np.sqrt(np.mean(er ** 2)))
        rec_range = float(np.ptp(yr))
    return DelayErrorRow(kind=approx.kind, order=approx.order, omega=tuple(float(x) for x in w),
                         phase_error_deg=tuple(float(x) for x in approx.phase_error_deg(w)),
                         step_max=float(np.max(np.abs(e))), step_rms=float(np.sqrt(np.mean(e ** 2))),
                         step_peak=float(np.max(np.abs(y_exact))),
                         recording_max=rec_max, recording_rms=rec_rms, recording_range=rec_range)


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayChoice:
    """The approximation chosen for a model, its error row and the table it came from."""

    approximation: DelayApproximation
    row: DelayErrorRow
    table: tuple[DelayErrorRow, ...]
    target: float | None
    reason: str

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"approximation": self.approximation.to_dict(), "error": self.row.to_dict(),
                "target_step_rms_rel": self.target, "reason": self.reason,
                "table": [r.to_dict() for r in self.table]}


def delay_error_table(model: TransferModel, orders: ArrayLike = (1, 2, 3, 4, 5, 6, 8), *,
                      kind: DelayKind = "pade", omega: ArrayLike = (1.0, 2.0, 5.0),
                      recording: Recording | None = None) -> tuple[DelayErrorRow, ...]:
    """:func:`delay_error` for each order (``kind="cascade"``: the even orders only).

    For a delay below :data:`~pilotmodel.allpass.TAU_NEGLIGIBLE` (or 0) every row is the
    identity's (order 0), as for ``tau = 0``.

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=4.9e-40)
    >>> [(r.order, r.step_max < 1e-9) for r in delay_error_table(m, (1, 2))]
    [(0, True), (0, True)]
    """
    kind = check_kind(kind)
    tau = _tau(model)
    rows = []
    for n in np.atleast_1d(np.asarray(orders)).astype(int).tolist():
        if kind == "cascade" and n % 2:
            continue
        rows.append(delay_error(model, approximation(tau, n, kind=kind), omega=omega,
                                recording=recording))
    return tuple(rows)


def choose_delay(model: TransferModel, *, order: int | None = None, target: float = 0.05,
                 kind: DelayKind = "pade", max_order: int = 10, omega: ArrayLike = (1.0, 2.0, 5.0),
                 recording: Recording | None = None) -> DelayChoice:
    """Pick the delay approximation: the given ``order``, or the lowest meeting ``target``.

    Parameters
    ----------
    model : TransferModel
        PilotParams, PilotCoeffs or any model with ``num``, ``den``, ``tau``.  A delay
        below :data:`~pilotmodel.allpass.TAU_NEGLIGIBLE` is treated as 0 (the identity).
    order : int, optional
        Use this order (no search), at most :data:`~pilotmodel.allpass.MAX_ORDER`.
    target : float
        Largest RMS step error allowed, as a fraction of the step response's
        peak (default 0.05 = 5 %), judged on :func:`step_window`.
    kind : {"pade", "cascade"}
    max_order : int
        Highest order tried (at most :data:`~pilotmodel.allpass.MAX_ORDER`); when none
        meets the target the best is used and ``reason`` says so.

    Returns
    -------
    DelayChoice

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> m = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> choose_delay(m).approximation.order
    3
    """
    c = model
    target = check_positive("delay error target", target)
    kind = check_kind(kind)
    max_order = check_order(max_order, "max_order")
    if order is not None:
        order = check_order(order)
    tau = _tau(c)
    if tau == 0.0:
        approx = identity(c.tau)
        row = delay_error(c, approx, omega=omega, recording=recording)
        why = ("tau = 0: no delay to approximate" if c.tau == 0.0 else
               f"tau = {c.tau:.3g} s is below {TAU_NEGLIGIBLE:g} s: no delay to approximate")
        return DelayChoice(approximation=approx, row=row, table=(row,), target=target, reason=why)
    if order is not None:
        approx = approximation(tau, order, kind=kind)
        row = delay_error(c, approx, omega=omega, recording=recording)
        return DelayChoice(approximation=approx, row=row, table=(row,), target=None,
                           reason=f"order {order} given by the user")
    rows: list[DelayErrorRow] = []
    step = 2 if kind == "cascade" else 1
    for n in range(step, max(int(max_order), step) + 1, step):
        approx = approximation(tau, n, kind=kind)
        row = delay_error(c, approx, omega=omega, recording=recording)
        rows.append(row)
        if row.step_rms_rel <= target:
            return DelayChoice(approximation=approx, row=row, table=tuple(rows), target=target,
                               reason=f"lowest order with RMS step error <= {target:g} of the peak "
                                      f"({row.step_rms_rel:.3g})")
    best = min(rows, key=lambda r: r.step_rms_rel)
    return DelayChoice(approximation=approximation(tau, best.order, kind=kind), row=best,
                       table=tuple(rows), target=target,
                       reason=f"no order up to {max_order} meets {target:g}; best is order "
                              f"{best.order} ({best.step_rms_rel:.3g})")
