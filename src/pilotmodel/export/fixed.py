"""Fixed-point (Q15, Q31) design of the exact discrete filter: scaling, coefficients, error bound.

Notes
-----
Every quantity is stored as a fraction of a full scale, as an integer of ``B`` bits
(``B = 16`` for Q15, ``32`` for Q31; ``W = 2^(B-1)`` is one full scale):

- the input ``u`` as ``u / U`` with ``U = max(|lo|, |hi|)`` of the stated input range;
- state ``i`` as ``X_i / S_i``; the output as ``y / S_y``.

**No overflow (L1 scaling).**  From rest, a state is a weighted sum of the delayed input
samples, ``X_i[n] = sum_j K_n[j] u_j``; the weights of every sample after the first are the
steady impulse response ``h_i`` and the first sample's weight is a start term ``s_i[n]``
(the start from rest reads it differently), so
``|X_i[n]| <= U (||h_i||_1 + max_n |s_i[n]|) = B_i`` for every input within the range, and
the bound is reached by the input ``U sign(K_n[j])``.  The scale is ``S_i = B_i (1 + m)``
with a margin ``m`` (first 1/8) that must cover the accumulated rounding errors; the
design is then checked on the *quantized* coefficients — the bound of each state of the
quantized recursion, plus the largest error its roundings can add, stays below one full
scale — and the margin is doubled until it does.  The same for the output.

**No overflow inside a step.**  Each state update is ``s_i += round(acc / 2^F_i)`` with
``acc = sum_j c_ij s_j + a_i p + b_i v`` in a ``2B``-bit accumulator; the integer
coefficients of a row are chosen so that ``sum |c| <= W - 1``, hence
``|acc| < W^2 = 2^(2B-2)``: the accumulator cannot overflow, and ``F_i`` (the row's
binary point) is the largest that allows it.  Results are saturated (and counted) as a
last guard that the analysis says is never reached.

**Error bound.**  Against the exact response of the continuous model to inputs within the
range, the output error is at most ``S_y`` times

- ``sup_n sum_j |K_n[j] - Kq_n[j]|``: the quantized coefficients (computed from the
  impulse responses of the ideal and of the quantized recursion);
- ``sum_i ||g_i||_1 / (2W)``: one rounding of at most half a unit per state update, ``g_i``
  the response of the output to an error in state ``i``;
- ``1/(2W)``: the rounding of the output;
- with the ``double`` interface, ``(1/W) (||hq||_1 + max|sq|)``: the rounding of the input
  to ``B`` bits (a full unit at the top of the range, which saturates to ``W - 1``).

The impulse responses are summed until they decay below 1e-17 of their size (the
recursion must be stable; an integrator has no finite L1 norm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ._discrete import DiscreteFilter, recursion_kernels

__all__ = ["FixedDesign", "FixedPrecision", "design_fixed"]

FixedPrecision = Literal["q15", "q31"]


@dataclass(frozen=True, kw_only=True, slots=True)
class FixedDesign:
    """A fixed-point realization of a :class:`DiscreteFilter` and its guarantees.

    Attributes
    ----------
    precision : {"q15", "q31"}
    bits : int
        Word length B (16 or 32); the accumulator has 2B bits.
    input_range : (float, float)
        The stated input range; inputs are scaled by ``input_scale = max(|lo|, |hi|)``.
    state_scale, output_scale : ndarray, float
        Full scale of each state and of the output (their units per ``W``).
    coef, shift : ndarray
        Integer coefficients of each state update, columns (states..., previous input,
        current input), and the row's binary point ``F_i``.
    out_coef, out_shift
        The same for the output row.
    state_bound, output_bound : ndarray, float
        Largest magnitude the quantized recursion can reach for inputs in the range, as a
        fraction of full scale (rounding included): all < 1.
    error_bound : float
        Largest output error against the exact response (output units) with integer
        input (the input taken as exact).
    error_bound_double : float
        The same for the ``double`` interface (input rounding included).
    error_parts : dict
        The bound's terms (output units): ``coefficients``, ``state_rounding``,
        ``output_rounding``, ``input_rounding``.
    margin : float
        Headroom factor used over the L1 bounds.
    """

    precision: FixedPrecision
    bits: int
    input_range: tuple[float, float]
    input_scale: float
    state_scale: NDArray[np.float64]
    output_scale: float
    coef: NDArray[np.int64]
    shift: NDArray[np.int64]
    out_coef: NDArray[np.int64]
    out_shift: int
    state_bound: NDArray[np.float64]
    output_bound: float
    error_bound: float
    error_bound_double: float
    error_parts: dict[str, float]
    margin: float

    @property
    def full_scale(self) -> int:
        """W = 2^(B-1)."""
        return 1 << (self.bits - 1)

    def summary(self) -> dict[str, object]:
        """The design's numbers as plain data (for JSON and the generated comments)."""
        return {"precision": self.precision, "bits": self.bits,
                "input_range": list(self.input_range), "input_scale": self.input_scale,
                "state_scale": self.state_scale.tolist(), "output_scale": self.output_scale,
                "state_peak_fraction": self.state_bound.tolist(),
                "output_peak_fraction": self.output_bound,
                "error_bound": self.error_bound, "error_bound_double_interface":
                self.error_bound_double, "error_parts": dict(self.error_parts),
                "margin": self.margin}


