"""Multisine forcing functions for compensatory tracking tasks.

Each forcing function is a sum of sines ``f(t) = sum_i A_i sin(w_i t + phi_i)`` with every
frequency an integer multiple of the measurement window's base frequency ``2 pi / T_m``, so each
sine falls on one DFT bin of the window (no leakage, no windowing).  The target and the
disturbance use disjoint, interleaved bins: one geometric grid of ``2 n`` frequencies between
``w_lo`` and ``w_hi`` is split alternately between them, so every bin carries one forcing signal
and the others carry only remnant.

Target amplitudes follow the usual low-pass shaping of the literature, ``A(w) ∝ |(1 + 0.1
jw)^2 / (1 + 0.8 jw)^2|`` (about 45 to 1 from 0.4 to 17 rad/s, as in published pitch-tracking
designs), so the target stays trackable; the disturbance may be flat (the aircraft's own
response then shapes its effect).  Phases are chosen for a low crest factor (peak over
rms) by drawing candidate phase sets and keeping the best, so each run gets its own phases (the
signal is not learnt) and stays near the crest factor of optimized sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_positive
from ..errors import ParameterError

__all__ = ["Multisine", "interleaved_bins", "multisine", "shaping_gain"]


def shaping_gain(omega: ArrayLike) -> NDArray[np.float64]:
    """The amplitude shaping ``|(1 + 0.1 jw)^2 / (1 + 0.8 jw)^2|`` at ``omega`` (rad/s).

    Examples
    --------
    >>> [round(float(g), 4) for g in shaping_gain([0.0, 1.0, 10.0])]
    [1.0, 0.6159, 0.0308]
    """
    s = 1j * np.asarray(omega, dtype=np.float64)
    return np.asarray(np.abs((1 + 0.1 * s) ** 2 / (1 + 0.8 * s) ** 2), dtype=np.float64)


def interleaved_bins(n_samples: int, dt: float, *, n_sines: int = 10, w_lo: float = 0.38,
                     w_hi: float = 17.5) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Target and disturbance DFT bins: disjoint, interleaved, on a geometric grid.

    Parameters
    ----------
    n_samples, dt : int, float
        The measurement window: ``n_samples`` samples of ``dt`` s (``T_m = n_samples dt``).
    n_sines : int
        Sines per forcing function.
    w_lo, w_hi : float
        Lowest and highest nominal frequency, rad/s.

    Returns
    -------
    (target_bins, disturbance_bins) : ndarrays of int, ascending

    Examples
    --------
    >>> ft, fd = interleaved_bins(8192, 0.01)
    >>> ft.tolist()
    [5, 7, 11, 17, 25, 37, 56, 83, 125, 187]
    >>> fd.tolist()
    [6, 9, 14, 20, 30, 45, 68, 102, 152, 228]
    """
    n = int(n_samples)
    h = check_positive("dt", dt)
    if n_sines < 1:
        raise ParameterError(f"n_sines must be >= 1, got {n_sines!r}")
    if not 0 < w_lo < w_hi:
        raise ParameterError(f"need 0 < w_lo < w_hi, got {w_lo!r}, {w_hi!r}")
    base = 2.0 * math.pi / (n * h)
    top = n // 2 - 1
    nominal = np.geomspace(w_lo, w_hi, 2 * n_sines) / base
    used: list[int] = []
    for x in nominal:
        k = max(1, round(float(x)))
        while k in used:
            k += 1
        used.append(k)
    if used[-1] > top:
        raise ParameterError(
            f"{2 * n_sines} forcing bins up to {w_hi:g} rad/s do not fit below the Nyquist frequency "
            f"of {n} samples at {h:g} s")
    arr = np.asarray(used, dtype=np.int64)
    return arr[0::2].copy(), arr[1::2].copy()


