"""Op-amp output levels on the input (against scipy's lsim of each node's transfer), the cascade's
gain distribution and order by measured peak, and the Realization's typed values."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from scipy import signal

from pilotmodel.circuits import Realization, SynthesisSpec, VerificationSpec, realize, synthesize
from pilotmodel.circuits.references import rational_output
from pilotmodel.circuits.swing import node_signals, swing_check
from pilotmodel.circuits.target import RationalModel
from pilotmodel.errors import PilotModelWarning
from pilotmodel.io import read_csv
from pilotmodel.model import get_structure
from pilotmodel.signals import Recording

from ..conftest import DATA, PAPER_COEFFS

REC = read_csv(DATA / "circuits" / "recording.csv", require_output=False)
MODELS = {
    "paper": PAPER_COEFFS,
    "precision": get_structure("precision").model(K=3.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2),
    "complex-zeros": RationalModel(num=3.0 * np.polymul([1.0, 0.8, 16.0], [1.0, 2.0]),
                                   den=np.polymul([1.0, 1.0], np.polymul([1.0, 2.4, 36.0], [1.0, 4.0, 9.0])),
                                   tau=0.2),
}
NO_SPICE = VerificationSpec(spice=False)


def _lsim_peak(num: np.ndarray, den: np.ndarray, t: np.ndarray, u: np.ndarray) -> float:
    """max |y| of num/den on u(t) by scipy (linear interpolation), from the steady state of u[0]."""
    num = np.trim_zeros(num, "f")
    if den.size == 1:
        return float(np.max(np.abs(num[0] / den[0] * u)))
    a, b, c, d = signal.tf2ss(num, den)
    x0 = -np.linalg.solve(a, b[:, 0] * u[0])
    _, y, _ = signal.lsim((a, b, c, d), u, t - t[0], X0=x0, interp=True)
    return float(np.max(np.abs(y)))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_levels_against_scipy_on_each_nodes_transfer(name: str) -> None:
    topology = "paper" if name == "paper" else "cascade"
    r = realize(MODELS[name], SynthesisSpec(topology=topology), recording=REC, verification=NO_SPICE)
    d, sw = r.design, r.analysis.swing
    assert [row.ref for row in sw.rows] == [p.ref for p in d.parts if p.kind == "OPAMP"]
    driven = {n for st in d.stages for n in st.outputs.values()}
    checked = 0
    for row in sw.rows:
        if row.node not in driven:
            continue  # an op-amp inside a stage (the all-pass's band-pass): checked below through the output
        num, den = d.transfer(upto=row.node)
        ref = _lsim_peak(num, den, REC.t, REC.u)
        assert row.peak == pytest.approx(ref, rel=5e-3, abs=1e-3 * sw.input_peak), (row.ref, row.node)
        checked += 1
    assert checked >= d.n_opamps - sum(st.kind == "allpass2" for st in d.stages)
    # the output node from the stage-by-stage levels equals the model with the same rational delay
    y = node_signals(d, REC.t, REC.u)["out"]
    np.testing.assert_allclose(y, rational_output(d, REC.t, REC.u), atol=3e-3 * np.max(np.abs(y)))


@pytest.mark.parametrize("name", ["precision", "complex-zeros"])
def test_cascade_sections_peak_at_one_level(name: str) -> None:
    """Equal maximum levels: every biquad's output peaks at the larger of the input's and the output's
    peak; the gain stage sets what is left (g = its output's peak over its input's), so its noise
    gain is 1 + g (inverting) or max(1, g) (non-inverting)."""
    r = realize(MODELS[name], SynthesisSpec(topology="cascade"), recording=REC, verification=NO_SPICE)
    d = r.design
    sig = node_signals(d, REC.t, REC.u)
    level = max(float(np.max(np.abs(REC.u))), float(np.max(np.abs(sig["f"]))))
    biquad_out = [st.outputs["out"] for st in d.stages if st.kind == "summer" and st.label.endswith("sum")
                  and st.label != "sum"]
    assert biquad_out
    for node in biquad_out:
        assert float(np.max(np.abs(sig[node]))) == pytest.approx(level, rel=0.01), node
    gain_stage = d.stage("sum")
    assert gain_stage.kind == "summer"
    (gain_row,) = [row for row in r.analysis.swing.rows if row.stage == "sum"]
    ratio = float(np.max(np.abs(sig["f"])) / np.max(np.abs(sig[gain_stage.inputs[0]])))
    inverting = "Ri0" in gain_stage.values()  # else the + input: a follower or a non-inverting gain
    assert gain_row.noise_gain == pytest.approx(1.0 + ratio if inverting else max(1.0, ratio), rel=0.01)
    assert gain_row.noise_gain < 3.0  # the lead-lag's gain follows its capacitor ratios: within 2x


@pytest.mark.parametrize("name", ["precision", "complex-zeros"])
def test_order_by_measured_peak_is_no_worse_than_the_default_order(name: str) -> None:
    spec = SynthesisSpec(topology="cascade", delay_order=2)
    chosen = synthesize(MODELS[name], spec, drive=REC)
    default = synthesize(MODELS[name], spec)
    peak = {k: swing_check(d, REC.t, REC.u, swing=13.5).worst.peak
            for k, d in (("c", chosen), ("d", default))}
    # (orders within 2 % of the lowest peak are ranked by their largest noise gain)
    assert peak["c"] <= peak["d"] * 1.02
    # and the chosen design still realizes the model
    num, den = chosen.transfer()
    tn, td = chosen.target_transfer()
    s = 1j * np.logspace(-1, 1.5, 25)
    h, ht = np.polyval(num, s) / np.polyval(den, s), np.polyval(tn, s) / np.polyval(td, s)
    assert np.max(np.abs(h - ht)) < 0.01 * np.max(np.abs(ht))


def test_an_input_beyond_the_swing_is_reported() -> None:
    t = np.round(np.arange(0.0, 10.0, 0.01), 12)
    rec = Recording(t=t, u=10.0 * (t >= 0.5), y=np.zeros_like(t))  # K = 3: the output would reach ~30 V
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PilotModelWarning)
        r = realize(MODELS["precision"], SynthesisSpec(topology="cascade"), recording=rec,
                    verification=NO_SPICE)
    sw = r.analysis.swing
    assert not sw.within and sw.worst.ratio > 2.0
    assert any("swing" in str(w.message) for w in caught) and any("swing" in w for w in r.warnings)
    assert r.summary()["swing"]["within_swing"] is False


def test_realization_is_a_few_typed_values_and_keeps_its_summary_keys() -> None:
    names = [f.name for f in dataclasses.fields(Realization)]
    assert names == ["design", "opamp", "stimulus", "analysis", "decks", "checks", "warnings"]
    r = realize(PAPER_COEFFS, SynthesisSpec(delay_order=2), verification=NO_SPICE)
    keys = set(r.summary())
    assert {"target", "topology", "n_opamps", "n_parts", "stages", "opamp", "spec", "delay", "realized",
            "sensitivity", "comparison", "bias_check", "input", "spice", "laplace", "monte_carlo", "notes",
            "warnings", "swing"} == keys
    assert r.summary()["input"]["n_samples"] == r.t.size == r.stimulus.recording.n_samples
    assert [d.name for d in r.decks.all] == ["circuit.cir", "laplace.cir"]


@pytest.mark.ngspice
def test_levels_measured_in_ngspice_match_the_prediction() -> None:
    """Every op-amp's output written by ngspice (TL072 macromodel) on the recording's input peaks where
    the ideal-op-amp levels say (measured within 0.1 %), and inside the swing."""
    from pilotmodel.circuits import NgspiceRunner, OpAmpModel

    r = realize(MODELS["complex-zeros"], SynthesisSpec(topology="cascade"), opamp=OpAmpModel.named("TL072"),
                recording=REC, runner=NgspiceRunner(timeout=120),
                verification=VerificationSpec(ac=False, laplace=False))
    rows = r.summary()["swing"]["opamps"]
    assert isinstance(rows, list) and len(rows) == r.design.n_opamps
    for row in rows:
        assert row["spice_peak_v"] == pytest.approx(row["peak_v"], rel=5e-3, abs=2e-3), row["ref"]
        assert row["spice_peak_v"] < row["swing_v"]
