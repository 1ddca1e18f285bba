"""The pilot model's two forms: time constants (eq. 1) and coefficients (eq. 2).

Paper: Boril, Zaplatilek, Jalovecky, "Analog Filter Realization for
Human-Machine Interaction in Aerospace", eq. (1) and (2)::

    F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)
         = (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)

    A1 = (T1 + T2)/(T1 T2),  A2 = 1/(T1 T2),  A3 = K T3/(T1 T2),  A4 = K/(T1 T2)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._display import html_block, html_table
from .._validate import as_float, check_nonnegative, check_positive
from ..errors import ParameterError, RealizabilityError
from .parameters import PARAMETERS

__all__ = ["PilotCoeffs", "PilotModel", "PilotParams", "model_from_dict"]

PARAM_KEYS = ("K", "T1", "T2", "T3", "tau")
COEFF_KEYS = ("A1", "A2", "A3", "A4", "tau")

#: Relative tolerance under which two real poles are treated as one double pole.
DOUBLE_POLE_RTOL = 1e-9


@dataclass(frozen=True, kw_only=True, slots=True)
class PilotParams:
    """The pilot model in time-constant form, paper eq. (1).

    Parameters
    ----------
    K : float
        Pilot gain (any sign; sign conventions differ between labs).
    T1 : float
        Lag time constant of learned routines, s (> 0).
    T2 : float
        Neuromuscular lag time constant, s (> 0).  Canonical order: T1 >= T2;
        use :meth:`canonical` to swap two lags given the other way round.
    T3 : float
        Prediction lead time constant (the numerator), s (> 0).
    tau : float
        Transport delay, s (>= 0).

    Notes
    -----
    ``F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)``.

    Examples
    --------
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> c = p.to_coeffs()
    >>> round(c.A1, 4), round(c.A2, 4), round(c.A3, 4), round(c.A4, 4)
    (6.4286, 7.1429, 7.1586, 5.2379)
    """

    K: float
    T1: float
    T2: float
    T3: float
    tau: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", as_float("K", self.K))
        object.__setattr__(self, "T1", check_positive("T1", self.T1))
        object.__setattr__(self, "T2", check_positive("T2", self.T2))
        object.__setattr__(self, "T3", check_positive("T3", self.T3))
        object.__setattr__(self, "tau", check_nonnegative("tau", self.tau))
        _check_coefficient_range(self)

    # -- conversions -------------------------------------------------------
    def canonical(self) -> PilotParams:
        """Return the same model with the lags ordered so that T1 >= T2."""
        if self.T1 >= self.T2:
            return self
        return replace(self, T1=self.T2, T2=self.T1)

    def to_coeffs(self) -> PilotCoeffs:
        """Return the coefficient form, paper eq. (2)."""
        p = self.T1 * self.T2
        return PilotCoeffs(
            A1=(self.T1 + self.T2) / p,
            A2=1.0 / p,
            A3=self.K * self.T3 / p,
            A4=self.K / p,
            tau=self.tau,
        )

    def to_params(self) -> PilotParams:
        """Return self (the time-constant form); for symmetry with PilotCoeffs."""
        return self

    @classmethod
    def from_coeffs(cls, coeffs: PilotCoeffs) -> PilotParams:
        """Convert a coefficient model to time constants.

        Raises
        ------
        RealizabilityError
            When the poles are complex (A1^2 < 4 A2), when A4 = 0 (K = 0 leaves
            T3 undefined) or when the zero is not in the left half-plane (T3 <= 0).
        """
        return coeffs.to_params()

    def with_(self, *, K: float | None = None, T1: float | None = None,
              T2: float | None = None, T3: float | None = None,
              tau: float | None = None) -> PilotParams:
        """Return a copy with some parameters changed."""
        return PilotParams(
            K=self.K if K is None else K, T1=self.T1 if T1 is None else T1,
            T2=self.T2 if T2 is None else T2, T3=self.T3 if T3 is None else T3,
            tau=self.tau if tau is None else tau,
        )

    def to_dict(self) -> dict[str, float]:
        """Return the JSON form ``{"K":…, "T1":…, "T2":…, "T3":…, "tau":…}``."""
        return {k: float(getattr(self, k)) for k in PARAM_KEYS}

    # -- properties shared with PilotCoeffs -------------------------------
    def poles(self) -> NDArray[np.complex128]:
        """Poles in rad/s, slowest first: -1/T1 and -1/T2 for T1 >= T2."""
        return self.to_coeffs().poles()

    def zero(self) -> float:
        """The zero in rad/s: -1/T3."""
        return -1.0 / self.T3

    @property
    def dc_gain(self) -> float:
        """Steady-state gain F(0) = K."""
        return self.K

    @property
    def num(self) -> NDArray[np.float64]:
        """Numerator [K T3, K]/(T1 T2) = [A3, A4], descending powers of s (delay excluded)."""
        return self.to_coeffs().num

    @property
    def den(self) -> NDArray[np.float64]:
        """Denominator [1, A1, A2] (monic), descending powers of s."""
        return self.to_coeffs().den

    def freqresp(self, omega: ArrayLike, *, delay: bool = True) -> NDArray[np.complex128]:
        """Frequency response F(j omega), with the exact delay unless ``delay=False``."""
        return self.to_coeffs().freqresp(omega, delay=delay)

    def decomposition(self) -> Decomposition:
        """The BP2 + LP2 split of paper eq. (7)-(8)."""
        return self.to_coeffs().decomposition()

    def _repr_html_(self) -> str:
        """The parameters with units and meaning, as an HTML table (Jupyter's display)."""
        return _form_html("PilotParams: F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)",
                          self, PARAM_KEYS)


@dataclass(frozen=True, kw_only=True, slots=True)
class PilotCoeffs:
    """The pilot model in coefficient form, paper eq. (2), monic denominator.

    ``F(s) = (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)``.  More general than
    :class:`PilotParams`: the poles may be complex (A1^2 < 4 A2), and then no
    time-constant view exists.  A1 > 0 and A2 > 0 (a stable model) are required.

    Examples
    --------
    >>> c = PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667)
    >>> p = c.to_params()
    >>> round(p.K, 4), round(p.T1, 4), round(p.T2, 4), round(p.T3, 4)
    (0.7333, 0.7, 0.2, 1.3667)
    >>> d = c.decomposition()
    >>> round(d.bandpass_center_gain, 4), round(d.lowpass_dc_gain, 4)
    (1.1136, 0.7333)
    """

    A1: float
    A2: float
    A3: float
    A4: float
    tau: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "A1", check_positive("A1", self.A1))
        object.__setattr__(self, "A2", check_positive("A2", self.A2))
        object.__setattr__(self, "A3", as_float("A3", self.A3))
        object.__setattr__(self, "A4", as_float("A4", self.A4))
        object.__setattr__(self, "tau", check_nonnegative("tau", self.tau))

    @property
    def has_real_poles(self) -> bool:
        """True when A1^2 >= 4 A2 (two real lags; a double pole within rounding counts)."""
        return bool(self.A1 * self.A1 - 4.0 * self.A2 >= -16.0 * np.finfo(float).eps * self.A1 * self.A1)

    def to_coeffs(self) -> PilotCoeffs:
        """Return self (the coefficient form); for symmetry with PilotParams."""
        return self

    def to_params(self) -> PilotParams:
        """Convert to time constants (see :meth:`PilotParams.from_coeffs`)."""
        # Scaled discriminant d = (A1^2 - 4 A2) / A1^2 = 1 - 4 A2/A1^2: A1^2 itself may overflow.
        d = 1.0 - 4.0 * ((self.A2 / self.A1) / self.A1)
        # A double pole (T1 = T2) can come out a few ulps negative after rounding.
        if -16.0 * np.finfo(float).eps <= d < 0.0:
            d = 0.0
        if d < 0.0:
            disc = self.A1 * self.A1 - 4.0 * self.A2
            raise RealizabilityError(
                f"coefficients A1={self.A1!r}, A2={self.A2!r} give complex poles "
                f"(A1^2 - 4 A2 = {disc:.6g} < 0): the model has no time-constant "
                "(K, T1, T2, T3) form"
            )
        if self.A4 == 0.0:
            raise RealizabilityError(
                "coefficient A4 = 0 means K = 0, which leaves T3 undefined: "
                "the model has no time-constant form"
            )
        # Stable root formulas (no cancellation, no overflow): p_fast = -(A1/2)(1 + sqrt(d)).
        p_fast = -(self.A1 / 2.0) * (1.0 + math.sqrt(d))
        p_slow = self.A2 / p_fast
        T3 = self.A3 / self.A4
        if T3 <= 0.0:
            raise RealizabilityError(
                f"A3/A4 = {T3!r} must be > 0 for a lead time constant T3 "
                f"(A3={self.A3!r}, A4={self.A4!r}): the model has no time-constant form"
            )
        with np.errstate(over="ignore", divide="ignore"):
            T1, T2 = float(-1.0 / np.float64(p_slow)), -1.0 / p_fast
            K = float(np.float64(self.A4) / self.A2)
        try:
            return PilotParams(K=K, T1=T1, T2=T2, T3=T3, tau=self.tau)
        except ParameterError as exc:
            raise RealizabilityError(
                f"coefficients A1={self.A1!r}, A2={self.A2!r}, A3={self.A3!r}, A4={self.A4!r}: "
                f"the time-constant form lies outside the float range ({exc})"
            ) from None

    @classmethod
    def from_params(cls, params: PilotParams) -> PilotCoeffs:
        """Convert time constants to coefficients, paper eq. (2)."""
        return params.to_coeffs()

    def to_dict(self) -> dict[str, float]:
        """Return the JSON form ``{"A1":…, "A2":…, "A3":…, "A4":…, "tau":…}``."""
        return {k: float(getattr(self, k)) for k in COEFF_KEYS}

    @property
    def num(self) -> NDArray[np.float64]:
        """Numerator [A3, A4], descending powers of s (delay excluded)."""
        return np.array([self.A3, self.A4])

    @property
    def den(self) -> NDArray[np.float64]:
        """Denominator [1, A1, A2], descending powers of s."""
        return np.array([1.0, self.A1, self.A2])

    def poles(self) -> NDArray[np.complex128]:
        """The two poles in rad/s, slowest (largest real part) first."""
        d = 1.0 - 4.0 * ((self.A2 / self.A1) / self.A1)  # scaled discriminant (A1^2 may overflow)
        if d >= 0.0:
            p_fast = -(self.A1 / 2.0) * (1.0 + math.sqrt(d))
            return np.array([self.A2 / p_fast, p_fast], dtype=np.complex128)
        w0 = math.sqrt(self.A2)
        zeta = self.A1 / (2.0 * w0)
        re, im = -zeta * w0, w0 * math.sqrt(max(1.0 - zeta * zeta, 0.0))
        return np.array([complex(re, im), complex(re, -im)], dtype=np.complex128)

    def zero(self) -> float:
        """The zero -A4/A3 in rad/s (``inf`` when A3 = 0)."""
        return -self.A4 / self.A3 if self.A3 != 0.0 else math.inf

    @property
    def dc_gain(self) -> float:
        """Steady-state gain F(0) = A4/A2."""
        return self.A4 / self.A2

    def freqresp(self, omega: ArrayLike, *, delay: bool = True) -> NDArray[np.complex128]:
        """Frequency response F(j omega) at ``omega`` rad/s.

        With ``delay=True`` (default) the exact factor e^(-j omega tau) is included.
        """
        w = np.asarray(omega, dtype=np.float64)
        s = 1j * np.atleast_1d(w)
        with np.errstate(over="ignore", invalid="ignore"):
            den = s * s + self.A1 * s + self.A2
            num = self.A3 * s + self.A4
            h = num / den
        odd = ~np.isfinite(h) | (np.maximum(np.abs(den.real), np.abs(den.imag)) < 1e-290)
        if np.any(odd):  # a subnormal denominator: numpy's division overflows in its reciprocal
            h[odd] = _complex_div(num[odd], den[odd])
        far = ~(np.isfinite(den) & np.isfinite(num))
        if np.any(far):
            # coefficients near the float range: divide by the pole factors one at a time, so no
            # intermediate product overflows (s - p_fast is the large one)
            p_slow, p_fast = self.poles()
            sf = s[far]
            with np.errstate(over="ignore", invalid="ignore"):
                h[far] = _complex_div(self.A3 * _complex_div(sf, sf - p_fast)
                                      + _complex_div(np.full_like(sf, self.A4), sf - p_fast), sf - p_slow)
        if delay:
            h = h * np.exp(-s * self.tau)
        return np.asarray(h.reshape(w.shape), dtype=np.complex128)

    def decomposition(self) -> Decomposition:
        """The BP2 + LP2 split of paper eq. (7)-(8)."""
        return Decomposition.from_coeffs(self)

    def _repr_html_(self) -> str:
        """The coefficients with units and meaning, as an HTML table (Jupyter's display)."""
        return _form_html("PilotCoeffs: F(s) = (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)",
                          self, COEFF_KEYS)


