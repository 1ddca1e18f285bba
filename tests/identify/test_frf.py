"""Calibration of the measured frequency response's stated variance and 95 % circle.

Seeded Monte Carlo on synthetic periodic recordings (exact bin by bin): the error of every point
against the true response, ``z = |H_hat - H|^2 / var``, must have mean 1 and the stated 95 %
circle must hold the truth in 95 % of the points.  With the variance estimated from ``nu = 16``
real squares, ``z`` is ``(nu - 2)/nu F(2, nu)``: an unscaled estimate would give a mean of
``nu/(nu - 2) = 1.143`` and the chi-square circle 93.6 % (both outside the bands below).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from pilotmodel.identify.frf import FRF, measure_frf
from pilotmodel.model import get_structure
from pilotmodel.signals import Recording

from .tracking import tracking_recording

FAST = {"n": 4096, "dt": 0.02}


def _open_loop_points(runs: int, seed: int) -> tuple[np.ndarray, np.ndarray, int]:
    """A gain-nm pilot driven by a 10-line multisine, white Gaussian remnant on its output."""
    pilot = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.2)
    rng = np.random.default_rng(seed)
    n, dt = 4096, 0.02
    k = np.arange(n // 2 + 1)
    bins = np.array([5, 8, 13, 21, 34, 55, 89, 121, 173, 233])
    w = 2 * np.pi * k / (n * dt)
    H = np.asarray(pilot.freqresp(np.maximum(w, 1e-9)))
    z, inside = [], []
    dof = 0
    for _ in range(runs):
        E = np.zeros(k.size, dtype=complex)
        E[bins] = np.exp(1j * rng.uniform(0, 2 * np.pi, bins.size)) * n / 2
        N = 0.15 * n / 2 * (rng.standard_normal(k.size) + 1j * rng.standard_normal(k.size))
        N[0] = 0.0
        N[-1] = N[-1].real
        U = H * E + N
        e, u = np.fft.irfft(E, n), np.fft.irfft(U, n)
        f = measure_frf(Recording(t=dt * np.arange(n), u=e, y=u, channels={"ft": e}), forcing="ft")
        dH = np.abs(f.H - H[bins])
        z.append(dH ** 2 / f.var)
        inside.append(dH <= f.circle95)
        dof = f.dof
    return np.concatenate(z), np.concatenate(inside), dof


def test_circle_is_the_scaled_f_quantile() -> None:
    """``circle95`` against scipy's F quantile (nu = 16) and the chi-square one (known variance)."""
    f = FRF(omega=np.array([1.0, 2.0]), H=np.array([1.0 + 0j, 2.0j]), var=np.array([0.04, 0.25]), n_runs=1,
            bins=np.array([3, 5]), dof=16)
    q = stats.f.ppf(0.95, 2, 16) * 14 / 16
    np.testing.assert_allclose(f.circle95, np.sqrt(q * f.var), rtol=1e-12)
    known = dataclasses.replace(f, dof=0)
    np.testing.assert_allclose(known.circle95, np.sqrt(stats.chi2.ppf(0.95, 2) / 2 * f.var), rtol=1e-12)


def test_open_loop_points_follow_the_scaled_f_distribution() -> None:
    """Open loop (no remnant fed back, no correlation correction): 1500 points, z has mean 1
    (±0.08, about 3 standard errors), 95 % of them inside the circle (±2 %), and its
    distribution is (nu - 2)/nu F(2, nu) (Kolmogorov-Smirnov p > 0.001)."""
    z, inside, dof = _open_loop_points(150, seed=1)
    assert dof == 16
    assert abs(z.mean() - 1.0) < 0.08
    assert abs(inside.mean() - 0.95) < 0.02
    assert stats.kstest(z * dof / (dof - 2), stats.f(2, dof).cdf).pvalue > 1e-3


@pytest.mark.parametrize(("name", "truth", "remnant"), [
    ("gain-nm", {"K": 2.0, "omega_nm": 10.0, "zeta_nm": 0.3, "tau": 0.25}, 0.3),
    ("precision", {"K": 1.5, "TL": 0.5, "TI": 1.5, "omega_nm": 10.0, "zeta_nm": 0.3, "tau": 0.25}, 0.5),
])
def test_closed_loop_points_within_their_stated_std(name: str, truth: dict[str, float],
                                                   remnant: float) -> None:
    """Closed loop (the remnant fed back through K/s): 1200 points, mean z within 1 ± 0.1 and
    95 % circle coverage within 95 ± 2 %."""
    pilot = get_structure(name).model(truth)
    z, inside = [], []
    for seed in range(120):
        rec, h = tracking_recording(pilot, remnant=remnant, seed=seed, **FAST)
        f = measure_frf(rec, forcing="ft")
        dH = np.abs(f.H - h)
        z.append(dH ** 2 / f.var)
        inside.append(dH <= f.circle95)
    zz, ii = np.concatenate(z), np.concatenate(inside)
    assert abs(zz.mean() - 1.0) < 0.1, zz.mean()
    assert abs(ii.mean() - 0.95) < 0.02, ii.mean()


def test_several_runs_add_degrees_of_freedom() -> None:
    """Three runs averaged: nu = 2 x 8 x 3 = 48, and the circle's factor approaches -ln 0.05."""
    pilot = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.25)
    recs = [tracking_recording(pilot, remnant=0.2, seed=s, **FAST)[0] for s in range(3)]
    f = measure_frf(recs, forcing="ft")
    assert f.dof == 48
    q = float(np.median(f.circle95 ** 2 / f.var))
    assert q == pytest.approx(stats.f.ppf(0.95, 2, 48) * 46 / 48, rel=1e-9)
    assert -math.log(0.05) < q < stats.f.ppf(0.95, 2, 16) * 14 / 16
