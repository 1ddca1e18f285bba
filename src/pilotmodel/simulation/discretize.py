"""The exact discretization blocks: the one owner of the toolkit's sampled-data formulas.

Every exact simulator of the toolkit — :func:`~pilotmodel.simulation.simulate`, the state
stepper of :mod:`~pilotmodel.simulation.statespace`, the series simulation of rational
factors (delay tables, circuit verification, Monte Carlo), the fitter's kernels, the online
pilot of the closed-loop flight tests and the digital export — builds on these few blocks:

:func:`hold_blocks`
    ``Phi, G0, G1`` over a step h from the augmented matrix exponential
    ``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])``: ``x(t0 + h) = Phi x0 + G0 u0 + G1 (u1 - u0)``
    for an input rising linearly from ``u0`` to ``u1`` over the step (Van Loan, IEEE TAC 23(3), 1978).
:func:`step_matrices`
    the one-sample recursion ``x_{k+1} = Phi x_k + Ga u_k + Gb u_{k+1}`` for a
    first-order hold (``hold="linear"``) or a zero-order hold (``hold="zero"``, ``Gb = 0``).
:func:`discretize`
    the same recursion as a standard causal system ``xi_{k+1} = Phi xi_k + G u_k``,
    ``y_k = C xi_k + D u_k`` with ``xi_k = x_k - Gb u_k`` (what ``lfilter`` and generated code run).
:func:`split_delay` and :func:`delayed_readout`
    the exact fractional delay: ``tau = d dt + eps``; for ``eps > 0`` the undelayed output is
    read at ``t_j + theta`` (``theta = dt - eps``) by one partial step from each state,
    ``y0(t_j + theta) = Cw x_j + g0 u_j + g1 u_{j+1}``, and shifted by ``d + 1`` samples.
:func:`initial_state`
    the exact initial state: zero (``"rest"``) or the steady state ``-A^-1 B u0`` (``"steady"``).
:func:`tf2ss`
    the controllable canonical realization of one proper num/den.
:func:`step_states`
    the state sequence of the recursion (for high orders, where a polynomial filter loses
    accuracy), advanced in blocks of samples with matrix products instead of a Python loop
    over samples.

All functions take continuous-time matrices ``A`` (n x n), ``B`` (n x m) and are exact to
rounding for the stated reading of the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg

from ..errors import ParameterError

__all__ = [
    "MAX_STEP_NORM",
    "WHOLE_SAMPLE_RTOL",
    "Blocks",
    "DelaySplit",
    "DelayedReadout",
    "DiscreteSystem",
    "Hold",
    "Initial",
    "StepMatrices",
    "check_hold",
    "check_initial",
    "delayed_readout",
    "discretize",
    "hold_blocks",
    "initial_state",
    "lag_blocks",
    "split_delay",
    "step_matrices",
    "step_states",
    "tf2ss",
]

Hold = Literal["linear", "zero"]
Initial = Literal["rest", "steady"]

#: Relative tolerance (of dt) under which a delay is a whole number of samples.
WHOLE_SAMPLE_RTOL = 1e-9

#: Largest ``h * ||[A B]||`` (infinity norm) :func:`hold_blocks` accepts.  Tested exact to
#: rounding up to 1e30 on the pilot model; the matrix exponential overflows near 1e50.  For a
#: pilot model (poles of a few rad/s) the bound is a step of ~1e19 s: it refuses nonsense only.
MAX_STEP_NORM = 1e20


def check_hold(hold: str) -> None:
    """Refuse a hold other than ``"linear"`` or ``"zero"`` (ParameterError)."""
    if hold not in ("linear", "zero"):
        raise ParameterError(f"hold must be 'linear' or 'zero', got {hold!r}")


def check_initial(initial: str) -> None:
    """Refuse an initial condition other than ``"rest"`` or ``"steady"`` (ParameterError)."""
    if initial not in ("rest", "steady"):
        raise ParameterError(f"initial must be 'rest' or 'steady', got {initial!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class Blocks:
    """Blocks of the augmented matrix exponential for one step length h.

    Attributes
    ----------
    Phi : ndarray, (n, n)
        State transition ``e^(A h)``.
    G0 : ndarray, (n, m)
        Response to a constant unit input over the step, ``∫_0^h e^(A s) ds B``.
    G1 : ndarray, (n, m)
        Response to a unit ramp rising from 0 to 1 over the step.
    """

    Phi: NDArray[np.float64]
    G0: NDArray[np.float64]
    G1: NDArray[np.float64]


def hold_blocks(A: ArrayLike, B: ArrayLike, h: float) -> Blocks:
    """``Phi``, ``G0`` and ``G1`` over a step ``h`` (any number of inputs ``B.shape[1]``).

    Refuses (ParameterError) a step with ``h ||[A B]|| > MAX_STEP_NORM``.

    Examples
    --------
    >>> b = hold_blocks([[-1.0]], [[1.0]], 0.5)        # 1/(s + 1)
    >>> bool(np.isclose(b.Phi[0, 0], np.exp(-0.5)) and np.isclose(b.G0[0, 0], 1 - np.exp(-0.5)))
    True
    >>> bool(np.isclose(b.G1[0, 0], 1 - (1 - np.exp(-0.5)) / 0.5))  # unit ramp over the step
    True
    """
    Am = np.atleast_2d(np.asarray(A, dtype=np.float64))
    Bm = np.asarray(B, dtype=np.float64)
    n = Am.shape[0] if Am.size else 0
    Bm = Bm.reshape(n, -1) if n else Bm.reshape(0, max(Bm.shape[-1] if Bm.ndim else 1, 1))
    m = Bm.shape[1]
    M = np.zeros((n + 2 * m, n + 2 * m))
    with np.errstate(over="ignore", invalid="ignore"):
        M[:n, :n] = Am.reshape(n, n) * h
        M[:n, n:n + m] = Bm * h
    M[n:n + m, n + m:] = np.eye(m)
    size = float(np.max(np.abs(M[:n]).sum(axis=1))) if n else 0.0  # the step's ‖[A B]‖ h (inf-norm)
    if not size <= MAX_STEP_NORM:
        raise ParameterError(
            f"time step {h:g} s is too long for an exact discretization of this system: the rule is "
            f"step x ||[A B]|| <= {MAX_STEP_NORM:g} (the matrix exponential overflows beyond), "
            f"got {size:.3g}")
    if n == 1 and m == 1:
        return _scalar_blocks(float(M[0, 0]), float(M[0, 1]))
    E = linalg.expm(M)
    return Blocks(Phi=E[:n, :n], G0=E[:n, n:n + m], G1=E[:n, n + m:])


def _scalar_gains(z: float) -> tuple[float, float]:
    """``(e^z - 1)/z`` and ``(e^z - 1 - z)/z^2``, with their series near ``z = 0`` (where the closed
    forms cancel): the scalar case of the augmented exponential."""
    if abs(z) < 1e-2:  # Taylor series to z^5: relative error below 3e-15
        g0 = 1.0 + z * (1 / 2 + z * (1 / 6 + z * (1 / 24 + z * (1 / 120 + z / 720))))
        g1 = 1 / 2 + z * (1 / 6 + z * (1 / 24 + z * (1 / 120 + z * (1 / 720 + z / 5040))))
    else:
        em1 = math.expm1(z)
        g0 = em1 / z
        g1 = (em1 - z) / (z * z)
    return g0, g1


def _scalar_blocks(z: float, bh: float) -> Blocks:
    """The blocks of ``x' = a x + b u`` in closed form, with ``z = a h`` and ``bh = b h``.

    ``Phi = e^z``, ``G0 = bh (e^z - 1)/z``, ``G1 = bh (e^z - 1 - z)/z^2``.  The fits call this for
    every first-order lag they try, where it is ~100x cheaper than a 3x3 ``expm``.
    """
    g0, g1 = _scalar_gains(z)
    return Blocks(Phi=np.array([[math.exp(z)]]), G0=np.array([[bh * g0]]), G1=np.array([[bh * g1]]))


def lag_blocks(T: float, h: float) -> tuple[float, float, float]:
    """``(Phi, G0, G1)`` of the lag ``1/(T s + 1)`` over a step ``h``, as plain floats.

    The same numbers as :func:`hold_blocks` of ``x' = (u - x)/T`` (its closed form, without the
    arrays), for code that steps many lags one at a time.

    Examples
    --------
    >>> phi, g0, g1 = lag_blocks(2.0, 0.5)
    >>> b = hold_blocks([[-0.5]], [[0.5]], 0.5)
    >>> bool(np.allclose([phi, g0, g1], [b.Phi[0, 0], b.G0[0, 0], b.G1[0, 0]], rtol=1e-15))
    True
    """
    z = -h / T
    g0, g1 = _scalar_gains(z)
    return math.exp(z), -z * g0, -z * g1


@dataclass(frozen=True, kw_only=True, slots=True)
class StepMatrices:
    """One sample of the exact recursion ``x_{k+1} = Phi x_k + Ga u_k + Gb u_{k+1}``.

    For ``hold="zero"`` ``Gb`` is zero (``Ga = G0``); for ``hold="linear"``
    ``Ga = G0 - G1`` and ``Gb = G1``.
    """

    Phi: NDArray[np.float64]
    Ga: NDArray[np.float64]
    Gb: NDArray[np.float64]


def step_matrices(A: ArrayLike, B: ArrayLike, dt: float, *, hold: Hold = "linear") -> StepMatrices:
    """The one-sample recursion of ``x' = A x + B u`` for the chosen reading of the samples.

    Examples
    --------
    >>> s = step_matrices([[-1.0]], [[1.0]], 0.1, hold="zero")
    >>> bool(np.isclose(s.Ga[0, 0], 1 - np.exp(-0.1))), float(s.Gb[0, 0])
    (True, 0.0)
    """
    check_hold(hold)
    bl = hold_blocks(A, B, dt)
    if hold == "linear":
        return StepMatrices(Phi=bl.Phi, Ga=bl.G0 - bl.G1, Gb=bl.G1)
    return StepMatrices(Phi=bl.Phi, Ga=bl.G0, Gb=np.zeros_like(bl.G0))


@dataclass(frozen=True, kw_only=True, slots=True)
class DiscreteSystem:
    """The exact sampled system in standard causal form (SISO or one input).

    ``xi_{k+1} = Phi xi_k + G u_k``, ``y_k = C xi_k + D u_k``, with the state
    ``xi_k = x_k - Gb u_k`` (``Gb = 0`` for a zero-order hold, then ``xi = x``).

    Attributes
    ----------
    Phi, G, C, D : ndarray
        Discrete matrices, shapes (n, n), (n, m), (p, n), (p, m).
    Gb : ndarray, (n, m)
        The map between the continuous state and ``xi``.
    dt : float
        Sample step, s.
    hold : {"linear", "zero"}
    """

    Phi: NDArray[np.float64]
    G: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    Gb: NDArray[np.float64]
    dt: float
    hold: Hold

    def xi(self, x0: ArrayLike, u0: ArrayLike) -> NDArray[np.float64]:
        """The causal-form state for the continuous state ``x0`` and the input ``u0`` at t0."""
        return np.asarray(np.asarray(x0, float) - self.Gb @ np.atleast_1d(np.asarray(u0, float)))


def discretize(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike, dt: float, *,
               hold: Hold = "linear") -> DiscreteSystem:
    """Exact discretization of ``x' = A x + B u``, ``y = C x + D u`` (no delay).

    Examples
    --------
    >>> d = discretize([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1)   # 1/(s + 1), first-order hold
    >>> from scipy import signal
    >>> ref = signal.cont2discrete(([1.0], [1.0, 1.0]), 0.1, method="foh")
    >>> bool(np.allclose(np.poly(d.Phi), ref[1]))
    True
    """
    Am = np.atleast_2d(np.asarray(A, dtype=np.float64))
    n = Am.shape[0] if Am.size else 0
    Cm = np.atleast_2d(np.asarray(C, dtype=np.float64)).reshape(-1, n) if n else \
        np.zeros((np.atleast_2d(np.asarray(D, float)).shape[0], 0))
    Dm = np.atleast_2d(np.asarray(D, dtype=np.float64))
    s = step_matrices(Am.reshape(n, n), np.asarray(B, float).reshape(n, -1) if n else
                      np.zeros((0, Dm.shape[1])), dt, hold=hold)
    return DiscreteSystem(Phi=s.Phi, G=s.Phi @ s.Gb + s.Ga, C=Cm, D=Dm + Cm @ s.Gb, Gb=s.Gb,
                          dt=float(dt), hold=hold)


@dataclass(frozen=True, slots=True)
class DelaySplit:
    """A delay in samples: ``tau = whole dt + eps`` with ``0 <= eps < dt``.

    Attributes
    ----------
    whole : int
        Whole samples d.
    eps : float
        The remainder, s (0 when tau is a whole number of samples to within
        :data:`WHOLE_SAMPLE_RTOL`).
    dt : float
    """

    whole: int
    eps: float
    dt: float

    @property
    def fractional(self) -> bool:
        """True when the delay is not a whole number of samples."""
        return self.eps > 0.0

    @property
    def theta(self) -> float:
        """``dt - eps``: the partial step read from each sample (0 for a whole delay)."""
        return self.dt - self.eps if self.eps > 0.0 else 0.0

    @property
    def shift(self) -> int:
        """Samples the read-out is shifted by: ``whole + 1`` for a fractional delay, else ``whole``."""
        return self.whole + 1 if self.eps > 0.0 else self.whole


def split_delay(tau: float, dt: float) -> DelaySplit:
    """Split ``tau`` into whole samples of ``dt`` and a remainder.

    Examples
    --------
    >>> s = split_delay(0.66667, 0.02)
    >>> s.whole, round(s.eps, 6), s.shift
    (33, 0.00667, 34)
    >>> split_delay(0.06, 0.02).fractional                      # 3 samples to rounding
    False
    """
    d = math.floor(tau / dt + WHOLE_SAMPLE_RTOL)
    eps = tau - d * dt
    if eps <= WHOLE_SAMPLE_RTOL * dt:
        eps = 0.0
    return DelaySplit(whole=int(d), eps=float(eps), dt=float(dt))


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayedReadout:
    """The undelayed output read a partial step ``theta`` after each sample.

    ``y0(t_j + theta) = C x_j + g0 u_j + g1 u_{j+1}`` (SISO; ``g1 = 0`` for a zero-order hold).
    """

    C: NDArray[np.float64]
    g0: float
    g1: float


def delayed_readout(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: float, dt: float, theta: float, *,
                    hold: Hold = "linear") -> DelayedReadout:
    """Output map of one partial step ``theta`` (``0 < theta < dt``) from the state at a sample.

    Examples
    --------
    >>> r = delayed_readout([[-1.0]], [[1.0]], [[1.0]], 0.0, 0.1, 0.05, hold="zero")
    >>> bool(np.isclose(r.C[0, 0], np.exp(-0.05)) and np.isclose(r.g0, 1 - np.exp(-0.05)))
    True
    """
    check_hold(hold)
    Am = np.atleast_2d(np.asarray(A, dtype=np.float64))
    n = Am.shape[0] if Am.size else 0
    r = theta / dt
    d0 = float(D)
    if n == 0:
        g0, g1 = (d0 * (1.0 - r), d0 * r) if hold == "linear" else (d0, 0.0)
        return DelayedReadout(C=np.zeros((1, 0)), g0=g0, g1=g1)
    Cm = np.asarray(C, dtype=np.float64).reshape(1, n)
    part = hold_blocks(Am.reshape(n, n), np.asarray(B, float).reshape(n, 1), theta)
    pg0, pg1 = part.G0[:, 0], part.G1[:, 0]
    if hold == "linear":
        g0 = float(Cm[0] @ (pg0 - r * pg1)) + d0 * (1.0 - r)
        g1 = r * float(Cm[0] @ pg1) + d0 * r
    else:
        g0, g1 = float(Cm[0] @ pg0) + d0, 0.0
    return DelayedReadout(C=Cm @ part.Phi, g0=g0, g1=g1)


def initial_state(A: ArrayLike, B: ArrayLike, u0: ArrayLike, *, initial: Initial = "rest"
                  ) -> NDArray[np.float64]:
    """The state at t0: zero (``"rest"``) or the steady state for the input ``u0`` (``"steady"``).

    ``u0`` may be a scalar (shape (n,) returned) or one value per trial (shape (rows, n)).

    Examples
    --------
    >>> initial_state([[-2.0]], [[1.0]], 3.0, initial="steady").tolist()   # x = u/2 at rest
    [1.5]
    """
    check_initial(initial)
    Am = np.atleast_2d(np.asarray(A, dtype=np.float64))
    n = Am.shape[0] if Am.size else 0
    u = np.asarray(u0, dtype=np.float64)
    if initial == "rest" or n == 0:
        return np.zeros((*u.shape, n))
    try:
        xss = -np.linalg.solve(Am.reshape(n, n), np.asarray(B, float).reshape(n, -1)[:, 0])
    except np.linalg.LinAlgError:
        raise ParameterError("initial='steady' needs a system without a pole at s = 0") from None
    return np.asarray(np.multiply.outer(u, xss))


def _leading_zeros_off(p: ArrayLike) -> NDArray[np.float64]:
    """The coefficients (1-D float) without their leading zeros: ``np.trim_zeros(p, "f")``, which
    costs ~50 us a call in numpy 2 (the fits realize thousands of candidate models)."""
    a = np.atleast_1d(np.asarray(p, dtype=np.float64))
    nz = np.flatnonzero(a)
    return a[nz[0]:] if nz.size else a[:0]


def tf2ss(num: ArrayLike, den: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                   NDArray[np.float64], NDArray[np.float64]]:
    """Controllable-canonical realization ``(A, B, C, D)`` of a proper num/den (descending powers).

    Examples
    --------
    >>> A, B, C, D = tf2ss([1.0, 2.0], [1.0, 3.0, 2.0])
    >>> A.tolist(), C.tolist(), D.tolist()
    ([[-3.0, -2.0], [1.0, 0.0]], [[1.0, 2.0]], [[0.0]])
    """
    dd = _leading_zeros_off(den)
    nn = _leading_zeros_off(num)
    if dd.size == 0 or dd[0] == 0.0:
        raise ParameterError("den must have a non-zero leading coefficient")
    if nn.size == 0:
        nn = np.zeros(1)
    if nn.size > dd.size:
        raise ParameterError(
            f"the transfer function must be proper: numerator degree {nn.size - 1} "
            f"> denominator degree {dd.size - 1}"
        )
    nn = nn / dd[0]
    dd = dd / dd[0]
    n = dd.size - 1
    nn = np.concatenate([np.zeros(n + 1 - nn.size), nn])
    D = np.array([[nn[0]]])
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), D
    rem = nn[1:] - nn[0] * dd[1:]  # strictly proper remainder, length n
    A = np.zeros((n, n))
    A[0, :] = -dd[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = rem.reshape(1, n)
    return A, B, C, D


#: Samples per block in :func:`step_states` (F x Padé [8/8], one BLAS thread: 16 and 32 are
#: fastest, 4-6x faster than the per-sample loop it replaced at 4e3 and 1e5 samples).
_BLOCK = 16


def step_states(Phi: NDArray[np.float64], drive: NDArray[np.float64], x0: NDArray[np.float64]
                ) -> NDArray[np.float64]:
    """States ``x_0 .. x_N`` of ``x_{k+1} = Phi x_k + drive_k`` (``drive`` shape (N, n)).

    Runs in blocks of :data:`_BLOCK` samples: inside a block every state is
    ``Phi^(i+1) x_start + sum_{j<=i} Phi^(i-j) drive_j``; the forced part of all blocks
    is one matrix product with the block-Toeplitz matrix of the powers of ``Phi``, and
    only the block starts are chained in Python.  The arithmetic is the plain
    recursion's, regrouped (rounding of the same order).

    Returns
    -------
    ndarray, shape (N + 1, n)

    Examples
    --------
    >>> Phi = np.array([[0.5]])
    >>> step_states(Phi, np.ones((3, 1)), np.zeros(1))[:, 0].tolist()
    [0.0, 1.0, 1.5, 1.75]
    """
    drive = np.asarray(drive, dtype=np.float64)
    N, n = drive.shape
    out = np.empty((N + 1, n))
    out[0] = x0
    if N == 0:
        return out
    L = min(_BLOCK, N)
    nb = -(-N // L)
    P = np.empty((L + 1, n, n))  # P[i] = Phi^i
    P[0] = np.eye(n)
    for i in range(1, L + 1):
        P[i] = Phi @ P[i - 1]
    # T[i, :, j, :] = Phi^(i-j) for j <= i: the state after step i+1 of a block from drive_j
    lag = np.arange(L)[:, None] - np.arange(L)[None, :]
    T = np.where((lag >= 0)[:, :, None, None], P[np.clip(lag, 0, L)], 0.0)
    Tm = T.transpose(0, 2, 1, 3).reshape(L * n, L * n)
    padded = np.zeros((nb * L, n))
    padded[:N] = drive
    forced = (padded.reshape(nb, L * n) @ Tm.T).reshape(nb, L, n)
    starts = np.empty((nb, n))
    x = np.asarray(x0, dtype=np.float64)
    for b in range(nb):
        starts[b] = x
        x = P[L] @ x + forced[b, L - 1]
    states = np.einsum("iab,kb->kia", P[1:], starts) + forced
    out[1:] = states.reshape(nb * L, n)[:N]
    return out
