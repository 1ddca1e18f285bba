"""Model structures: transfer functions against closed forms and scipy, JSON round trips, pickling."""

from __future__ import annotations

import copy
import json
import math
import pickle

import numpy as np
import pytest
from scipy import signal

from pilotmodel.errors import FileFormatError, ParameterError
from pilotmodel.io import model_to_dict, read_model, read_transfer_model, write_model
from pilotmodel.model import (
    PARAMETERS,
    STRUCTURE_NAMES,
    PilotCoeffs,
    PilotParams,
    StructureModel,
    TransferModel,
    as_structure_model,
    get_structure,
    transfer_model_from_dict,
)

VALUES = {
    "paper": {"K": 0.7333, "T1": 0.7, "T2": 0.2, "T3": 1.3667, "tau": 0.66667},
    "coeffs": {"A1": 3.0, "A2": 25.0, "A3": 2.0, "A4": 40.0, "tau": 0.2},
    "precision": {"K": 3.0, "TL": 0.5, "TI": 1.5, "omega_nm": 12.0, "zeta_nm": 0.25, "tau": 0.22},
    "gain-nm": {"K": 2.0, "omega_nm": 9.0, "zeta_nm": 0.35, "tau": 0.18},
    "lead-nm": {"K": 1.5, "TL": 0.6, "omega_nm": 11.0, "zeta_nm": 0.2, "tau": 0.3},
}
W = np.geomspace(0.05, 60.0, 37)


def closed_form(name: str, v: dict[str, float], w: np.ndarray) -> np.ndarray:
    """Each structure's F(j w) written out directly from its formula."""
    s = 1j * w
    d = np.exp(-s * v["tau"])
    if name == "paper":
        return v["K"] * (v["T3"] * s + 1) / ((v["T1"] * s + 1) * (v["T2"] * s + 1)) * d
    if name == "coeffs":
        return (v["A3"] * s + v["A4"]) / (s * s + v["A1"] * s + v["A2"]) * d
    wn, z = v.get("omega_nm", 1.0), v.get("zeta_nm", 1.0)
    nm = wn ** 2 / (s * s + 2 * z * wn * s + wn ** 2)
    if name == "precision":
        return v["K"] * (v["TL"] * s + 1) / (v["TI"] * s + 1) * nm * d
    if name == "gain-nm":
        return v["K"] * nm * d
    return v["K"] * (v["TL"] * s + 1) * nm * d


@pytest.mark.parametrize("name", STRUCTURE_NAMES)
def test_frequency_response_matches_formula_and_scipy(name: str) -> None:
    st = get_structure(name)
    m = st.model(VALUES[name])
    want = closed_form(name, VALUES[name], W)
    np.testing.assert_allclose(m.freqresp(W), want, rtol=1e-12)
    _, h = signal.freqs(m.num, m.den, worN=W)
    np.testing.assert_allclose(h * np.exp(-1j * W * m.tau), want, rtol=1e-10)
    assert isinstance(m, TransferModel) and m.tau == VALUES[name]["tau"]
    assert m.dc_gain == pytest.approx(abs(closed_form(name, VALUES[name], np.array([0.0]))[0]), rel=1e-12)


@pytest.mark.parametrize("name", STRUCTURE_NAMES)
def test_every_parameter_is_in_the_one_table(name: str) -> None:
    st = get_structure(name)
    assert st.names[-1] == "tau"
    for p in st.parameters:
        assert PARAMETERS[p.name] is p and p.bounds[0] < p.bounds[1]
    assert st.units["tau"] == "s"


def test_paper_and_coeffs_agree_with_pilot_forms() -> None:
    p = PilotParams(**VALUES["paper"])
    sm = as_structure_model(p)
    np.testing.assert_allclose(sm.freqresp(W), p.freqresp(W), rtol=1e-12)
    # PilotParams has num/den (the monic coefficient form), same response
    _, h = signal.freqs(p.num, p.den, worN=W)
    np.testing.assert_allclose(h * np.exp(-1j * W * p.tau), p.freqresp(W), rtol=1e-10)
    assert isinstance(sm.to_pilot(), PilotParams) and sm.to_pilot() == p
    c = get_structure("coeffs").model(VALUES["coeffs"])
    assert isinstance(c.to_pilot(), PilotCoeffs)
    d = c.derived()
    assert d["omega0"] == pytest.approx(5.0) and d["zeta"] == pytest.approx(0.3)


