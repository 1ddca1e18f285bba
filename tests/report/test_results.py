"""The results tree: path lookup, JSON conversion and goodness-of-fit formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilotmodel.model import PilotCoeffs, PilotParams
from pilotmodel.report.results import goodness_of_fit, jsonable, lookup, model_entry


def test_lookup_follows_dotted_paths_and_list_items() -> None:
    tree = {"a": {"b": [{"c": 1.0}, {"c": 2.0}]}}
    assert lookup(tree, "a.b[1].c") == 2.0
    with pytest.raises(KeyError, match="missing 'x'"):
        lookup(tree, "a.x")
    with pytest.raises(KeyError, match="no item 5"):
        lookup(tree, "a.b[5].c")


def test_jsonable_converts_numpy_and_non_finite() -> None:
    out = jsonable({"a": np.float64(1.5), "b": np.array([1, 2]), "c": math.nan, "d": (np.bool_(True),)})
    assert out == {"a": 1.5, "b": [1, 2], "c": None, "d": [True]}


def test_goodness_of_fit_against_hand_values() -> None:
    rng = np.random.default_rng(3)
    y = rng.standard_normal(500)
    yh = y + 0.1 * rng.standard_normal(500)
    g = goodness_of_fit(y, yh, n_params=5)
    e = y - yh
    assert g["fit_percent"] == pytest.approx(100 * (1 - np.linalg.norm(e) / np.linalg.norm(y - y.mean())))
    assert g["vaf"] == pytest.approx(100 * (1 - np.var(e) / np.var(y)))
    assert g["rmse"] == pytest.approx(np.sqrt(np.mean(e ** 2)))
    assert g["aic"] == pytest.approx(500 * np.log(np.sum(e ** 2) / 500) + 10)
    assert g["bic"] == pytest.approx(500 * np.log(np.sum(e ** 2) / 500) + 5 * np.log(500))


def test_model_entry_prefers_time_constants() -> None:
    p = PilotParams(K=0.7333, T1=0.2, T2=0.7, T3=1.3667, tau=0.66667)
    assert model_entry(p)["T1"] == 0.7  # canonical order T1 >= T2
    complex_poles = PilotCoeffs(A1=1.0, A2=4.0, A3=1.0, A4=1.0, tau=0.1)
    assert set(model_entry(complex_poles)) == {"A1", "A2", "A3", "A4", "tau"}
