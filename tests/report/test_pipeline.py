"""`pilotmodel report` end to end on simulated recordings: the real fit, the page and results.json agree."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.io import write_csv, write_model
from pilotmodel.model import PilotParams
from pilotmodel.report.check import check_report, read_page
from pilotmodel.report.pipeline import ReportSpec, make_report, write_report
from pilotmodel.signals import Provenance, Recording
from pilotmodel.simulation import simulate

TRUTH = PilotParams(K=1.15, T1=0.9, T2=0.12, T3=2.1, tau=0.42)
#: Identification tolerances of the project (relative for K..T3, seconds for tau).
TOL = {"K": 0.10, "T1": 0.15, "T2": 0.25, "T3": 0.15, "tau": 0.03}


def _first_params(tree: object) -> dict[str, float]:
    """The first dict holding K, T1, T2, T3, tau found breadth-first (as the acceptance check reads it)."""
    queue = [tree]
    while queue:
        node = queue.pop(0)
        if isinstance(node, dict):
            if all(k in node for k in TOL):
                return {k: (node[k]["value"] if isinstance(node[k], dict) else node[k]) for k in TOL}
            queue.extend(node.values())
        elif isinstance(node, list):
            queue.extend(node)
    raise AssertionError("no parameter set in results")


def _trials(n: int = 3, seed: int = 7) -> list[Recording]:
    """Step plus a second disturbance, 50 Hz, 40 s, 30 dB SNR white noise (like the acceptance data)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 40.0 + 1e-9, 0.02)
    recs = []
    for i in range(n):
        t1, t2 = 2.0 + i, 22.0 + 1.5 * i
        u = (-np.where(t >= t1, np.exp(-np.clip(t - t1 - 1.0, 0, None) / 3.0), 0.0)
             + 0.5 * np.where(t >= t2, np.exp(-np.clip(t - t2, 0, None) / 2.0), 0.0) * (-1) ** i)
        y = simulate(TRUTH, t, u).y
        noise = np.sqrt(np.mean(y ** 2)) / 10 ** (30 / 20)
        recs.append(Recording(t=t, u=u, y=y + noise * rng.standard_normal(t.size),
                              provenance=Provenance(file=f"/data/trial_{i + 1:02d}.csv", fmt="csv")))
    return recs


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("report")
    rep = make_report(_trials(), spec=ReportSpec())
    files = write_report(rep, out)
    return out, (rep, files)


def test_results_hold_the_fitted_parameters_within_tolerance(report_dir: tuple[Path, object]) -> None:
    out, _ = report_dir
    results = json.loads((out / "results.json").read_text())
    est = _first_params(results)
    assert est == {k: results["model"][k] for k in TOL}  # the first set found is the fitted model
    truth = TRUTH.to_dict()
    for k, tol in TOL.items():
        err = est[k] - truth[k] if k == "tau" else (est[k] - truth[k]) / truth[k]
        assert abs(err) <= tol, (k, est[k], truth[k])
    for k in TOL:
        entry = results["fit"]["params"][k]
        assert entry["std"] >= 0 and entry["ci95"][0] <= entry["value"] <= entry["ci95"][1]
    assert len(results["trials"]["rows"]) == 3
    # step trials: no multisine forcing, so the default comparison is the paper's two forms, without a
    # measured frequency response
    sel = results["model_selection"]
    assert [r["structure"] for r in sel["rows"]] == ["paper", "coeffs"] and sel["frf"] is None
    assert results["state_space"]["max_abs_diff"] < 1e-9 * results["state_space"]["peak_output"] + 1e-12


def test_every_number_on_the_page_is_from_results_json(report_dir: tuple[Path, object]) -> None:
    out, _ = report_dir
    html = (out / "report.html").read_text(encoding="utf-8")
    results = json.loads((out / "results.json").read_text())
    assert check_report(html, results) == []
    facts = read_page(html)
    keys = {k for k, _, _ in facts.numbers}
    # the headline numbers are there and tied to results.json
    assert {"fit.params.K.value", "fit.params.tau.ci95[1]", "fit.fit_percent", "fit.vaf",
            "state_space.max_abs_diff", "delay_approximation.rows[0].step_rms_error_percent",
            "trials.rows[2].tau.value"} <= keys
    # tampering with one number in results.json is detected
    results["fit"]["params"]["T2"]["value"] *= 1.5
    assert any(p.startswith("fit.params.T2.value shows") for p in check_report(html, results))


