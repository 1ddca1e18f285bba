"""Stage designers: a vectorized search over capacitor pairs from the capacitor series, resistors
from the stage equations snapped to the resistor series (or built as series pairs), the candidate
whose snapped values realize the stage's coefficients best, all resistors in range.

The design equations are those of :mod:`pilotmodel.circuits.stages` solved for the parts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import RealizabilityError
from ..model import PilotCoeffs
from .eseries import SERIES, snap_array
from .spec import SynthesisSpec

__all__ = ["design_allpass1", "design_mfb_bp", "design_sk_lp", "design_tow_thomas"]

# ----------------------------------------------------------------------------------------------
# stage designers: vectorized search over capacitor pairs, snapped resistors, best realized error
# ----------------------------------------------------------------------------------------------

#: Realized-coefficient error a candidate may give up against the best one to use smaller
#: capacitors (cheaper, smaller film parts): 0.05 %, a tenth of an E96 step.
_ERROR_SLACK = 5e-4
#: Stage coefficient error above which series pairs of resistors are tried (0.2 %).
_PAIR_THRESHOLD = 2e-3


@dataclass(frozen=True, kw_only=True, slots=True)
class _Choice:
    values: dict[str, float]
    ideal: dict[str, float]
    error: float
    in_range: bool


def _pair_array(x: NDArray[np.float64], series: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two series values a + b closest to x, each about x/2 (a series pair breaks the E-series lattice)."""
    n = len(SERIES[series])
    base = snap_array(x / 2.0, series)
    best_a, best_b = base, snap_array(np.maximum(x - base, 1e-30), series)
    best_e = np.abs(best_a + best_b - x)
    for k in range(-8, 9):
        a = snap_array(base * 10.0 ** (k / n), series)
        rest = x - a
        b = snap_array(np.where(rest > 0, rest, 1.0), series)
        e = np.where(rest > 0, np.abs(a + b - x), np.inf)
        better = e < best_e
        best_a, best_b, best_e = (
            np.where(better, a, best_a),
            np.where(better, b, best_b),
            np.minimum(e, best_e),
        )
    return best_a, best_b


def _select(
    spec: SynthesisSpec,
    caps: dict[str, NDArray[np.float64]],
    physical: dict[str, NDArray[np.float64]],
    err: NDArray[np.float64],
    feasible: NDArray[np.bool_],
) -> tuple[int, bool]:
    """Index of the best candidate: in range, lowest error, then the smallest capacitors."""
    lo, hi = spec.r_min, spec.r_max
    viol = np.zeros(err.shape)
    for v in physical.values():
        viol = np.maximum(viol, np.maximum(np.log(lo / v), np.log(v / hi)))
    ok = feasible & (viol <= 1e-12)
    if np.any(ok):
        score = np.where(ok, err, np.inf)
        # among near-best candidates prefer the smallest capacitors (cheaper film parts)
        best = float(np.min(score))
        csum = sum(caps.values())
        return int(np.argmin(np.where(score <= best + _ERROR_SLACK, csum, np.inf))), True
    return int(np.argmin(np.where(feasible, viol * 1e3 + err, np.inf))), False


