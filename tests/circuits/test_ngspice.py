"""ngspice integration: the runner's failure paths, the circuit against the models, op-amp models,
Monte Carlo.  ngspice is installed by the Makefile; these tests run (never skip) in CI.

Targets: paper model, E96/E24, TL072 macromodel: transient NRMSE vs the same-rational-
delay model <= 1 % of the output's range; here it is ~2e-4, so the test limit 2e-3 keeps a wide
margin for other ngspice builds while failing on any wiring or sign error (those give >= 5 %).
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from pilotmodel.circuits import (
    Deck,
    MonteCarloSpec,
    NgspiceRunner,
    OpAmpModel,
    SynthesisSpec,
    VerificationSpec,
    get_opamp,
    monte_carlo,
    opamp_subckt,
    realize,
    synthesize,
    verify_spice,
)
from pilotmodel.circuits.montecarlo import draw_samples
from pilotmodel.errors import ExternalToolError
from pilotmodel.signals import Recording
from tests.conftest import PAPER_COEFFS as PAPER

pytestmark = pytest.mark.ngspice

RUNNER = NgspiceRunner(timeout=120)


def _step(t_end: float = 6.0, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    t = np.round(np.arange(0.0, t_end + dt / 2, dt), 12)
    return t, (t >= 0.3).astype(float)


def test_runner_missing_program() -> None:
    with pytest.raises(ExternalToolError, match="not found"):
        NgspiceRunner(executable="ngspice-does-not-exist").run(Deck(text="* x\n.end\n"))


def test_runner_error_in_deck() -> None:
    deck = Deck(text="* bad deck\nR1 a 0 1k\nX1 a b nosuchsubckt\n.tran 1m 10m\n.end\n")
    with pytest.raises(ExternalToolError, match="error"):
        RUNNER.run(deck)


def test_runner_missing_output_file() -> None:
    deck = Deck(
        text="* no output\nR1 a 0 1k\nV1 a 0 1\n.control\nop\nquit 0\n.endc\n.end\n", outputs=("tran.txt",)
    )
    with pytest.raises(ExternalToolError, match=r"wrote no tran\.txt"):
        RUNNER.run(deck)


def test_runner_ignores_the_users_spiceinit_and_spice_variables(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A ~/.spiceinit may hold shell commands, SPICE_SCRIPTS moves the init scripts: neither runs.

    The control run (plain ``ngspice -b`` in the same environment) shows that both would
    otherwise have run, so the test cannot pass for the wrong reason.
    """
    home, scripts = tmp_path / "home", tmp_path / "scripts"
    home.mkdir()
    scripts.mkdir()
    marker_home, marker_scripts = tmp_path / "ran_spiceinit", tmp_path / "ran_spinit"
    (home / ".spiceinit").write_text(f"shell touch {marker_home}\n")
    (scripts / "spinit").write_text(f"shell touch {marker_scripts}\n")
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("SPICE_SCRIPTS", str(scripts))
    deck = Deck(text="* x\nV1 a 0 1\nR1 a 0 1k\n.control\nop\nprint v(a) > a.txt\nquit 0\n.endc\n.end\n",
                outputs=("a.txt",))
    run = RUNNER.run(deck)
    assert "v(a) = 1" in run.outputs["a.txt"]
    assert not marker_home.exists() and not marker_scripts.exists()
    work = tmp_path / "control"
    work.mkdir()
    (work / "x.cir").write_text(deck.text)
    subprocess.run(["ngspice", "-b", "x.cir"], cwd=work, capture_output=True, timeout=60, check=False)
    assert marker_home.exists() and marker_scripts.exists()


def test_runner_timeout() -> None:
    deck = Deck(
        text="* slow\nV1 a 0 SIN(0 1 1k)\nR1 a b 1k\nC1 b 0 1u\n.control\n"
        "tran 1n 10 0 1n\nquit 0\n.endc\n.end\n"
    )
    with pytest.raises(ExternalToolError, match="timed out"):
        NgspiceRunner(timeout=1.0).run(deck)


@pytest.mark.parametrize("topology", ["paper", "state-variable"])
def test_tl072_circuit_matches_the_rational_model(topology: str) -> None:
    t, u = _step()
    d = synthesize(PAPER, SynthesisSpec(topology=topology, delay_order=2))
    v = verify_spice(d, t, u, runner=RUNNER, opamp=OpAmpModel.named("TL072", kind="boyle"))
    # the realized (snapped) circuit differs from the target by its response deviation (~0.1 %)
    assert v.nrmse_vs_rational < 2e-3, v.nrmse_vs_rational
    # Padé [2/2] vs the true delay: the gap is the approximation's, 2-5 % NRMSE on a step
    assert 0.02 < v.nrmse_vs_exact < 0.08
    assert v.ac is not None and v.ac.max_rel_dev_vs_rational < 0.02
    # DC group delay T1 + T2 - T3 + tau = 0.2 s, read from the circuit's phase slope
    assert v.ac.dc_group_delay_exact == pytest.approx(0.7 + 0.2 - 1.3667 + 0.66667, abs=2e-3)
    assert abs(v.ac.dc_group_delay_spice - v.ac.dc_group_delay_exact) < 5e-3
    assert abs(v.y_spice[-1] - PAPER.dc_gain) < 5e-3


