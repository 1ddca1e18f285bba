"""Rational approximations of the transport delay e^(-s tau) and their measured error.

Padé approximants of any order, cascades of 2nd-order all-pass sections, the
split of any approximant into the 1st/2nd-order all-pass factors a circuit
builds, error tables (phase error at chosen frequencies; max and RMS error
of the whole model's response to a step and to a recording) and the choice
of the order from an error target (default: RMS step error <= 5 % of the
step response's peak).

The diagonal [n/n] Padé approximant has the closed-form denominator
coefficients ``c_k = (2n - k)! n! / ((2n)! k! (n - k)!) tau^k`` (ascending
powers of s) and the numerator ``den(-s)``, so it is all-pass (|P(j w)| = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg, signal

from ._validate import check_nonnegative, check_positive
from .errors import ParameterError
from .model import PilotModel
from .simulation import simulate

__all__ = [
    "KINDS",
    "DelayApproximation",
    "DelayChoice",
    "DelayErrorRow",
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


def pade(tau: float, order: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Diagonal Padé approximant of e^(-s tau) of the given order.

    Parameters
    ----------
    tau : float
        Delay in seconds (>= 0).
    order : int
        Order n >= 0 (numerator and denominator degree).

    Returns
    -------
    num, den : ndarray
        Coefficients in descending powers of s, ``den`` monic.

    Examples
    --------
    >>> num, den = pade(1.8, 2)
    >>> np.round(den, 5).tolist(), np.round(num, 5).tolist()
    ([1.0, 3.33333, 3.7037], [1.0, -3.33333, 3.7037])
    """
    tau = check_nonnegative("tau", tau)
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 0:
        raise ParameterError(f"order must be an integer >= 0, got {order!r}")
    n = int(order)
    if n == 0 or tau == 0.0:
        return np.array([1.0]), np.array([1.0])
    asc = np.array([
        math.factorial(2 * n - k) * math.factorial(n)
        / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k)) * tau ** k
        for k in range(n + 1)
    ])
    den_desc = asc[::-1] / asc[-1]
    num_desc = (asc * (-1.0) ** np.arange(n + 1))[::-1] / asc[-1]
    return num_desc, den_desc


# ---------------------------------------------------------------------------
# Approximations as objects, all-pass sections, error tables, order choice
# ---------------------------------------------------------------------------

#: Kinds of rational delay approximation.
KINDS = ("pade", "cascade")


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayApproximation:
    """A rational all-pass approximation P(s) of e^(-s tau).

    Parameters
    ----------
    kind : {"pade", "cascade"}
        ``"pade"``: the diagonal [n/n] Padé approximant.  ``"cascade"``: n/2
        identical Padé [2/2] sections, each for tau/(n/2) (a cascade of
        2nd-order all-pass sections, as built from op-amp all-pass stages).
    order : int
        Total order n (numerator and denominator degree); 0 means P = 1.
    tau : float
        Delay approximated, s.
    num, den : ndarray
        Descending coefficients, ``den`` monic, ``num(s) = den(-s)``.
    sections : tuple of tuple of float
        The monic denominators of the 1st- and 2nd-order all-pass factors,
        ``P = prod d_i(-s)/d_i(s)``, slowest first.

    Examples
    --------
    >>> p = pade_approximation(0.66667, 2)
    >>> [round(c, 3) for c in p.sections[0]]
    [1.0, 9.0, 27.0]
    >>> round(p.dc_group_delay, 5)
    0.66667
    """

    kind: str
    order: int
    tau: float
    num: NDArray[np.float64]
    den: NDArray[np.float64]
    sections: tuple[tuple[float, ...], ...]

    def freqresp(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """P(j omega)."""
        s = 1j * np.asarray(omega, dtype=np.float64)
        return np.asarray(np.polyval(self.num, s) / np.polyval(self.den, s), dtype=np.complex128)

    def phase_error_deg(self, omega: ArrayLike) -> NDArray[np.float64]:
        """Phase of P(j omega) minus the exact -omega tau, degrees (positive: P lags less)."""
        w = np.asarray(omega, dtype=np.float64)
        ph = np.unwrap(np.angle(self.freqresp(np.concatenate([[0.0], np.atleast_1d(w)]))))[1:]
        return np.asarray(np.degrees(ph + w * self.tau), dtype=np.float64).reshape(w.shape)

    @property
    def dc_group_delay(self) -> float:
        """Group delay at omega = 0, s: sum of 2 a1/a0 over the sections."""
        return float(sum(2.0 * d[-2] / d[-1] for d in self.sections))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"kind": self.kind, "order": self.order, "tau": self.tau,
                "num": self.num.tolist(), "den": self.den.tolist(),
                "sections": [list(d) for d in self.sections],
                "dc_group_delay": self.dc_group_delay}