def _pick(
    spec: SynthesisSpec,
    caps: dict[str, NDArray[np.float64]],
    ideal: dict[str, NDArray[np.float64]],
    realized: Callable[[dict[str, NDArray[np.float64]]], NDArray[np.float64]],
    what: str,
) -> _Choice:
    """Snap every resistor in ``ideal``, evaluate ``realized`` error, keep the best candidate.

    When the best single-resistor candidate misses the stage coefficients by more than
    ``_PAIR_THRESHOLD`` (products R C of E96 and E24 values lie on a lattice 2.4 % apart, so a
    coefficient set by one R C product can be 1.2 % off whatever the capacitor) and
    ``spec.series_pairs`` is on, every resistor may be built as two series parts of about half
    the value each, which brings the error to a few 0.01 %.
    """
    shape = next(iter(caps.values())).shape
    feasible = np.ones(shape, dtype=bool)
    for v in ideal.values():
        feasible &= np.isfinite(v) & (v > 0)
    if not np.any(feasible):
        raise RealizabilityError(
            f"{what}: no capacitor pair from {spec.cap_series} in the searched range "
            "gives positive resistor values"
        )
    safe = {k: np.where(feasible, v, 1.0) for k, v in ideal.items()}
    snapped = {k: snap_array(v, spec.series) for k, v in safe.items()}
    allv = {**caps, **snapped}
    err = np.where(feasible, realized(allv), np.inf)
    i, in_range = _select(spec, caps, snapped, err, feasible)
    idx = np.unravel_index(i, shape)
    ideal_out = {
        **{k: float(v[idx]) for k, v in caps.items()},
        **{k: float(v[idx]) for k, v in ideal.items()},
    }
    values = {k: float(v[idx]) for k, v in allv.items()}
    error = float(err[idx])
    if spec.series_pairs and error > _PAIR_THRESHOLD:
        pairs = {k: _pair_array(v, spec.series) for k, v in safe.items()}
        phys = {**{k: a for k, (a, _) in pairs.items()}, **{k + "_2": b for k, (_, b) in pairs.items()}}
        sums = {k: a + b for k, (a, b) in pairs.items()}
        err2 = np.where(feasible, realized({**caps, **sums}), np.inf)
        j, ok2 = _select(spec, caps, phys, err2, feasible)
        jdx = np.unravel_index(j, shape)
        if (ok2 or not in_range) and float(err2[jdx]) < error / 2:
            idx, in_range, error = jdx, ok2, float(err2[jdx])
            values = {k: float(v[idx]) for k, v in caps.items()}
            ideal_out = {k: float(v[idx]) for k, v in caps.items()}
            for k, (a, b) in pairs.items():
                values[k], values[k + "_2"] = float(a[idx]), float(b[idx])
                x = float(ideal[k][idx])
                ideal_out[k] = x * values[k] / (values[k] + values[k + "_2"])
                ideal_out[k + "_2"] = x - ideal_out[k]
    return _Choice(values=values, ideal=ideal_out, error=error, in_range=in_range)


def _rel(a: NDArray[np.float64], b: float) -> NDArray[np.float64]:
    return np.abs(a / b - 1.0) if b != 0 else np.zeros_like(a)


def _grid(spec: SynthesisSpec) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    c = spec.capacitor_candidates()
    return np.meshgrid(c, c, indexing="ij")


def design_sk_lp(spec: SynthesisSpec, *, w2: float, bw: float, k: float) -> _Choice:
    """Sallen-Key unity-gain LP, den s^2 + bw s + w2, DC gain 0 < k <= 1 via R1a/R1b.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> choice = design_sk_lp(SynthesisSpec(), w2=7.1429, bw=6.4286, k=0.7333)   # the paper's LP2
    >>> sorted(choice.values), choice.in_range
    (['C1', 'C2', 'R1a', 'R1b', 'R2'], True)
    """
    c1, c2 = _grid(spec)  # c1 feedback, c2 ground
    P = 1.0 / (w2 * c1 * c2)  # R1p R2
    S = bw / (w2 * c2)  # R1p + R2
    disc = S * S - 4.0 * P
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, np.nan))
    best: _Choice | None = None
    for sign in (1.0, -1.0):
        r1p = (S + sign * sq) / 2.0
        r2 = P / r1p
        ideal = {"R1a": r1p / k, "R2": r2}
        if k < 1.0 - 1e-9:
            ideal["R1b"] = r1p / (1.0 - k)

        def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
            if "R1b" in v:
                kk = v["R1b"] / (v["R1a"] + v["R1b"])
                rp = v["R1a"] * v["R1b"] / (v["R1a"] + v["R1b"])
            else:
                kk, rp = np.ones_like(v["R1a"]), v["R1a"]
            pw2 = 1.0 / (v["C1"] * v["C2"] * rp * v["R2"])
            pbw = (rp + v["R2"]) / (v["C1"] * rp * v["R2"])
            return np.maximum.reduce([_rel(pw2, w2), _rel(pbw, bw), _rel(kk * pw2, k * w2)])

        ch = _pick(spec, {"C1": c1, "C2": c2}, ideal, realized, "Sallen-Key low-pass")
        if best is None or (ch.in_range, -ch.error) > (best.in_range, -best.error):
            best = ch
    assert best is not None
    return best


