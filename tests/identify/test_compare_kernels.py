"""The fast paths of the general fit give the numbers of their reference paths.

- the grid's stacked discretization (``_basis.discrete_systems``) against the project's
  discretization (``_basis.discrete_system``, i.e. ``simulation.discretize``), element by element;
- the grid's stacked cost of every (denominator, whole-sample delay) pair
  (``_general._grid_cost_batch``) against the one-denominator reference ``_general._grid_cost``,
  which builds its regressors another way (``basis_responses`` and ``modes_with_recursion``);
- the delayed regressors from the cached state stack against the plain path and against
  ``simulate_tf`` (the project's exact simulation with a fractional delay);
- the grid's denominators built as a stack (``_general._dens``) against ``_general._den``.
"""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.identify import _basis, _general
from pilotmodel.identify._prep import prepare
from pilotmodel.model import get_structure
from pilotmodel.simulation import simulate_tf
from pilotmodel.simulation.discretize import tf2ss

from .tracking import tracking_recording


def _precision_dens() -> np.ndarray:
    return np.array([np.polymul([ti, 1.0], [1.0, 2 * z * w, w * w]) for ti in (0.05, 0.4, 3.5, 10.0)
                     for w in (2.0, 9.0, 40.0) for z in (0.05, 0.4, 1.5)])


@pytest.mark.parametrize("dt", [0.01, 0.04])
def test_stacked_discretization_matches_the_project_discretization(dt: float) -> None:
    w, z = np.meshgrid([0.1, 2.0, 9.0, 40.0, 60.0], [0.04, 0.4, 1.5, 6.0])
    stacks = [_precision_dens(), np.column_stack([np.ones(w.size), 2 * (z * w).ravel(), (w * w).ravel()])]
    for dd in stacks:
        Phi, G, Gb = _basis.discrete_systems(dd, dt)
        for d in range(dd.shape[0]):
            P0, G0, Gb0 = _basis.discrete_system(dd[d], dt)
            # 1e-12 of the largest entry: the scaling of the stack is its largest norm's
            assert np.allclose(Phi[d], P0, rtol=0, atol=1e-12 * np.abs(P0).max())
            assert np.allclose(G[d], G0[:, 0], rtol=0, atol=1e-12 * np.abs(G0).max())
            assert np.allclose(Gb[d], Gb0[:, 0], rtol=0, atol=1e-12 * np.abs(Gb0).max())


@pytest.fixture(scope="module")
def coarse_recording():
    pilot = get_structure("precision").model(K=1.7, TL=0.4, TI=1.5, omega_nm=11.0, zeta_nm=0.3,
                                             tau=0.2).to_pilot()
    rec, _ = tracking_recording(pilot, remnant=0.2, seed=3)
    return rec


@pytest.mark.parametrize("initial", [True, False])
def test_stacked_grid_cost_matches_the_one_denominator_reference(coarse_recording, initial: bool) -> None:
    p = _general._coarse(prepare(coarse_recording, offsets=True, estimate_initial=initial))
    shifts = np.arange(0, 30, 3)
    rc = _general._rec(p, shifts)
    dens = _precision_dens()
    rss, coef = _general._grid_cost_batch([rc], dens, 2)
    for d in range(dens.shape[0]):
        r0, c0 = _general._grid_cost([rc], dens[d], 2)
        # the profiled cost is a difference of large inner products (|y|^2 - g'c): agreement to
        # 1e-9 of |y|^2, and the numerator to 1e-6 relative where it is determined
        assert np.allclose(rss[d], r0, rtol=0, atol=1e-9 * rc.yy)
        assert np.allclose(coef[d], c0, rtol=1e-6, atol=1e-9 * np.abs(c0).max())