def allpass_sections(den: ArrayLike) -> tuple[tuple[float, ...], ...]:
    """Split a stable denominator into monic 1st-order (real root) and 2nd-order (pair) factors.

    Real roots are kept as 1st-order factors (at most one for a Padé
    denominator); complex pairs become ``(1, -2 Re p, |p|^2)``.  Sorted
    slowest (smallest |p|) first.
    """
    roots = np.roots(np.asarray(den, dtype=np.float64))
    if np.any(roots.real >= 0):
        raise ParameterError(f"all-pass denominator must be stable, got roots {roots.tolist()}")
    out: list[tuple[float, ...]] = []
    used = np.zeros(roots.size, dtype=bool)
    for i in np.argsort(np.abs(roots)):
        if used[i]:
            continue
        p = roots[i]
        used[i] = True
        if abs(p.imag) <= 1e-9 * abs(p):
            out.append((1.0, float(-p.real)))
            continue
        j = int(np.argmin(np.where(used, np.inf, np.abs(roots - np.conj(p)))))
        used[j] = True
        out.append((1.0, float(-2.0 * p.real), float(abs(p) ** 2)))
    return tuple(out)


def _from_sections(kind: str, tau: float, sections: tuple[tuple[float, ...], ...]) -> DelayApproximation:
    den = np.array([1.0])
    num = np.array([1.0])
    for d in sections:
        dd = np.asarray(d)
        den = np.polymul(den, dd)
        num = np.polymul(num, dd * (-1.0) ** np.arange(dd.size - 1, -1, -1))
    return DelayApproximation(kind=kind, order=int(den.size - 1), tau=tau, num=num, den=den,
                              sections=sections)