@dataclass(frozen=True, kw_only=True, slots=True)
class Multisine:
    """A sum of sines on whole periods of a window.

    Attributes
    ----------
    bins : ndarray of int
        DFT bins of the window (the number of periods of each sine in it).
    window_s : float
        The measurement window ``T_m``, s.
    amplitude, phase : ndarray
        Amplitude (signal units) and phase (rad) of each sine.
    """

    bins: NDArray[np.int64]
    window_s: float
    amplitude: NDArray[np.float64]
    phase: NDArray[np.float64]

    @property
    def omega(self) -> NDArray[np.float64]:
        """Frequencies, rad/s: ``2 pi bins / window_s``."""
        return np.asarray(2.0 * math.pi * self.bins / self.window_s, dtype=np.float64)

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """The signal at times ``t`` (s; periodic with period ``window_s``)."""
        tt = np.asarray(t, dtype=np.float64)
        return np.asarray(np.sin(np.multiply.outer(tt, self.omega) + self.phase) @ self.amplitude,
                          dtype=np.float64)

    @property
    def rms(self) -> float:
        """RMS over the window: ``sqrt(sum A_i^2 / 2)``."""
        return float(np.sqrt(np.sum(self.amplitude ** 2) / 2.0))

    def crest_factor(self, dt: float) -> float:
        """Peak over rms of the signal sampled at ``dt`` over one window."""
        t = np.arange(round(self.window_s / dt)) * dt
        return float(np.max(np.abs(self(t))) / self.rms)

    def to_dict(self, dt: float | None = None) -> dict[str, Any]:
        """JSON-ready description (with the crest factor at ``dt`` when given)."""
        out: dict[str, Any] = {"bins": self.bins.tolist(), "omega_rad_s": self.omega.tolist(),
                               "amplitude": self.amplitude.tolist(), "phase_rad": self.phase.tolist(),
                               "window_s": self.window_s, "rms": self.rms}
        if dt is not None:
            out["crest_factor"] = self.crest_factor(dt)
        return out


def multisine(bins: ArrayLike, *, n_samples: int, dt: float, rms: float, rng: np.random.Generator,
              candidates: int = 100, shape: str = "lowpass") -> Multisine:
    """A shaped multisine of the given ``rms`` on ``bins``, phases drawn for a low crest factor.

    ``shape``: ``"lowpass"`` (:func:`shaping_gain`, for targets) or ``"flat"`` (equal amplitudes,
    for disturbances: the aircraft itself attenuates their high-frequency part).

    ``candidates`` random phase sets are drawn from ``rng`` and the one with the lowest crest
    factor (on the sampled window) is kept.

    Examples
    --------
    >>> ft, _ = interleaved_bins(2048, 0.01, n_sines=5)
    >>> m = multisine(ft, n_samples=2048, dt=0.01, rms=1.0, rng=np.random.default_rng(0))
    >>> round(m.rms, 12), bool(m.crest_factor(0.01) < 2.5)
    (1.0, True)
    """
    k = np.asarray(bins, dtype=np.int64)
    n = int(n_samples)
    h = check_positive("dt", dt)
    r = check_positive("rms", rms)
    window = n * h
    w = 2.0 * math.pi * k / window
    if shape not in ("lowpass", "flat"):
        raise ParameterError(f"shape must be 'lowpass' or 'flat', got {shape!r}")
    a = shaping_gain(w) if shape == "lowpass" else np.ones(w.size)
    a = a * (r / float(np.sqrt(np.sum(a ** 2) / 2.0)))
    t = np.arange(n) * h
    S = np.sin(np.multiply.outer(t, w))
    C = np.cos(np.multiply.outer(t, w))
    best_phase, best_cf = None, math.inf
    for _ in range(max(1, int(candidates))):
        ph = rng.uniform(0.0, 2.0 * math.pi, k.size)
        x = S @ (a * np.cos(ph)) + C @ (a * np.sin(ph))
        cf = float(np.max(np.abs(x)))
        if cf < best_cf:
            best_cf, best_phase = cf, ph
    assert best_phase is not None
    return Multisine(bins=k, window_s=window, amplitude=a, phase=best_phase)
