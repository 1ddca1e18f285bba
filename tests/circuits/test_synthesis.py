"""Synthesis: values from the series and the range, realized-vs-target, wiring, signs, topologies."""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.circuits import SynthesisSpec, in_series, realized, sensitivity, synthesize
from pilotmodel.circuits.analysis import bias_check
from pilotmodel.circuits.opamps import get_opamp
from pilotmodel.errors import ParameterError, RealizabilityError
from pilotmodel.model import PilotCoeffs, PilotParams
from tests.conftest import PAPER_COEFFS as PAPER

from .mna import design_elements, mna_response

COMPLEX = PilotCoeffs(A1=2.0, A2=9.0, A3=3.0, A4=6.0, tau=0.3)  # Q = 1.5, complex poles


def _h(num: np.ndarray, den: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.polyval(num, s) / np.polyval(den, s)


@pytest.mark.parametrize("topology", ["paper", "state-variable"])
@pytest.mark.parametrize(
    "model",
    [PAPER, COMPLEX, PilotParams(K=-1.8, T1=1.2, T2=0.1, T3=0.4, tau=0.2)],
    ids=["paper", "complex", "negative-K"],
)
def test_design_realizes_the_target(topology: str, model: PilotCoeffs) -> None:
    spec = SynthesisSpec(topology=topology, delay_order=2)
    d = synthesize(model, spec)
    for p in d.parts:
        if p.kind == "R":
            assert in_series(p.value, "E96"), p
            assert spec.r_min <= p.value <= spec.r_max, p
        elif p.kind == "C":
            assert in_series(p.value, "E24"), p
    r = realized(d)
    # snapping to E96 moves each RC product by <= 1.2 %; the search keeps the response within 1.5 %
    assert r.response_deviation < 0.015, r.response_deviation
    assert max(abs(e) for e in r.coefficient_errors.values()) < 0.02, r.coefficient_errors
    assert abs(r.delay - d.delay.dc_group_delay) / d.delay.dc_group_delay < 0.02
    # the wiring: nodal analysis of the part list equals the closed-form chain (ideal op-amps)
    s = 1j * np.sqrt(model.to_coeffs().A2) * np.logspace(-1, 1, 9)
    h_mna = mna_response(design_elements(d), s, {"in": 1.0}, "out")
    # (rtol 1e-5: the MNA's op-amps have gain 1e10 and the matrix mixes 1e-6 S and 1e10 entries)
    np.testing.assert_allclose(h_mna, _h(*d.transfer(), s), rtol=1e-5)
    # the sign: +F(s) P(s), not -F
    tn, td = d.target_transfer()
    assert np.max(np.abs(h_mna - _h(tn, td, s))) < 0.03 * np.max(np.abs(_h(tn, td, s)))


def test_paper_topology_structure_and_counts() -> None:
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    assert [st.kind for st in d.stages] == ["buffer", "sk_lp", "mfb_bp", "diff_amp", "allpass2"]
    assert d.n_opamps == 6
    bp = next(st for st in d.stages if st.kind == "mfb_bp").values()
    # the equal-capacitor MFB cannot reach the centre gain 1.1135 at Q = 0.416: Cb/Ca >= 5.44
    assert bp["Cb"] / bp["Ca"] >= PAPER.A1 * PAPER.A3 / PAPER.A2 - 1
    lp = next(st for st in d.stages if st.kind == "sk_lp").values()
    k = lp["R1b"] / (lp["R1a"] + lp["R1b"])
    assert abs(k - PAPER.A4 / PAPER.A2) < 0.01


def test_state_variable_shares_the_poles_and_costs_more_opamps() -> None:
    sv = synthesize(PAPER, SynthesisSpec(topology="state-variable", delay_order=2))
    pa = synthesize(PAPER, SynthesisSpec(topology="paper", delay_order=2))
    _fn, fd = sv.transfer(upto=sv.filter_node)
    assert len(np.roots(fd)) == 2  # one shared denominator
    _fn, fd = pa.transfer(upto=pa.filter_node)
    assert len(np.roots(fd)) == 4  # two biquads, equal only up to the part values
    assert sv.n_opamps > pa.n_opamps


@pytest.mark.parametrize("topology", ["paper", "state-variable"])
def test_sensitivities_match_nodal_analysis(topology: str) -> None:
    """Each part's sensitivity (max |dH/d ln x| / max |H| of the filter part) against a finite
    difference of the nodal-analysis oracle, and the predicted spread sqrt(sum (S tol)^2)."""
    d = synthesize(PAPER, SynthesisSpec(topology=topology, delay_order=2))
    step = 1e-2  # the oracle solves to ~1e-6 of |H| (op-amp gain 1e10): a 1 % step keeps that below 1e-4
    sens = sensitivity(d, rel_step=step)
    w = np.sqrt(PAPER.A2) * np.logspace(-2, 2, 161)
    s = 1j * w
    base = design_elements(d)
    h0 = mna_response(base, s, {"in": 1.0}, d.filter_node)
    peak = np.max(np.abs(h0))
    expected_spread2 = 0.0
    for i, p in enumerate(d.parts):
        if p.kind == "OPAMP":
            continue
        els = list(base)
        kind, nodes, value = els[i]
        els[i] = (kind, nodes, value * (1 + step))
        h1 = mna_response(els, s, {"in": 1.0}, d.filter_node)
        s_mna = float(np.max(np.abs(h1 - h0)) / (step * peak))
        # (abs 5e-4: the oracle's own error, ~2e-6 of |H|, over the 1 % step)
        assert sens.per_part[p.ref] == pytest.approx(s_mna, rel=1e-3, abs=5e-4), p.ref
        expected_spread2 += (sens.per_part[p.ref] * p.tolerance) ** 2
    assert sens.spread == pytest.approx(np.sqrt(expected_spread2), rel=1e-12)
    assert sens.max_value == max(sens.per_part.values()) and sens.per_part[sens.max_part] == sens.max_value
    # filter-part sensitivities of a second-order section are of order one (MFB within +-1, SK small at
    # unity gain); every part before the filter node sets a coefficient, the all-pass parts none
    last = next(i for i, st in enumerate(d.stages) if d.filter_node in st.outputs.values())
    delay_stages = {st.label for st in d.stages[last + 1 :]}
    for p in d.parts:
        if p.kind != "OPAMP":
            assert (sens.per_part[p.ref] == 0.0) == (p.stage in delay_stages), p
    assert 0.2 < sens.max_value < 5


def test_lowpass_only_bandpass_only_and_no_delay() -> None:
    lp_only = synthesize(PilotCoeffs(A1=3.0, A2=2.0, A3=0.0, A4=2.0, tau=0.0), SynthesisSpec())
    assert "mfb_bp" not in [st.kind for st in lp_only.stages]
    assert lp_only.delay.order == 0
    bp_only = synthesize(PilotCoeffs(A1=3.0, A2=2.0, A3=4.0, A4=0.0, tau=0.1), SynthesisSpec(delay_order=1))
    assert "sk_lp" not in [st.kind for st in bp_only.stages]
    for d in (lp_only, bp_only):
        assert realized(d).response_deviation < 0.015


def test_odd_order_uses_a_first_order_section() -> None:
    d = synthesize(PAPER, SynthesisSpec(delay_order=3))
    assert [st.kind for st in d.stages][-2:] == ["allpass1", "allpass2"] or "allpass1" in [
        st.kind for st in d.stages
    ]


def test_zero_model_and_bad_spec_are_refused() -> None:
    with pytest.raises(RealizabilityError, match="zero"):
        synthesize(PilotCoeffs(A1=1.0, A2=1.0, A3=0.0, A4=0.0), SynthesisSpec())
    with pytest.raises(ParameterError, match="topology"):
        SynthesisSpec(topology="magic")
    with pytest.raises(ParameterError, match="series"):
        SynthesisSpec(series="E7")
    with pytest.raises(ParameterError, match="r_min"):
        SynthesisSpec(r_min=1e6, r_max=1e4)


def test_capacitor_sets_the_impedance_level() -> None:
    d = synthesize(PAPER, SynthesisSpec(capacitor=1e-6, r_max=10e6, delay_order=2))
    caps = [p.value for p in d.parts if p.kind == "C"]
    assert min(caps) >= 1e-6 and max(caps) <= 10e-6


def test_bias_check_flags_bipolar_inputs_on_high_resistances() -> None:
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    assert not any(b.warn for b in bias_check(d, get_opamp("TL072")))  # 65 pA x < 1 MOhm
    assert any(b.warn for b in bias_check(d, get_opamp("LM358")))  # 20 nA x 750 kOhm = 15 mV


def test_series_pairs_break_the_e_series_lattice() -> None:
    """A1 = 1/(R2 C1) of the Tow-Thomas is one R C product: E96 x E24 products lie on a lattice
    ~2.4 % apart, so one part per resistor leaves up to 1.2 %; two series parts reach ~0.05 %."""
    single = synthesize(PAPER, SynthesisSpec(topology="state-variable", delay_order=2, series_pairs=False))
    paired = synthesize(PAPER, SynthesisSpec(topology="state-variable", delay_order=2))
    assert realized(single).response_deviation > 0.005
    assert realized(paired).response_deviation < 0.003
    seconds = [p for p in paired.parts if p.role.endswith("_2")]
    assert seconds
    for p2 in seconds:
        p1 = next(p for p in paired.parts if p.stage == p2.stage and p.role == p2.role[:-2])
        assert in_series(p1.value, "E96") and in_series(p2.value, "E96")
        assert set(p1.nodes) & set(p2.nodes)  # in series through their mid node
        assert abs((p1.value + p2.value) / (p1.ideal + p2.ideal) - 1) < 2e-3


@pytest.mark.parametrize("topology", ["paper", "state-variable"])
@pytest.mark.parametrize(("a3", "a4"), [(-2.0, 5.0), (3.0, -4.0), (-3.0, -4.0), (0.0, -4.0), (-3.0, 0.0)])
def test_every_sign_combination_gives_plus_f(topology: str, a3: float, a4: float) -> None:
    m = PilotCoeffs(A1=4.0, A2=6.0, A3=a3, A4=a4, tau=0.4)
    d = synthesize(m, SynthesisSpec(topology=topology, delay_order=2))
    assert realized(d).response_deviation < 0.005
    s = 1j * np.logspace(-1, 1, 7)
    h_mna = mna_response(design_elements(d), s, {"in": 1.0}, "out")
    tn, td = d.target_transfer()
    assert np.max(np.abs(h_mna - _h(tn, td, s))) < 0.01 * np.max(np.abs(_h(tn, td, s)))


@pytest.mark.parametrize("topology", ["paper", "state-variable"])
@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize(
    ("a3", "a4"),
    [(-0.3, 5.0), (0.3, -5.0), (3.0, -0.3), (-3.0, 0.3), (0.0, 3.0), (0.0, -3.0), (3.0, 0.0)],
)
def test_signs_are_derived_not_searched(topology: str, order: int, a3: float, a4: float) -> None:
    """One term much smaller than the other, of opposite sign, or one term alone with |K| = 1.5:
    a search that kept any wiring within 50 % of the target took the wrong one here (13-33 %
    response deviation); the derived signs give +F(s) P(s) every time."""
    m = PilotCoeffs(A1=3.0 if a3 == 0.0 else 4.0, A2=2.0 if a3 == 0.0 else 6.0, A3=a3, A4=a4, tau=0.4)
    d = synthesize(m, SynthesisSpec(topology=topology, delay_order=order))
    assert realized(d).response_deviation < 0.005
    s = 1j * np.logspace(-1, 1, 7)
    h_mna = mna_response(design_elements(d), s, {"in": 1.0}, "out")
    tn, td = d.target_transfer()
    assert np.max(np.abs(h_mna - _h(tn, td, s))) < 0.01 * np.max(np.abs(_h(tn, td, s)))
    # an inverter only where the topology's sign and the all-pass chain's sign differ
    n_inv = sum(st.kind == "inverter" for st in d.stages)
    assert n_inv <= 1