def series_state_space(factors: list[tuple[ArrayLike, ArrayLike]]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """State space (A, B, C, D) of the series connection of proper rational factors.

    Each factor (num, den) is realized on its own (low order, well
    conditioned) and the blocks are chained, so high-order products such as
    F(s) times a Padé [8/8] stay accurate where one expanded polynomial would not.
    """
    blocks = []
    for num, den in factors:
        nn = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
        a, b, c, d = signal.tf2ss(nn if nn.size else np.zeros(1), np.atleast_1d(np.asarray(den, float)))
        blocks.append((np.atleast_2d(a) if a.size else np.zeros((0, 0)),
                       b.reshape(-1, 1), c.reshape(1, -1), float(np.asarray(d).reshape(()))))
    n = sum(b[0].shape[0] for b in blocks)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    D = 1.0
    off = 0
    for a, b, c, d in blocks:
        k = a.shape[0]
        # new input = previous output = C x_prev + D u
        A[off:off + k, :off] = b @ C[:, :off]
        A[off:off + k, off:off + k] = a
        B[off:off + k] = b * D
        C = np.hstack([d * C[:, :off], c, np.zeros((1, n - off - k))])
        D = d * D
        off += k
    return A, B, C, D


def simulate_factors(factors: list[tuple[ArrayLike, ArrayLike]], t: ArrayLike, u: ArrayLike, *,
                     initial: str = "rest") -> NDArray[np.float64]:
    """Exact first-order-hold response of a product of rational factors to samples ``u(t)``.

    The input is piecewise linear between uniform samples; ``initial="rest"``
    means zero state and input before ``t[0]`` (a jump to ``u[0]`` at ``t[0]``),
    ``"steady"`` the steady state for ``u[0]``.  The state recursion uses the
    exact matrix exponential of the block (series) realization.
    """
    tt = np.asarray(t, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    A, B, C, D = series_state_space(factors)
    n = A.shape[0]
    if n == 0:
        return D * uu
    dt = float(tt[1] - tt[0])
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = A * dt
    M[:n, n:n + 1] = B * dt
    M[n, n + 1] = 1.0
    E = linalg.expm(M)
    Phi, G0, G1 = E[:n, :n], E[:n, n], E[:n, n + 1]
    Ga, Gb = G0 - G1, G1
    if initial == "steady":
        x = -np.linalg.solve(A, B[:, 0]) * uu[0]
    elif initial == "rest":
        x = np.zeros(n)
    else:
        raise ParameterError(f"initial must be 'rest' or 'steady', got {initial!r}")
    # x_{k+1} = Phi x_k + Ga u_k + Gb u_{k+1}; run as a linear recursion in one lfilter per state
    # would be ill-conditioned for high orders, so iterate the state directly.
    xs = np.empty((uu.size, n))
    xs[0] = x
    drive = np.outer(uu[:-1], Ga) + np.outer(uu[1:], Gb)
    for k in range(uu.size - 1):
        x = Phi @ x + drive[k]
        xs[k + 1] = x
    return np.asarray(xs @ C[0] + D * uu, dtype=np.float64)


def pade_approximation(tau: float, order: int) -> DelayApproximation:
    """The [n/n] Padé approximant of e^(-s tau) as a :class:`DelayApproximation`."""
    num, den = pade(tau, order)
    if den.size == 1:
        return DelayApproximation(kind="pade", order=0, tau=float(tau), num=num, den=den, sections=())
    secs = allpass_sections(den)
    approx = _from_sections("pade", float(tau), secs)
    return DelayApproximation(kind="pade", order=approx.order, tau=float(tau), num=num, den=den,
                              sections=secs)


def allpass_cascade(tau: float, n_sections: int) -> DelayApproximation:
    """``n_sections`` identical 2nd-order Padé [2/2] all-pass sections, each for tau/n.

    Examples
    --------
    >>> c = allpass_cascade(1.0, 3)
    >>> c.order, round(c.dc_group_delay, 12)
    (6, 1.0)
    """
    tau = check_nonnegative("tau", tau)
    if isinstance(n_sections, bool) or not isinstance(n_sections, int | np.integer) or n_sections < 0:
        raise ParameterError(f"n_sections must be an integer >= 0, got {n_sections!r}")
    if n_sections == 0 or tau == 0.0:
        return DelayApproximation(kind="cascade", order=0, tau=tau, num=np.array([1.0]),
                                  den=np.array([1.0]), sections=())
    h = tau / int(n_sections)
    sec = (1.0, 6.0 / h, 12.0 / h ** 2)
    return _from_sections("cascade", tau, (sec,) * int(n_sections))


def approximation(tau: float, order: int, *, kind: str = "pade") -> DelayApproximation:
    """A delay approximation of total ``order`` (``"cascade"`` needs an even order)."""
    if kind == "pade":
        return pade_approximation(tau, order)
    if kind == "cascade":
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or order % 2:
            raise ParameterError(f"order of a cascade of 2nd-order sections must be even, got {order!r}")
        return allpass_cascade(tau, int(order) // 2)
    raise ParameterError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")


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

    kind: str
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


def model_factors(model: PilotModel, approx: DelayApproximation
                  ) -> list[tuple[ArrayLike, ArrayLike]]:
    """F(s) (no delay) and the all-pass sections of ``approx``, as (num, den) factors."""
    c = model.to_coeffs()
    out: list[tuple[ArrayLike, ArrayLike]] = [(c.num, c.den)]
    for d in approx.sections:
        dd = np.asarray(d, dtype=np.float64)
        out.append((dd * (-1.0) ** np.arange(dd.size - 1, -1, -1), dd))
    return out


def step_window(model: PilotModel) -> NDArray[np.float64]:
    """Time grid of the step-error figures: 0 .. tau + 5 T_slow, 4001 points.

    T_slow = 1/min|Re p| is the slowest time constant of F (the response has
    settled to < 1 % by then), so the RMS is not diluted by a long flat tail.
    """
    c = model.to_coeffs()
    slow = float(np.min(np.abs(c.poles().real)))
    t_end = c.tau + 5.0 / slow
    return np.linspace(0.0, t_end, 4001)


def delay_error(model: PilotModel, approx: DelayApproximation, *,
                omega: ArrayLike = (1.0, 2.0, 5.0),
                recording_t: ArrayLike | None = None,
                recording_u: ArrayLike | None = None) -> DelayErrorRow:
    """Error figures of ``approx`` for ``model``: phase error and time-domain error.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    approx : DelayApproximation
        For ``model.tau``.
    omega : array_like
        Frequencies for the phase error, rad/s.
    recording_t, recording_u : array_like, optional
        A recorded input (uniform t, s): the error of the whole model's response
        to it is added (piecewise-linear input, at rest before ``t[0]``).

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
    c = model.to_coeffs()
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    factors = model_factors(c, approx)
    t = step_window(c)
    one = np.ones_like(t)
    y_exact = simulate(c, t, one).y
    e = simulate_factors(factors, t, one) - y_exact
    rec_max = rec_rms = rec_range = None
    if recording_t is not None and recording_u is not None:
        rt = np.asarray(recording_t, dtype=np.float64)
        ru = np.asarray(recording_u, dtype=np.float64)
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


def delay_error_table(model: PilotModel, orders: ArrayLike = (1, 2, 3, 4, 5, 6, 8), *,
                      kind: str = "pade", omega: ArrayLike = (1.0, 2.0, 5.0),
                      recording_t: ArrayLike | None = None,
                      recording_u: ArrayLike | None = None) -> tuple[DelayErrorRow, ...]:
    """:func:`delay_error` for each order (``kind="cascade"``: the even orders only)."""
    tau = model.to_coeffs().tau
    rows = []
    for n in np.atleast_1d(np.asarray(orders)).astype(int).tolist():
        if kind == "cascade" and n % 2:
            continue
        rows.append(delay_error(model, approximation(tau, n, kind=kind), omega=omega,
                                recording_t=recording_t, recording_u=recording_u))
    return tuple(rows)


def choose_delay(model: PilotModel, *, order: int | None = None, target: float = 0.05,
                 kind: str = "pade", max_order: int = 10, omega: ArrayLike = (1.0, 2.0, 5.0),
                 recording_t: ArrayLike | None = None,
                 recording_u: ArrayLike | None = None) -> DelayChoice:
    """Pick the delay approximation: the given ``order``, or the lowest meeting ``target``.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    order : int, optional
        Use this order (no search).
    target : float
        Largest RMS step error allowed, as a fraction of the step response's
        peak (default 0.05 = 5 %), judged on :func:`step_window`.
    kind : {"pade", "cascade"}
    max_order : int
        Highest order tried; when none meets the target the best is used and
        ``reason`` says so.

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
    c = model.to_coeffs()
    target = check_positive("delay error target", target)
    if kind not in KINDS:
        raise ParameterError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if c.tau == 0.0:
        approx = pade_approximation(0.0, 0)
        row = delay_error(c, approx, omega=omega, recording_t=recording_t, recording_u=recording_u)
        return DelayChoice(approximation=approx, row=row, table=(row,), target=target,
                           reason="tau = 0: no delay to approximate")
    if order is not None:
        approx = approximation(c.tau, order, kind=kind)
        row = delay_error(c, approx, omega=omega, recording_t=recording_t, recording_u=recording_u)
        return DelayChoice(approximation=approx, row=row, table=(row,), target=None,
                           reason=f"order {order} given by the user")
    rows: list[DelayErrorRow] = []
    step = 2 if kind == "cascade" else 1
    for n in range(step, max(int(max_order), step) + 1, step):
        approx = approximation(c.tau, n, kind=kind)
        row = delay_error(c, approx, omega=omega, recording_t=recording_t, recording_u=recording_u)
        rows.append(row)
        if row.step_rms_rel <= target:
            return DelayChoice(approximation=approx, row=row, table=tuple(rows), target=target,
                               reason=f"lowest order with RMS step error <= {target:g} of the peak "
                                      f"({row.step_rms_rel:.3g})")
    best = min(rows, key=lambda r: r.step_rms_rel)
    return DelayChoice(approximation=approximation(c.tau, best.order, kind=kind), row=best,
                       table=tuple(rows), target=target,
                       reason=f"no order up to {max_order} meets {target:g}; best is order "
                              f"{best.order} ({best.step_rms_rel:.3g})")