def test_sections_figures_and_png_copies(report_dir: tuple[Path, object]) -> None:
    out, _ = report_dir
    html = (out / "report.html").read_text(encoding="utf-8")
    facts = read_page(html)
    assert facts.section_ids == ["summary", "recording", "fit", "parameters", "model-selection",
                                 "state-space", "bode", "trials"]
    assert len(facts.images) == 7 and facts.scripts == 0 and facts.external == []
    pngs = sorted((out / "figures").glob("*.png"))
    names = ["recording", "fit", "residual_correlation", "compare_bode", "state_space", "bode", "trials"]
    assert [p.stem for p in pngs] == sorted(names)
    pattern = r'<figure[^>]*id="fig-([\w-]+)"><img src="data:image/png;base64,([^"]+)"'
    inline = {m.group(1): base64.b64decode(m.group(2)) for m in re.finditer(pattern, html)}
    for p in pngs:
        data = p.read_bytes()
        assert data == inline[p.stem] and len(data) > 20_000  # a real plot, not an empty canvas
    assert not list(out.glob(".*.tmp"))  # no temporary files left behind


def test_a_given_model_is_checked_not_fitted(tmp_path: Path) -> None:
    rec = _trials(1)[0]
    rep = make_report([rec], model=TRUTH)
    assert rep.results["source"] == "given" and rep.fit is None
    assert rep.results["model"] == pytest.approx(TRUTH.to_dict())
    assert "trials" not in rep.results and "params" not in rep.results["fit"]
    assert rep.results["fit"]["fit_percent"] > 90.0  # the truth explains 30 dB data
    assert check_report(rep.html, rep.results) == []


