"""Stability of a pilot-vehicle loop with the pilot's delay exact in the frequency domain.

The loop: the pilot ``F(s) = (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s)`` drives the
vehicle through the yoke, and the vehicle returns the pilot's input,
``u = P(s) yoke`` with ``P(s) = c^T (sI - A)^-1 b + d`` (a linear plant, e.g.
JSBSim's linearization with the inner attitude loop closed).  With the loop
transfer ``L(s) = -F(s) P(s)`` the closed loop is ``1 + L(s) = 0``.

Method (no rational approximation of the delay anywhere):

* **Stability** by the argument principle on the line ``Re s = -sigma``
  (``sigma = 1e-6`` 1/s, so a mode at the origin such as the altitude
  integrator counts as open-loop unstable rather than sitting on the contour):
  the number of closed-loop characteristic roots right of the line is
  ``Z = P + N``, with ``P`` the eigenvalues of ``A`` right of the line and ``N``
  the clockwise windings of ``1 + L`` around 0, counted on an adaptively refined
  frequency grid (every step of the phase below 0.3 rad).  Because the count uses
  the eigenvalues of ``A`` itself, modes hidden from ``L`` are counted too.
* **Margins** on the imaginary axis: phase crossovers ``Im L(j w) = 0,
  Re L < 0``, ``w = 0`` included (gain margin ``-1/Re L``, the factor on K at which a root reaches the
  axis) and gain crossovers ``|L(j w)| = 1`` (phase margin, and delay margin
  ``PM/w``: the extra delay that brings the root to the axis; the delay does not
  change ``|L|``, so this is exact).
* **Critical gain**: the stable range of the gain factor, from the sorted
  phase-crossover gains, each interval checked by the winding count.
* **Critical delay**: ``tau + min(delay margins)``, checked by the count just
  above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from .._validate import frozen_array
from ..errors import ConvergenceError, DataError, ParameterError
from ..model import PilotCoeffs, PilotParams, StructureModel, as_structure_model

__all__ = ["MAX_DELAY_S", "AnyPilot", "LinearPlant", "LoopAnalysis", "analyze_loop", "check_analysable",
           "closed_loop_unstable_count"]

#: A pilot of any structure: the paper's forms or a :class:`~pilotmodel.model.StructureModel`.
AnyPilot = Union[PilotParams, PilotCoeffs, StructureModel]

#: The stability contour is Re s = -SIGMA (1/s).
SIGMA = 1e-6
_W_MIN, _W_MAX = 1e-8, 1e4

#: The pilots the analysis is built for, and answers in bounded time: a pilot delay up to
#: MAX_DELAY_S (the winding count must follow the delay's phase, tau omega, at 0.3 rad a step:
#: 1e6 s would need 1e7 points a decade; 10 s took 18 s with JSBSim's c172p on a busy 2-core
#: machine, and a human pilot's delay is under a second), pilot poles and zero between
#: 1/MAX_TIME_CONSTANT_S and 1/MIN_TIME_CONSTANT_S rad/s, and a gain |K| in [MIN_GAIN, MAX_GAIN].
MAX_DELAY_S = 10.0
MIN_TIME_CONSTANT_S, MAX_TIME_CONSTANT_S = 1e-6, 1e6
MIN_GAIN, MAX_GAIN = 1e-9, 1e9


@dataclass(frozen=True, kw_only=True, slots=True)
class LinearPlant:
    """A single-input single-output plant ``P(s) = c^T (sI - A)^-1 b + d``.

    In the pilot loop: input the yoke, output the pilot's input ``u``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    b, c : ndarray, shape (n,)
    d : float
    state_names : tuple of str
    """

    A: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: float = 0.0
    state_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        A = frozen_array("A", self.A, ndim=2)
        n = A.shape[0]
        if A.shape != (n, n):
            raise DataError(f"A must be square, got shape {A.shape}")
        b = frozen_array("b", self.b)
        c = frozen_array("c", self.c)
        if b.shape != (n,) or c.shape != (n,):
            raise DataError(f"b and c must have {n} entries, got {b.shape} and {c.shape}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "d", float(self.d))

    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of A, 1/s."""
        return np.asarray(np.linalg.eigvals(self.A), dtype=np.complex128)

    def freqresp(self, s: ArrayLike) -> NDArray[np.complex128]:
        """``P(s)`` at complex ``s`` (any shape)."""
        ss = np.asarray(s, dtype=np.complex128)
        flat = ss.ravel()
        n = self.A.shape[0]
        m = flat[:, None, None] * np.eye(n)[None] - self.A[None]
        rhs = np.broadcast_to(self.b.astype(np.complex128), (flat.size, n))[..., None]
        x = np.linalg.solve(m, rhs)[..., 0]
        return np.asarray((x @ self.c + self.d).reshape(ss.shape), dtype=np.complex128)


