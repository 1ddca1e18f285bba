"""Closed-loop multisine tracking recordings, exact in the frequency domain (for tests and benchmarks).

The loop of a compensatory tracking task: ``e = ft - y``, ``y = Hc u``, ``u = Hp e + n`` with a
multisine target ``ft`` (sines on whole periods of the window) and a periodic remnant ``n``
(white noise through a first-order filter, as labs describe it).  Every signal is periodic in the
window, so the steady state is exact bin by bin: ``E = (Ft - Hc N)/(1 + Hp Hc)``,
``U = (Hp Ft + N)/(1 + Hp Hc)``; the time signals are their inverse DFTs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pilotmodel.signals import Recording

#: 10 target sines on whole periods of an 81.92 s window at 100 Hz (0.38 to 18 rad/s).
BINS = np.array([5, 8, 13, 21, 34, 55, 89, 121, 173, 233])


def tracking_recording(pilot, *, remnant: float = 0.2, seed: int = 0, n: int = 8192, dt: float = 0.01,
                       Kc: float = 1.0, element: str = "K/s", bins: NDArray[np.int64] = BINS,
                       name: str = "", open_loop: bool = False) -> tuple[Recording, NDArray[np.float64]]:
    """A recording (u = error e, y = control u, channel 'ft') of ``pilot`` (anything with
    ``freqresp``) in closed loop, with a remnant carrying ``remnant`` of the control variance.

    ``open_loop``: the error is the loop's noise-free error ``Ft/(1 + Hp Hc)`` and the remnant is
    only added to the pilot's output (not fed back): ``U = Hp E + N``, the case in which a direct
    output-error fit is unbiased.

    Returns the recording and the true pilot response at the forcing frequencies.
    """
    rng = np.random.default_rng(seed)
    T = n * dt
    k = np.arange(n // 2 + 1)
    w = 2 * np.pi * k / T
    s = 1j * w
    s[0] = 1e-12j
    Hc = {"K/s": Kc / s, "K": Kc + 0 * s, "K/s2": Kc / (s * s)}[element]
    Hp = np.asarray(pilot.freqresp(w))
    amp = 1.0 / (1.0 + (w[bins] / 3.0))
    Ft = np.zeros(k.size, dtype=complex)
    Ft[bins] = amp * np.exp(1j * rng.uniform(0, 2 * np.pi, bins.size)) * n / 2
    # remnant: white noise through 1/(0.2 s + 1) (periodic: random coefficients at every bin)
    Nn = (rng.standard_normal(k.size) + 1j * rng.standard_normal(k.size)) / (1 + 0.2 * s)
    Nn[0] = 0.0
    Nn[-1] = Nn[-1].real
    L = 1 + Hp * Hc
    U_f = Hp * Ft / L
    U_n = Nn if open_loop else Nn / L
    # scale the remnant so that it carries `remnant` of the control variance
    pf = np.sum(np.abs(U_f[1:]) ** 2)
    pn = np.sum(np.abs(U_n[1:]) ** 2)
    g = np.sqrt(remnant / max(1 - remnant, 1e-12) * pf / pn) if remnant > 0 else 0.0
    Nn = Nn * g
    if open_loop:
        E = Ft / L
        U = Hp * E + Nn
    else:
        E = (Ft - Hc * Nn) / L
        U = (Hp * Ft + Nn) / L
    E[0] = U[0] = 0.0
    e = np.fft.irfft(E, n)
    u = np.fft.irfft(U, n)
    ft = np.fft.irfft(Ft, n)
    t = dt * np.arange(n)
    from pilotmodel.signals import Provenance
    rec = Recording(t=t, u=e, y=u, channels={"ft": ft}, provenance=Provenance(file=name))
    return rec, Hp[bins]