def test_a_complex_pole_model_is_reported_by_its_coefficients(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    # `report --model` with an underdamped coefficient model ended in KeyError "results have no 'model.K'"
    from pilotmodel.model import PilotCoeffs

    model = PilotCoeffs(A1=1.2, A2=7.0, A3=2.0, A4=5.0, tau=0.3)
    assert model.to_coeffs().poles().imag.any()
    rec = _trials(1)[0]
    rep = make_report([rec], model=model)
    assert rep.results["model"] == pytest.approx(model.to_dict())
    assert "truth" not in rep.results and check_report(rep.html, rep.results) == []
    assert "complex poles" in rep.html
    path = tmp_path / "trial_01.csv"
    write_csv(path, rec)
    mpath = tmp_path / "m.json"
    write_model(mpath, model)
    r = cli(["report", path, "--model", mpath, "--quiet", "--out", tmp_path / "out"])
    assert r.rc == 0, r.err
    written = json.loads((tmp_path / "out" / "results.json").read_text())
    assert written["model"]["A1"] == pytest.approx(1.2)
    assert check_report((tmp_path / "out" / "report.html").read_text(), written) == []


def test_a_delay_at_its_bound_zero_gives_a_report() -> None:
    # a real tracking recording's fit returned tau = 4.9e-40 s (its bound 0 in all but name): the delay
    # table's Padé of it overflowed; now the table is the identity's, as for tau = 0
    model = PilotParams(K=1.15, T1=0.9, T2=0.12, T3=2.1, tau=4.9e-40)
    rep = make_report([_trials(1)[0]], model=model)
    rows = rep.results["delay_approximation"]["rows"]
    assert [r["order"] for r in rows] == [0] * 6 and rep.results["delay_approximation"]["chosen_order"] == 0
    assert all(r["step_rms_error_percent"] < 1e-6 for r in rows)
    assert check_report(rep.html, rep.results) == []


def test_cli_report_writes_the_report_and_refuses_bad_input(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    paths = []
    for i, rec in enumerate(_trials(2)):
        p = tmp_path / f"trial_{i + 1:02d}.csv"
        write_csv(p, rec)
        paths.append(p)
    model = tmp_path / "m.json"
    write_model(model, TRUTH)
    r = cli(["report", *paths, "--model", model, "--json", "--quiet", "--out", tmp_path / "out"])
    assert r.rc == 0, r.err
    printed = json.loads(r.out)
    assert printed["source"] == "given"
    assert json.loads((tmp_path / "out" / "results.json").read_text()) == printed
    bad = tmp_path / "bad.csv"
    bad.write_text("time,input\n0,1\n0.1,2\n")
    r = cli(["report", bad, "--out", tmp_path / "out2"])
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "Traceback" not in r.err
    assert "bad.csv" in r.err
    assert not (tmp_path / "out2" / "report.html").exists()


@pytest.mark.ngspice
def test_realize_without_spice_shows_the_circuit_but_no_simulation(tmp_path: Path) -> None:
    rep = make_report(_trials(1), model=TRUTH, spec=ReportSpec(realize=True))
    facts = read_page(rep.html)
    assert "circuit" in facts.section_ids
    assert rep.results["pipeline"][-1] == "ARC synthesis"
    assert "spice_nrmse_vs_rational_percent" not in rep.results["circuit"]
    assert "not simulated" in rep.html and check_report(rep.html, rep.results) == []
    files = write_report(rep, tmp_path)
    names = {p.name for p in files.circuit}
    assert {"circuit.cir", "bom.csv", "summary.json"} <= names
    assert [f.name for f in rep.page.figures()] == ["recording", "fit", "residual_correlation", "state_space",
                                                    "bode", "schematic"]


def test_bad_specs_are_refused() -> None:
    from pilotmodel.demo import DemoSpec
    from pilotmodel.errors import DataError, ParameterError

    with pytest.raises(ParameterError, match="monte_carlo needs spice"):
        ReportSpec(monte_carlo=10)
    with pytest.raises(ParameterError, match="circuit_window_s"):
        ReportSpec(circuit_window_s=0.0)
    with pytest.raises(ParameterError, match="trials must be"):
        DemoSpec(trials=0)
    with pytest.raises(ParameterError, match="duration_s"):
        DemoSpec(duration_s=5.0)
    with pytest.raises(DataError, match="at least one recording"):
        make_report([])


def test_cli_demo_refuses_bad_arguments(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    r = cli(["demo", "--out", tmp_path / "d", "--trials", "0"])
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "trials" in r.err
    assert not (tmp_path / "d").exists()


def test_many_recordings_draw_the_first_few_and_tabulate_all() -> None:
    recs = _trials(5, seed=3)
    rep = make_report(recs, model=TRUTH)
    assert "Only the first four recordings are drawn." in rep.html
    assert "Only the first three recordings are drawn; the table gives every one." in rep.html
    assert len(rep.results["fit"]["per_recording"]) == 5
    assert check_report(rep.html, rep.results) == []


def test_missing_ngspice_is_one_line_and_leaves_no_report(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    rec = tmp_path / "trial_01.csv"
    write_csv(rec, _trials(1)[0])
    model = tmp_path / "m.json"
    write_model(model, TRUTH)
    env = {**os.environ, "PATH": str(tmp_path / "empty")}  # no ngspice (nor anything else) on PATH
    proc = subprocess.run([sys.executable, "-m", "pilotmodel.cli", "report", str(rec), "--model", str(model),
                           "--spice", "--quiet", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env, timeout=300, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "ngspice" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "out" / "report.html").exists()


def test_cli_report_fit_options_and_a_bad_second_file(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    good = tmp_path / "trial_01.csv"
    write_csv(good, _trials(1)[0])
    r = cli(["report", good, "--fix", "tau=0.42", "--json", "--quiet", "--out", tmp_path / "a"])
    assert r.rc == 0, r.err
    res = json.loads(r.out)
    assert res["model"]["tau"] == 0.42 and res["fit"]["params"]["tau"]["std"] == 0.0
    # a bad file after a good one: still exactly one line, and no report
    r = cli(["report", good, tmp_path / "missing.csv", "--out", tmp_path / "b"])
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "missing.csv" in r.err
    r = cli(["report", good, "--fix", "taux=1", "--out", tmp_path / "c"])
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "--fix" in r.err
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


def test_recordings_with_the_external_signal_are_fitted_in_closed_loop_as_pilotmodel_fit_does() -> None:
    # a linear closed loop with the drop protocol's event column: the report's joint and per-trial
    # fits are what `pilotmodel fit` runs (fit_recordings: the closed-loop maximum likelihood with the
    # re-flown loops' intervals); without the column they stay the direct fit
    from pilotmodel.identify import FitSpec, fit
    from pilotmodel.identify.closed_loop import fit_recordings
    from tests.identify.test_closed_loop_ml import PILOT, _loop

    recs = [_loop(0.05, seed, n=1500, dt=0.02, corner_hz=1.6, every_s=15.0)[0] for seed in (3, 4)]
    fspec = FitSpec(bootstrap=12)
    rep = make_report(recs, spec=ReportSpec(fit_spec=fspec, structures=()))
    assert rep.fit is not None and rep.fit.method == "closed-loop ML with a closed-loop bootstrap"
    same = fit_recordings(recs, fspec)
    assert rep.fit.values == pytest.approx(same.values, rel=1e-12) and rep.fit.ci95 == same.ci95
    rows = rep.results["trials"]["rows"]
    assert len(rows) == 2 and all(any(w.startswith("closed loop: maximum likelihood") for w in r["warnings"])
                                  for r in rows)
    truth = PILOT.to_dict()
    assert rep.fit.params.K == pytest.approx(truth["K"], rel=0.05)
    assert rep.fit.params.tau == pytest.approx(truth["tau"], abs=0.02)
    bare = [Recording(t=r.t, u=r.u, y=r.y) for r in recs]
    rep_bare = make_report(bare, spec=ReportSpec(structures=(), per_trial=False))
    direct = fit(bare)
    assert rep_bare.fit is not None and rep_bare.fit.method == direct.method != rep.fit.method
    assert rep_bare.fit.values == pytest.approx(direct.values, rel=1e-9)