def test_ideal_opamps_and_laplace_sources() -> None:
    t, u = _step()
    r = realize(
        PAPER,
        SynthesisSpec(delay_order=2),
        opamp=OpAmpModel.named("TL072", kind="ideal"),
        recording=Recording(t=t, u=u, y=np.zeros_like(t)),
        runner=RUNNER,
        verification=VerificationSpec(ac=False),
    )
    assert r.checks.spice is not None and r.checks.spice.nrmse_vs_rational < 2e-3
    assert r.checks.laplace is not None
    # s_xfer + lossless line: first-order accurate in the step (ngspice's s_xfer), here 2 ms max step
    assert r.checks.laplace.nrmse_exact_delay < 2e-3 and r.checks.laplace.nrmse_rational_delay < 2e-3


@pytest.mark.parametrize("part", ["TL072", "LM358"])
def test_boyle_model_follower_slew_and_bias(part: str) -> None:
    """A follower fed through 1 MOhm: DC error = Ib x 1 MOhm; slope of a 10 V step = the slew rate."""
    spec = get_opamp(part)
    text = (
        "* follower\n.global vcc vee\nVcc vcc 0 15\nVee vee 0 -15\n"
        + opamp_subckt(spec, kind="boyle")
        + "Vin in 0 PWL(0 0 10u 0 10.01u 5)\nRs in p 1e6\nX1 p out out opamp\nRl out 0 10k\n"
        + ".control\nset wr_singlescale\nset wr_vecnames\noption numdgt=12\n"
        + "tran 10n 200u 0 10n\nlinearize v(out)\nwrdata f.txt v(out)\nquit 0\n.endc\n.end\n"
    )
    run = RUNNER.run(Deck(text=text, outputs=("f.txt",)))
    tab = np.loadtxt(run.outputs["f.txt"].splitlines()[1:])
    t, y = tab[:, 0], tab[:, 1]
    dc_err = abs(y[t < 9e-6].mean())
    assert dc_err == pytest.approx(spec.ib * 1e6, rel=0.3, abs=1e-4)
    mid = (y > 1.0) & (y < 4.0)
    slope = np.polyfit(t[mid], y[mid], 1)[0]
    # GBW and SR both matter for the rise; a slew-limited rise gives SR within ~35 %
    assert slope / 1e6 == pytest.approx(spec.slew_v_per_us, rel=0.35)
    assert abs(y[-1] - 5.0) < 0.05


def test_monte_carlo_in_ngspice_agrees_with_the_analytic_runs() -> None:
    t, u = _step(5.0, 0.02)
    d = synthesize(PAPER, SynthesisSpec(delay_order=2))
    mc = monte_carlo(d, t, u, runner=RUNNER, opamp=get_opamp("TL072"), spec=MonteCarloSpec(runs=3, seed=7))
    assert mc.errors.shape == (3,) and mc.errors_analytic.shape == (3,)
    # single-pole op-amps (GBW 3 MHz) vs ideal: the difference is far below the tolerance spread
    np.testing.assert_allclose(mc.errors, mc.errors_analytic, rtol=0.2, atol=2e-4)
    again = draw_samples(d, 3, seed=7)
    first = draw_samples(d, 3, seed=7)
    for k in again:
        np.testing.assert_array_equal(again[k], first[k])
        p = next(p for p in d.parts if p.ref == k)
        assert np.all(np.abs(again[k] / p.value - 1) <= p.tolerance + 1e-12)


@pytest.mark.parametrize("tau", [0.66667, 4.9e-40])
def test_realize_on_a_tracking_like_input(tau: float) -> None:
    """A compensatory-tracking-like input (a sum of sines, 100 Hz, as a forcing function is built)
    rather than a step; with tau = 4.9e-40 s, the delay a fit returned at its bound on real data,
    the circuit has no delay section and still matches."""
    import dataclasses

    t = np.round(np.arange(0.0, 20.48, 0.01), 12)
    freqs = 2 * np.pi * np.array([3, 7, 13, 23, 37, 53]) / 20.48
    phases = np.random.default_rng(4).uniform(0, 2 * np.pi, freqs.size)
    u = 0.3 * np.sum(np.sin(np.outer(t, freqs) + phases) / np.arange(1, freqs.size + 1), axis=1)
    model = dataclasses.replace(PAPER, tau=tau)
    r = realize(model, SynthesisSpec(), opamp=OpAmpModel.named("TL072"),
                recording=Recording(t=t, u=u, y=np.zeros_like(t)), runner=RUNNER,
                verification=VerificationSpec(ac=False, laplace=False))
    v = r.checks.spice
    assert v is not None and v.nrmse_vs_rational < 2e-3, v.nrmse_vs_rational
    if tau < 1e-9:
        assert r.design.delay.order == 0 and r.design.target.tau == 0.0
        assert r.checks.spice.nrmse_vs_exact == pytest.approx(r.checks.spice.nrmse_vs_rational)
    else:
        assert r.checks.spice.nrmse_vs_exact > r.checks.spice.nrmse_vs_rational
