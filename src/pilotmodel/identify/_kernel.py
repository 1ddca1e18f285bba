"""Fast exact simulation kernels for the fit (first-order lags, FOH input, fractional delay).

The pilot model splits into two first-order lags: with ``z_T = 1/(T s + 1) [v]``,

    K (T3 s + 1)/((T1 s + 1)(T2 s + 1)) [v] = K ((T1 - T3) z_T1 + (T3 - T2) z_T2) / (T1 - T2),

so the output is linear in two lag responses, each one ``lfilter`` call.  Each lag is
simulated exactly for a piecewise-linear input (first-order hold): over a step h,
``x[k+1] = Phi x[k] + G0 u[k] + G1 (u[k+1] - u[k])`` with ``Phi = exp(-h/T)``, ``G0 = 1 - Phi``,
``G1 = 1 - T (1 - Phi)/h``: Van Loan's augmented-exponential blocks (IEEE TAC 23(3), 1978) from
:func:`pilotmodel.simulation.discretize.lag_blocks` (the closed form ``hold_blocks`` uses, the
project's one discretization), from rest at ``t[0]``.  The delay is exact too: an integer shift
plus a partial step ``theta`` from the same blocks with h = theta (the delay commutes with the LTI
model).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from ..simulation.discretize import lag_blocks

__all__ = ["delayed_lag", "delayed_lag_at", "delayed_lag_dT", "free_basis", "lag_response", "lag_response_dT",
           "lag_responses", "split_delay"]

#: Below this relative separation the two lags are evaluated at Tm (1 ± SEP) (a central
#: divided difference: error O(SEP^2) relative, free of cancellation).
SEP = 1e-4


def _coeffs(T: float, h: float) -> tuple[float, float, float]:
    """(phi, g_prev, g_next) of the FOH step x' = phi x + g_prev u[k] + g_next u[k+1]."""
    phi, g0, g1 = lag_blocks(T, h)
    return phi, g0 - g1, g1


