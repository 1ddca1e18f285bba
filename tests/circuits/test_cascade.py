"""The cascade topology: any stable num/den with real zeros as biquads and a lead-lag in series.

Oracles: the polynomial product of the sections (numpy), nodal analysis of the part list
(tests/circuits/mna.py), and ngspice against the model with the same rational delay
(target: NRMSE <= 1 % of the output's range, as for the paper's model).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.circuits import (
    NgspiceRunner,
    OpAmpModel,
    SynthesisSpec,
    VerificationSpec,
    default_input,
    realize,
    realized,
    synthesize,
)
from pilotmodel.circuits.target import RationalModel
from pilotmodel.circuits.topologies.cascade import factor_sections
from pilotmodel.errors import RealizabilityError
from pilotmodel.model import get_structure
from pilotmodel.signals import Recording

from ..conftest import run_cli
from .mna import design_elements, mna_response

MODELS = {
    "precision": get_structure("precision").model(K=3.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2),
    "gain-nm": get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.2, tau=0.15),
    "lead-nm": get_structure("lead-nm").model(K=1.5, TL=0.3, omega_nm=8.0, zeta_nm=0.5, tau=0.25),
    "third-rhp-zero": RationalModel(num=[-2.0, 6.0], den=np.polymul([1, 1], np.polymul([1, 2], [1, 3])),
                                    tau=0.3),
    "fourth-two-zeros": RationalModel(num=np.polymul([1.0, 0.5], [1.0, 4.0]),
                                      den=np.polymul([1, 1.2, 9.0], [1, 2.0, 25.0]), tau=0.1),
    "paper": RationalModel(num=[7.1587, 5.2381], den=[1.0, 6.4286, 7.1429], tau=0.66667),
}


def _h(num: np.ndarray, den: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.polyval(num, s) / np.polyval(den, s)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_sections_multiply_back_to_the_model(name: str) -> None:
    m = RationalModel(num=MODELS[name].num, den=MODELS[name].den)
    gain, secs = factor_sections(m.num, m.den)
    num, den = np.array([gain]), np.array([1.0])
    for n, d in secs:
        assert d.size in (2, 3) and n.size <= 2  # first- or second-order, at most one zero each
        num, den = np.polymul(num, n), np.polymul(den, d)
    np.testing.assert_allclose(den, m.den, rtol=1e-10, atol=1e-10 * np.max(np.abs(m.den)))
    np.testing.assert_allclose(np.trim_zeros(num, "f"), m.num, rtol=1e-9, atol=1e-9 * np.max(np.abs(m.num)))


@pytest.mark.parametrize("drive", [False, True], ids=["static-order", "order-by-peak"])
@pytest.mark.parametrize("name", sorted(MODELS))
def test_cascade_realizes_the_model(name: str, drive: bool) -> None:
    m = MODELS[name]
    rec = default_input(m) if drive else None
    d = synthesize(m, SynthesisSpec(topology="cascade", delay_order=2), drive=rec)
    # snapped E96/E24 values with series pairs: measured 1.5e-4 .. 2.3e-3
    assert realized(d).response_deviation < 0.005
    # nodal analysis of the part list (ideal op-amps): +F(s) P(s), the sign derived, not searched
    w0 = float(abs(np.asarray(d.target.den)[-1]) ** (1 / (len(d.target.den) - 1)))
    s = 1j * w0 * np.logspace(-1.5, 1.5, 13)
    h = mna_response(design_elements(d), s, {"in": 1.0}, "out")
    tn, td = d.target_transfer()
    assert np.max(np.abs(h - _h(tn, td, s))) < 0.01 * np.max(np.abs(_h(tn, td, s)))
    assert sum(st.kind == "inverter" for st in d.stages) <= 1


@pytest.mark.parametrize(
    ("num", "den", "needle"),
    [
        ([1.0], [1.0, -1.0, 4.0], "stable"),
        ([1.0, 3.0, 2.0, 1.0], [1.0, 1.0, 4.0], "proper"),
        ([1.0, -2.0], [1.0, 3.0], "left-half-plane"),
        (np.polymul([1.0, -2.0], [1.0, 0.5, 4.0]), np.polymul([1.0, 1.0], [1.0, 1.0, 9.0]),
         "left-half-plane"),
        ([1.0, 0.4, 16.0], [1.0, -1.0, 9.0], "stable"),
    ],
    ids=["unstable", "improper", "rhp-zero-first-order", "rhp-zero-and-a-full-biquad",
         "unstable-with-complex-zeros"],
)
def test_what_the_cascade_cannot_build_is_refused(num: list[float], den: list[float], needle: str) -> None:
    with pytest.raises(RealizabilityError, match=needle):
        synthesize(RationalModel(num=num, den=den), SynthesisSpec(topology="cascade"))


def test_other_structures_need_the_cascade() -> None:
    with pytest.raises(RealizabilityError, match="'cascade' topology"):
        synthesize(MODELS["precision"], SynthesisSpec())


@pytest.mark.ngspice
@pytest.mark.parametrize("name", ["precision", "third-rhp-zero"])
def test_cascade_in_ngspice_within_one_percent(name: str) -> None:
    t = np.round(np.arange(0.0, 6.0 + 0.005, 0.01), 12)
    rec = Recording(t=t, u=(t >= 0.3).astype(float), y=np.zeros_like(t))
    r = realize(MODELS[name], SynthesisSpec(topology="cascade"), opamp=OpAmpModel.named("TL072"),
                recording=rec, runner=NgspiceRunner(timeout=120),
                verification=VerificationSpec(laplace=False))
    v = r.checks.spice
    assert v is not None and v.nrmse_vs_rational < 0.01, v.nrmse_vs_rational
    assert r.checks.spice.ac is not None and r.checks.spice.ac.max_rel_dev_vs_rational < 0.02
    assert list(r.summary()["comparison"]) == ["cascade"]


@pytest.mark.ngspice
def test_cli_realizes_a_structure_model_with_the_cascade(tmp_path: Path) -> None:
    model = tmp_path / "precision.json"
    model.write_text(json.dumps({"structure": "precision", "K": 3.0, "TL": 0.5, "TI": 1.0, "omega_nm": 12.0,
                                 "zeta_nm": 0.3, "tau": 0.2}))
    r = run_cli(["realize", model, "--out", tmp_path / "o"], cwd=tmp_path)
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "'cascade' topology" in r.err
    r = run_cli(["realize", model, "--out", tmp_path / "o", "--topology", "cascade", "--spice", "--json",
                 "--no-ac"], cwd=tmp_path)
    assert r.rc == 0, r.err
    s = json.loads(r.out)
    assert s["topology"] == "cascade" and s["spice"]["nrmse_vs_rational"] <= 0.01
    assert s["target"]["coefficients"]["den"] == pytest.approx([1.0, 8.2, 151.2, 144.0])


@pytest.mark.parametrize("q", [0.4, 1.0, 5.0])
def test_lowpass_and_bandpass_sections_reach_q_5(q: float) -> None:
    """The sections a cascade will use for complex poles: Sallen-Key LP and MFB BP up to Q = 5,
    each against nodal analysis of its own elements (ideal op-amps)."""
    from pilotmodel.circuits.sections import MfbBandPass, SallenKeyLowPass

    from .mna import stage_elements

    w0 = 3.0
    den = np.array([1.0, w0 / q, w0 * w0])
    s = 1j * w0 * np.logspace(-1, 1, 41)
    for section, num, sign in ((SallenKeyLowPass(), np.array([0.8 * w0 * w0]), 1),
                               (MfbBandPass(), np.array([1.5 * w0 / q, 0.0]), -1)):
        built = section.build(SynthesisSpec(), num, den, label="x", src="a", dst="b")
        assert built.sign == sign and built.in_range
        h = mna_response(stage_elements(built.stage), s, {"a": 1.0}, "b")
        target = sign * _h(num, den, s)
        # E96 x E24 values keep each coefficient within a few 0.01 % (series pairs): 0.08-0.15 % of the
        # peak response measured; the MFB band-pass at Q = 5 is the exception (3.7 % measured: near its
        # peak a coefficient error is amplified about 2 Q times)
        tol = 0.06 if (q > 1 and sign < 0) else 0.005
        assert np.max(np.abs(h - target)) < tol * np.max(np.abs(target)), (section, q)