@dataclass(frozen=True, kw_only=True, slots=True)
class LoopAnalysis:
    """Stability margins of the pilot loop (see the module notes for the method).

    Attributes
    ----------
    stable : bool
        True when no closed-loop root lies right of ``Re s = -1e-6``.
    unstable_roots : int
        How many closed-loop roots lie right of that line.
    gain_margin : float or None
        Factor on the pilot's gain at which the loop becomes unstable (upper end
        of the stable gain range); None when unstable or when no gain destabilizes.
    lower_gain_margin : float or None
        Factor below which the loop is unstable (conditionally stable loops); None if none.
    phase_crossover_rad_s : float or None
        Frequency of the gain-margin crossing, rad/s.
    phase_margin_deg : float or None
        Smallest phase margin over the gain crossovers, deg.
    gain_crossover_rad_s : float or None
        Its frequency, rad/s.
    delay_margin_s : float or None
        Extra transport delay that makes the loop unstable, s.
    critical_frequency_rad_s : float or None
        Frequency of the oscillation at the critical delay, rad/s.
    stable_gain_range : tuple of float or None
        ``(low, high)`` factors on the gain between which the loop is stable
        (``high`` may be ``inf``): the range holding the nominal gain, or when the
        loop is unstable, the stable range nearest to it; None when no gain is stable.
    crossovers : tuple of (float, float)
        Every phase crossover found: ``(omega rad/s, gain factor)``.
    """

    stable: bool
    unstable_roots: int
    gain_margin: float | None
    lower_gain_margin: float | None
    phase_crossover_rad_s: float | None
    phase_margin_deg: float | None
    gain_crossover_rad_s: float | None
    delay_margin_s: float | None
    critical_frequency_rad_s: float | None
    stable_gain_range: tuple[float, float] | None
    crossovers: tuple[tuple[float, float], ...]


