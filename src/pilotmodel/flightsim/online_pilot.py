"""The pilot model stepped online, sample by sample, inside a closed loop.

:class:`OnlinePilot` advances ``F(s) = (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s)``
one sample at a time with no approximation beyond floating point:

* **Exact discretization of the rational part.**  The input is read
  piecewise-linearly between samples (first-order hold, the same reading as
  :func:`pilotmodel.simulate` and the identification fitter), and the state of
  the controllable-canonical realization ``A = [[0, 1], [-A2, -A1]]``,
  ``B = [0, 1]^T``, ``C = [A4, A3]`` is propagated with the matrix exponential of
  the augmented matrix ``[[A, B, 0], [0, 0, 1], [0, 0, 0]]`` — the blocks of the project's
  one discretization, :func:`pilotmodel.simulation.discretize.hold_blocks`, and its
  whole-sample rule for the delay, :func:`~pilotmodel.simulation.discretize.split_delay`.
* **Exact fractional delay.**  Write ``tau = (M - g) h`` with ``M = ceil(tau/h)``
  and ``0 <= g < 1``.  The output at ``t_k`` is the undelayed output at
  ``t_k - tau = t_(k-M) + g h``, computed exactly from the stored state at
  ``t_(k-M)`` and the two input samples around it with a second, sub-step
  propagator of length ``g h``.  No rounding of the delay to whole samples,
  no Thiran or Padé approximation.

Because every sample of the output needs input only up to ``t_k - tau``, the
scheme is causal for any ``tau >= 0``: the output at ``t_k`` is available as
soon as the input sample ``u_k`` has been measured (and, when ``tau > h``,
even one sample earlier, which :meth:`OnlinePilot.next_output` exposes so the
yoke can be interpolated between samples).

The pilot starts at rest with zero input before the first sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from .._validate import check_nonnegative, check_positive
from ..errors import DataError, ParameterError
from ..model import PilotModel
from ..simulation.discretize import hold_blocks, split_delay

__all__ = ["OnlinePilot", "colored_noise"]

@dataclass(frozen=True, kw_only=True, slots=True)
class _Propagator:
    """x(t0 + s) = Phi x0 + G1 u0 + G2 slope for an input u0 + slope (t - t0).

    The blocks are the project's one exact discretization
    (:func:`pilotmodel.simulation.discretize.hold_blocks`), unpacked into floats: its ``G1``
    multiplies the input's change over the step, ``slope s``, hence ``G2 = G1 s``.
    """

    phi: tuple[float, float, float, float]
    g1: tuple[float, float]
    g2: tuple[float, float]

    @classmethod
    def build(cls, a1: float, a2: float, s: float) -> _Propagator:
        b = hold_blocks([[0.0, 1.0], [-a2, -a1]], [[0.0], [1.0]], s)   # B = [0, 1]^T
        e, g0, g1 = b.Phi, b.G0[:, 0], b.G1[:, 0] * s
        return cls(phi=(float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1])),
                   g1=(float(g0[0]), float(g0[1])), g2=(float(g1[0]), float(g1[1])))


class OnlinePilot:
    """The pilot model advanced one sample at a time (exact, see the module notes).

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
        The pilot.  Complex poles are allowed (coefficient form).
    dt : float
        Sampling step, s.
    n_samples : int
        How many samples will be pushed (the history is preallocated).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams, step_response
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> pilot = OnlinePilot(p, dt=0.02, n_samples=1000)
    >>> y = [pilot.push(0.0 if k == 0 else 1.0) for k in range(1000)]
    >>> y[33], y[34] > 0.0          # nothing before tau = 33.33 samples
    (0.0, True)
    >>> round(y[-1], 6)             # the DC gain K after 20 s
    0.7333
    """

    __slots__ = ("_c", "_dt", "_full", "_g", "_k", "_m", "_n", "_sub", "_u", "_x1", "_x2")

    def __init__(self, model: PilotModel, *, dt: float, n_samples: int) -> None:
        h = check_positive("dt", dt)
        if int(n_samples) < 1:
            raise ParameterError(f"n_samples must be >= 1, got {n_samples!r}")
        c = model.to_coeffs()
        tau = check_nonnegative("tau", c.tau)
        # tau = whole h + eps (the one rule for whole samples): M = whole (+1 with a fraction),
        # and the sub-step g h = h - eps reaches t_(k-M) + g h = t_k - tau.
        split = split_delay(tau, h)
        m = split.shift
        g = split.theta / h if split.fractional else 0.0
        self._dt = h
        self._m = int(m)
        self._g = float(g)
        self._c = (c.A4, c.A3)
        self._full = _Propagator.build(c.A1, c.A2, h)
        self._sub = _Propagator.build(c.A1, c.A2, g * h) if g > 0.0 else None
        self._n = int(n_samples)
        # plain lists: scalar access is several times faster than numpy indexing here
        self._x1 = [0.0] * self._n
        self._x2 = [0.0] * self._n
        self._u = [0.0] * self._n
        self._k = -1

    @property
    def delay_samples(self) -> int:
        """M = ceil(tau/dt): the whole-sample part of the delay line."""
        return self._m

    @property
    def delay_fraction(self) -> float:
        """g = M - tau/dt in [0, 1): the sub-step handled by the exact propagator."""
        return self._g

    @property
    def n_pushed(self) -> int:
        """How many input samples have been pushed."""
        return self._k + 1

    def push(self, u: float) -> float:
        """Take the input sample at the next time step; return the output there.

        Parameters
        ----------
        u : float
            The input at ``t_k = k dt`` (k counts the calls from 0).

        Returns
        -------
        float
            The exact output ``y(t_k)`` for the input read piecewise-linearly.
        """
        k = self._k + 1
        if k >= self._n:
            raise DataError(f"OnlinePilot holds {self._n} samples; sample {k} is one too many")
        uk = float(u)
        if not math.isfinite(uk):
            raise DataError(f"pilot input must be finite, got {uk!r} at sample {k}")
        self._u[k] = uk
        if k > 0:
            p = self._full
            x1, x2 = self._x1[k - 1], self._x2[k - 1]
            u0 = self._u[k - 1]
            slope = (uk - u0) / self._dt
            self._x1[k] = p.phi[0] * x1 + p.phi[1] * x2 + p.g1[0] * u0 + p.g2[0] * slope
            self._x2[k] = p.phi[2] * x1 + p.phi[3] * x2 + p.g1[1] * u0 + p.g2[1] * slope
        self._k = k
        return self._output(k)

    def next_output(self) -> float | None:
        """The output one step ahead, ``y(t_(k+1))``, when it is already determined.

        It is when ``tau >= dt`` (with a fractional part, ``tau > dt``): the output
        at ``t_(k+1)`` then needs input only up to ``t_k``.  Returns None otherwise.
        """
        k = self._k + 1
        j = k - self._m
        if j < 0:
            return 0.0
        need = j if self._g == 0.0 else j + 1
        if need > self._k:
            return None
        return self._output(k)

    def _output(self, k: int) -> float:
        j = k - self._m
        if j < 0:
            return 0.0                      # t_k - tau < t_0: at rest, zero input before t_0
        c0, c1 = self._c
        x1, x2 = self._x1[j], self._x2[j]
        p = self._sub
        if p is None:
            return c0 * x1 + c1 * x2
        u0 = self._u[j]
        slope = (self._u[j + 1] - u0) / self._dt
        z1 = p.phi[0] * x1 + p.phi[1] * x2 + p.g1[0] * u0 + p.g2[0] * slope
        z2 = p.phi[2] * x1 + p.phi[3] * x2 + p.g1[1] * u0 + p.g2[1] * slope
        return c0 * z1 + c1 * z2


def colored_noise(rng: np.random.Generator, n: int, *, std: float, dt: float,
                  cutoff_hz: float | None) -> NDArray[np.float64]:
    """Stationary first-order low-pass (Ornstein-Uhlenbeck) noise, sampled exactly.

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of randomness (seeded by the caller).
    n : int
        Number of samples.
    std : float
        Standard deviation of the stationary process (>= 0).
    dt : float
        Sampling step, s.
    cutoff_hz : float or None
        Corner frequency of the filter ``1/(s/(2 pi f_c) + 1)``, Hz; None gives
        white noise at the sampling rate.

    Notes
    -----
    The exact discretization of the filtered white noise is the AR(1) process
    ``n_k = a n_(k-1) + sqrt(1 - a^2) std e_k`` with ``a = exp(-2 pi f_c dt)``
    and ``e_k`` standard normal; ``n_0`` is drawn from the stationary law, so the
    process has the same variance ``std^2`` at every sample.

    Examples
    --------
    >>> x = colored_noise(np.random.default_rng(0), 200_000, std=0.5, dt=0.02, cutoff_hz=1.0)
    >>> bool(abs(x.std() - 0.5) < 0.01)
    True
    """
    s = check_nonnegative("std", std)
    h = check_positive("dt", dt)
    e = rng.standard_normal(int(n))
    if s == 0.0:
        return np.zeros(int(n))
    if cutoff_hz is None:
        return s * e
    fc = check_positive("cutoff_hz", cutoff_hz)
    a = math.exp(-2.0 * math.pi * fc * h)
    b = math.sqrt(1.0 - a * a)
    x = np.empty(int(n))
    if x.size:
        x[0] = s * e[0]
        x[1:] = lfilter([b * s], [1.0, -a], e[1:], zi=[a * x[0]])[0]
    return x