@dataclass(frozen=True, kw_only=True, slots=True)
class Decomposition:
    """F = BP2 + LP2, paper eq. (7)-(8), sharing the denominator s^2 + A1 s + A2.

    ``BP2 = H_bp (omega0/Q) s / (s^2 + (omega0/Q) s + omega0^2)`` with centre
    gain ``H_bp = A3/A1``; ``LP2 = H_lp omega0^2 / (s^2 + (omega0/Q) s + omega0^2)``
    with DC gain ``H_lp = A4/A2``.  For the paper's model the semi-symbolic
    gains of eq. (8) are 1.1135 and 0.7333.

    Attributes
    ----------
    omega0 : float
        Pole frequency sqrt(A2), rad/s.
    Q : float
        Pole quality factor sqrt(A2)/A1 (<= 0.5 whenever the poles are real).
    bandpass_center_gain : float
        A3/A1, the band-pass gain at omega0.
    lowpass_dc_gain : float
        A4/A2, the low-pass gain at DC.
    tau : float
        The transport delay, s (realized separately).
    """

    omega0: float
    Q: float
    bandpass_center_gain: float
    lowpass_dc_gain: float
    tau: float = 0.0

    @classmethod
    def from_coeffs(cls, coeffs: PilotCoeffs) -> Decomposition:
        """Split a coefficient model into BP2 + LP2."""
        w0 = math.sqrt(coeffs.A2)
        return cls(omega0=w0, Q=w0 / coeffs.A1, bandpass_center_gain=coeffs.A3 / coeffs.A1,
                   lowpass_dc_gain=coeffs.A4 / coeffs.A2, tau=coeffs.tau)

    @property
    def f0_hz(self) -> float:
        """Pole frequency in Hz."""
        return self.omega0 / (2.0 * math.pi)

    @property
    def bandwidth(self) -> float:
        """omega0/Q = A1, rad/s."""
        return self.omega0 / self.Q

    def to_coeffs(self) -> PilotCoeffs:
        """Sum the sections back into one coefficient model."""
        A1 = self.omega0 / self.Q
        A2 = self.omega0 ** 2
        return PilotCoeffs(A1=A1, A2=A2, A3=self.bandpass_center_gain * A1,
                           A4=self.lowpass_dc_gain * A2, tau=self.tau)

    def bandpass(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """BP2(j omega), no delay."""
        s = 1j * np.asarray(omega, dtype=np.float64)
        bw = self.bandwidth
        return np.asarray(self.bandpass_center_gain * bw * s
                          / (s * s + bw * s + self.omega0 ** 2), dtype=np.complex128)

    def lowpass(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """LP2(j omega), no delay."""
        s = 1j * np.asarray(omega, dtype=np.float64)
        w2 = self.omega0 ** 2
        return np.asarray(self.lowpass_dc_gain * w2 / (s * s + self.bandwidth * s + w2),
                          dtype=np.complex128)

    def to_dict(self) -> dict[str, float]:
        """Return the fields as a plain dict (for JSON)."""
        return {"omega0": self.omega0, "f0_hz": self.f0_hz, "Q": self.Q,
                "bandpass_center_gain": self.bandpass_center_gain,
                "lowpass_dc_gain": self.lowpass_dc_gain, "tau": self.tau}

    def _repr_html_(self) -> str:
        """The sections' figures as an HTML table (Jupyter's display)."""
        rows = [("omega0", self.omega0, "rad/s", "pole frequency"),
                ("f0_hz", self.f0_hz, "Hz", "pole frequency"),
                ("Q", self.Q, "", "pole quality factor"),
                ("bandpass_center_gain", self.bandpass_center_gain, "", "BP2 gain at omega0 (A3/A1)"),
                ("lowpass_dc_gain", self.lowpass_dc_gain, "", "LP2 gain at DC (A4/A2)"),
                ("tau", self.tau, "s", "transport delay (realized separately)")]
        return html_block("Decomposition: F = BP2 + LP2", html_table(rows, header=("", "value", "unit", "")))


def _complex_div(a: ArrayLike, b: ArrayLike) -> NDArray[np.complex128]:
    """``a / b`` with both scaled by the size of ``b`` first, part by part: numpy's complex
    division overflows in its reciprocal for a subnormal ``b`` (1e-309 / 1e-309 gave NaN)."""
    ac = np.asarray(a, dtype=np.complex128)
    bc = np.asarray(b, dtype=np.complex128)
    m = np.maximum(np.abs(bc.real), np.abs(bc.imag))
    m = np.where(m > 0.0, m, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        an = (ac.real / m) + 1j * (ac.imag / m)
        bn = (bc.real / m) + 1j * (bc.imag / m)
        return np.asarray(an / bn, dtype=np.complex128)


def _check_coefficient_range(p: PilotParams) -> None:
    """Refuse time constants whose coefficient form (paper eq. 2) leaves the float range.

    A1 = (T1 + T2)/(T1 T2) and A2 = 1/(T1 T2) must be finite and > 0, and A3, A4 finite and,
    for K != 0, non-zero: T1 = T2 = 1e-200 (A2 = 1e400) or T1 = T2 = 1e300 (A2 = 1e-600) cannot
    be simulated, fitted or realized, so they are refused here, once, with the rule named.
    """
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        prod = np.float64(p.T1) * np.float64(p.T2)
        coeffs = {"A1": (np.float64(p.T1) + p.T2) / prod, "A2": 1.0 / prod,
                  "A3": np.float64(p.K) * p.T3 / prod, "A4": np.float64(p.K) / prod}
    bad = [k for k, v in coeffs.items()
           if not np.isfinite(v) or (k in ("A1", "A2") and v <= 0.0) or (p.K != 0.0 and v == 0.0)]
    if bad:
        def show(k: str) -> str:
            v = float(coeffs[k])
            return f"{k} overflows" if not math.isfinite(v) else f"{k} = {v:.3g}"

        shown = ", ".join(show(k) for k in bad)
        raise ParameterError(
            f"K={p.K!r}, T1={p.T1!r}, T2={p.T2!r}, T3={p.T3!r} give coefficients outside the float "
            f"range ({shown}; A1 = (T1+T2)/(T1 T2), A2 = 1/(T1 T2), A3 = K T3/(T1 T2), "
            "A4 = K/(T1 T2) must be finite and non-zero)"
        )


PilotModel = Union[PilotParams, PilotCoeffs]


def _form_html(title: str, model: PilotParams | PilotCoeffs, keys: tuple[str, ...]) -> str:
    rows = [(k, getattr(model, k), PARAMETERS[k].unit, PARAMETERS[k].description) for k in keys]
    return html_block(title, html_table(rows, header=("parameter", "value", "unit", "meaning")))


def model_from_dict(data: Mapping[str, Any], *, where: str = "model") -> PilotModel:
    """Build a model from its JSON form.

    Accepts ``{"K","T1","T2","T3","tau"}`` (a :class:`PilotParams`) or
    ``{"A1","A2","A3","A4","tau"}`` (a :class:`PilotCoeffs`); ``tau`` defaults
    to 0.  Keys are matched case-sensitively first, then case-insensitively.
    Other keys are ignored.

    Raises
    ------
    ParameterError
        When neither key set is complete, or a value breaks its rule.
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where}: expected a JSON object, got {type(data).__name__}")
    lower = {str(k).lower(): v for k, v in data.items()}

    def pick(keys: tuple[str, ...]) -> dict[str, Any] | None:
        out: dict[str, Any] = {}
        for k in keys:
            if k in data:
                out[k] = data[k]
            elif k.lower() in lower:
                out[k] = lower[k.lower()]
            elif k == "tau":
                out[k] = 0.0
            else:
                return None
        return out

    try:
        params = pick(PARAM_KEYS)
        if params is not None:
            return PilotParams(**params)
        coeffs = pick(COEFF_KEYS)
        if coeffs is not None:
            return PilotCoeffs(**coeffs)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    # The output of `pilotmodel model --json` nests the forms: read it as well.
    for key in ("params", "coefficients"):
        inner = data.get(key)
        if isinstance(inner, Mapping):
            return model_from_dict(inner, where=f"{where} ({key})")
    raise ParameterError(
        f"{where}: expected the keys K, T1, T2, T3, tau or A1, A2, A3, A4, tau; "
        f"got {sorted(map(str, data))}"
    )
