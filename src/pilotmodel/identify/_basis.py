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

import math

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ..simulation.discretize import discretize, hold_blocks, split_delay, step_states, tf2ss

__all__ = ["basis_responses", "delayed_basis", "delayed_from_states", "discrete_system", "free_modes",
           "free_modes_fast", "modes_with_recursion", "stack_states", "state_filters", "state_responses"]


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


def _state_filters(Phi: NDArray[np.float64], g: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(a, B): the characteristic polynomial of Phi and, row j, the numerator of the state
    ``xi_j`` of ``xi_{k+1} = Phi xi_k + g v_k`` (both in powers of z^-1, lfilter's form).

    ``adj(zI - Phi) = sum_k z^(n-1-k) M_k`` with ``M_0 = I``, ``M_k = Phi M_(k-1) + a_k I``
    (Faddeev-LeVerrier), so state j's numerator is ``[0, (M_0 g)_j, ..., (M_(n-1) g)_j]``.
    """
    n = Phi.shape[0]
    a = np.real(np.poly(Phi))
    B = np.zeros((n, n + 1))
    w = g.astype(np.float64).copy()          # M_k g
    for k in range(n):
        B[:, k + 1] = w
        w = Phi @ w + a[k + 1] * g
    return a, B


def state_filters(Phi: NDArray[np.float64], g: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Public name of :func:`_state_filters`."""
    return _state_filters(Phi, g)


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
    a, B = _state_filters(Phi, G[:, 0])
    for i in range(m):
        j = n - 1 - i
        z = np.asarray(signal.lfilter(B[j], a, v)) + Gb[j, 0] * v
        if free is not None:
            z = z + free[:, j]
        out[i] = z / den[0]
    return out


def free_modes(den: NDArray[np.float64], n_samples: int, dt: float,
               system: tuple[NDArray[np.float64], ...] | None = None) -> NDArray[np.float64]:
    """Rows spanning the free responses of the state at t0 (exact samples of the continuous
    modes), each scaled to a unit maximum (shape (deg D, n_samples))."""
    Phi = (system if system is not None else _system(np.asarray(den, dtype=np.float64), dt))[0]
    n = Phi.shape[0]
    # C Phi^k e_j (C = e_(n-1)'): row n-1 of Phi^k, i.e. the response of xi_{k+1} = Phi' xi_k + e_(n-1) d_k
    a, B = _state_filters(np.ascontiguousarray(Phi.T), np.eye(n)[n - 1])
    imp = np.zeros(n_samples + 1)
    imp[0] = 1.0
    R = np.empty((n, n_samples))
    for j in range(n):
        R[j] = np.asarray(signal.lfilter(B[j], a, imp))[1:]     # (Phi^(k))[n-1, j], k = 0..N-1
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


def delayed_basis(den: NDArray[np.float64], v: NDArray[np.float64], dt: float, m: int, tau: float,
                  system: tuple[NDArray[np.float64], ...] | None = None) -> NDArray[np.float64]:
    """Rows ``s^i/D(s) e^(-tau s) [v]``, i = 0..m-1, from rest, first-order hold, exact delay.

    The delay splits into whole samples and a partial step (:func:`pilotmodel.simulation.
    discretize.split_delay`); for a fractional delay the continuous state at each sample is
    advanced by the partial step ``theta`` with the blocks of
    :func:`pilotmodel.simulation.discretize.hold_blocks` (the input ramping over it), as
    :func:`pilotmodel.simulation.simulate_tf` does; the rows are then shifted.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.simulation import simulate_tf
    >>> t = np.arange(0, 5, 0.01); v = np.sin(3 * t)
    >>> Z = delayed_basis(np.array([1.0, 0.8, 4.0]), v, 0.01, 2, 0.1234)
    >>> y = simulate_tf([2.0, 3.0], [1.0, 0.8, 4.0], t, v, tau=0.1234).y
    >>> bool(np.allclose(3.0 * Z[0] + 2.0 * Z[1], y, atol=1e-12))
    True
    """
    den = np.asarray(den, dtype=np.float64)
    n = den.size - 1
    N = v.size
    Z = basis_responses(den, v, dt, n, system)              # rows s^i/D [v], i = 0..n-1
    out = np.zeros((m, N))
    sp = split_delay(tau, dt)
    k = N - sp.shift
    if k <= 0:
        return out
    if not sp.fractional:
        out[:, sp.shift:] = Z[:m, :k]
        return out
    A, B, _, _ = tf2ss([1.0], den)
    part = hold_blocks(A, B, sp.theta)
    r = sp.theta / dt
    pg0, pg1 = part.G0[:, 0], part.G1[:, 0]
    X = Z[::-1] * den[0]                                   # the continuous (canonical) states
    rows = [n - 1 - i for i in range(m)]
    Pr = part.Phi[rows]                                    # (m, n)
    out[:, sp.shift:] = (Pr @ X[:, :k] + np.outer(pg0[rows] - r * pg1[rows], v[:k])
                         + np.outer(r * pg1[rows], v[1:k + 1])) / den[0]
    return out


def state_responses(den: NDArray[np.float64], v: NDArray[np.float64], dt: float,
                    system: tuple[NDArray[np.float64], ...] | None = None,
                    filters: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
                    ) -> NDArray[np.float64]:
    """The continuous canonical state of ``1/D(s)`` (``tf2ss([1], den)``) at the samples, driven
    from rest by the piecewise-linear input ``v`` with ``v[0] = 0``: rows ``den[0] s^(n-1-j)/D [v]``.

    One recursion ``w = v / a(z)`` (a: the characteristic polynomial of the exact one-step
    matrix), then every state as a short FIR of ``w`` (its numerator by Faddeev-LeVerrier).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 5, 0.01); v = np.sin(2 * t)
    >>> X = state_responses(np.array([1.0, 0.6, 9.0]), v, 0.01)
    >>> Z = basis_responses(np.array([1.0, 0.6, 9.0]), v, 0.01, 2)
    >>> bool(np.allclose(X[::-1], Z, atol=1e-12))
    True
    """
    den = np.asarray(den, dtype=np.float64)
    Phi, G, Gb = system if system is not None else _system(den, dt)
    n = Phi.shape[0]
    N = v.size
    a, B = filters if filters is not None else _state_filters(Phi, G[:, 0])
    w = np.asarray(signal.lfilter([1.0], a, v))
    wpad = np.concatenate([np.zeros(n), w])
    X = np.outer(Gb[:, 0], v)
    for i in range(1, n + 1):
        X += np.outer(B[:, i], wpad[n - i: n - i + N])
    return np.asarray(X)


def delayed_from_states(den: NDArray[np.float64], X: NDArray[np.float64], v: NDArray[np.float64],
                        dt: float, m: int, tau: float,
                        realization: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
                        stacked: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Rows ``s^i/D(s) e^(-tau s) [v]`` (i < m) from the states of :func:`state_responses`
    (the partial step of a fractional delay as in :func:`delayed_basis`).

    ``stacked``: :func:`stack_states` of ``X`` and ``v``, when the caller keeps it for several
    delays (the partial step is then one matrix product)."""
    den = np.asarray(den, dtype=np.float64)
    n = den.size - 1
    N = v.size
    out = np.zeros((m, N))
    sp = split_delay(tau, dt)
    k = N - sp.shift
    if k <= 0:
        return out
    rows = [n - 1 - i for i in range(m)]
    if not sp.fractional:
        out[:, sp.shift:] = X[rows, :k] / den[0]
        return out
    A, B = realization if realization is not None else tf2ss([1.0], den)[:2]
    part = hold_blocks(A, B, sp.theta)
    r = sp.theta / dt
    pg0, pg1 = part.G0[rows, 0], part.G1[rows, 0]
    if stacked is not None:
        coef = np.concatenate([part.Phi[rows], (pg0 - r * pg1)[:, None], (r * pg1)[:, None]], axis=1)
        out[:, sp.shift:] = (coef / den[0]) @ stacked[:, :k]
        return out
    out[:, sp.shift:] = (part.Phi[rows] @ X[:, :k] + np.outer(pg0 - r * pg1, v[:k])
                         + np.outer(r * pg1, v[1:k + 1])) / den[0]
    return out


def stack_states(X: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[X; v; v[1:]]`` (the last column of the shifted input 0): the rows that the partial step
    of :func:`delayed_from_states` combines."""
    S = np.empty((X.shape[0] + 2, v.size))
    S[:-2] = X
    S[-2] = v
    S[-1, :-1] = v[1:]
    S[-1, -1] = 0.0
    return S


def free_modes_fast(Phi: NDArray[np.float64], n_samples: int, a: NDArray[np.float64] | None = None
                    ) -> NDArray[np.float64]:
    """:func:`free_modes` from the one-step matrix: rows ``(Phi^k)[n-1, j]``, k < n_samples, by
    one homogeneous recursion from their first n values, each scaled to a unit maximum
    (``a``: the characteristic polynomial of Phi, if known)."""
    n = Phi.shape[0]
    if a is None:
        a = np.real(np.poly(Phi))
    first = np.empty((n, n))
    P = np.eye(n)
    for k in range(n):
        first[:, k] = P[n - 1]
        P = P @ Phi
    x0 = np.zeros((n, n_samples))
    for j in range(n):
        x0[j, :n] = np.convolve(a, first[j])[:n]
    R = np.asarray(signal.lfilter([1.0], a, x0, axis=-1))
    peak = np.max(np.abs(R), axis=1)
    peak[peak == 0] = 1.0
    return np.asarray(R / peak[:, None])


#: Padé [13/13] coefficients of the scaling-and-squaring exponential (Higham, SIAM J. Matrix
#: Anal. Appl. 26(4), 2005), and the 1-norm up to which it needs no scaling.
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def _expm_stack(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """``e^M`` for a stack of small matrices (D, k, k): Padé [13/13] with one scaling for the
    stack (the largest 1-norm's), as stacked products; the algorithm of ``scipy.linalg.expm``
    without its per-matrix Python loop."""
    b = _PADE13
    k = M.shape[-1]
    nrm = float(np.max(np.abs(M).sum(axis=-2))) if M.size else 0.0
    s = max(0, math.ceil(math.log2(nrm / _THETA13))) if nrm > _THETA13 else 0
    A = M / (2.0 ** s)
    eye = np.eye(k)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return np.asarray(E)


def discrete_systems(dens: NDArray[np.float64], dt: float
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`discrete_system` for a stack of denominators of one degree (D, n + 1) at once:
    (Phi (D, n, n), G (D, n), Gb (D, n)).

    The same blocks as :func:`pilotmodel.simulation.discretize.discretize` of ``tf2ss([1], den)``
    with a first-order hold (Van Loan's augmented exponential ``[[A h, B h, 0], [0, 0, 1], [0, 0,
    0]]``), its exponential evaluated for the stack at once (:func:`_expm_stack`); agrees with it
    to rounding (tests/identify/test_compare_kernels.py).  For the grid, which seeds the
    refinement: the refinement itself uses the project's discretization.
    """
    dens = np.asarray(dens, dtype=np.float64)
    D, n1 = dens.shape
    n = n1 - 1
    M = np.zeros((D, n + 2, n + 2))
    M[:, 0, :n] = -dens[:, 1:] / dens[:, :1] * dt
    M[:, 1:n, : n - 1] += np.eye(n - 1) * dt
    M[:, 0, n] = dt
    M[:, n, n + 1] = 1.0
    E = _expm_stack(M)
    Phi = np.ascontiguousarray(E[:, :n, :n])
    G0, G1 = E[:, :n, n], E[:, :n, n + 1]
    G = np.einsum("dij,dj->di", Phi, G1) + G0 - G1
    return Phi, G, np.ascontiguousarray(G1)