def test_delayed_regressors_from_the_state_stack(coarse_recording) -> None:
    p = prepare(coarse_recording, offsets=True, estimate_initial=True)
    den = np.array([1.5, 1.0 + 1.5 * 6.6, 121.0 * 1.5 + 6.6, 121.0])
    X = _basis.state_responses(den, p.v, p.dt)
    AB = tf2ss([1.0], den)[:2]
    S = _basis.stack_states(X, p.v)
    for tau in (0.0, 0.2, 0.2345, 0.99999):
        plain = _basis.delayed_from_states(den, X, p.v, p.dt, 2, tau, AB)
        fast = _basis.delayed_from_states(den, X, p.v, p.dt, 2, tau, AB, S)
        assert np.allclose(fast, plain, rtol=0, atol=1e-13 * np.abs(plain).max())
        y = simulate_tf([0.6, 1.0], den, p.t_rel, p.v, tau=tau).y     # 0.6 s + 1 over the den
        assert np.allclose(0.6 * fast[1] + fast[0], y, rtol=0, atol=1e-11 * np.abs(y).max())


@pytest.mark.parametrize("name", ["precision", "gain-nm", "lead-nm", "coeffs"])
def test_stacked_grid_denominators(name: str) -> None:
    from pilotmodel.identify.spec import FitSpec
    bounds = dict(FitSpec().for_structure(name).bounds)
    axes = _general._axes(name, bounds, {}, 12)
    mesh = np.meshgrid(*[a for _, a in axes], indexing="ij")
    pts = np.stack([x.ravel() for x in mesh], axis=-1)
    names = [k for k, _ in axes]
    ref = np.array([_general._den(name, dict(zip(names, map(float, row), strict=True))) for row in pts])
    assert np.array_equal(_general._dens(name, names, pts), ref)


@pytest.mark.parametrize(("offsets", "initial"), [(True, True), (False, True), (False, False), (True, False)])
def test_paper_lag_columns_match_central_differences(coarse_recording, offsets: bool, initial: bool) -> None:
    """The paper fit's T1, T2 Jacobian columns in closed form (the lag responses' derivatives in
    T, exact for the sampled recursion, and the free modes') against central differences of the
    prediction (step 1e-5 T: truncation error ~1e-10 of the column)."""
    from pilotmodel.identify import _refine
    p = prepare(coarse_recording, offsets=offsets, estimate_initial=initial)
    th = {"K": 1.9, "T1": 0.85, "T2": 0.13, "T3": 0.45, "tau": 0.2345}
    nu = np.array([0.1, 0.3, -0.2])[: len(p.nuisance_names)]
    _, J, _ = _refine._jac_block(p, th, nu, ("K", "T1", "T2", "T3", "tau"))
    for j, k in ((1, "T1"), (2, "T2")):
        h = 1e-5 * th[k]
        up, dn = dict(th), dict(th)
        up[k] += h
        dn[k] -= h
        fd = (_refine.predict(p, up, nu) - _refine.predict(p, dn, nu)) / (2 * h)
        assert np.allclose(J[:, j], fd, rtol=0, atol=1e-8 * np.abs(fd).max())


# -- a window's first samples out of the criterion (Prepared.skip, initial "window") ---------------

def _masked_lstsq_rss(p, den: np.ndarray, m: int, s: int, skip: int) -> float:
    """Brute force: the regressors (s^i / D delayed by s whole samples, ones, the free modes of
    the state at ``skip``: the span of the state at t0's there, well conditioned) on the samples
    from ``skip`` on, solved by ``lstsq``."""
    Z = _basis.basis_responses(den, p.v, p.dt, m, _basis.discrete_system(den, p.dt))
    Zs = np.zeros_like(Z)
    Zs[:, s:] = Z[:, : p.n - s]
    X = np.column_stack([*Zs[:, skip:], np.ones(p.n - skip), *_basis.free_modes(den, p.n - skip, p.dt)])
    y = p.y[skip:]
    coef = np.linalg.lstsq(X, y, rcond=None)[0]
    r = y - X @ coef
    return float(r @ r)


