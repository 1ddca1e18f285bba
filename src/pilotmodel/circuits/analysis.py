"""Analysis of a design: realized coefficients and their deviation, sensitivities, bias-current check.

All figures come from the snapped part values through the closed-form stage
transfer functions (ideal op-amps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model import PilotCoeffs
from .design import Design
from .opamps import OpAmpSpec
from .stages import stage_transfer
from .target import natural_frequency

__all__ = ["BiasCheck", "Realized", "Sensitivity", "bias_check", "realized", "sensitivity"]


def _omega_grid(design: Design) -> NDArray[np.float64]:
    w0 = natural_frequency(design.target.den)
    return w0 * np.logspace(-2, 2, 161)


def _h(num: NDArray[np.float64], den: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.complex128]:
    s = 1j * w
    return np.asarray(np.polyval(num, s) / np.polyval(den, s), dtype=np.complex128)


def _dc_group_delay(num: NDArray[np.float64], den: NDArray[np.float64]) -> float:
    n = np.trim_zeros(num[::-1], "f")
    d = np.trim_zeros(den[::-1], "f")
    gn = n[1] / n[0] if n.size > 1 else 0.0
    gd = d[1] / d[0] if d.size > 1 else 0.0
    return float(gd - gn)


def _levy(h: NDArray[np.complex128], w: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """Least-squares (A1, A2, A3, A4) of (A3 s + A4)/(s^2 + A1 s + A2) matching h(jw) (Levy's method)."""
    s = 1j * w
    # A3 s + A4 - h A1 s - h A2 = h s^2
    cols = np.stack([-h * s, -h, s, np.ones_like(s)], axis=1)
    rhs = h * s * s
    scale = 1.0 / np.maximum(np.abs(s * s), 1e-12)
    a = np.concatenate([(cols * scale[:, None]).real, (cols * scale[:, None]).imag])
    b = np.concatenate([(rhs * scale).real, (rhs * scale).imag])
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    return float(x[0]), float(x[1]), float(x[2]), float(x[3])


@dataclass(frozen=True, kw_only=True, slots=True)
class Realized:
    """What the snapped values realize, and the deviation from the target.

    ``coefficients`` are the best-fitting (A1..A4) of the filter part (exact for
    the state-variable topology, whose LP and BP share their poles);
    ``poles`` all poles of the filter part (the paper topology has four: two
    per biquad, equal only up to the part values); ``delay`` the all-pass
    chain's DC group delay (s); ``response_deviation`` is
    max |H_realized - H_target| / max |H_target| over 0.01..100 omega0 with the
    rational delay included.  A cascade's target is any num/den: its ``coefficients`` and
    ``coefficient_errors`` are empty.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> r = realized(d)
    >>> sorted(r.coefficients), r.response_deviation < 0.005, round(r.delay, 2)
    (['A1', 'A2', 'A3', 'A4'], True, 0.67)
    """

    coefficients: dict[str, float]
    coefficient_errors: dict[str, float]
    poles: tuple[complex, ...]
    zeros: tuple[complex, ...]
    dc_gain: float
    delay: float
    delay_target: float
    delay_approximation: float
    response_deviation: float
    filter_deviation: float
    sections: dict[str, dict[str, float]]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready figures."""
        return {
            "coefficients": self.coefficients,
            "coefficient_errors": self.coefficient_errors,
            "poles": [{"re": p.real, "im": p.imag} for p in self.poles],
            "zeros": [{"re": z.real, "im": z.imag} for z in self.zeros],
            "dc_gain": self.dc_gain,
            "delay": self.delay,
            "delay_target": self.delay_target,
            "delay_approximation": self.delay_approximation,
            "response_deviation": self.response_deviation,
            "filter_deviation": self.filter_deviation,
            "sections": self.sections,
        }


def _biquad(num: NDArray[np.float64], den: NDArray[np.float64], kind: str) -> dict[str, float]:
    num, den = num / den[0], den / den[0]
    w0 = math.sqrt(den[2])
    q = w0 / den[1]
    g = num[-1] / den[2] if kind == "lp" else -num[0] / den[1]
    return {
        "omega0": w0,
        "f0_hz": w0 / (2 * math.pi),
        "Q": float(q),
        ("dc_gain" if kind == "lp" else "center_gain"): float(abs(g)),
    }


def realized(design: Design) -> Realized:
    """Realized transfer function of ``design`` (snapped values, ideal op-amps) and its deviation.

    Returns
    -------
    Realized
        (example there)

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> r = realized(design)
    >>> round(r.coefficients["A1"], 2), round(r.delay, 4), r.response_deviation < 0.01
    (6.43, 0.6663, True)
    """
    c = design.target
    w = _omega_grid(design)
    fn, fd = design.transfer(upto=design.filter_node)
    hf = _h(fn, fd, w)
    hft = _h(c.num, c.den, w)
    # the filter node may carry -F (an inverting all-pass section restores the sign)
    sign = 1.0 if np.real(np.vdot(hft, hf)) >= 0 else -1.0
    fn, hf = sign * fn, sign * hf
    coeffs: dict[str, float] = {}
    errs: dict[str, float] = {}
    if isinstance(c, PilotCoeffs):  # (the cascade's target is any num/den: no A1..A4 to fit)
        a1, a2, a3, a4 = _levy(hf, w)
        coeffs = {"A1": a1, "A2": a2, "A3": a3, "A4": a4}
        target = c.to_dict()
        errs = {k: (v - target[k]) / target[k] if target[k] != 0 else v for k, v in coeffs.items()}
    num, den = design.transfer()
    tn, td = design.target_transfer()
    ht = _h(tn, td, w)
    dev = float(np.max(np.abs(_h(num, den, w) - ht)) / np.max(np.abs(ht)))
    fdev = float(np.max(np.abs(hf - hft)) / np.max(np.abs(hft)))
    delay = _dc_group_delay(num, den) - _dc_group_delay(fn, fd)
    sections: dict[str, dict[str, float]] = {}
    for st in design.stages:
        tf = stage_transfer(st)
        if st.kind == "sk_lp":
            sections["lowpass"] = _biquad(*tf["out"][0], "lp")
        elif st.kind == "mfb_bp":
            sections["bandpass"] = _biquad(*tf["out"][0], "bp")
        elif st.kind == "tow_thomas":
            sections["bandpass"] = _biquad(*tf["bp"][0], "bp")
            sections["lowpass"] = _biquad(*tf["lp"][0], "lp")
    return Realized(
        coefficients=coeffs,
        coefficient_errors=errs,
        poles=tuple(complex(p) for p in np.roots(fd)),
        zeros=tuple(complex(z) for z in np.roots(fn)),
        dc_gain=float(fn[-1] / fd[-1]),
        delay=delay,
        delay_target=c.tau,
        delay_approximation=design.delay.dc_group_delay,
        response_deviation=dev,
        filter_deviation=fdev,
        sections=sections,
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class Sensitivity:
    """Frequency-response sensitivity of the filter part to each passive part.

    ``per_part[ref]`` = max over omega of |dH/d ln x| / max |H| (a 1 % change of
    the part moves the response by about that many percent of its peak).
    ``spread`` = sqrt(sum (S tol)^2): the predicted relative response spread (1 sigma
    if tolerances are 3 sigma: divide by 3).

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> s = sensitivity(d)
    >>> s.max_part in s.per_part, 0.2 < s.max_value < 5, 0 < s.spread < 0.2
    (True, True, True)
    """

    per_part: dict[str, float]
    max_part: str
    max_value: float
    spread: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready figures."""
        return {
            "per_part": self.per_part,
            "max_part": self.max_part,
            "max": self.max_value,
            "predicted_spread": self.spread,
        }


def sensitivity(design: Design, *, rel_step: float = 1e-4) -> Sensitivity:
    """Normalized sensitivities of the filter part (before the delay) to every passive part.

    Parameters
    ----------
    design : Design
    rel_step : float
        Relative change of each part for the finite difference.

    Returns
    -------
    Sensitivity
        (example there)

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> s = sensitivity(design)
    >>> s.max_part, round(s.max_value, 2)
    ('R6', 1.05)
    """
    w = _omega_grid(design)
    fn, fd = design.transfer(upto=design.filter_node)
    h0 = _h(fn, fd, w)
    peak = float(np.max(np.abs(h0)))
    per: dict[str, float] = {}
    spread2 = 0.0
    for p in design.parts:
        if p.kind == "OPAMP":
            continue
        n1, d1 = design.transfer({p.ref: p.value * (1 + rel_step)}, upto=design.filter_node)
        s = float(np.max(np.abs(_h(n1, d1, w) - h0)) / (rel_step * peak))
        per[p.ref] = s
        spread2 += (s * p.tolerance) ** 2
    ref = max(per, key=lambda k: per[k]) if per else ""
    return Sensitivity(per_part=per, max_part=ref, max_value=per.get(ref, 0.0), spread=math.sqrt(spread2))


@dataclass(frozen=True, kw_only=True, slots=True)
class BiasCheck:
    """Input-bias DC error estimate of one op-amp: Ib times the larger DC source resistance.

    Attributes
    ----------
    opamp, stage : str
        Its reference and stage.
    r_plus, r_minus : float
        DC source resistance at the + and - inputs, Ω.
    error_v : float
        Ib x max(r_plus, r_minus), V.
    warn : bool
        ``error_v`` above the threshold.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> from pilotmodel.circuits import get_opamp
    >>> checks = bias_check(design, get_opamp("TL072"))
    >>> isinstance(checks[0], BiasCheck), any(c.warn for c in checks)    # JFET inputs: pA of bias
    (True, False)
    """

    opamp: str
    stage: str
    r_plus: float
    r_minus: float
    error_v: float
    warn: bool

    def to_dict(self) -> dict[str, object]:
        """JSON-ready figures."""
        return {
            "opamp": self.opamp,
            "stage": self.stage,
            "r_plus": self.r_plus,
            "r_minus": self.r_minus,
            "error_v": self.error_v,
            "warn": self.warn,
        }


def bias_check(design: Design, spec: OpAmpSpec | None, *, threshold: float = 1e-3) -> tuple[BiasCheck, ...]:
    """DC error estimates from input bias current x source resistance, per op-amp.

    The DC resistance at each op-amp input is the Thevenin resistance with the
    capacitors open and the circuit input, ground and every op-amp output as
    zero-impedance nodes.  ``warn`` when Ib x max(R+, R-) exceeds ``threshold`` (V).

    Examples
    --------
    >>> from pilotmodel.circuits import get_opamp
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> any(b.warn for b in bias_check(d, get_opamp("TL072")))  # 65 pA: microvolts
    False
    >>> any(b.warn for b in bias_check(d, get_opamp("LM358")))  # 20 nA on hundreds of kOhm
    True
    """
    if spec is None:
        return ()
    fixed = {"0", design.input_node}
    for p in design.parts:
        if p.kind == "OPAMP":
            fixed.add(p.nodes[2])
    nodes = sorted({n for p in design.parts for n in p.nodes} - fixed)
    idx = {n: i for i, n in enumerate(nodes)}
    g = np.zeros((len(nodes), len(nodes)))
    for p in design.parts:
        if p.kind != "R":
            continue
        a, b = p.nodes
        y = 1.0 / p.value
        for x in (a, b):
            if x in idx:
                g[idx[x], idx[x]] += y
        if a in idx and b in idx:
            g[idx[a], idx[b]] -= y
            g[idx[b], idx[a]] -= y
    g += np.eye(len(nodes)) * 1e-15  # a node reached only through capacitors: bias current has no path
    zinv = np.linalg.inv(g) if nodes else np.zeros((0, 0))
    out = []
    for p in design.parts:
        if p.kind != "OPAMP":
            continue
        rs = [float(zinv[idx[n], idx[n]]) if n in idx else 0.0 for n in p.nodes[:2]]
        err = spec.ib * max(rs)
        out.append(
            BiasCheck(
                opamp=p.ref, stage=p.stage, r_plus=rs[0], r_minus=rs[1], error_v=err, warn=err > threshold
            )
        )
    return tuple(out)
