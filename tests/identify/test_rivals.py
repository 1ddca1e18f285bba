"""The 95 % intervals over rival local optima (likelihood-ratio hull, ``fit._rivals``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify._refine import NAMES, Layout, Refined
from pilotmodel.identify.fit import CHI2_95, Z_95, _rivals
from pilotmodel.model import PilotParams

from .conftest import make_recording

LAY = Layout(free=NAMES, fixed={}, starts=(), sizes=())
N = 400


def _refined(x: list[float], cost_scale: float, jac: np.ndarray, seed: int) -> Refined:
    e = np.random.default_rng(seed).standard_normal(N)
    e *= math.sqrt(cost_scale / float(e @ e))          # cost = e @ e = cost_scale exactly
    return Refined(x=np.array(x), cost=float(e @ e), residuals=e, wres=e, wjac=jac, blocks=(N,),
                   whiten=None, converged=True, nfev=1, message="")


def _white_se(r: Refined) -> np.ndarray:
    """Independent oracle: s^2 (J'J)^-1 with s^2 = cost/N and the N/(N - k) correction."""
    s2 = r.cost / N * N / (N - len(NAMES))
    return np.sqrt(np.diag(s2 * np.linalg.inv(r.wjac.T @ r.wjac)))


def test_hull_covers_a_rival_under_the_threshold_and_only_its_part_under_it() -> None:
    rng = np.random.default_rng(3)
    J = rng.standard_normal((N, 5))
    best = _refined([1.0, 0.8, 0.2, 1.4, 0.5], 100.0, J, 1)
    s2 = best.cost / (N - 5)
    d = 1.5                                              # the rival's excess cost, in units of s^2
    rival = _refined([1.1, 2.0, 0.1, 2.6, 0.45], best.cost + d * s2, 1.3 * J, 2)
    far = _refined([3.0, 5.0, 0.05, 6.0, 1.0], best.cost + 1.2 * CHI2_95 * s2, J, 4)
    wald = {k: (v - 0.01, v + 0.01) for k, v in zip(NAMES, best.x, strict=True)}
    ci, notes = _rivals(best, [rival, far], LAY, FitSpec(noise="white"), wald)
    se = _white_se(rival)
    half = Z_95 * se * math.sqrt(1 - d / CHI2_95)
    for i, k in enumerate(NAMES):
        lo = min(wald[k][0], max(rival.x[i] - half[i], 0.0) if k != "K" else rival.x[i] - half[i])
        hi = max(wald[k][1], rival.x[i] + half[i])
        assert ci[k] == pytest.approx((lo, hi), rel=1e-9), k
    assert len(notes) == 1 and "another local optimum" in notes[0]   # the far one is rejected


def test_a_rival_that_is_the_same_optimum_changes_nothing() -> None:
    J = np.random.default_rng(5).standard_normal((N, 5))
    best = _refined([1.0, 0.8, 0.2, 1.4, 0.5], 50.0, J, 1)
    same = _refined([1.0, 0.2, 0.8, 1.4, 0.5], 50.0, J, 1)   # T1 and T2 swapped: the same model
    wald = {k: (v - 0.01, v + 0.01) for k, v in zip(NAMES, best.x, strict=True)}
    ci, notes = _rivals(best, [same], LAY, FitSpec(noise="white"), wald)
    assert ci == wald and notes == []


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fit_intervals_hold_the_local_wald_interval(seed: int) -> None:
    """The hull only ever widens: ci95 contains conf_int() (the best basin's Wald interval),
    here on a poorly identifiable case (the lead nearly cancels the slow lag, slow remnant)."""
    truth = PilotParams(K=1.0, T1=1.7, T2=0.16, T3=2.0, tau=0.4)
    rec = make_recording(truth, kind="multisine", fs=30.0, duration=30.0, snr_db=10.0, seed=seed,
                         colored_tc=0.6)
    res = fit(rec, FitSpec(noise="ar"))  # the AR prediction-error fit (checked with it when written)
    wald = res.conf_int(0.05)
    for k in NAMES:
        assert res.ci95[k][0] <= wald[k][0] + 1e-12 and res.ci95[k][1] >= wald[k][1] - 1e-12, k
    widened = any(res.ci95[k] != pytest.approx(wald[k], rel=1e-12) for k in NAMES)
    assert widened == any("another local optimum" in w for w in res.warnings)
    if seed == 1:  # this draw has a rival basin under the threshold (checked when written)
        assert widened