def check_analysable(pilot: AnyPilot, *, extra_delay: float = 0.0) -> None:
    """Refuse a pilot outside the range the loop analysis answers for in bounded time.

    Raises ParameterError naming the parameter, the bound and the value: a delay (with
    ``extra_delay``) above :data:`MAX_DELAY_S`, a pole or zero whose time constant lies outside
    [:data:`MIN_TIME_CONSTANT_S`, :data:`MAX_TIME_CONSTANT_S`], a gain K = 0 (no loop: the margins
    are the aircraft's alone) or |K| outside [:data:`MIN_GAIN`, :data:`MAX_GAIN`].

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> check_analysable(PilotParams(K=1.0, T1=1.0, T2=0.2, T3=0.5, tau=1e6))
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: tau = 1e+06 s: the loop analysis handles delays up to 10 s
    """
    lo, hi = 1.0 / MAX_TIME_CONSTANT_S, 1.0 / MIN_TIME_CONSTANT_S
    if hasattr(pilot, "to_coeffs"):    # the paper's forms: poles and zero from A1..A4 (exact at 1e300 s)
        c = pilot.to_coeffs()
        tau, no_gain, integrator = c.tau + extra_delay, c.A4 == 0.0, c.A2 == 0.0
        poles = list(c.poles())
        zeros = [c.A4 / c.A3] if c.A3 != 0.0 else []
    else:                              # any other structure: the roots of num and den
        sm = as_structure_model(pilot)
        num, den = sm.num, sm.den
        tau, no_gain, integrator = sm.tau + extra_delay, num[-1] == 0.0, den[-1] == 0.0
        poles, zeros = list(np.roots(den)), list(np.roots(num))
    if not tau <= MAX_DELAY_S:
        raise ParameterError(f"tau = {tau:.6g} s: the loop analysis handles delays up to {MAX_DELAY_S:g} s")
    if no_gain:
        raise ParameterError("K = 0: the pilot closes no loop (the margins would be the aircraft's "
                             "alone); stability needs a pilot gain K != 0")
    if integrator:
        raise ParameterError(f"the pilot's pole at 0 rad/s (an integrator): the loop analysis handles time "
                             f"constants from {MIN_TIME_CONSTANT_S:g} s to {MAX_TIME_CONSTANT_S:g} s")
    k = pilot.dc_gain
    if not MIN_GAIN <= abs(k) <= MAX_GAIN:
        raise ParameterError(f"K = {k:.6g}: the loop analysis handles pilot gains with "
                             f"{MIN_GAIN:g} <= |K| <= {MAX_GAIN:g}")
    corners = [("pole", abs(complex(p))) for p in poles] + [("zero", abs(complex(z))) for z in zeros]
    for what, w in corners:
        if not lo <= w <= hi:
            raise ParameterError(
                f"the pilot's {what} at {w:.6g} rad/s (time constant {1.0 / w if w else math.inf:.6g} s): "
                f"the loop analysis handles time constants from {MIN_TIME_CONSTANT_S:g} s to "
                f"{MAX_TIME_CONSTANT_S:g} s")


def _loop(pilot: AnyPilot, plant: LinearPlant, s: NDArray[np.complexfloating[Any, Any]],
          *, gain: float = 1.0, extra_delay: float = 0.0) -> NDArray[np.complex128]:
    # extreme loop settings may overflow: the callers check for non-finite values and say so
    with np.errstate(over="ignore", invalid="ignore", under="ignore", divide="ignore"):
        if hasattr(pilot, "to_coeffs"):        # the paper's forms, as the loop analysis always wrote them
            c = pilot.to_coeffs()
            f = (c.A3 * s + c.A4) / (s * s + c.A1 * s + c.A2) * np.exp(-s * (c.tau + extra_delay))
        else:                                  # any other structure: num/den e^(-tau s)
            sm = as_structure_model(pilot)
            f = np.polyval(sm.num, s) / np.polyval(sm.den, s) * np.exp(-s * (sm.tau + extra_delay))
        return np.asarray(-gain * f * plant.freqresp(s), dtype=np.complex128)


def closed_loop_unstable_count(pilot: AnyPilot, plant: LinearPlant, *, gain: float = 1.0,
                               extra_delay: float = 0.0) -> int:
    """Closed-loop roots right of ``Re s = -1e-6`` (argument principle, exact delay).

    Parameters
    ----------
    pilot : PilotParams, PilotCoeffs or StructureModel (any structure)
    plant : LinearPlant
        From the yoke to the pilot's input.
    gain : float
        Factor on the pilot's gain (> 0).
    extra_delay : float
        Added transport delay, s.

    Returns
    -------
    int

    Raises
    ------
    ConvergenceError
        When the winding count does not settle on a whole number (a root on the
        contour, or a grid that cannot be refined enough).
    """
    check_analysable(pilot)
    p_open = int(np.count_nonzero(plant.poles().real > -SIGMA))
    p_open += int(np.count_nonzero(as_structure_model(pilot).poles().real > -SIGMA))
    w = np.concatenate(([0.0], np.geomspace(_W_MIN, _W_MAX, 3000)))

    def f(om: NDArray[np.float64]) -> NDArray[np.complex128]:
        return 1.0 + _loop(pilot, plant, -SIGMA + 1j * om, gain=gain, extra_delay=extra_delay)

    vals = f(w)
    if not np.all(np.isfinite(vals)):
        raise ConvergenceError(_NOT_FINITE)
    for _ in range(40):
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            step = np.angle(vals[1:] / vals[:-1])
        bad = np.flatnonzero(np.abs(step) > 0.3)
        if bad.size == 0:
            break
        mid = 0.5 * (w[bad] + w[bad + 1])
        w = np.insert(w, bad + 1, mid)
        vals = np.insert(vals, bad + 1, f(mid))
        if w.size > 2_000_000:
            break
    if not np.all(np.isfinite(vals)):
        raise ConvergenceError(_NOT_FINITE)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        step = np.angle(vals[1:] / vals[:-1])
    if np.any(np.abs(step) > 0.3) or np.any(vals == 0):
        raise ConvergenceError("stability count: 1 + L(s) passes through 0 on the contour "
                               "(a closed-loop root on the stability boundary)")
    # beyond w_max, f -> 1 (L is strictly proper): that last stretch adds -arg f(w_max); by the
    # real-coefficient symmetry the negative half of the line adds as much again (hence / pi).
    total = float(np.sum(step)) - float(np.angle(vals[-1]))
    z = p_open - total / math.pi
    zi = round(z)
    if abs(z - zi) > 0.05:
        raise ConvergenceError(f"stability count did not settle on a whole number of roots (got {z:.3f})")
    return int(zi)


