"""Exact simulation of a series connection of proper rational factors.

The model's rational part F(s) times the 1st- and 2nd-order all-pass sections of a
delay approximation is simulated as a chain of low-order blocks — each factor realized
on its own — rather than as one expanded polynomial, whose coefficients lose their
accuracy at high orders (F times a Padé [8/8]).  The state recursion uses the exact
first-order-hold blocks of :mod:`pilotmodel.simulation.discretize` and runs in
blocks of samples (:func:`~pilotmodel.simulation.discretize.step_states`).

Delay tables, the circuit verification and the Monte Carlo compare against this.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from .discretize import Initial, check_initial, initial_state, step_matrices, step_states

__all__ = ["series_state_space", "simulate_factors"]


def series_state_space(factors: Sequence[tuple[ArrayLike, ArrayLike]]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """State space (A, B, C, D) of the series connection of proper rational factors.

    Each factor (num, den) is realized on its own (low order, well
    conditioned) and the blocks are chained, so high-order products such as
    F(s) times a Padé [8/8] stay accurate where one expanded polynomial would not.

    Examples
    --------
    >>> A, B, C, D = series_state_space([([1.0], [1.0, 1.0]), ([2.0], [1.0, 2.0])])
    >>> A.tolist(), D
    ([[-1.0, 0.0], [1.0, -2.0]], 0.0)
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


def simulate_factors(factors: Sequence[tuple[ArrayLike, ArrayLike]], t: ArrayLike, u: ArrayLike, *,
                     initial: Initial = "rest") -> NDArray[np.float64]:
    """Exact first-order-hold response of a product of rational factors to samples ``u(t)``.

    The input is piecewise linear between uniform samples; ``initial="rest"``
    means zero state and input before ``t[0]`` (a jump to ``u[0]`` at ``t[0]``),
    ``"steady"`` the steady state for ``u[0]``.  The state recursion uses the
    exact matrix exponential of the block (series) realization.

    Parameters
    ----------
    factors : sequence of (num, den)
        Proper rational factors, descending powers of s.
    t : array_like, shape (n,)
        Uniform sample times, s (the step is ``t[1] - t[0]``).
    u : array_like, shape (n,)
        Input samples.
    initial : {"rest", "steady"}

    Returns
    -------
    ndarray
        The output at the sample times.

    Examples
    --------
    >>> t = np.arange(0.0, 5.0, 0.01)
    >>> y = simulate_factors([([1.0], [1.0, 1.0])], t, np.ones_like(t))  # 1/(s+1), unit step
    >>> bool(abs(y[-1] - (1 - np.exp(-t[-1]))) < 1e-12)
    True
    """
    check_initial(initial)
    tt = np.asarray(t, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    A, B, C, D = series_state_space(factors)
    n = A.shape[0]
    if n == 0:
        return np.asarray(D * uu, dtype=np.float64)
    dt = float(tt[1] - tt[0])
    step = step_matrices(A, B, dt, hold="linear")
    x0 = initial_state(A, B, uu[0], initial=initial)
    # x_{k+1} = Phi x_k + Ga u_k + Gb u_{k+1}
    drive = np.outer(uu[:-1], step.Ga[:, 0]) + np.outer(uu[1:], step.Gb[:, 0])
    xs = step_states(step.Phi, drive, x0)
    return np.asarray(xs @ C[0] + D * uu, dtype=np.float64)