def lag_response(T: float, v: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Response of 1/(T s + 1) to the piecewise-linear input ``v`` from rest (x(t0) = 0).

    Examples
    --------
    >>> import numpy as np
    >>> x = lag_response(1.0, np.ones(4), 0.5)  # the input jumps to 1 at t0, then holds
    >>> bool(np.allclose(x, [0.0, 1 - np.exp(-0.5), 1 - np.exp(-1.0), 1 - np.exp(-1.5)]))
    True
    """
    phi, g0, g1 = _coeffs(T, dt)
    x, _ = lfilter([g1, g0], [1.0, -phi], v, zi=[-g1 * v[0]])
    return np.asarray(x)


def lag_responses(Ts: NDArray[np.float64], v: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Rows: :func:`lag_response` for every T in ``Ts`` (shape (len(Ts), len(v)))."""
    out = np.empty((len(Ts), v.size))
    for i, T in enumerate(Ts):
        out[i] = lag_response(float(T), v, dt)
    return out


def split_delay(tau: float, dt: float) -> tuple[int, float]:
    """Return (s, theta): ``t_n - tau = (n - s) dt + theta`` with 0 <= theta < dt."""
    d = math.floor(tau / dt + 1e-12)
    eps = tau - d * dt
    if eps <= 1e-12 * dt:
        return d, 0.0
    return d + 1, dt - eps


def delayed_lag(x: NDArray[np.float64], v: NDArray[np.float64], T: float, dt: float,
                tau: float) -> NDArray[np.float64]:
    """The lag state ``x`` (from :func:`lag_response`) read at ``t_n - tau`` (0 before t0).

    Exact for the piecewise-linear input: a partial step of length theta from each sample.
    """
    s, theta = split_delay(tau, dt)
    return delayed_lag_at(x, v, T, dt, s, theta)


def delayed_lag_at(x: NDArray[np.float64], v: NDArray[np.float64], T: float, dt: float, s: int,
                   theta: float) -> NDArray[np.float64]:
    """:func:`delayed_lag` for a delay already split by :func:`split_delay` into ``(s, theta)``."""
    n = x.size
    out = np.zeros(n)
    if s >= n:
        return out
    if theta == 0.0:
        out[s:] = x[: n - s]
        return out
    phi, one_m, g1 = lag_blocks(T, theta)
    r = theta / dt
    # over the partial step the input rises by r (u[j+1] - u[j]): its ramp response is r G1
    w = r * g1
    k = n - s
    out[s:] = phi * x[:k] + one_m * v[:k] + w * (v[1:k + 1] - v[:k])
    return out


def delayed_input(v: NDArray[np.float64], dt: float, tau: float) -> NDArray[np.float64]:
    """The piecewise-linear input read at ``t_n - tau`` (0 before t0)."""
    s, theta = split_delay(tau, dt)
    n = v.size
    out = np.zeros(n)
    if s >= n:
        return out
    if theta == 0.0:
        out[s:] = v[: n - s]
        return out
    r = theta / dt
    k = n - s
    out[s:] = (1.0 - r) * v[:k] + r * v[1:k + 1]
    return out


def separated(T1: float, T2: float) -> tuple[float, float]:
    """Lags far enough apart for the partial-fraction form (see :data:`SEP`)."""
    if abs(T1 - T2) >= 2.0 * SEP * max(T1, T2):
        return T1, T2
    tm = 0.5 * (T1 + T2)
    sign = 1.0 if T1 >= T2 else -1.0
    return tm * (1.0 + sign * SEP), tm * (1.0 - sign * SEP)


def free_basis(t_rel: NDArray[np.float64], T1: float, T2: float) -> NDArray[np.float64]:
    """Two free-response regressors spanning {e^(-t/T1), e^(-t/T2)}, stable for T1 -> T2.

    Rows: ``e^(-t/T1)`` and ``(e^(-t/T1) - e^(-t/T2)) / (1/T2 - 1/T1)`` (-> t e^(-t/T1)).
    """
    e1 = np.exp(-t_rel / T1)
    d = 1.0 / T2 - 1.0 / T1
    x = d * t_rel
    near = np.abs(x) < 0.5           # e1 * t * (1 - e^(-x))/x, free of cancellation
    xs = np.where(near, x, 1.0)
    tiny = np.abs(xs) < 1e-8
    phi = np.where(tiny, 1.0 - xs / 2.0, -np.expm1(-xs) / np.where(tiny, 1.0, xs))
    far = (e1 - np.exp(-t_rel / T2)) / (d if d != 0.0 else 1.0)
    return np.vstack([e1, np.where(near, t_rel * e1 * phi, far)])


def _dblocks(T: float, h: float) -> tuple[float, float, float]:
    """d/dT of :func:`pilotmodel.simulation.discretize.lag_blocks` ``(Phi, G0, G1)`` of the lag
    ``1/(T s + 1)`` over a step ``h``.

    With ``z = -h/T`` (dz/dT = -z/T): ``Phi = e^z``, ``G0 = 1 - e^z``, ``G1 = -(e^z - 1 - z)/z``,
    so ``dG1/dz = (e^z - 1 - z e^z)/z^2`` (its series near z = 0, where the closed form cancels).
    """
    z = -h / T
    dz = -z / T
    ez = math.exp(z)
    if abs(z) < 1e-2:     # sum_k (1 - k)/k! z^(k-2): relative error below 1e-14
        q = -0.5 + z * (-1 / 3 + z * (-1 / 8 + z * (-1 / 30 + z * (-1 / 144 + z * (-1 / 840)))))
    else:
        q = (math.expm1(z) - z * ez) / (z * z)
    return ez * dz, -ez * dz, q * dz


def lag_response_dT(T: float, v: NDArray[np.float64], dt: float, x: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
    """d/dT of :func:`lag_response` (``x``: that response), exact for the sampled recursion.

    Differentiating ``x[k] = Phi x[k-1] + (G0 - G1) v[k-1] + G1 v[k]`` (x[0] = 0 for every T)
    gives the same recursion driven by ``Phi' x[k-1] + (G0' - G1') v[k-1] + G1' v[k]``.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.sin(np.arange(200) * 0.05)
    >>> x = lag_response(0.7, v, 0.01)
    >>> fd = (lag_response(0.7 + 1e-6, v, 0.01) - lag_response(0.7 - 1e-6, v, 0.01)) / 2e-6
    >>> bool(np.allclose(lag_response_dT(0.7, v, 0.01, x), fd, rtol=0, atol=1e-8))
    True
    """
    phi = math.exp(-dt / T)
    dphi, dg0, dg1 = _dblocks(T, dt)
    drive = np.empty(v.size)
    drive[0] = 0.0
    drive[1:] = dphi * x[:-1] + (dg0 - dg1) * v[:-1] + dg1 * v[1:]
    return np.asarray(lfilter([1.0], [1.0, -phi], drive))


def delayed_lag_dT(x: NDArray[np.float64], dx: NDArray[np.float64], v: NDArray[np.float64], T: float,
                   dt: float, tau: float) -> NDArray[np.float64]:
    """d/dT of :func:`delayed_lag` (``x``, ``dx``: the lag state and its derivative in T)."""
    s, theta = split_delay(tau, dt)
    n = x.size
    out = np.zeros(n)
    if s >= n:
        return out
    if theta == 0.0:
        out[s:] = dx[: n - s]
        return out
    phi, _, _ = lag_blocks(T, theta)
    dphi, _, dg1 = _dblocks(T, theta)
    r = theta / dt
    k = n - s
    out[s:] = phi * dx[:k] + dphi * (x[:k] - v[:k]) + r * dg1 * (v[1:k + 1] - v[:k])
    return out