def test_precision_poles_are_the_lag_and_the_neuromuscular_pair() -> None:
    m = get_structure("precision").model(VALUES["precision"])
    v = VALUES["precision"]
    wn, z = v["omega_nm"], v["zeta_nm"]
    want = sorted([-1 / v["TI"], complex(-z * wn, wn * math.sqrt(1 - z * z)),
                   complex(-z * wn, -wn * math.sqrt(1 - z * z))], key=lambda x: (x.real, x.imag))
    got = sorted(m.poles(), key=lambda x: (x.real, x.imag))
    np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize("name", STRUCTURE_NAMES)
def test_json_round_trip(tmp_path, name: str) -> None:
    m = get_structure(name).model(VALUES[name]).to_pilot()
    path = tmp_path / "m.json"
    write_model(path, m)
    data = json.loads(path.read_text())
    assert data["structure"] == name and data["tau"] == VALUES[name]["tau"]
    for k, v in VALUES[name].items():
        assert data[k] == v and data["params"][k] == v
    sm = as_structure_model(m)
    np.testing.assert_allclose(data["num"], sm.num, rtol=0)
    np.testing.assert_allclose(data["den"], sm.den, rtol=0)
    back = read_transfer_model(path)
    assert type(back) is type(m)
    np.testing.assert_allclose(back.freqresp(W), m.freqresp(W), rtol=1e-14)


def test_old_json_files_still_read(tmp_path) -> None:
    (tmp_path / "a.json").write_text(json.dumps({"K": 1, "T1": 1, "T2": 0.5, "T3": 0.2, "tau": 0.1}))
    (tmp_path / "b.json").write_text(json.dumps({"A1": 3, "A2": 2, "A3": 1, "A4": 2}))
    assert read_model(tmp_path / "a.json") == PilotParams(K=1, T1=1, T2=0.5, T3=0.2, tau=0.1)
    assert read_transfer_model(tmp_path / "b.json") == PilotCoeffs(A1=3, A2=2, A3=1, A4=2)


def test_bad_structure_json_is_one_line(tmp_path) -> None:
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"structure": "nope", "K": 1}))
    with pytest.raises(FileFormatError, match="unknown model structure 'nope'"):
        read_transfer_model(p)
    p.write_text(json.dumps({"structure": "gain-nm", "K": 1, "omega_nm": -2, "zeta_nm": 0.3}))
    with pytest.raises(FileFormatError, match="omega_nm must be > 0"):
        read_transfer_model(p)
    p.write_text(json.dumps({"structure": "gain-nm", "K": 1, "zeta_nm": 0.3}))
    with pytest.raises(FileFormatError, match="missing omega_nm"):
        read_transfer_model(p)
    write_model(p, get_structure("gain-nm").model(VALUES["gain-nm"]))
    with pytest.raises(FileFormatError, match="'gain-nm' model"):
        read_model(p)
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(FileFormatError):
        read_transfer_model(p)


def test_unknown_parameter_and_values_refused() -> None:
    st = get_structure("lead-nm")
    with pytest.raises(ParameterError, match="no parameter"):
        st.model(K=1, TL=1, omega_nm=10, zeta_nm=0.3, T1=2)
    with pytest.raises(ParameterError, match="zeta_nm must be a finite number"):
        st.model(K=1, TL=1, omega_nm=10, zeta_nm=float("nan"))
    with pytest.raises(ParameterError, match="overflow"):
        st.model(K=1e300, TL=1, omega_nm=1e200, zeta_nm=0.3)
    with pytest.raises(ParameterError, match="unknown model structure"):
        get_structure("lead")


def test_models_pickle_copy_and_compare() -> None:
    m = get_structure("precision").model(VALUES["precision"])
    assert pickle.loads(pickle.dumps(m)) == m
    assert copy.deepcopy(m) == m and hash(m.structure) == hash(get_structure("precision"))
    assert m.with_(tau=0.3).tau == 0.3 and m.tau == 0.22
    assert isinstance(m, StructureModel) and dict(m.values) == VALUES["precision"]
    assert transfer_model_from_dict(model_to_dict(m)) == m
