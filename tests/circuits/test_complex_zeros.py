"""Second-order numerators (complex zeros) in the cascade, and coefficient models with Q 0.3-5 in ngspice.

Oracles: nodal analysis of the part list (tests/circuits/mna.py), the polynomial product of
the sections (numpy), scipy's lsim of the rational model (F(s) times the rational delay) on
the recording's input, and ngspice (TL072 macromodel) against the rational model.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from pilotmodel.circuits import (
    NgspiceRunner,
    OpAmpModel,
    SynthesisSpec,
    VerificationSpec,
    realize,
    realized,
    synthesize,
)
from pilotmodel.circuits.sections.biquad import TowThomasBiquad
from pilotmodel.circuits.sections.summing import weighted_summer
from pilotmodel.circuits.stages import chain_transfer
from pilotmodel.circuits.target import RationalModel
from pilotmodel.io import read_csv
from pilotmodel.model import PilotCoeffs

from ..conftest import DATA
from .mna import design_elements, mna_response, stage_elements

DEN = np.array([1.0, 1.2, 9.0])  # poles at 3 rad/s, Q 2.5
NUMERATORS = {
    "complex-zeros-narrow": np.array([1.0, 0.4, 16.0]),  # n1/n2 = 0.4 < A1: every summer input inverting
    "complex-zeros-wide": np.array([1.0, 6.0, 16.0]),  # n1/n2 = 6 > A1: the input through the + side
    "notch": np.array([2.0, 0.0, 18.0]),  # zeros on the j axis at the poles' frequency
    "high-pass": np.array([1.0, 0.0, 0.0]),
    "negative-lead": np.array([-3.0, 1.0, 5.0]),  # real zeros of both signs, negative n2
    "first-order": np.array([2.0, 9.0]),  # no s^2 term: the Tow-Thomas of the real-zero cascade
}


def _h(num: np.ndarray, den: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.polyval(num, s) / np.polyval(den, s)


@pytest.mark.parametrize("name", sorted(NUMERATORS))
@pytest.mark.parametrize("want", [1, -1])
def test_biquad_section_against_nodal_analysis(name: str, want: int) -> None:
    num = NUMERATORS[name]
    b = TowThomasBiquad(want=want).build(SynthesisSpec(), num, DEN, label="s1", src="a", dst="b")
    assert [st.kind for st in b.stages] == ["tow_thomas", "summer"] and b.in_range
    els = [e for st in b.stages for e in stage_elements(st)]
    s = 1j * 3.0 * np.logspace(-1.5, 1.5, 31)
    h = mna_response(els, s, {"a": 1.0}, "b")
    target = b.sign * _h(num, DEN, s)
    # E96/E24 parts with series pairs: each coefficient within ~0.05 %; near the Q = 2.5 peak that
    # is amplified ~2Q times (measured 0.02-0.3 % of the peak response)
    assert np.max(np.abs(h - target)) < 5e-3 * np.max(np.abs(target)), name
    # and the closed-form stage formulas give the same (the formulas the design and SPICE decks rest on)
    n, d = chain_transfer(b.stages, "a", "b")
    np.testing.assert_allclose(_h(n, d, s), h, rtol=1e-6, atol=1e-9 * np.max(np.abs(h)))


def test_biquad_sign_is_derived_not_free_when_a3_is_set() -> None:
    # A3 = n1 - n2 A1 != 0 fixes the sign to sign(A3), whatever is asked for
    num = NUMERATORS["complex-zeros-wide"]
    signs = {TowThomasBiquad(want=w).build(SynthesisSpec(), num, DEN, label="s", src="a", dst="b").sign
             for w in (1, -1)}
    assert signs == {int(np.sign(num[1] - num[0] * DEN[1]))}


@pytest.mark.parametrize("gains", [(-1.0, -0.5, 2.0), (-1.0, 5.0), (0.37, -1.0), (-3.3, -1.0),
                                   (-1.0, -1.0, 0.05), (-1.0, 25.0), (0.97,), (40.0,), (0.9999,), (1.02,)])
def test_weighted_summer_against_nodal_analysis(gains: tuple[float, ...]) -> None:
    nodes = tuple(f"i{k}" for k in range(len(gains)))
    spec = SynthesisSpec()
    st = weighted_summer(spec, "w", tuple(zip(nodes, gains, strict=True)), "y", "test")
    assert all(spec.r_min <= e.value <= spec.r_max for e in st.elements if e.kind == "R")
    s = np.array([1j])
    for k, g in enumerate(gains):
        h = mna_response(stage_elements(st), s, {n: float(n == nodes[k]) for n in nodes}, "y")
        # within 0.2 % where a series pair may be built; a gain resistor near r_min has no pair in range
        # and the E96 lattice leaves up to ~0.3 % (measured 0.26 % at a gain of 25, 0.29 % at 40)
        assert h[0].real == pytest.approx(g, rel=2e-3 if abs(g) < 10 else 4e-3), (gains, k)


MODELS = {
    "lead-notch": RationalModel(num=3.0 * np.polymul([1.0, 0.8, 16.0], [1.0, 2.0]),
                                den=np.polymul([1.0, 1.0], np.polymul([1.0, 2.4, 36.0], [1.0, 4.0, 9.0])),
                                tau=0.2),
    "precision-cz": RationalModel(num=np.polymul([0.5, 1.0], [1.0, 2.0, 50.0]),
                                  den=np.polymul([1.0, 1.0], [1.0, 3.6, 144.0]), tau=0.15),
    "biquad-hp": RationalModel(num=[2.0, 0.0, 0.0], den=[1.0, 2.0, 16.0], tau=0.0),
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_cascade_builds_complex_zeros(name: str) -> None:
    m = MODELS[name]
    d = synthesize(m, SynthesisSpec(topology="cascade", delay_order=2))
    assert realized(d).response_deviation < 0.01
    w0 = float(abs(np.asarray(d.target.den)[-1]) ** (1 / (len(d.target.den) - 1)))
    s = 1j * w0 * np.logspace(-1.5, 1.5, 17)
    h = mna_response(design_elements(d), s, {"in": 1.0}, "out")
    tn, td = d.target_transfer()
    assert np.max(np.abs(h - _h(tn, td, s))) < 0.01 * np.max(np.abs(_h(tn, td, s))), name


def _recording():  # type: ignore[no-untyped-def]
    return read_csv(DATA / "circuits" / "recording.csv", require_output=False)


def _scipy_rational(design, t: np.ndarray, u: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The rational model F(s) P(s) by scipy's lsim (linear interpolation of u), from the steady state."""
    num, den = design.target_transfer()
    a, b, c, dd = signal.tf2ss(num, den)
    x0 = -np.linalg.solve(a, b[:, 0] * u[0])
    _, y, _ = signal.lsim((a, b, c, dd), u, t - t[0], X0=x0, interp=True)
    return np.asarray(y)


