"""A realistic compensatory-tracking recording, for end-to-end tests on real-like data.

A pilot tracks a multisine target on a compensatory display: they see only the error
``e = f_t - y_c`` and move the stick ``u``; the controlled element is a single integrator
``Y_c = K_c/s`` (the classic crossover experiment).  The pilot is McRuer's precision model
with a neuromuscular resonance,

``Y_p(s) = K_p (T_L s + 1)/(T_I s + 1) e^(-tau s) w_nm^2/(s^2 + 2 zeta_nm w_nm s + w_nm^2)``,

plus a coloured remnant (white noise through a second-order low-pass) added to the stick.
81.92 s at 100 Hz (8192 samples, a whole number of periods of every target sine), as in
tracking experiments that analyse the run with one FFT.  The loop is simulated at 1 kHz
(exact zero-order-hold blocks of each part, the delay as whole 1 ms samples) and kept at
every tenth sample.

The recording has the columns ``time, e, u`` and, for reference, ``ft`` (the target) and
``yc`` (the controlled element's output).  The pilot's parameters are in :data:`TRUTH`.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
from scipy import signal

#: The hidden pilot: precision model + neuromuscular system (McRuer-like values), the
#: controlled element gain, and the remnant.
TRUTH = {"K_p": 1.8, "T_L": 0.15, "T_I": 0.1, "tau": 0.28, "w_nm": 11.0, "zeta_nm": 0.16,
         "K_c": 1.5, "remnant_std": 0.15, "remnant_w": 6.0}
DURATION_S = 81.92
RATE_HZ = 100.0
#: Target: sines at these multiples of the base frequency 1/81.92 Hz (0.077 .. 12.2 rad/s),
#: amplitudes falling off above 1.5 rad/s, as in tracking experiments.
TARGET_HARMONICS = (6, 13, 27, 41, 53, 73, 103, 139, 194, 229, 334, 458, 602, 896, 1159, 1590)


def _zoh(num: list[float] | np.ndarray, den: list[float] | np.ndarray, h: float
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    A, B, C, D = signal.tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), h, method="zoh")
    return Ad, Bd[:, 0], Cd[0], float(Dd[0, 0])


def _run(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, u: np.ndarray, x0: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray]:
    """``x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k`` from ``x0``; return y and the next state."""
    _, y, x = signal.dlsim((A, B[:, None], C[None, :], np.array([[D]]), 1.0), u, x0=x0)
    x_last = np.atleast_2d(x)[-1]
    return np.asarray(y).ravel(), A @ x_last + B * u[-1]


def target(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The multisine target, rms about 1."""
    w0 = 2.0 * math.pi / DURATION_S
    f = np.zeros_like(t)
    for k in TARGET_HARMONICS:
        w = k * w0
        amp = 1.0 if w < 1.5 else 0.15
        f += amp * np.sin(w * t + rng.uniform(0.0, 2.0 * math.pi))
    return f / np.std(f)


@functools.lru_cache(maxsize=4)
def make_tracking(seed: int = 1) -> dict[str, np.ndarray]:
    """Simulate one run; return the columns ``time, e, u, ft, yc`` (cached: read-only arrays)."""
    rng = np.random.default_rng(seed)
    p = TRUTH
    h = 0.001
    sub = round(1.0 / (RATE_HZ * h))
    n = round(DURATION_S * RATE_HZ)
    t_fine = np.arange(n * sub) * h
    ft = target(t_fine, rng)
    # pilot, rational part: K_p (T_L s + 1) w^2 / ((T_I s + 1)(s^2 + 2 zeta w s + w^2))
    w, z = p["w_nm"], p["zeta_nm"]
    num = p["K_p"] * w * w * np.array([p["T_L"], 1.0])
    den = np.polymul([p["T_I"], 1.0], [1.0, 2.0 * z * w, w * w])
    Ap, Bp, Cp, Dp = _zoh(num, den, h)
    Ac, Bc, Cc, Dc = _zoh([p["K_c"]], [1.0, 0.0], h)
    # remnant: white noise through w_r^2/(s^2 + 1.4 w_r s + w_r^2), scaled to its std
    wr = p["remnant_w"]
    Ar, Br, Cr, Dr = _zoh([wr * wr], [1.0, 1.4 * wr, wr * wr], h)
    white = rng.standard_normal(n * sub)
    rem = _run(Ar, Br, Cr, Dr, white, np.zeros(2))[0]
    rem *= p["remnant_std"] / np.std(rem)
    # The loop, a delay at a time: the pilot's input over the next `shift` samples is the error
    # already seen, so each block is two open-loop runs (pilot, then controlled element).
    shift = round(p["tau"] / h)
    e_hist = np.zeros(n * sub)
    u_out = np.zeros(n * sub)
    yc = np.zeros(n * sub)
    xp = np.zeros(Ap.shape[0])
    xc = np.zeros(Ac.shape[0])
    for start in range(0, n * sub, shift):
        stop = min(start + shift, n * sub)
        lo = start - shift
        e_del = np.zeros(stop - start)
        if stop - shift > 0:
            src = e_hist[max(lo, 0):stop - shift]
            e_del[e_del.size - src.size:] = src
        up, xp = _run(Ap, Bp, Cp, Dp, e_del, xp)
        u_out[start:stop] = up + rem[start:stop]
        # y_c(k) = C x_c(k) sees u up to k - 1: the element has no feed-through (Dc = 0)
        yc[start:stop], xc = _run(Ac, Bc, Cc, Dc, u_out[start:stop], xc)
        e_hist[start:stop] = ft[start:stop] - yc[start:stop]
    keep = slice(0, n * sub, sub)
    t = np.arange(n) / RATE_HZ
    out = {"time": t, "e": e_hist[keep], "u": u_out[keep], "ft": ft[keep], "yc": yc[keep]}
    for v in out.values():
        v.setflags(write=False)
    return out


def write_tracking(path: str | Path, seed: int = 1) -> Path:
    """Write the run as CSV (``time,e,u,ft,yc``, 9 significant digits); return the path."""
    cols = make_tracking(seed)
    names = list(cols)
    mat = np.column_stack([cols[k] for k in names])
    out = Path(path)
    lines = [",".join(names)] + [",".join(f"{x:.9g}" for x in row) for row in mat]
    out.write_text("\n".join(lines) + "\n")
    return out


if __name__ == "__main__":  # pragma: no cover - writes a copy to look at
    import sys

    print(write_tracking(sys.argv[1] if len(sys.argv) > 1 else "tracking.csv"))