def design_mfb_bp(spec: SynthesisSpec, *, w2: float, bw: float, b: float, what: str) -> _Choice:
    """MFB band-pass -(b s)/(s^2 + bw s + w2) with Cb = m Ca (any ratio from the series)."""
    ca, cb = _grid(spec)
    r3 = (ca + cb) / (ca * cb * bw)
    r1 = 1.0 / (b * ca)
    g2 = w2 * ca * cb * r3 - 1.0 / r1
    r2 = np.where(g2 > 0, 1.0 / np.where(g2 > 0, g2, 1.0), np.nan)

    def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        cc = v["Ca"] * v["Cb"] * v["R3"]
        pbw = (v["Ca"] + v["Cb"]) / cc
        pw2 = (1.0 / v["R1"] + 1.0 / v["R2"]) / cc
        pb = 1.0 / (v["R1"] * v["Ca"])
        return np.maximum.reduce([_rel(pw2, w2), _rel(pbw, bw), _rel(pb, b)])

    return _pick(spec, {"Ca": ca, "Cb": cb}, {"R1": r1, "R2": r2, "R3": r3}, realized, what)


def design_allpass1(spec: SynthesisSpec, *, p: float) -> _Choice:
    """First-order all-pass (p - s)/(p + s): R C = 1/p.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec
    >>> choice = design_allpass1(SynthesisSpec(), p=3.0)
    >>> r = choice.values["R"] + choice.values.get("R_2", 0.0)       # a series pair where needed
    >>> round(1.0 / (r * choice.values["C"]), 2)                      # p = 1/(R C), rad/s
    3.0
    """
    c = spec.capacitor_candidates()
    r = 1.0 / (p * c)

    def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        return _rel(1.0 / (v["R"] * v["C"]), p)

    return _pick(spec, {"C": c}, {"R": r}, realized, "first-order all-pass")


def design_tow_thomas(spec: SynthesisSpec, *, c: PilotCoeffs) -> _Choice:
    """Tow-Thomas biquad: bp = -(|A3| s)/D, lp = |A4|/D, D = s^2 + A1 s + A2 (R5 = R6)."""
    c1, c2 = _grid(spec)
    a3 = abs(c.A3) if c.A3 != 0 else c.A1
    a4 = abs(c.A4)
    r2 = 1.0 / (c.A1 * c1)
    r1 = 1.0 / (a3 * c1)
    if a4 > 0:
        r3 = 1.0 / (a4 * r1 * c1 * c2)
    else:
        r3 = 1.0 / (math.sqrt(c.A2) * np.sqrt(c1 * c2))
    r4 = 1.0 / (c.A2 * r3 * c1 * c2)

    def realized(v: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        pa1 = 1.0 / (v["R2"] * v["C1"])
        pa2 = 1.0 / (v["R3"] * v["R4"] * v["C1"] * v["C2"])
        pa3 = 1.0 / (v["R1"] * v["C1"])
        pa4 = 1.0 / (v["R1"] * v["R3"] * v["C1"] * v["C2"])
        errs = [_rel(pa1, c.A1), _rel(pa2, c.A2), _rel(pa3, a3)]
        if a4 > 0:
            errs.append(_rel(pa4, a4))
        return np.maximum.reduce(errs)

    return _pick(
        spec, {"C1": c1, "C2": c2}, {"R1": r1, "R2": r2, "R3": r3, "R4": r4}, realized, "Tow-Thomas biquad"
    )
