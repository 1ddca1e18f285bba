"""The closed-loop maximum likelihood on the paper's drop flown in JSBSim (c172p; installed by make)."""

from __future__ import annotations

import numpy as np
import pytest
from tests.conftest import PAPER_PARAMS as PAPER

from pilotmodel.flightsim import ExperimentSpec, run_trial
from pilotmodel.identify.closed_loop_ml import fit_paper_ml
from pilotmodel.simulation import simulate

pytestmark = pytest.mark.jsbsim


def test_a_drop_flown_without_remnant_returns_the_pilot_exactly():
    # The simulated pilot is the nominal model itself (exact first-order hold and fractional delay, the
    # reading the fit uses): with no remnant the yoke is the model's response to the recorded input to
    # rounding, and the fit returns the pilot to its convergence tolerance.  Measured: every parameter
    # within 2e-13 (relative), innovation variance 6e-30.  So the intervals' misses at the default
    # remnant are the remnant's doing, not a mismatch between the flown pilot and the fitted model.
    tr = run_trial(ExperimentSpec(remnant=0.0, seed=1), PAPER)
    rec = tr.recording
    assert tr.n_clipped == 0
    assert np.max(np.abs(rec.y - simulate(PAPER, rec.t, rec.u).y)) < 1e-12 * np.max(np.abs(rec.y))
    est = fit_paper_ml([(np.asarray(rec.u), np.asarray(rec.y))], rec.dt)
    truth = PAPER.to_dict()
    for k, v in est.values.items():
        assert v == pytest.approx(truth[k], rel=1e-8), k
    assert est.sigma2 < 1e-20 * float(np.var(rec.y))


def test_bootstrap_refits_never_end_above_the_point_that_generated_them(monkeypatch):
    # Trial 2 of the benchmark's remnant-0.2 level (seed 5200): flown in JSBSim, fitted, its loop
    # re-flown 60 times.  Each re-flown record was drawn from the estimate, so the estimate's own
    # innovation sum of squares (with its AR model) bounds the refit's optimum from above.  Measured
    # before the guard: 3 of these 60 quick refits ended above it (a worse delay basin, in the tail
    # of the refits' delays), and so widened the interval.  Oracle: generating_cost, the criterion
    # evaluated directly at the generating point (the full residual, no projection).
    from pilotmodel.identify import closed_loop_ml as M
    from pilotmodel.identify.closed_loop import loop_model

    rec = run_trial(ExperimentSpec(remnant=0.2, seed=5200), PAPER, trial_index=2).recording
    data = [(np.asarray(rec.u, float), np.asarray(rec.y, float))]
    est = fit_paper_ml(data, rec.dt)
    seen = []
    inner = M.refit_replicate

    def spy(d, dt, values, ar, **kw):
        b, restarted = inner(d, dt, values, ar, **kw)
        seen.append((b.cost, M.generating_cost(d, dt, values, ar), restarted))
        return b, restarted

    monkeypatch.setattr(M, "refit_replicate", spy)
    ev = np.asarray(rec.channels["event_ft"], float)
    _ci, D, fails = M.bootstrap_intervals(est, [(ev, rec.n_samples)], [loop_model(rec, "event_ft")], rec.dt,
                                          draws=60)
    cost, bound, restarted = (np.array(x) for x in zip(*seen, strict=True))
    assert fails == 0 and D.shape == (60, 5) and len(seen) == 60
    assert 1 <= np.count_nonzero(restarted) <= 6          # the quick search failed there (3 measured)
    assert np.all(cost <= bound * (1 + 1e-9))


def test_the_fit_leaves_no_better_basin_on_a_drop_where_the_coarse_grid_misled_it():
    # Trial 69 of the benchmark's remnant-0.2 level: the coarse grid's refinements all ended at
    # tau = 0.964 s; a basin at tau = 0.706 s is better by 2.0 in twice the log-likelihood.  The fit's
    # global check (a finer grid at the fitted AR model) must find it.  Oracle: scipy's least squares
    # on the full residual (all five parameters and the AR coefficient, no variable projection),
    # started in that basin.
    from scipy.optimize import least_squares

    from pilotmodel.identify.closed_loop_ml import _full_residual

    rec = run_trial(ExperimentSpec(remnant=0.2, seed=5200), PAPER, trial_index=69).recording
    data = [(np.asarray(rec.u, float), np.asarray(rec.y, float))]
    est = fit_paper_ml(data, rec.dt)
    sol = least_squares(lambda th: _full_residual(data, rec.dt, th, 1), [0.72, 0.5, 0.2, 1.0, 0.70, -0.8],
                        x_scale=[0.05, 0.2, 0.05, 0.2, 0.02, 0.05], xtol=1e-12, ftol=1e-12, max_nfev=2000)
    oracle = 2.0 * sol.cost
    n = est.n_samples
    assert abs(sol.x[4] - 0.706) < 0.01
    assert n * np.log(est.cost / oracle) < 0.01                 # as good as the oracle's basin (was +2.0)
    assert est.values["tau"] == pytest.approx(sol.x[4], abs=2e-3)
