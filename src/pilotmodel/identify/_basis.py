"""Exact regressors of a rational model for the fit: the responses of s^i/D(s) and the free modes.

For a denominator D(s) of degree n, the controllable-canonical state of 1/D driven by the
input v holds the responses of ``s^(n-1)/D, ..., s/D, 1/D``; with a first-order-hold reading
of the samples these are exact at the sample times (the discretization is
:func:`pilotmodel.simulation.discretize.discretize`, the project's one).  Any numerator
``N(s) = sum_i c_i s^i`` of degree < n then gives ``N/D [v] = sum_i c_i Z_i``: linear in the
coefficients.  The free response of the state at t0 is spanned by ``e' Phi^k e_j``
(j = 0..n-1), exact samples of the continuous modes (real, complex or repeated poles alike).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ..simulation.discretize import discretize, step_states, tf2ss

__all__ = ["basis_responses", "discrete_system", "free_modes", "modes_with_recursion"]


def discrete_system(den: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], ...]:
    """(Phi, G, Gb) of 1/D(s) over a step dt (first-order hold), for reuse across calls."""
    return _system(np.asarray(den, dtype=np.float64), dt)


def _system(den: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], ...]:
    A, B, _, _ = tf2ss([1.0], den)
    n = A.shape[0]
    d = discretize(A, B, np.eye(n), np.zeros((n, 1)), dt)
    return d.Phi, d.G, d.Gb


def _run(Phi: NDArray[np.float64], G: NDArray[np.float64], C: NDArray[np.float64],
         x: NDArray[np.float64], a: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Output ``C xi_k`` of ``xi_{k+1} = Phi xi_k + G x_k`` from xi_0 = 0 (one lfilter).

    The transfer function is ``c adj(zI - Phi) g = det(zI - Phi + g c) - det(zI - Phi)`` (a
    rank-one determinant identity); ``a``: the characteristic polynomial of Phi, if known.
    """
    if a is None:
        a = np.real(np.poly(Phi))
    b = np.real(np.poly(Phi - np.outer(G.reshape(-1), C.reshape(-1)))) - a
    return np.asarray(signal.lfilter(b, a, x))


def basis_responses(den: NDArray[np.float64], v: NDArray[np.float64], dt: float, m: int,
                    system: tuple[NDArray[np.float64], ...] | None = None) -> NDArray[np.float64]:
    """Rows ``Z_i = s^i/D(s) [v]``, i = 0..m-1 (m <= deg D), from rest, FOH, no delay.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 5, 0.01)
    >>> Z = basis_responses(np.array([1.0, 1.0]), np.ones(t.size), 0.01, 1)   # 1/(s+1), a step
    >>> bool(np.allclose(Z[0], 1 - np.exp(-t)))
    True
    """
    den = np.asarray(den, dtype=np.float64)
    Phi, G, Gb = system if system is not None else _system(den, dt)
    n = Phi.shape[0]
    out = np.empty((m, v.size))
    free = None
    if v[0] != 0.0:   # xi_0 = -Gb v_0: add its free evolution Phi^k xi_0
        free = step_states(Phi, np.zeros((v.size - 1, n)), -Gb[:, 0] * v[0])
    a = np.real(np.poly(Phi))
    for i in range(m):
        j = n - 1 - i
        e = np.zeros(n)
        e[j] = 1.0
        z = _run(Phi, G[:, 0], e, v, a) + Gb[j, 0] * v
        if free is not None:
            z = z + free[:, j]
        out[i] = z / den[0]
    return out


def free_modes(den: NDArray[np.float64], n_samples: int, dt: float) -> NDArray[np.float64]:
    """Rows spanning the free responses of the state at t0 (exact samples of the continuous
    modes), each scaled to a unit maximum (shape (deg D, n_samples))."""
    Phi, _, _ = _system(np.asarray(den, dtype=np.float64), dt)
    n = Phi.shape[0]
    c = np.zeros(n)
    c[n - 1] = 1.0
    imp = np.zeros(n_samples + 1)
    imp[0] = 1.0
    R = np.empty((n, n_samples))
    for j in range(n):
        b = np.zeros(n)
        b[j] = 1.0
        R[j] = _run(Phi, b, c, imp)[1:]          # C Phi^k e_j, k = 0..N-1
    peak = np.max(np.abs(R), axis=1)
    peak[peak == 0] = 1.0
    return np.asarray(R / peak[:, None])


def modes_with_recursion(den: NDArray[np.float64], n_samples: int, dt: float,
                         system: tuple[NDArray[np.float64], ...] | None = None
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(Phi, M): the exact one-step matrix and the rows ``M[j, k] = e' Phi^k e_j`` (unscaled),
    so that ``M[:, k + s] = (M[:, k]' Phi^s)'``."""
    Phi = (system if system is not None else _system(np.asarray(den, dtype=np.float64), dt))[0]
    n = Phi.shape[0]
    c = np.zeros(n)
    c[n - 1] = 1.0
    imp = np.zeros(n_samples + 1)
    imp[0] = 1.0
    R = np.empty((n, n_samples))
    a = np.real(np.poly(Phi))
    for j in range(n):
        b = np.zeros(n)
        b[j] = 1.0
        R[j] = _run(Phi, b, c, imp, a)[1:]
    return Phi, R
