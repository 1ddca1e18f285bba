"""Exact simulation of the pilot model (and any proper rational system) with its delay.

The samples of the input are read either as a piecewise-linear signal
(``hold="linear"``, first-order hold, the reading of MATLAB's ``lsim(…,'foh')``,
scipy's ``lsim`` and python-control's ``forced_response``) or as a staircase
(``hold="zero"``).  For either reading the response at the sample times is
computed exactly (to rounding) by an exact discretization plus an exact
fractional-sample delay; the recursion runs in :func:`scipy.signal.lfilter`.

Notes
-----
Over one step h with the input linear from u_k to u_{k+1}, the state obeys
(Van Loan, IEEE TAC 23(3), 1978: blocks of one augmented exponential)::

    x(t_k + h) = E11 x_k + E12 u_k + E13 (u_{k+1} - u_k) h / dt

where E11, E12, E13 are the blocks of ``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])``
(E13 is the response to a ramp rising from 0 to 1 over the step h).  For h = dt
this gives ``x_{k+1} = Phi x_k + Ga u_k + Gb u_{k+1}`` with ``Ga = E12 - E13``,
``Gb = E13``.  With ``xi_k = x_k - Gb u_k`` the
first-order-hold recursion becomes a standard causal system
``xi_{k+1} = Phi xi_k + (Phi Gb + Ga) u_k``, ``y_k = C xi_k + (D + C Gb) u_k``,
which :func:`scipy.signal.lfilter` runs; its initial state is matched to
``xi_0`` exactly (the plain ``lfilter`` start is wrong when ``u[0] != 0``).

The delay commutes with the LTI system: ``y(t) = y0(t - tau)``.  Write
``tau = d dt + eps`` with ``0 <= eps < dt``.  When ``eps`` is not zero, the
undelayed response ``y0`` is evaluated at ``t_j + theta`` (``theta = dt - eps``)
by one partial step of length ``theta`` from each state ``x_j`` — the same
recursion with another output matrix plus two vector terms — and shifted by
``d + 1`` samples.  Exact for any tau, including fractions of a sample.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg, signal

from .._validate import check_nonnegative, checked_array, frozen_array, uniform_step
from ..errors import DataError
from ..model import TransferModel
from ..signals import TimeResponse
from .discretize import (
    Hold,
    Initial,
    check_hold,
    check_initial,
    delayed_readout,
    initial_state,
    split_delay,
    step_matrices,
    tf2ss,
)

__all__ = ["Hold", "Initial", "resample_uniform", "simulate", "simulate_ss", "simulate_tf"]

def _prepare(t: ArrayLike, u: ArrayLike, resample: bool) -> tuple[NDArray[np.float64],
                                                                 NDArray[np.float64], float,
                                                                 tuple[str, ...]]:
    # t's finiteness is part of the uniform-grid check below (a NaN fails it).
    tt = frozen_array("t", t, finite=False)
    # A private writeable copy: lfilter copies read-only inputs first; it is
    # frozen in the returned TimeResponse.
    # Finiteness of u is checked after the recursion (see simulate_ss): a NaN or inf
    # in the input propagates through the IIR state to the last output sample.
    uu = checked_array("u", u, ndim=(1, 2), finite=False)
    if uu.shape[-1] != tt.size:
        raise DataError(f"u has {uu.shape[-1]} samples per row but t has {tt.size}")
    notes: tuple[str, ...] = ()
    try:
        dt = uniform_step(tt)
    except DataError:
        if not resample:
            raise
        tt, uu, dev = resample_uniform(tt, uu)
        dt = float(tt[1] - tt[0])
        notes = (f"resampled to a uniform grid of {dt:.6g} s; largest deviation of the "
                 f"original time stamps from that grid {dev:.3g} s",)
    return tt, uu, dt, notes


def resample_uniform(t: NDArray[np.float64], u: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                                              NDArray[np.float64],
                                                                              float]:
    """Resample ``u`` (1-D or rows) onto a uniform grid with the same span and count.

    Returns the new grid, the resampled input (linear interpolation) and the
    largest deviation of the original stamps from the new grid, in seconds.
    """
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise DataError("t must increase strictly to be resampled")
    grid = np.linspace(t[0], t[-1], t.size)
    dev = float(np.max(np.abs(t - grid)))
    if u.ndim == 1:
        return grid, np.interp(grid, t, u), dev
    return grid, np.vstack([np.interp(grid, t, row) for row in u]), dev


def _filter(b: NDArray[np.float64], a: NDArray[np.float64], x: NDArray[np.float64],
            first: NDArray[np.float64]) -> NDArray[np.float64]:
    """lfilter(b, a, x) along the last axis, started so that its first outputs equal ``first``.

    ``first`` has shape (rows, m) with m = max(len(a), len(b)) - 1 (the filter's
    state size): the exact first outputs, computed by a direct state recursion.
    The map from lfilter's ``zi`` to the first m outputs is linear; it is built
    column by column and solved, so the start is exact whatever u[0] is.
    """
    m = max(a.size, b.size) - 1
    if m == 0:
        return np.asarray(b[0] / a[0] * x)
    zero_start = signal.lfilter(b, a, x[:, :m], axis=-1)
    cols = np.empty((m, m))
    zeros = np.zeros(m)
    for i in range(m):
        e = np.zeros(m)
        e[i] = 1.0
        cols[:, i] = signal.lfilter(b, a, zeros, zi=e)[0]
    zi = np.linalg.solve(cols, (first - zero_start).T).T
    y, _ = signal.lfilter(b, a, x, axis=-1, zi=zi)
    return np.asarray(y)


def _direct(Phi: NDArray[np.float64], G: NDArray[np.float64], Cw: NDArray[np.float64], Dw: float,
            g0: float, g1: float, xi0: NDArray[np.float64], u: NDArray[np.float64], count: int,
            z_before: NDArray[np.float64], lag: bool) -> NDArray[np.float64]:
    """The first ``count`` outputs z_k by direct state recursion (rows of u).

    ``y0_k = Cw xi_k + (Dw + g0) u_k + g1 u_{k+1}``; ``z_k = y0_{k-1}`` (with
    ``z_0 = z_before``) when ``lag`` is true, else ``z_k = y0_k``.
    """
    rows, N = u.shape
    out = np.empty((rows, count))
    xi = xi0.copy()
    k0 = 0
    if lag:
        out[:, 0] = z_before
        k0 = 1
    for k in range(count - k0):
        nxt = u[:, k + 1] if k + 1 < N else u[:, k]
        out[:, k + k0] = xi @ Cw[0] + (Dw + g0) * u[:, k] + g1 * nxt
        xi = xi @ Phi.T + np.outer(u[:, k], G[:, 0])
    return out


def _high_order(Phi: NDArray[np.float64], G: NDArray[np.float64], Cw: NDArray[np.float64], Dw: float,
                g0: float, g1: float, xi0: NDArray[np.float64], u: NDArray[np.float64], M: int,
                z_before: NDArray[np.float64], lag: bool) -> NDArray[np.float64]:
    """z_0..z_{M-1} for a system of order > 2, in modal coordinates.

    One polynomial of high degree loses its accuracy in ``lfilter`` (its roots
    cluster near z = 1, and so do the zeros of a factored form); the exact
    discrete system is therefore diagonalized, ``Phi = V diag(lambda) V^-1``, and
    each mode ``q_{k+1} = lambda q_k + g u_k`` runs as a first-order (complex)
    ``lfilter`` from its exact initial value.  When ``V`` is ill-conditioned
    (nearly repeated poles) the state recursion runs directly instead.
    """
    x = u[:, :M]
    lam, V = np.linalg.eig(Phi)
    if np.linalg.cond(V) > 1e8:
        return _direct(Phi, G, Cw, Dw, g0, g1, xi0, u, M, z_before, lag)
    Vinv = np.linalg.inv(V)
    g = Vinv @ G[:, 0]
    c = Cw[0] @ V
    q0 = xi0 @ Vinv.T  # rows x modes
    w = (Dw + g0) * x.astype(np.complex128)
    for i in range(lam.size):
        # Phi is real: LAPACK returns real eigenvalues with imag exactly 0 and complex
        # ones in exact conjugate pairs; each pair is counted once, twice its real part.
        if lam[i].imag < 0:
            continue
        pair = lam[i].imag > 0
        qi, _ = signal.lfilter([g[i]], [1.0, -lam[i]], x[:, :-1].astype(np.complex128), axis=-1,
                               zi=(lam[i] * q0[:, i])[:, None])
        contrib = np.empty(x.shape, dtype=np.complex128)
        contrib[:, 0] = q0[:, i]
        contrib[:, 1:] = qi
        w += (2.0 if pair else 1.0) * c[i] * contrib
    y0 = np.real(w)
    y0[:, :-1] += g1 * x[:, 1:]
    y0[:, -1] += g1 * (u[:, M] if M < u.shape[1] else u[:, M - 1])
    if not lag:
        return np.asarray(y0)
    z = np.empty_like(y0)
    z[:, 0] = z_before
    z[:, 1:] = y0[:, :-1]
    return z


def simulate_ss(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike, t: ArrayLike, u: ArrayLike,
                *, tau: float = 0.0, hold: Hold = "linear", initial: Initial = "rest",
                resample: bool = False, label: str = "exact") -> TimeResponse:
    """Exact response of a SISO state-space system with an input delay.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous-time SISO system ``x' = A x + B v``, ``y = C x + D v`` with
        ``v(t) = u(t - tau)``.  ``A`` must be invertible when ``initial="steady"``.
    t : array_like, shape (n,)
        Uniform, strictly increasing sample times, s.
    u : array_like, shape (n,) or (m, n)
        Input samples; one row per trial when 2-D (all rows run in one call).
    tau : float
        Transport delay, s (>= 0); any value, fractions of a sample included.
    hold : {"linear", "zero"}
        Reading of the samples: piecewise linear (default) or held.
    initial : {"rest", "steady"}
        ``"rest"``: zero state and zero input before ``t[0]``.  ``"steady"``: the
        input equals ``u[0]`` before ``t[0]`` and the system is at its steady state.
    resample : bool
        Resample a non-uniform ``t`` to a uniform grid (linear interpolation) instead
        of refusing it; the largest deviation is reported in ``notes``.

    Returns
    -------
    TimeResponse
        ``t``, ``u`` and the output ``y`` at the sample times.
    """
    check_hold(hold)
    check_initial(initial)
    tau = check_nonnegative("tau", tau)
    tt, uu, dt, notes = _prepare(t, u, resample)
    Am = np.atleast_2d(np.asarray(A, float))
    n = Am.shape[0] if Am.size else 0
    Am = Am.reshape(n, n)
    Bm = np.asarray(B, float).reshape(n, 1)
    Cm = np.asarray(C, float).reshape(1, n)
    d0 = float(np.asarray(D, float).reshape(()))

    if n > 2:
        # Balance (a diagonal similarity) so that expm and the factorization keep
        # their accuracy on badly scaled companion forms (e.g. F(s) x Padé).
        _, (sc, _perm) = linalg.matrix_balance(Am, permute=False, separate=True)
        Am = Am * sc[None, :] / sc[:, None]
        Bm = Bm / sc[:, None]
        Cm = Cm * sc[None, :]
    u2 = np.atleast_2d(uu)
    N = tt.size
    u0 = u2[:, 0]
    if initial == "steady":
        xss = initial_state(Am, Bm, 1.0, initial="steady")  # the steady state for a unit input
        x0 = np.outer(u0, xss)
        y_before = u0 * (float(Cm[0] @ xss) + d0 if n else d0)
    else:
        x0 = np.zeros((u2.shape[0], n))
        y_before = np.zeros(u2.shape[0])

    if n == 0:  # a pure gain: y(t) = D u(t - tau), read with the same hold
        Phi = np.zeros((0, 0))
        G = np.zeros((0, 1))
        Gb = np.zeros((0, 1))
        xi0 = np.zeros((u2.shape[0], 0))
    else:
        step = step_matrices(Am, Bm, dt, hold=hold)
        Phi, Gb = step.Phi, step.Gb
        G = Phi @ Gb + step.Ga
        xi0 = x0 - u0[:, None] * Gb[:, 0]
    split = split_delay(tau, dt)
    d = split.whole
    lag = split.fractional
    if lag:
        # y(t_n) = y0(t_{n-d-1} + theta): one partial step of theta from each x_j.
        ro = delayed_readout(Am, Bm, Cm, d0, dt, split.theta, hold=hold)
        Cw, g0, g1 = ro.C, ro.g0, ro.g1
    else:
        Cw, g0, g1 = Cm, d0, 0.0
    Dw = float(Cw[0] @ Gb[:, 0]) if n else 0.0
    # z_k is y0_{k-1} (lag) or y0_k; in both cases y[n] = z[n - d] for n >= d.
    M = N - d
    y = np.empty_like(u2)
    y[:, :min(d, N)] = y_before[:, None]
    # A non-finite input would raise floating-point warnings on its way; it is refused below.
    with np.errstate(invalid="ignore", over="ignore"):
        if M > 0:
            uz = u2[:, :M]
            if n == 0 or M <= 2 * n + 3:
                z = _direct(Phi, G, Cw, Dw, g0, g1, xi0, u2, M, y_before, lag)
            elif n > 2:
                z = _high_order(Phi, G, Cw, Dw, g0, g1, xi0, u2, M, y_before, lag)
            else:
                bb, aa = signal.ss2tf(Phi, G, Cw, np.array([[Dw]]))
                bb = np.asarray(bb, float).ravel()
                aa = np.asarray(aa, float).ravel()
                # Fold the partial-step terms g0 u_k + g1 u_{k+1} (and the one-sample lag)
                # into the numerator, so that one lfilter pass gives z directly:
                # Z = [z^-1 B/A + (g1 + g0 z^-1)] U  (lag)  or  Z = [B/A] U + g0 U.
                if lag:
                    bz = np.concatenate([[0.0], bb]) + np.concatenate([g1 * aa, [0.0]]) \
                        + np.concatenate([[0.0], g0 * aa])
                else:
                    bz = bb + g0 * aa if g0 else bb
                m = max(bz.size, aa.size) - 1
                first = _direct(Phi, G, Cw, Dw, g0, g1, xi0, u2, m, y_before, lag)
                z = _filter(bz, aa, uz, first)
            y[:, d:] = z
    # A non-finite input sample reaches every later output through the recursion, so
    # the last outputs (and the input samples the delay pushed past the end) tell;
    # the exact scan runs only then, to name the first bad sample.
    tail_ok = np.isfinite(y[:, -1]).all() and np.isfinite(u2[:, max(M - 1, 0):]).all()
    if n == 0 or M <= 2 * n + 3 or not tail_ok:
        checked_array("u", uu, ndim=(1, 2))
        if not np.isfinite(y).all():
            # the input is finite: the response itself left the float range
            umax = float(np.max(np.abs(u2)))
            raise DataError(
                f"the simulated response overflows the float range (|y| > {np.finfo(float).max:.3g}) "
                f"for a finite input (max |u| = {umax:.3g}): the rule is |gain x input| below it; "
                "scale the input or the model's gain down")
    if uu.ndim == 1:
        y = y[0]
    y.setflags(write=False)
    uu.setflags(write=False)
    return TimeResponse(t=tt, u=uu, y=y, label=label, notes=notes)


def simulate_tf(num: ArrayLike, den: ArrayLike, t: ArrayLike, u: ArrayLike, *, tau: float = 0.0,
                hold: Hold = "linear", initial: Initial = "rest", resample: bool = False) -> TimeResponse:
    """Exact response of any proper rational transfer function num/den with a delay.

    For example F(s) times a Padé approximant of the delay.  Same conventions as
    :func:`simulate`; coefficients in descending powers of s.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 5, 0.01)
    >>> r = simulate_tf([1.0], [1.0, 1.0], t, np.ones_like(t))  # 1/(s+1), unit step at t=0
    >>> bool(abs(r.y[-1] - (1 - np.exp(-t[-1]))) < 1e-12)
    True
    """
    A, B, C, D = tf2ss(np.asarray(num, float), np.asarray(den, float))
    return simulate_ss(A, B, C, D, t, u, tau=tau, hold=hold, initial=initial, resample=resample,
                       label="exact")


def simulate(model: TransferModel, t: ArrayLike, u: ArrayLike, *, hold: Hold = "linear",
             initial: Initial = "rest", resample: bool = False) -> TimeResponse:
    """Exact response of the pilot model, transport delay included, to a sampled input.

    Parameters
    ----------
    model : TransferModel
        The pilot model F(s) = (A3 s + A4)/(s^2 + A1 s + A2) e^(-tau s) (PilotParams,
        PilotCoeffs) or any model with ``num``, ``den`` (proper) and ``tau``.
    t : array_like, shape (n,)
        Uniform, strictly increasing sample times, s.  A non-uniform grid is
        refused (DataError) unless ``resample=True``.
    u : array_like, shape (n,) or (m, n)
        Input samples (e.g. altitude deviation); one row per trial when 2-D.
    hold : {"linear", "zero"}
        ``"linear"`` (default): the input is piecewise linear between samples.
        ``"zero"``: it is held constant over each sample interval.
    initial : {"rest", "steady"}
        ``"rest"`` (default): the system is at rest with zero input before
        ``t[0]`` (so an input starting at ``u[0] != 0`` is a jump at ``t[0]``).
        ``"steady"``: the input was ``u[0]`` forever before ``t[0]`` and the
        system is at the corresponding steady state.
    resample : bool
        Resample a non-uniform time vector instead of refusing it.

    Returns
    -------
    TimeResponse
        The output ``y`` at the sample times (same shape as ``u``).

    Notes
    -----
    Exact to rounding (about 1e-12 of the signal's scale) for the chosen reading
    of the samples, for any delay including fractions of a sample; the method is
    described in the module docstring.  Cost: about two ``lfilter`` passes.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(0.0, 30.0, 0.01)
    >>> r = simulate(p, t, -np.ones_like(t))
    >>> round(float(r.y[-1]), 4)
    -0.7333
    """
    A, B, C, D = tf2ss(model.num, model.den)
    return simulate_ss(A, B, C, D, t, u, tau=model.tau, hold=hold, initial=initial, resample=resample,
                       label="exact")
