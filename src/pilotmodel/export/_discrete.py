"""The exact discrete realization of a model as a causal one-sample recursion.

Every export target (C, FMU, MATLAB/Octave script) runs the same recursion, built
from the exact discretization of :mod:`pilotmodel.simulation` (the augmented
matrix exponential blocks, the whole-sample plus fractional split of the delay).

Notes
-----
With ``v_m = u_{m-d}`` the input delayed by ``d`` whole samples (zero before the
first sample), ``X_m`` the state of the undelayed system at the m-th delayed
sample (``X_0 = 0``: at rest) and ``p = v_{m-1}``::

    X_m = Phi X_{m-1} + Ga p + Gb v_m              (m >= 1)
    y   = C X_m + g0 v_m                           (no fractional part)
    y   = C X_{m-1} + g0 p + g1 v_m, m >= 1; 0     (fractional part: one partial step)

``Ga``/``Gb`` are the first-order-hold blocks (``Gb = 0`` for a zero-order hold).
With a fractional delay ``eps = tau - d dt > 0`` the output is the undelayed
response at ``theta = dt - eps`` after the previous delayed sample:
``C = C_c Phi_theta``, ``g0``, ``g1`` from the partial-step blocks.  This is
exactly the computation of :func:`pilotmodel.simulation.simulate_ss`, rearranged
so that each output needs only the inputs received so far.

The state is rotated to the real Schur form of ``Phi`` (an orthogonal change of
coordinates, so no accuracy is lost) and the recursion is written in delta form,
``X += (Phi - I) X + Ga p + Gb v``: the coefficients ``Phi - I`` are small when
the sampling is fast, so they keep their relative precision in float and fixed
point, where ``Phi`` itself (close to the identity) would not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg

from ..errors import ParameterError
from ..simulation.discretize import delayed_readout, split_delay, step_matrices, tf2ss

__all__ = ["DiscreteFilter", "Hold", "discretize", "model_arrays"]

Hold = Literal["linear", "zero"]

#: The largest delay line the generated code accepts (samples); beyond it the rate is absurd.
MAX_DELAY_SAMPLES = 1 << 20


def model_arrays(model: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """``(num, den, tau)`` of any model with those attributes, checked.

    Raises
    ------
    ParameterError
        When the model lacks them, they are not finite, or the model is improper.
    """
    try:
        num = np.atleast_1d(np.asarray(model.num, dtype=float))
        den = np.atleast_1d(np.asarray(model.den, dtype=float))
        tau = float(model.tau)
    except (AttributeError, TypeError, ValueError):
        raise ParameterError(f"the model must have num, den and tau (got {type(model).__name__})") \
            from None
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den)) and math.isfinite(tau)):
        raise ParameterError("the model's num, den and tau must be finite")
    if den.size == 0:
        raise ParameterError("the model's denominator is zero")
    if num.size > den.size:
        raise ParameterError(f"the model must be proper: numerator degree {num.size - 1} > "
                             f"denominator degree {den.size - 1}")
    if tau < 0:
        raise ParameterError(f"tau must be >= 0, got {tau!r}")
    if num.size == 0:
        num = np.zeros(1)
    return num, den, tau


@dataclass(frozen=True, kw_only=True, slots=True)
class DiscreteFilter:
    """The exact discrete realization of ``num/den e^(-tau s)`` at one sampling rate.

    Attributes
    ----------
    dt : float
        Sampling period, s.
    hold : {"linear", "zero"}
        Reading of the input samples (piecewise linear or held).
    delay_samples : int
        Whole samples ``d`` of the input delay line.
    lag : bool
        Whether the delay has a fractional part (the output is then one partial step
        after the previous delayed sample).
    D, Ga, Gb : ndarray
        Delta-form state update ``X += D X + Ga p + Gb v`` (``D = Phi - I``), real Schur
        coordinates.
    C : ndarray
        Output row.
    g0, g1 : float
        Output weights of the previous and the current delayed input (see the module notes).
    num, den, tau
        The continuous model it came from.

    Examples
    --------
    >>> import numpy as np
    >>> f = discretize(np.array([1.0]), np.array([1.0, 1.0]), 0.25, rate_hz=10.0)
    >>> f.delay_samples, f.lag, f.order
    (2, True, 1)
    >>> y = f.run(np.ones(50))
    >>> bool(abs(y[-1] - (1 - np.exp(-(4.9 - 0.25)))) < 1e-12)
    True
    """

    dt: float
    hold: Hold
    delay_samples: int
    lag: bool
    D: NDArray[np.float64]
    Ga: NDArray[np.float64]
    Gb: NDArray[np.float64]
    C: NDArray[np.float64]
    g0: float
    g1: float
    num: NDArray[np.float64]
    den: NDArray[np.float64]
    tau: float

    @property
    def order(self) -> int:
        """Number of states."""
        return int(self.Ga.size)

    @property
    def rate_hz(self) -> float:
        """Sampling rate, Hz."""
        return 1.0 / self.dt

    @property
    def Phi(self) -> NDArray[np.float64]:
        """State transition over one sample."""
        return np.asarray(self.D + np.eye(self.order))

    def run(self, u: ArrayLike) -> NDArray[np.float64]:
        """The recursion in double precision, one sample at a time (a reference for the exports).

        Parameters
        ----------
        u : array_like, shape (n,)
            Input samples from rest.

        Returns
        -------
        ndarray, shape (n,)
            Output samples.
        """
        uu = np.asarray(u, dtype=float).ravel()
        d = self.delay_samples
        v_all = np.concatenate([np.zeros(min(d, uu.size)), uu[:max(uu.size - d, 0)]])
        y = np.zeros(uu.size)
        n = self.order
        x = np.zeros(n)
        D, Ga, Gb, C = self.D, self.Ga, self.Gb, self.C
        prev = 0.0
        for k in range(d, uu.size):
            v = v_all[k]
            m = k - d
            if self.lag:
                if m >= 1:
                    y[k] = C @ x + self.g0 * prev + self.g1 * v
                    x = x + (D @ x + Ga * prev + Gb * v)
            else:
                if m >= 1:
                    x = x + (D @ x + Ga * prev + Gb * v)
                y[k] = C @ x + self.g0 * v
            prev = v
        return y

    def kernels(self, length: int) -> dict[str, NDArray[np.float64]]:
        """Impulse responses of the recursion, for scaling and error bounds.

        Returns the responses of every state and of the output to a unit delayed input
        sample: ``"state_ss"`` and ``"output_ss"`` for a sample after the first (the
        steady, time-invariant part), ``"state_start"`` and ``"output_start"`` for the
        first delayed sample (the start from rest treats it differently), and
        ``"noise"``: the output's response to a unit error added to each state.
        Arrays have shape ``(n, length)`` for states and ``(length,)`` for the output.
        """
        return recursion_kernels(self.Phi, self.Ga, self.Gb, self.C, self.g0, self.g1, self.lag,
                                 length)

    def decay_length(self, *, floor: float = 1e-17, cap: int = 2_000_000) -> int:
        """Samples after which every impulse response has decayed below ``floor`` (relative).

        Raises
        ------
        ParameterError
            When the recursion does not decay (a pole on or outside the unit circle).
        """
        if self.order == 0:
            return 4
        rho = float(np.max(np.abs(np.linalg.eigvals(self.Phi))))
        if rho >= 1.0 - 1e-12:
            raise ParameterError(f"the model is not stable at {self.rate_hz:g} Hz (a discrete "
                                 f"pole of magnitude {rho:.12g}): the impulse response has no "
                                 "finite L1 norm, so no fixed-point scaling exists")
        # A transient factor for non-normal Phi (Schur form: bounded by the off-diagonal).
        n_decay = math.ceil(math.log(floor) / math.log(rho)) + 8 * self.order + 16
        if n_decay > cap:
            raise ParameterError(f"the model's slowest discrete pole ({rho:.12g}) needs "
                                 f"{n_decay} samples to decay; sample slower")
        return int(n_decay)


def recursion_kernels(Phi: NDArray[np.float64], Ga: NDArray[np.float64], Gb: NDArray[np.float64],
                      C: NDArray[np.float64], g0: float, g1: float, lag: bool, length: int
                      ) -> dict[str, NDArray[np.float64]]:
    """Impulse responses of the recursion for any (e.g. quantized) coefficients; see
    :meth:`DiscreteFilter.kernels`."""
    n = Ga.size
    G = Phi @ Gb + Ga
    L = max(int(length), 4)
    # Columns Phi^k b for k = 0..L-1, in chunks of matrix powers.
    def powers(b: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros((n, L))
        if n == 0:
            return out
        v = b.copy()
        for k in range(L):
            out[:, k] = v
            v = Phi @ v
            if k % 64 == 63 and not np.any(v):
                break
        return out

    if n:
        pG = powers(G)
        pGa = powers(Ga)
        state_ss = np.concatenate([Gb[:, None], pG[:, :-1]], axis=1)
        state_start = np.concatenate([np.zeros((n, 1)), pGa[:, :-1]], axis=1)
        # Output kernels (no fractional part): output right after the update.
        out_ss = C @ state_ss
        out_ss[0] += g0
        out_start = C @ state_start
        out_start[0] += g0
        # Noise: an error e added to state i after its update reaches the output through C Phi^k.
        noise = np.zeros((n, L))
        row = C.copy()
        for k in range(L):
            noise[:, k] = row
            row = row @ Phi
    else:
        state_ss = np.zeros((0, L))
        state_start = np.zeros((0, L))
        out_ss = np.zeros(L)
        out_ss[0] = g0
        out_start = out_ss.copy()
        noise = np.zeros((0, L))
    if lag:
        # The output uses the state before the update: one sample later, plus g1 v now.
        out_ss = np.concatenate([[g1], out_ss[:-1]])
        out_start = np.concatenate([[0.0], out_start[:-1]])
        # Output weights of the previous input (g0) are what the no-lag g0 term was.
    return {"state_ss": state_ss, "state_start": state_start, "output_ss": out_ss,
            "output_start": out_start, "noise": noise}


def discretize(num: ArrayLike, den: ArrayLike, tau: float, *, rate_hz: float,
               hold: Hold = "linear") -> DiscreteFilter:
    """The exact discrete realization of ``num/den e^(-tau s)`` at ``rate_hz``.

    Parameters
    ----------
    num, den : array_like
        Proper transfer function, descending powers of s.
    tau : float
        Transport delay, s (>= 0).
    rate_hz : float
        Sampling rate, Hz (> 0).
    hold : {"linear", "zero"}
        Reading of the input samples, as in :func:`pilotmodel.simulate`.

    Returns
    -------
    DiscreteFilter

    Examples
    --------
    >>> f = discretize([7.1587, 5.2381], [1.0, 6.4286, 7.1429], 0.66667, rate_hz=100.0)
    >>> f.delay_samples, f.lag, f.order
    (66, True, 2)
    """
    if hold not in ("linear", "zero"):
        raise ParameterError(f"hold must be 'linear' or 'zero', got {hold!r}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"rate must be a positive number of Hz, got {rate_hz!r}")
    nn, dd = np.asarray(num, float), np.asarray(den, float)
    A, B, Cc, Dc = tf2ss(nn, dd)
    n = A.shape[0]
    d0 = float(Dc.reshape(()))
    dt = 1.0 / rate_hz
    if n > 2:  # the same balancing as simulate_ss, for the accuracy of expm
        _, (sc, _perm) = linalg.matrix_balance(A, permute=False, separate=True)
        A = A * sc[None, :] / sc[:, None]
        B = B / sc[:, None]
        Cc = Cc * sc[None, :]
    split = split_delay(tau, dt)
    d, lag = split.whole, split.fractional
    if d > MAX_DELAY_SAMPLES:
        raise ParameterError(f"the delay {tau:g} s is {d} samples at {rate_hz:g} Hz; the delay line "
                             f"is limited to {MAX_DELAY_SAMPLES} samples")
    if n:
        st = step_matrices(A, B, dt, hold=hold)
        Phi, Ga, Gb = st.Phi, st.Ga[:, 0], st.Gb[:, 0]
    else:
        Phi, Ga, Gb = np.zeros((0, 0)), np.zeros(0), np.zeros(0)
    if lag:
        ro = delayed_readout(A, B, Cc, d0, dt, split.theta, hold=hold)
        C, g0, g1 = np.asarray(ro.C, float).reshape(n), ro.g0, ro.g1
    else:
        C, g0, g1 = np.asarray(Cc, float).reshape(n).copy(), d0, 0.0
    if n:
        T, Z = linalg.schur(Phi, output="real")
        Dm = T - np.eye(n)
        # Exact zeros below the quasi-diagonal (the generated code skips them).
        Dm[np.tril_indices(n, -2)] = 0.0
        Ga, Gb, C = Z.T @ Ga, Z.T @ Gb, C @ Z
    else:
        Dm = np.zeros((0, 0))
    for a in (Dm, Ga, Gb, C):
        a.setflags(write=False)
    return DiscreteFilter(dt=dt, hold=hold, delay_samples=int(d), lag=bool(lag), D=Dm, Ga=Ga, Gb=Gb,
                          C=C, g0=float(g0), g1=float(g1), num=nn, den=dd, tau=float(tau))
