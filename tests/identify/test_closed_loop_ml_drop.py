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