_NOT_FINITE = ("stability: the loop transfer 1 + L(s) is not finite on the frequency grid (a loop "
               "setting or the plant overflows the float range)")


def _roots(fun: object, grid: NDArray[np.float64]) -> list[float]:
    g = np.asarray(fun(grid))  # type: ignore[operator]
    if np.any(np.isnan(g)) or np.any(np.isposinf(g)):
        raise ConvergenceError(_NOT_FINITE)
    out: list[float] = []
    idx = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
    for i in idx:
        try:
            out.append(float(brentq(fun, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-12)))  # type: ignore[arg-type]
        except ValueError:  # pragma: no cover - sign change vanished under refinement
            continue
    return out


def analyze_loop(pilot: AnyPilot, plant: LinearPlant, *, w_min: float = 1e-4,
                 w_max: float = 100.0) -> LoopAnalysis:
    """Margins, stable gain range and critical delay of the loop ``1 + L = 0``.

    Parameters
    ----------
    pilot : PilotParams, PilotCoeffs or StructureModel (any structure)
        The pilot, its delay exact.
    plant : LinearPlant
        From the yoke to the pilot's input.
    w_min, w_max : float
        Frequency band searched for crossovers, rad/s.

    Returns
    -------
    LoopAnalysis

    Examples
    --------
    A pilot on a pure integrator ``u = -(1/s) yoke``:

    >>> from pilotmodel.model import PilotParams
    >>> plant = LinearPlant(A=[[0.0]], b=[1.0], c=[-1.0])
    >>> a = analyze_loop(PilotParams(K=1.0, T1=0.5, T2=0.1, T3=0.2, tau=0.3), plant)
    >>> a.stable, round(a.gain_margin, 3), round(a.phase_crossover_rad_s, 3)
    (True, 4.467, 2.843)
    >>> round(a.phase_margin_deg, 2), round(a.delay_margin_s, 4)
    (54.66, 1.0371)
    """
    check_analysable(pilot)
    grid = np.geomspace(w_min, w_max, 20000)

    def im_l(w: NDArray[np.float64] | float) -> NDArray[np.float64] | float:
        return np.imag(_loop(pilot, plant, 1j * np.asarray(w, dtype=np.float64)))

    def mag_l(w: NDArray[np.float64] | float) -> NDArray[np.float64] | float:
        # log|L| (|L| = 0 where the plant has a zero on the axis: -inf, a sign like any other)
        with np.errstate(divide="ignore"):
            return np.log(np.abs(_loop(pilot, plant, 1j * np.asarray(w, dtype=np.float64))))

    cross: list[tuple[float, float]] = []
    for w in _roots(im_l, grid):
        re = float(np.real(_loop(pilot, plant, np.array([1j * w]))[0]))
        if re < 0.0:
            cross.append((w, -1.0 / re))
    # a real root crossing at s = 0 (open-loop unstable real modes): L(0) real and negative
    try:
        l0 = complex(_loop(pilot, plant, np.array([0j]))[0])
    except np.linalg.LinAlgError:       # a pole at the origin: L(0) is infinite
        l0 = complex(math.nan)
    if math.isfinite(l0.real) and l0.real < 0.0:
        cross.append((0.0, -1.0 / l0.real))
    cross.sort(key=lambda x: x[1])
    z_nom = closed_loop_unstable_count(pilot, plant)
    stable = z_nom == 0

    gains = sorted({k for _, k in cross})
    # Stability can change only where a root crosses the axis, i.e. at these gains.  Probe the
    # intervals between them (lazily, walking out from the nominal gain when it is stable) and
    # merge neighbours that are both stable (a tangential touch is no change).
    bounds = [0.0, *gains, math.inf]
    n_iv = len(bounds) - 1
    memo: dict[int, bool] = {}

    def iv_stable(i: int) -> bool:
        if i not in memo:
            lo_b, hi_b = bounds[i], bounds[i + 1]
            if lo_b < 1.0 < hi_b and stable:
                memo[i] = True          # the nominal count (when unstable, 1 may sit on a boundary)
            else:
                probe = (hi_b / 2.0 if lo_b == 0.0 else
                         (2.0 * lo_b if math.isinf(hi_b) else math.sqrt(lo_b * hi_b)))
                memo[i] = closed_loop_unstable_count(pilot, plant, gain=probe) == 0
        return memo[i]

    home = next(i for i in range(n_iv) if bounds[i] <= 1.0 < bounds[i + 1])
    stable_ivs: list[list[float]] = []
    if stable:
        lo_i = hi_i = home
        while hi_i + 1 < n_iv and iv_stable(hi_i + 1):
            hi_i += 1
        while lo_i > 0 and iv_stable(lo_i - 1):
            lo_i -= 1
        stable_ivs.append([bounds[lo_i], bounds[hi_i + 1]])
    else:
        for i in range(n_iv):
            if iv_stable(i):
                if stable_ivs and stable_ivs[-1][1] == bounds[i]:
                    stable_ivs[-1][1] = bounds[i + 1]
                else:
                    stable_ivs.append([bounds[i], bounds[i + 1]])
    gain_margin = lower = w_pc = None
    rng: tuple[float, float] | None = None
    if stable_ivs:
        best = min(stable_ivs, key=lambda iv: 0.0 if iv[0] <= 1.0 <= iv[1] else
                   min(abs(math.log(iv[1])) if iv[1] > 0 else math.inf,
                       abs(math.log(iv[0])) if iv[0] > 0 else math.inf))
        rng = (best[0], best[1])
    if stable and rng is not None:
        if math.isfinite(rng[1]):
            gain_margin = rng[1]
            w_pc = next(w for w, k in cross if k == rng[1])
        lower = rng[0] if rng[0] > 0.0 else None

    pm = wgc = dm = wc = None
    for w in _roots(mag_l, grid):
        ang = float(np.angle(_loop(pilot, plant, np.array([1j * w]))[0]))
        margin = (ang + math.pi) % (2.0 * math.pi)     # in [0, 2 pi): extra lag that reaches -180°
        signed = margin if margin <= math.pi else margin - 2.0 * math.pi
        if pm is None or abs(signed) < abs(math.radians(pm)):
            pm, wgc = math.degrees(signed), w
        delay = margin / w
        if dm is None or delay < dm:
            dm, wc = delay, w
    if stable and dm is not None and closed_loop_unstable_count(
            pilot, plant, extra_delay=dm * 1.01 + 1e-6) == 0:
        raise ConvergenceError(f"delay margin check: the loop is still stable with {dm * 1.01:.6g} s "
                               "more delay than the margin found")
    if not stable:
        dm = wc = None
    return LoopAnalysis(stable=stable, unstable_roots=z_nom, gain_margin=gain_margin, lower_gain_margin=lower,
                        phase_crossover_rad_s=w_pc, phase_margin_deg=pm, gain_crossover_rad_s=wgc,
                        delay_margin_s=dm, critical_frequency_rad_s=wc, stable_gain_range=rng,
                        crossovers=tuple(cross))
