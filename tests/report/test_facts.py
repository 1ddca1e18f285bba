"""The report's typed facts: path lookup of the checker, JSON conversion, fit measures read from the fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilotmodel._json import to_jsonable
from pilotmodel.identify import fit
from pilotmodel.model import PilotCoeffs, PilotParams
from pilotmodel.report.check import lookup
from pilotmodel.report.facts import FitFacts, Goodness, ParamEstimate, model_entry
from pilotmodel.signals import Recording
from pilotmodel.simulation import simulate


def test_lookup_follows_dotted_paths_and_list_items() -> None:
    tree = {"a": {"b": [{"c": 1.0}, {"c": 2.0}]}}
    assert lookup(tree, "a.b[1].c") == 2.0
    with pytest.raises(KeyError, match="missing 'x'"):
        lookup(tree, "a.x")
    with pytest.raises(KeyError, match="no item 5"):
        lookup(tree, "a.b[5].c")


def test_json_converts_numpy_and_non_finite() -> None:
    out = to_jsonable({"a": np.float64(1.5), "b": np.array([1, 2]), "c": math.nan, "d": (np.bool_(True),)})
    assert out == {"a": 1.5, "b": [1, 2], "c": None, "d": [True]}


def test_goodness_against_hand_values() -> None:
    rng = np.random.default_rng(3)
    y = rng.standard_normal(500)
    yh = y + 0.1 * rng.standard_normal(500)
    g = Goodness.of(y, yh)
    e = y - yh
    assert g.fit_percent == pytest.approx(100 * (1 - np.linalg.norm(e) / np.linalg.norm(y - y.mean())))
    assert g.vaf == pytest.approx(100 * (1 - np.var(e) / np.var(y)))
    assert g.rmse == pytest.approx(np.sqrt(np.mean(e ** 2)))
    assert g.n_samples == 500


def test_a_fit_reports_the_fits_own_metrics_and_a_given_model_has_no_aic() -> None:
    # one owner of the fit metrics: the report copies FitResult's, it does not recompute them
    p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    t = np.arange(0.0, 30.0, 0.02)
    u = np.where(t > 2.0, -1.0, 0.0) + 0.3 * np.sin(0.7 * t) * (t > 2.0)
    y = simulate(p, t, u).y + 0.01 * np.random.default_rng(1).standard_normal(t.size)
    rec = Recording(t=t, u=u, y=y)
    res = fit(rec)
    ff = FitFacts.of_fit(res, ["r"])
    d = ff.to_dict()
    assert (d["aic"], d["bic"], d["fit_percent"], d["vaf"]) == (res.aic, res.bic, res.fit_percent, res.vaf)
    assert d["per_recording"][0]["fit_percent"] == res.recordings[0].fit_percent
    assert "aic" not in d["per_recording"][0]
    assert d["params"]["K"]["value"] == res.params.K and d["params"]["tau"]["unit"] == "s"
    given = FitFacts.of_model([rec], [simulate(p, t, u).y], ["r"]).to_dict()
    assert "aic" not in given and "bic" not in given and "params" not in given
    assert given["fit_percent"] > 90.0


def test_units_come_from_the_parameter_table() -> None:
    assert ParamEstimate(name="K", value=1.0).unit == ""
    assert ParamEstimate(name="T1", value=1.0).to_dict() == {"value": 1.0, "unit": "s"}


def test_model_entry_prefers_time_constants() -> None:
    p = PilotParams(K=0.7333, T1=0.2, T2=0.7, T3=1.3667, tau=0.66667)
    assert model_entry(p)["T1"] == 0.7  # canonical order T1 >= T2
    complex_poles = PilotCoeffs(A1=1.0, A2=4.0, A3=1.0, A4=1.0, tau=0.1)
    assert set(model_entry(complex_poles)) == {"A1", "A2", "A3", "A4", "tau"}