def _quantize_row(values: NDArray[np.float64], bits: int) -> tuple[NDArray[np.int64], int]:
    """Integers c and F with c / 2^F ~ values and sum |c| <= W - 1 (largest such F)."""
    W = 1 << (bits - 1)
    top = 2 * bits - 2  # a shift the accumulator type can take
    total = float(np.sum(np.abs(values)))
    if total == 0.0:
        return np.zeros(values.size, dtype=np.int64), 0
    F = min(top, math.floor(math.log2((W - 1) / total)) + 1)
    while F >= 0:
        q = np.round(values * 2.0 ** F).astype(np.int64)
        if int(np.sum(np.abs(q))) <= W - 1:
            return q, F
        F -= 1
    raise ParameterError(f"a coefficient row sums to {total:.6g} in units of the state scales: "
                         f"too large for {bits}-bit fixed point")


def sup_gain(ss: NDArray[np.float64], start: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sup_n sum_j |K_n[j]| = sup_n (sum_{m<n} |ss[m]| + |start[n]|)`` (rows: states).

    Exact over the computed length (the responses have decayed below 1e-17 by then, so
    beyond it the sum is ``||ss||_1``); the input ``sign(K_n)`` at the maximizing n reaches it.
    """
    cum = np.cumsum(np.abs(ss), axis=-1)
    before = np.concatenate([np.zeros((*ss.shape[:-1], 1)), cum[..., :-1]], axis=-1)
    return np.asarray(np.maximum(np.max(before + np.abs(start), axis=-1), cum[..., -1]))


def _state_noise(Phi: NDArray[np.float64], L: int) -> NDArray[np.float64]:
    """sum_k |Phi^k| elementwise (k = 0..L-1): how state roundings accumulate in the states."""
    n = Phi.shape[0]
    acc = np.zeros((n, n))
    P = np.eye(n)
    for _ in range(L):
        acc += np.abs(P)
        P = Phi @ P
    return acc


def design_fixed(f: DiscreteFilter, *, precision: FixedPrecision, input_range: tuple[float, float]
                 ) -> FixedDesign:
    """Scale and quantize ``f`` for Q15 or Q31 so that no overflow can occur on the input range.

    Parameters
    ----------
    f : DiscreteFilter
        The exact discrete filter (stable, delay of at least one sample).
    precision : {"q15", "q31"}
    input_range : (lo, hi)
        Inputs are guaranteed within it (the ``double`` interface clamps to it).

    Returns
    -------
    FixedDesign

    Raises
    ------
    ParameterError
        For an unstable model, a delay under one sample, or an empty input range.

    Examples
    --------
    >>> from pilotmodel.export import discretize
    >>> f = discretize([7.1587, 5.2381], [1.0, 6.4286, 7.1429], 0.66667, rate_hz=50.0)
    >>> d = design_fixed(f, precision="q31", input_range=(-1.0, 1.0))
    >>> bool(d.state_bound.max() < 1 and d.output_bound < 1), d.error_bound < 1e-6
    (True, True)
    """
    if precision not in ("q15", "q31"):
        raise ParameterError(f"fixed-point precision must be 'q15' or 'q31', got {precision!r}")
    bits = 16 if precision == "q15" else 32
    lo, hi = float(input_range[0]), float(input_range[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--input-range must be LO:HI with LO < HI, got {lo:g}:{hi:g}")
    U = max(abs(lo), abs(hi))
    if f.tau < f.dt * (1.0 - 1e-9):
        raise ParameterError(f"the delay tau = {f.tau:g} s is under one sample at {f.rate_hz:g} Hz "
                             f"({f.dt:g} s): fixed point needs tau >= 1/rate (the output must not "
                             "depend on the sample that has just arrived)")
    W = 1 << (bits - 1)
    L = f.decay_length()
    n = f.order
    k = f.kernels(L)
    Bx = U * sup_gain(k["state_ss"], k["state_start"]) if n else np.zeros(0)
    By = U * float(sup_gain(k["output_ss"][None, :], k["output_start"][None, :])[0])
    if By == 0.0:
        raise ParameterError("the model's output is identically zero; nothing to export")
    margin = 1.0 / 8.0
    for _ in range(8):
        S = np.where(Bx > 0, Bx * (1.0 + margin), U)
        Sy = By * (1.0 + margin)
        # Scaled coefficients: s = X / S, inputs as u / U, output as y / Sy.
        Ds = f.D * S[None, :] / S[:, None] if n else np.zeros((0, 0))
        Gas = f.Ga * U / S if n else np.zeros(0)
        Gbs = f.Gb * U / S if n else np.zeros(0)
        rows = np.hstack([Ds, Gas[:, None], Gbs[:, None]]) if n else np.zeros((0, 2))
        coef = np.zeros(rows.shape, dtype=np.int64)
        shift = np.zeros(n, dtype=np.int64)
        for i in range(n):
            coef[i], shift[i] = _quantize_row(rows[i], bits)
        # Output columns (states..., previous input, current input): with a fractional
        # delay g0 weighs the previous delayed input and g1 the current one; without, g0
        # weighs the current one.
        w_prev, w_now = (f.g0, f.g1) if f.lag else (0.0, f.g0)
        out_row = np.concatenate([f.C * S / Sy, [w_prev * U / Sy, w_now * U / Sy]])
        out_coef, out_shift = _quantize_row(out_row, bits)
        # The quantized recursion, in scaled units.
        sc = 2.0 ** -shift.astype(float)
        Phiq = np.eye(n) + coef[:, :n] * sc[:, None] if n else np.zeros((0, 0))
        Gaq = coef[:, n] * sc if n else np.zeros(0)
        Gbq = coef[:, n + 1] * sc if n else np.zeros(0)
        oq = out_coef * 2.0 ** -out_shift
        Cq = np.asarray(oq[:n], dtype=np.float64)
        g0q, g1q = (float(oq[n]), float(oq[n + 1])) if f.lag else (float(oq[n + 1]), 0.0)
        if n and np.max(np.abs(np.linalg.eigvals(Phiq))) >= 1.0:
            raise ParameterError(f"the model's poles are too close to the unit circle at "
                                 f"{f.rate_hz:g} Hz for {precision}: the quantized filter is "
                                 "unstable; sample slower or use q31")
        kq = recursion_kernels(Phiq, Gaq, Gbq, Cq, g0q, g1q, f.lag, L)
        # Ideal recursion in the same scaled units.
        Phis = np.eye(n) + Ds
        ki = recursion_kernels(Phis, Gas, Gbs, np.asarray(f.C * S / Sy, dtype=np.float64),
                               f.g0 * U / Sy, f.g1 * U / Sy, f.lag, L)
        rnd = 1.0 / (2 * W)
        state_peak = (sup_gain(kq["state_ss"], kq["state_start"])
                      + _state_noise(Phiq, L) @ np.full(n, rnd)) if n else np.zeros(0)
        noise_out = float(np.sum(np.abs(kq["noise"]))) * rnd
        e_coef = float(np.sum(np.abs(ki["output_ss"] - kq["output_ss"]))
                       + np.max(np.abs(ki["output_start"] - kq["output_start"])))
        yq_gain = float(sup_gain(kq["output_ss"][None, :], kq["output_start"][None, :])[0])
        out_peak = yq_gain + noise_out
        ok = (state_peak.size == 0 or float(state_peak.max()) <= (W - 1) / W) and \
            out_peak + rnd <= (W - 1) / W
        if ok:
            parts = {"coefficients": e_coef * Sy, "state_rounding": noise_out * Sy,
                     "output_rounding": rnd * Sy, "input_rounding": yq_gain / W * Sy}
            bound = parts["coefficients"] + parts["state_rounding"] + parts["output_rounding"]
            return FixedDesign(
                precision=precision, bits=bits, input_range=(lo, hi), input_scale=U,
                state_scale=S, output_scale=Sy, coef=coef, shift=shift, out_coef=out_coef,
                out_shift=int(out_shift), state_bound=state_peak, output_bound=out_peak + rnd,
                error_bound=bound, error_bound_double=bound + parts["input_rounding"],
                error_parts=parts, margin=margin)
        margin *= 2.0
    raise ParameterError(f"no {precision} scaling keeps the rounding errors of this model within "
                         f"the headroom at {f.rate_hz:g} Hz; use q31 or a lower rate")
