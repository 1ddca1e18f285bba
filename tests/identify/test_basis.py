"""The exact regressors of the structure fits, the stacked grid and the model-selection likelihood,
against independent oracles (the project's exact simulator, a per-denominator loop, plain
differences)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from pilotmodel.identify import _general as G
from pilotmodel.identify import fit
from pilotmodel.identify._basis import (
    delayed_basis,
    delayed_from_states,
    discrete_system,
    free_modes,
    free_modes_fast,
    state_responses,
)
from pilotmodel.identify._prep import Prepared
from pilotmodel.model import get_structure
from pilotmodel.simulation import simulate_tf

from .tracking import tracking_recording

DT = 0.01
T = np.arange(0, 40.96, DT)
#: (num, den): complex poles, real poles, third order with a slow lag, a light resonance
CASES = [([2.0, 3.0], [1.0, 0.8, 4.0]),
         ([1.0, 5.0], [0.5, 3.0, 1.0]),
         ([60.0, 120.0], np.convolve([1.5, 1.0], [1.0, 6.6, 121.0])),
         ([1600.0], [1.0, 4.0, 1600.0])]


def _input() -> np.ndarray:
    v = lfilter([0.05], [1.0, -0.95], np.random.default_rng(4).standard_normal(T.size))
    return v - v[0]


@pytest.mark.parametrize(("num", "den"), CASES)
@pytest.mark.parametrize("tau", [0.0, 0.23, 0.2537, 0.004])
def test_delayed_regressors_equal_the_exact_simulation(num: list[float], den: list[float],
                                                       tau: float) -> None:
    v = _input()
    den = np.asarray(den, dtype=float)
    ref = simulate_tf(num, den, T, v, tau=tau).y
    c = np.asarray(num, float)[::-1]
    scale = np.max(np.abs(ref))
    Z = delayed_basis(den, v, DT, c.size, tau)
    assert np.max(np.abs(c @ Z - ref)) <= 1e-10 * scale
    X = state_responses(den, v, DT)
    Z2 = delayed_from_states(den, X, v, DT, c.size, tau)
    assert np.max(np.abs(c @ Z2 - ref)) <= 1e-9 * scale


@pytest.mark.parametrize(("num", "den"), CASES)
def test_free_modes_from_one_recursion(num: list[float], den: list[float]) -> None:
    den = np.asarray(den, dtype=float)
    Phi = discrete_system(den, DT)[0]
    ref = np.empty((den.size - 1, T.size))
    P = np.eye(den.size - 1)
    for k in range(T.size):            # (Phi^k)[n-1, j] by plain powers
        ref[:, k] = P[-1]
        P = P @ Phi
    ref /= np.abs(ref).max(axis=1)[:, None]
    assert np.max(np.abs(free_modes_fast(Phi, T.size) - ref)) < 1e-10
    assert np.max(np.abs(free_modes(den, T.size, DT) - ref)) < 1e-10


@pytest.mark.parametrize("name", ["gain-nm", "precision", "coeffs"])
def test_stacked_grid_equals_one_denominator_at_a_time(name: str) -> None:
    v = _input()
    y = simulate_tf([2.0, 30.0], [1.0, 4.0, 100.0], T, v, tau=0.2).y + 0.01 * np.random.default_rng(1) \
        .standard_normal(T.size) + 0.3
    p = Prepared(t_rel=T, dt=DT, v=v, y=y, u_ref=0.0, offsets=True, estimate_initial=True, name="x")
    shifts = np.arange(0, 60, 3)
    recs = [G._rec(p, shifts)]
    st = get_structure(name)
    bounds = {k: (0.01, 10.0) for k in st.names} | {"omega_nm": (1.0, 50.0), "zeta_nm": (0.02, 2.0),
                                                    "A2": (1e-6, 1e6)}
    axes = G._axes(name, bounds, {}, 6)
    pts = np.stack([x.ravel() for x in np.meshgrid(*[a for _, a in axes], indexing="ij")], -1)[::3]
    dens = np.array([G._den(name, dict(zip([k for k, _ in axes], map(float, r), strict=True))) for r in pts])
    m = G._n_num(name)
    rss, c = G._grid_cost_batch(recs, dens, m)
    for i, d in enumerate(dens):
        r1, c1 = G._grid_cost(recs, d, m)
        assert np.allclose(rss[i], r1, rtol=1e-7, atol=0), i
        assert np.allclose(c[i], c1, rtol=1e-6, atol=1e-9 * np.max(np.abs(c1)))


def test_jacobian_against_plain_differences() -> None:
    """Numerator columns in closed form, the others by differences, equal central differences of
    the projected residuals."""
    rec, _ = tracking_recording(get_structure("precision").model(K=1.8, TL=0.5, TI=1.5, omega_nm=11.0,
                                                                 zeta_nm=0.3, tau=0.25), remnant=0.2,
                                seed=2, n=2048, dt=0.02)
    p = Prepared(t_rel=rec.t - rec.t[0], dt=rec.dt, v=rec.u - rec.u[0], y=rec.y, u_ref=float(rec.u[0]),
                 offsets=True, estimate_initial=True, name="x")
    st = get_structure("precision")
    prob = G._Problem([p], st, st.names, {}, None)
    x = np.array([1.7, 0.45, 1.3, 10.5, 0.33, 0.2537])
    lo, hi = np.full(6, -np.inf), np.full(6, np.inf)
    r0 = prob.solve(x)[0]
    J = prob.jac(x, r0, lo, hi)
    Jf = prob.jac(x, r0, lo, hi, central=False)
    for j in range(x.size):
        h = 1e-5 * abs(x[j])
        up, dn = x.copy(), x.copy()
        up[j] += h
        dn[j] -= h
        ref = (prob.solve(up)[0] - prob.solve(dn)[0]) / (2 * h)
        assert np.linalg.norm(J[:, j] - ref) <= 1e-5 * np.linalg.norm(ref), j
        # the refinement's steps: forward differences in Kaufman's form (the part of the
        # projector's derivative orthogonal to the residuals left out): the gradient is kept
        g, gf = ref @ r0, Jf[:, j] @ r0
        assert abs(gf - g) <= 1e-3 * (abs(g) + 1e-3 * np.linalg.norm(ref) * np.linalg.norm(r0)), j


@pytest.mark.parametrize("open_loop", [False, True])
def test_auto_keeps_the_simple_structure_under_coloured_remnant(open_loop: bool) -> None:
    """A gain-nm pilot with coloured remnant: precision's extra lead-lag fits the remnant's slow
    colour, which the likelihood of independent samples counted as evidence (BIC chose precision
    by ~100); under the residuals' AR model the choice is gain-nm."""
    truth = get_structure("gain-nm").model(K=2.0, omega_nm=11.0, zeta_nm=0.3, tau=0.25)
    rec, _ = tracking_recording(truth, remnant=0.2, seed=5, n=4096, dt=0.02, open_loop=open_loop)
    res = fit(rec, structure="auto")
    assert res.structure == "gain-nm", [(r["structure"], round(r["delta_bic"], 1)) for r in res.comparison]
    white = fit(rec, structure="gain-nm")
    assert white.noise["leftover_ar_order"][0] > 0      # the residuals are coloured
