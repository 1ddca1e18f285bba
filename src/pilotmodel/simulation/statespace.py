"""State-space realizations of the pilot model (paper section IV) and their verification.

Three realizations of ``F(s) = (A3 s + A4)/(s^2 + A1 s + A2)`` (the delay acts on
the input, the paper's *Delay Block*):

``"integrator"`` — the paper's integrator synthesis, eq. (3)-(5) and Fig. 4::

    y1' = y2
    y2' = -A1 y2 - A2 y1 + A3 x' + A4 x,      y = y1

  Its states are the output and its rate; it takes **two inputs**, the delayed
  input x and its derivative x'.  The derivative of a measured signal amplifies
  the measurement noise (a high-pass with unbounded gain); on sampled data it is
  exact only under a reading of the samples (piecewise linear: x' is a
  staircase of slopes; a step in x is an impulse in x').
``"controllable"`` — controllable canonical form, no input derivative::

    z1' = z2,   z2' = -A2 z1 - A1 z2 + x,     y = A4 z1 + A3 z2

``"observable"`` — observable canonical form, no input derivative::

    w1' = -A1 w1 + w2 + A3 x,   w2' = -A2 w1 + A4 x,   y = w1

Any other structure (the precision model's third order, gain-nm, lead-nm, a plain
``num``/``den``) is realized the same three ways by :func:`realize_rational`: the integrator
chain then has the output and its first n − 1 derivatives as states.

The two canonical forms realize the same transfer function with a single input
and no differentiator; the observable form is the one an analog computer or an
op-amp integrator loop builds most directly (the input enters through gains).

:func:`simulate_state_space` steps a realization's **own state equations**
(exactly, interval by interval, splitting each sample interval where the
delayed input has a breakpoint) — independent of the transfer-function route of
:func:`~pilotmodel.simulation.simulate` — and :func:`verify` compares the two,
as the paper's Fig. 8 does.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from .._validate import frozen_array, uniform_step
from ..errors import ParameterError
from ..model import PilotCoeffs, PilotModel, PilotParams, TransferModel
from ..signals import TimeResponse
from .discretize import Hold, Initial, hold_blocks, split_delay
from .exact import simulate

__all__ = ["Form", "StateSpace", "Verification", "realize", "realize_rational", "simulate_state_space",
           "verify"]

Form = Literal["integrator", "controllable", "observable"]
_FORMS = ("integrator", "controllable", "observable")


@dataclass(frozen=True, kw_only=True, slots=True)
class StateSpace:
    """A state-space realization ``x' = A x + B w``, ``y = C x + D w`` with an input delay.

    Attributes
    ----------
    A, B, C, D : ndarray
        System matrices (read-only).  ``B`` and ``D`` have one column per input.
    tau : float
        Transport delay on the input, s.
    form : str
        "integrator" (the paper's Fig. 4; inputs x and dx/dt), "controllable"
        or "observable" (input x only).
    inputs : tuple of str
        Input names, e.g. ("x", "dx/dt").
    states : tuple of str
        State names.
    gains : mapping of str to float
        The block diagram's gains (A1..A4) for drawing or building it.

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> ss = realize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667))
    >>> ss.inputs, ss.A.tolist()
    (('x', 'dx/dt'), [[0.0, 1.0], [-7.1429, -6.4286]])
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    tau: float
    form: str
    inputs: tuple[str, ...]
    states: tuple[str, ...]
    gains: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D"):
            object.__setattr__(self, name, frozen_array(name, getattr(self, name), ndim=2))
        object.__setattr__(self, "gains", MappingProxyType(dict(self.gains)))

    @property
    def uses_derivative(self) -> bool:
        """True when the realization takes the input's derivative (the integrator form)."""
        return len(self.inputs) == 2

    def transfer_function(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The realized transfer function y/x as (num, den), descending powers.

        For the integrator form the derivative input is folded back in
        (``w = [x, s x]``), so every form gives ``(A3 s + A4)/(s^2 + A1 s + A2)``.
        """
        n = self.A.shape[0]
        den = np.real(np.poly(self.A))
        num = np.zeros(n + self.B.shape[1])
        for j in range(self.B.shape[1]):
            b, _ = signal.ss2tf(self.A, self.B[:, j:j + 1], self.C, self.D[:, j:j + 1])
            term = np.polymul(np.asarray(b, float).ravel(), np.r_[1.0, np.zeros(j)])
            num[num.size - term.size:] += term
        scale = float(np.max(np.abs(num))) if np.any(num) else 1.0
        k = 0
        while k < num.size - 1 and abs(num[k]) <= 1e-12 * scale:
            k += 1
        return num[k:], den


def realize(model: PilotModel | TransferModel, form: Form = "integrator") -> StateSpace:
    """State-space realization of the pilot model.

    Parameters
    ----------
    model : PilotParams, PilotCoeffs or any model with ``num``, ``den``, ``tau``
        The paper's forms give the matrices of the module docstring (gains A1..A4); any other
        structure (``precision``, ``gain-nm``, …) is realized from its rational part
        ``(b1 s + b0)/(s^n + a1 s^(n-1) + … + an)`` by :func:`realize_rational`.
    form : {"integrator", "controllable", "observable"}
        See the module docstring; "integrator" is the paper's Fig. 4.

    Returns
    -------
    StateSpace
    """
    if not isinstance(model, PilotParams | PilotCoeffs):
        return realize_rational(model.num, model.den, model.tau, form)
    c = model.to_coeffs()       # the paper's forms: the same matrices, the block diagram's gains A1..A4
    return replace(realize_rational(c.num, c.den, c.tau, form),
                   gains={"A1": c.A1, "A2": c.A2, "A3": c.A3, "A4": c.A4})


def _ordinal(k: int) -> str:
    return "dy/dt" if k == 1 else f"d{k}y/dt{k}"


def realize_rational(num: ArrayLike, den: ArrayLike, tau: float = 0.0, form: Form = "integrator"
                     ) -> StateSpace:
    """State-space realization of any proper ``num(s)/den(s) e^(-tau s)`` of order n.

    With ``den`` made monic, ``s^n + a1 s^(n-1) + … + an``, and ``num`` in ascending powers
    ``b0 + b1 s + …``:

    * ``"integrator"`` — the paper's integrator synthesis carried to order n: a chain of n
      integrators whose states are the output and its first n − 1 derivatives,
      ``y^(n) = -a1 y^(n-1) - … - an y + b1 x' + b0 x``; inputs x and x'.  It needs a
      numerator of degree 1 or less (every structure of :mod:`pilotmodel.model` has one).
    * ``"controllable"`` and ``"observable"`` — the companion forms, input x only; a
      numerator of the denominator's degree gives a direct term D.

    Gains: ``a1`` … ``an`` and ``b0``, ``b1``, … (for order 2 the paper's A1, A2 and A4, A3).

    Examples
    --------
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("precision").model(K=0.42, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.22)
    >>> ss = realize_rational(m.num, m.den, m.tau)
    >>> ss.states, ss.A[-1].round(4).tolist(), ss.B[-1].round(4).tolist()
    (('y1 = y', 'y2 = dy/dt', 'y3 = d2y/dt2'), [-144.0, -151.2, -8.2], [60.48, 30.24])
    >>> [round(float(v), 4) for v in ss.transfer_function()[0]]
    [30.24, 60.48]
    """
    n_ = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    d_ = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if d_.size < 2 or not np.all(np.isfinite(d_)) or not np.all(np.isfinite(n_)):
        raise ParameterError("a realization needs a finite denominator of degree 1 or more, "
                             f"got den={d_.tolist()}")
    if n_.size > d_.size:
        raise ParameterError(f"num must not be of higher degree than den (a proper model), got degree "
                             f"{n_.size - 1} over {d_.size - 1}")
    n = d_.size - 1
    a = d_[1:] / d_[0]                                   # a1 … an
    b = np.zeros(n + 1)
    if n_.size:
        b[:n_.size] = (n_ / d_[0])[::-1]                 # ascending: b0, b1, … bn
    direct = b[n]
    bs = b[:n] - direct * a[::-1]                        # the strictly proper part's numerator
    gains = {f"a{i + 1}": float(a[i]) for i in range(n)}
    gains.update({f"b{k}": float(b[k]) for k in range(max(n_.size, 1))})
    comp = np.zeros((n, n))
    comp[:-1, 1:] = np.eye(n - 1)
    comp[-1] = -a[::-1]
    if form == "integrator":
        if n_.size > 2:
            raise ParameterError(f"the integrator form takes x and dx/dt only: a numerator of degree 1 or "
                                 f"less, got degree {n_.size - 1}; use form 'controllable' or 'observable'")
        B = np.zeros((n, 2))
        B[-1] = [b[0], b[1] if n_.size > 1 else 0.0]
        C = np.zeros((1, n))
        C[0, 0] = 1.0
        if n == 1:      # y' = -a1 y + b1 x' + b0 x has a direct term: fold it (y = z + b1 x)
            B = np.array([[b[0] - a[0] * b[1], 0.0]])
            return StateSpace(A=comp, B=B, C=C, D=np.array([[b[1], 0.0]]), tau=float(tau), form=form,
                              inputs=("x", "dx/dt"), states=("z = y - b1 x",), gains=gains)
        states = ("y1 = y", *(f"y{k + 1} = {_ordinal(k)}" for k in range(1, n)))
        return StateSpace(A=comp, B=B, C=C, D=np.zeros((1, 2)), tau=float(tau), form=form,
                          inputs=("x", "dx/dt"), states=states, gains=gains)
    if form == "controllable":
        B = np.zeros((n, 1))
        B[-1, 0] = 1.0
        states = ("z1", *(f"z{k + 1} = dz{k}/dt" for k in range(1, n)))
        return StateSpace(A=comp, B=B, C=bs[None, :], D=np.array([[direct]]), tau=float(tau), form=form,
                          inputs=("x",), states=states, gains=gains)
    if form == "observable":
        A = np.zeros((n, n))
        A[:, 0] = -a
        A[:-1, 1:] = np.eye(n - 1)
        C = np.zeros((1, n))
        C[0, 0] = 1.0
        return StateSpace(A=A, B=bs[::-1][:, None], C=C, D=np.array([[direct]]), tau=float(tau), form=form,
                          inputs=("x",), states=("w1 = y", *(f"w{k + 1}" for k in range(1, n))), gains=gains)
    raise ParameterError(f"form must be one of {', '.join(_FORMS)}; got {form!r}")


def simulate_state_space(ss: StateSpace, t: ArrayLike, u: ArrayLike, *, hold: Hold = "linear",
                         initial: Initial = "rest") -> TimeResponse:
    """Simulate a realization by stepping its own state equations, delay included.

    The delayed input ``v(t) = u(t - tau)`` is piecewise linear (or piecewise
    constant for ``hold="zero"``) with breakpoints at ``t[0] + tau + k dt``.  Each
    sample interval is split at the breakpoint it contains, and the state is
    advanced exactly over each piece (matrix exponential of the augmented system).
    For the integrator form the derivative input is the slope of each piece, and
    a jump of the input (the start at rest, or every step of a staircase) is an
    impulse of the derivative: the state jumps by ``B[:, 1] * jump``.

    Parameters
    ----------
    ss : StateSpace
    t, u : array_like, shape (n,)
        Uniform time (s) and the (undelayed) input samples.
    hold, initial
        As for :func:`~pilotmodel.simulation.simulate`.

    Returns
    -------
    TimeResponse
        Output at the sample times (label "state-space:<form>").
    """
    if hold not in ("linear", "zero"):
        raise ParameterError(f"hold must be 'linear' or 'zero', got {hold!r}")
    if initial not in ("rest", "steady"):
        raise ParameterError(f"initial must be 'rest' or 'steady', got {initial!r}")
    tt = frozen_array("t", t)
    uu = frozen_array("u", u)
    dt = uniform_step(tt)
    if uu.size != tt.size:
        raise ParameterError(f"u has {uu.size} samples but t has {tt.size}")
    N = tt.size
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    n = A.shape[0]
    deriv = ss.uses_derivative
    pre = float(uu[0]) if initial == "steady" else 0.0

    def value(k: int) -> float:  # u at breakpoint k (u_k), with the pre-history
        return pre if k < 0 else float(uu[min(k, N - 1)])

    def slope(k: int) -> float:  # slope of the piece from breakpoint k to k+1
        if hold == "zero" or k < 0 or k + 1 > N - 1:
            return 0.0
        return (float(uu[k + 1]) - float(uu[k])) / dt

    def jump(k: int) -> float:  # jump of v at breakpoint k
        if hold == "zero":
            return value(k) - value(k - 1) if k <= N - 1 else 0.0
        return (float(uu[0]) - pre) if k == 0 else 0.0

    def w(vv: float, s: float) -> NDArray[np.float64]:
        return np.array([vv, s]) if deriv else np.array([vv])

    x = np.zeros(n)
    if initial == "steady":
        x = np.asarray(-np.linalg.solve(A, B[:, 0] * pre), float)  # derivative input is 0 at steady state
    split = split_delay(ss.tau, dt)
    d, eps = split.whole, split.eps
    hs = (eps, dt - eps) if eps > 0 else (dt,)
    blocks = [(bl.Phi, bl.G0, bl.G1) for bl in (hold_blocks(A, B, h) for h in hs)]
    y = np.empty(N)
    # At t_n the delayed input sits on the piece starting at breakpoint k = n - d - 1
    # (or exactly on breakpoint n - d when eps = 0), a fraction f into it.
    for i in range(N):
        if eps > 0:
            k = i - d - 1
            f = (dt - eps) / dt
        else:
            k = i - d
            f = 0.0
            jmp = jump(k)  # t_i sits on breakpoint k: the jump happens now
            if deriv and jmp:
                x = x + B[:, 1] * jmp
        vk = value(k)
        v_now = vk + (slope(k) * dt * f if hold == "linear" else 0.0)
        y[i] = float(C[0] @ x) + float(D[0] @ w(v_now, slope(k)))
        if i == N - 1:
            break
        if eps > 0:
            # piece 1: from t_i to the breakpoint k+1 (length eps), still on piece k
            Phi, G0, G1 = blocks[0]
            s = slope(k)
            v_end = value(k + 1) if hold == "linear" and k >= 0 else vk
            wa, wb = w(v_now, s), w(v_end, s)
            x = Phi @ x + G0 @ wa + G1 @ (wb - wa)
            jmp = jump(k + 1)
            if deriv and jmp:
                x = x + B[:, 1] * jmp
            # piece 2: from the breakpoint to t_{i+1} on piece k+1
            Phi, G0, G1 = blocks[1]
            k1 = k + 1
            s = slope(k1)
            v0 = value(k1)
            v1 = v0 + (s * (dt - eps) if hold == "linear" else 0.0)
            wa, wb = w(v0, s), w(v1, s)
            x = Phi @ x + G0 @ wa + G1 @ (wb - wa)
        else:
            Phi, G0, G1 = blocks[0]
            s = slope(k)
            v1 = vk + (s * dt if hold == "linear" else 0.0)
            wa, wb = w(vk, s), w(v1, s)
            x = Phi @ x + G0 @ wa + G1 @ (wb - wa)
    y.setflags(write=False)
    return TimeResponse(t=tt, u=uu, y=y, label=f"state-space:{ss.form}")


@dataclass(frozen=True, kw_only=True, slots=True)
class Verification:
    """State-space realization against the ideal transfer function (paper Fig. 8).

    Attributes
    ----------
    max_abs_diff : float
        Largest |y_state_space - y_ideal| over the samples.
    relative_diff : float
        ``max_abs_diff`` divided by max |y_ideal| (0 when that is 0).
    form : str
        The realization compared.
    ideal, state_space : TimeResponse
        The two responses.
    """

    max_abs_diff: float
    relative_diff: float
    form: str
    ideal: TimeResponse
    state_space: TimeResponse

    def to_dict(self) -> dict[str, float | str]:
        """The figures as a plain dict (for JSON)."""
        return {"form": self.form, "max_abs_diff": self.max_abs_diff,
                "relative_diff": self.relative_diff}


def verify(model: PilotModel | TransferModel, t: ArrayLike, u: ArrayLike, *, form: Form = "integrator",
           hold: Hold = "linear", initial: Initial = "rest") -> Verification:
    """Compare a state-space realization with the ideal transfer function on one input.

    The realization is simulated by stepping its own state equations
    (:func:`simulate_state_space`); the ideal response comes from the exact
    transfer-function route (:func:`~pilotmodel.simulation.simulate`).  On the
    paper's model both agree to about 1e-12.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(0.0, 10.0, 0.02)
    >>> v = verify(p, t, np.where(t > 1.0, -1.0, 0.0))
    >>> v.max_abs_diff < 1e-9
    True
    """
    ss = realize(model, form)
    ideal = simulate(model, t, u, hold=hold, initial=initial)
    sim = simulate_state_space(ss, t, u, hold=hold, initial=initial)
    diff = float(np.max(np.abs(sim.y - ideal.y)))
    scale = float(np.max(np.abs(ideal.y)))
    return Verification(max_abs_diff=diff, relative_diff=diff / scale if scale > 0 else 0.0,
                        form=form, ideal=ideal, state_space=sim)