@pytest.mark.ngspice
@pytest.mark.parametrize("q", [0.3, 0.7, 1.5, 3.0, 5.0])
def test_coefficient_models_q_03_to_5_in_ngspice_within_one_percent(q: float) -> None:
    """(A3 s + A4)/(s^2 + A1 s + A2) with Q from 0.3 (real poles) to 5, driven by a recording's input."""
    w0 = 4.0
    model = PilotCoeffs(A1=w0 / q, A2=w0 * w0, A3=2.0, A4=0.8 * w0 * w0, tau=0.3)
    rec = _recording()
    r = realize(model, SynthesisSpec(topology="cascade"), opamp=OpAmpModel.named("TL072"), recording=rec,
                runner=NgspiceRunner(timeout=120), verification=VerificationSpec(ac=False, laplace=False))
    v = r.checks.spice
    assert v is not None
    # the reference itself against scipy (an independent simulation of the same rational model)
    ref = _scipy_rational(r.design, v.t, v.u)
    assert np.max(np.abs(ref - v.y_rational)) < 1e-6 * np.ptp(ref)
    # measured 0.7e-4 .. 8e-4 (TL072 macromodel, E96/E24 parts)
    assert v.nrmse_vs_rational < 0.01, (q, v.nrmse_vs_rational)
    assert r.analysis.swing.within


@pytest.mark.ngspice
@pytest.mark.parametrize("name", ["lead-notch", "precision-cz"])
def test_complex_zero_models_in_ngspice_within_one_percent(name: str) -> None:
    rec = _recording()
    r = realize(MODELS[name], SynthesisSpec(topology="cascade"), opamp=OpAmpModel.named("TL072"),
                recording=rec, runner=NgspiceRunner(timeout=120),
                verification=VerificationSpec(ac=False, laplace=False))
    v = r.checks.spice
    assert v is not None and v.nrmse_vs_rational < 0.01, v.nrmse_vs_rational
    # a biquad's summer reads the biquad's own input: the feed-forward that gives the s^2 term
    tts = {st.label: st for st in r.design.stages if st.kind == "tow_thomas"}
    assert any(st.label[:-3] in tts and tts[st.label[:-3]].inputs[0] in st.inputs
               for st in r.design.stages if st.kind == "summer")


@pytest.mark.ngspice
def test_cli_realizes_complex_zeros_from_num_den(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from ..conftest import run_cli

    m = MODELS["lead-notch"]
    model = tmp_path / "model.json"
    model.write_text(json.dumps({"num": [float(x) for x in m.num], "den": [float(x) for x in m.den],
                                 "tau": m.tau}))
    r = run_cli(["realize", model, "--out", tmp_path / "o", "--topology", "cascade", "--spice", "--json",
                 "--no-ac", "--input", DATA / "circuits" / "recording.csv"], cwd=tmp_path)
    assert r.rc == 0, r.err
    s = json.loads(r.out)
    assert s["spice"]["nrmse_vs_rational"] <= 0.01
    assert s["target"]["has_real_poles"] is False and s["swing"]["within_swing"] is True
    rows = s["swing"]["opamps"]
    assert len(rows) == s["n_opamps"] and all(row["spice_peak_v"] is not None for row in rows)
    assert (tmp_path / "o" / "schematic.svg").stat().st_size > 0
