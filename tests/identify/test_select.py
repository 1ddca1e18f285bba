"""Structure selection: the nesting repair of ``auto``/``compare`` and the choice rule, on real fits."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from pilotmodel.identify import FitSpec, fit
from pilotmodel.identify.fit import NESTED, _embed, choose, repair_nested
from pilotmodel.model import get_structure

from .tracking import tracking_recording

W = np.geomspace(0.3, 30.0, 40)
SMALL = {"gain-nm": {"K": 2.0, "omega_nm": 10.0, "zeta_nm": 0.3, "tau": 0.22},
         "lead-nm": {"K": 1.2, "TL": 0.4, "omega_nm": 12.0, "zeta_nm": 0.25, "tau": 0.2},
         "paper": {"K": 2.0, "T1": 0.8, "T2": 0.1, "T3": 0.4, "tau": 0.2}}


def _fake_fit(name: str) -> SimpleNamespace:
    m = get_structure(name).model(SMALL[name])
    return SimpleNamespace(structure=name, values=dict(m.values), num=m.num, den=m.den, tau=m.tau)


@pytest.mark.parametrize(("big", "small"), NESTED)
def test_embedding_reproduces_the_nested_response(big: str, small: str) -> None:
    """The start given to the larger structure is the nested fit's transfer function: exactly
    (coeffs from any, precision from gain-nm with TL = TI), at the bound TL or TI = 0.01 s (the
    factor (0.01 s + 1) differs from 1 by at most 0.01 w), or, for paper in precision, with the
    fast lag 1/(T2 s + 1) replaced by a critically damped pair at 1/T2 (a start, not an equal:
    the ratio is that lag once more)."""
    nested = _fake_fit(small)
    bounds = dict(FitSpec().for_structure(big).bounds)
    start = _embed(big, nested, bounds)   # type: ignore[arg-type]
    h_big = get_structure(big).model(start).freqresp(W)
    h_small = get_structure(small).model(SMALL[small]).freqresp(W)
    ratio = h_big / h_small
    if big == "coeffs" or (big, small) == ("precision", "gain-nm"):
        np.testing.assert_allclose(ratio, 1.0, rtol=1e-12, atol=0)
    elif small == "paper":   # the fast lag 1/(T2 s + 1) doubled: omega_nm = 1/T2, zeta_nm = 1
        np.testing.assert_allclose(ratio, 1.0 / (1.0 + 1j * W * SMALL["paper"]["T2"]), rtol=1e-12)
    else:
        assert np.all(np.abs(ratio - 1.0) <= 0.01 * W + 1e-12)


@pytest.fixture(scope="module")
def gain_recording():   # type: ignore[no-untyped-def]
    truth = get_structure("gain-nm").model(SMALL["gain-nm"])
    rec, _ = tracking_recording(truth, remnant=0.2, seed=11, n=4096, dt=0.02)
    return rec


def test_repair_refits_a_structure_that_ended_above_a_structure_it_contains(gain_recording) -> None:  # type: ignore[no-untyped-def]
    """A lead-nm fit whose cost is above the gain-nm fit's cannot be lead-nm's optimum (lead-nm
    contains gain-nm at TL -> 0): it is refitted from the gain-nm fit and then fits at least
    as well (to the 1e-6 the check allows; a bounded TL of 0.01 s, not 0, can leave a trace)."""
    rec = gain_recording
    gain = fit(rec, structure="gain-nm")
    lead = fit(rec, structure="lead-nm")
    assert lead.cost <= gain.cost * (1 + 1e-6)            # the search itself nests them here
    failed = dataclasses.replace(lead, cost=3.0 * gain.cost)   # as if its search had missed
    out = repair_nested([rec], FitSpec(), [gain, failed])
    assert out[0] is gain
    assert out[1] is not failed and out[1].structure == "lead-nm"
    assert out[1].cost <= gain.cost * (1 + 1e-6), (out[1].cost, gain.cost)
    assert abs(out[1].cost - lead.cost) <= 1e-6 * lead.cost   # the same optimum as the search's own
    assert any(w.startswith("refitted with the 'gain-nm' fit") for w in out[1].warnings)
    # consistent fits are left alone (no refit), and so are prediction-error fits (noise="ar"),
    # whose costs are under different noise models and do not compare
    same = repair_nested([rec], FitSpec(), [gain, lead])
    assert same[0] is gain and same[1] is lead
    ar = repair_nested([rec], FitSpec(noise="ar"), [gain, failed])
    assert ar[1] is failed


def test_choose_keeps_the_fewer_parameters_within_weak_evidence() -> None:
    """The time-domain BIC of one development case (benchmarks/identify_selection.py, seed 2028,
    a paper pilot with T3 = 0.424 s on T1 = 0.430 s at 30 % remnant: its response at the forcing
    bins is within a chi-square of 0.009 of gain-nm's, so the data cannot tell them apart):
    gain-nm has the lowest BIC and is kept (BIC of commit 7d2254d; precision's is ln N = 9.0
    lower since the initial state is not charged, 1643.4, still not the lowest).  A larger
    structure 1.5 below gain-nm would not win
    (weak evidence, more parameters); 2.5 below, it would."""
    case = (("paper", 1635.51, 11, 5), ("coeffs", 1672.82, 11, 5), ("precision", 1652.39, 13, 6),
            ("gain-nm", 1628.69, 10, 4), ("lead-nm", 1636.16, 11, 5))
    rows = [SimpleNamespace(structure=s, bic=b, n_params=k, names=("x",) * n) for s, b, k, n in case]
    assert choose(rows).structure == "gain-nm"
    weak = [*rows, SimpleNamespace(structure="lead-nm", bic=1628.69 - 1.5, n_params=11, names=("x",) * 5)]
    assert choose(weak).structure == "gain-nm"
    clear = [*rows, SimpleNamespace(structure="coeffs", bic=1628.69 - 2.5, n_params=11, names=("x",) * 5)]
    assert choose(clear).structure == "coeffs"


@pytest.mark.parametrize(("name", "order"), [("precision", 3), ("gain-nm", 2), ("paper", 2)])
def test_bic_charges_ln_n_for_every_parameter_but_the_initial_state(gain_recording, name: str, order: int
                                                                    ) -> None:  # type: ignore[no-untyped-def]
    """BIC = -2 loglik + (k - k0) ln N, k0 = the initial state's coefficients (the denominator's
    order: their information does not grow with the record); AIC keeps 2 k.  Before, k0 was
    charged too, and precision (order 3) paid ln N more than every order-2 structure: on seed
    9001 of BENCHMARKS.md's structure selection, auto missed 12 of 36 precision pilots (9 taken
    for paper); recomputed from the same fits without that charge, 5."""
    import math
    res = fit(gain_recording, structure=name)
    n = res.n_samples
    assert res.noise["model"] == "white"                         # output error: N_eff = N
    np.testing.assert_allclose(res.aic, -2 * res.loglik + 2 * res.n_params, rtol=1e-12)
    np.testing.assert_allclose(res.bic, -2 * res.loglik + (res.n_params - order) * math.log(n), rtol=1e-12)