@pytest.mark.parametrize("skip", [7, 29])
def test_window_grid_cost_is_least_squares_on_the_samples_used(coarse_recording, skip: int) -> None:
    # the paper's lags of 0.01 s make free modes 1e-26 of their start by the window's end: a sum
    # formed as the whole less the head kept only rounding there (the first implementation)
    p = _general._coarse(prepare(coarse_recording, offsets=True, estimate_initial=True, skip=4 * skip))
    assert p.skip == skip           # every 4th sample: the skip in coarse samples, rounded up
    shifts = np.arange(0, 40, 4)
    rc = _general._rec(p, shifts)
    dens = _precision_dens()[::5]
    paper = np.array([[t1 * t2, t1 + t2, 1.0] for t1, t2 in ((0.01, 0.01), (0.7, 0.2), (5.0, 0.05))])
    for dd, m in ((dens, 2), (paper, 2)):
        rss, _ = _general._grid_cost_batch([rc], dd, m)
        for d in range(dd.shape[0]):
            r0, _ = _general._grid_cost([rc], dd[d], m)
            for j, s in enumerate(shifts.tolist()):
                ref = _masked_lstsq_rss(p, dd[d], m, s, skip)
                assert rss[d, j] == pytest.approx(ref, rel=1e-7, abs=1e-9 * rc.yy)
                assert r0[j] == pytest.approx(ref, rel=1e-7, abs=1e-9 * rc.yy)
    full = _general._rec(_general._coarse(prepare(coarse_recording, offsets=True, estimate_initial=True)),
                         shifts)
    assert not np.allclose(_general._grid_cost_batch([full], paper, 2)[0],
                           _general._grid_cost_batch([rc], paper, 2)[0])


def test_window_objective_is_least_squares_on_the_samples_used(coarse_recording) -> None:
    skip = 45
    p = prepare(coarse_recording, offsets=True, estimate_initial=True, skip=skip)
    st = get_structure("precision")
    vals = {"K": 1.6, "TL": 0.45, "TI": 1.4, "omega_nm": 10.5, "zeta_nm": 0.32, "tau": 0.2137}
    r_obj, parts = _general._Problem([p], st, (), vals, None).solve(np.zeros(0))
    num, den = st.tf(vals)
    y0 = simulate_tf(num, den, p.t_rel, p.v, tau=vals["tau"]).y
    X = np.column_stack([np.ones(p.n - skip), *_basis.free_modes(np.asarray(den, float), p.n - skip, p.dt)])
    tgt = p.y[skip:] - y0[skip:]
    ref = tgt - X @ np.linalg.lstsq(X, tgt, rcond=None)[0]
    assert r_obj.size == p.n - skip
    assert np.allclose(r_obj, ref, rtol=0, atol=1e-9 * np.abs(tgt).max())
    assert parts[0][0].size == p.n      # the residual of every sample is kept (the fit's record)


def test_window_fit_does_not_see_the_samples_it_leaves_out(coarse_recording) -> None:
    """With initial "window" the estimate is the same whatever the first ceil(tau_max/dt) output
    samples hold; with "estimate" it is not."""
    from pilotmodel.identify import FitSpec, fit
    from pilotmodel.signals import Recording
    rec = coarse_recording
    t, u, y = np.asarray(rec.t), np.asarray(rec.u), np.asarray(rec.y).copy()
    y2 = y.copy()
    y2[:40] += 3.0 * np.std(y) * np.sin(np.arange(40))          # 0.4 s of garbage; tau <= 0.4 s
    spec = FitSpec(structure="gain-nm", bounds={"tau": (0.0, 0.4)}, initial="window", noise="white")
    a, b = fit(Recording(t=t, u=u, y=y), spec), fit(Recording(t=t, u=u, y=y2), spec)
    assert a.recordings[0].skipped == 40 and a.n_samples == y.size - 40
    for k in a.values:
        assert a.values[k] == pytest.approx(b.values[k], rel=1e-7, abs=1e-10)
    assert a.vaf == pytest.approx(b.vaf, abs=1e-9)
    c, d = (fit(Recording(t=t, u=u, y=yy), spec.replace(initial="estimate")) for yy in (y, y2))
    assert abs(c.values["omega_nm"] - d.values["omega_nm"]) > 1e-4 * c.values["omega_nm"]
