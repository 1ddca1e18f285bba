"""The report's model-selection section (the table of `pilotmodel compare`, the Bode plot with the measured
frequency response) and the signals named after the recording's own columns."""

from __future__ import annotations

import dataclasses
import html as html_lib
import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from pilotmodel.identify.compare import compare
from pilotmodel.model import get_structure
from pilotmodel.report.check import check_report, read_page
from pilotmodel.report.facts import ModelSelection
from pilotmodel.report.names import SignalNames, split_unit
from pilotmodel.report.pipeline import ReportSpec, make_report, write_report
from pilotmodel.signals import Provenance, Recording
from pilotmodel.simulation import simulate

#: A precision-model pilot with a neuromuscular resonance (as in compensatory tracking).
TRUE = get_structure("precision").model(K=0.42, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.22)
BINS = np.array([2, 5, 11, 19, 37, 67, 113])
N, DT = 1024, 0.04  # 40.96 s at 25 Hz: every sine on whole periods of the record


def _multisine(seed: int = 0, noise: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """e (multisine) and the pilot's u in periodic steady state: simulated over two periods on a four
    times finer grid, the second period kept (so the measured response is the true one up to noise)."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * BINS / (N * DT)
    phases = rng.uniform(0, 2 * np.pi, BINS.size)
    amps = 1.0 / np.sqrt(np.arange(1, BINS.size + 1))
    fine = np.arange(8 * N) * (DT / 4)
    e_fine = (amps * np.sin(np.outer(fine, w) + phases)).sum(axis=1)
    u = simulate(TRUE, fine, e_fine).y[4 * N::4]
    t = np.arange(N) * DT
    e = e_fine[4 * N::4]
    return t, e, u + noise * float(np.std(u)) * rng.standard_normal(N)


def _rows(*cols: np.ndarray) -> str:
    return "".join(",".join(repr(float(v)) for v in row) + "\n" for row in zip(*cols, strict=True))


@pytest.fixture(scope="module")
def tracking(tmp_path_factory: pytest.TempPathFactory) -> tuple[Recording, object, Path]:
    """A multisine recording whose signals are called ``e`` (in deg) and ``u``."""
    t, e, u = _multisine()
    folder = tmp_path_factory.mktemp("selection")
    rec = Recording(t=t, u=e, y=u, input_name="e", output_name="u", input_unit="deg",
                    provenance=Provenance(file=str(folder / "lab.csv"), fmt="csv"))
    rep = make_report([rec], spec=ReportSpec(structures=("paper", "precision")))
    write_report(rep, folder / "out")
    return rec, rep, folder / "out"


def test_the_table_is_compare_s_own(tracking: tuple[Recording, object, Path]) -> None:
    rec, rep, _ = tracking
    sel = rep.results["model_selection"]  # type: ignore[attr-defined]
    ref = compare([rec], structures=("paper", "precision"))  # an independent run: the same numbers
    assert sel["chosen"] == ref.chosen == "precision" and sel["reason"] == ref.reason
    for row, r in zip(sel["rows"], ref.rows, strict=True):
        assert row["structure"] == r.structure
        assert row["bic"] == r.bic and row["aic"] == r.aic and row["loglik"] == r.loglik
        assert row["vaf"] == r.vaf and row["median_db"] == r.median_db
        for k in r.result.names:
            assert row["params"][k]["value"] == r.result.values[k]
            assert row["params"][k]["ci95"] == list(r.result.ci95[k])
    # the true structure is chosen and recovered (1 % output noise)
    prec = sel["rows"][1]["params"]
    assert prec["omega_nm"]["value"] == pytest.approx(12.0, rel=0.02)
    assert prec["tau"]["value"] == pytest.approx(0.22, abs=0.005)
    assert sel["rows"][1]["median_db"] < 0.5 < sel["rows"][0]["median_db"]
    # a "measured response" at one or two lines is no multisine (a step trial's spectrum can show one):
    # not drawn, no median miss against it, and the reason does not cite it
    assert ref.frf is not None and "median miss of the measured" in ref.reason
    few = dataclasses.replace(ref, frf=dataclasses.replace(ref.frf, omega=ref.frf.omega[:2], H=ref.frf.H[:2],
                                                           var=ref.frf.var[:2], bins=ref.frf.bins[:2]))
    facts = ModelSelection.of(few)
    assert facts.frf is None and facts.frf_note is not None
    assert all(r.median_db is None for r in facts.rows)
    assert facts.reason == ref.reason.split("; median miss")[0]


def test_the_main_fit_is_not_made_twice(tracking: tuple[Recording, object, Path],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The report's main fit (the direct paper fit) fills the table's paper row; only the other
    structures are fitted for the table, and the numbers are those of an independent compare."""
    import pilotmodel.identify.compare as cmp_mod
    from pilotmodel.errors import ParameterError
    from pilotmodel.identify import FitSpec, fit

    rec, rep, _ = tracking
    made: list[str] = []
    real = cmp_mod.fit_for_table

    def counting(recs, spec):  # type: ignore[no-untyped-def]
        made.append(spec.structure)
        return real(recs, spec)

    monkeypatch.setattr(cmp_mod, "fit_for_table", counting)
    again = make_report([rec], spec=ReportSpec(structures=("paper", "precision")))
    assert made == ["precision"]
    assert again.results["model_selection"] == rep.results["model_selection"]  # type: ignore[attr-defined]
    row = next(r for r in again.results["model_selection"]["rows"] if r["structure"] == "paper")
    assert row["bic"] == again.fit.bic and row["params"]["T1"]["value"] == again.fit.values["T1"]
    # with auto every structure is fitted once, for the choice and for the table
    made.clear()
    auto = make_report([rec], spec=ReportSpec(structures=("paper", "precision"),
                                              fit_spec=FitSpec(structure="auto")))
    assert made == [] and auto.fit.structure == "precision"
    assert auto.results["model_selection"]["rows"] == rep.results["model_selection"]["rows"]  # type: ignore[attr-defined]
    # a fit made with other options is fitted again; a fit of other data is refused
    made.clear()
    white = fit(rec, FitSpec(noise="white"))
    compare([rec], structures=("paper",), fitted=[white])
    assert made == ["paper"]
    short = Recording(t=rec.t[:600], u=rec.u[:600], y=rec.y[:600])
    with pytest.raises(ParameterError, match=r"fitted: the 'paper' fit was made on recordings of \[1024\]"):
        compare([short], structures=("paper",), fitted=[again.fit])


def test_a_report_of_every_structure(tracking: tuple[Recording, object, Path], tmp_path: Path) -> None:
    """The report fits (``--structure``) or takes (``--model``) a model of any structure: its named
    parameters, its polynomials where it has no A1..A4 form, the state-space check, every number
    tied to results.json."""
    from pilotmodel.identify import FitSpec, fit
    from pilotmodel.io import write_model

    rec, _, _ = tracking
    rep = make_report([rec, rec], spec=ReportSpec(fit_spec=FitSpec(structure="precision"), structures=()))
    ref = fit([rec, rec], FitSpec(structure="precision"))
    res = rep.results
    assert list(res["fit"]["params"]) == ["K", "TL", "TI", "omega_nm", "zeta_nm", "tau"]
    assert res["model"] == ref.values
    assert res["fit"]["params"]["omega_nm"]["ci95"] == list(ref.ci95["omega_nm"])
    assert res["forms"]["structure"] == "precision" and res["forms"]["coefficients"] is None
    np.testing.assert_allclose(res["forms"]["den"], ref.den, rtol=1e-12)
    assert res["state_space"]["max_abs_diff"] < 1e-9 * res["state_space"]["peak_output"]
    # each trial's own fit (the same recording twice): the joint estimate to the refinement's tolerance
    per_trial = [r["omega_nm"]["value"] for r in res["trials"]["rows"]]
    assert per_trial == pytest.approx([ref.values["omega_nm"]] * 2, rel=1e-6)
    assert "T1_slope_s_per_trial" not in res["trials"]
    assert check_report(rep.html, res) == []
    # a given gain-nm model (second order: it has A1..A4 and the BP2 + LP2 split too), via the CLI
    m = get_structure("gain-nm").model(K=0.4, omega_nm=11.0, zeta_nm=0.35, tau=0.2)
    write_model(tmp_path / "g.json", m)
    csv = tmp_path / "lab.csv"
    csv.write_text("time,e,u\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in
                                          zip(rec.t.tolist(), rec.u.tolist(), rec.y.tolist(), strict=True)))
    from tests.conftest import run_cli
    r = run_cli(["report", csv, "--input-col", "e", "--output-col", "u", "--model", tmp_path / "g.json",
                 "--out", tmp_path / "out", "--quiet"])
    assert r.rc == 0, r.err
    given = json.loads((tmp_path / "out" / "results.json").read_text())
    assert given["model"] == {"K": 0.4, "omega_nm": 11.0, "zeta_nm": 0.35, "tau": 0.2}
    assert given["forms"]["coefficients"]["A2"] == pytest.approx(121.0)
    assert given["forms"]["decomposition"]["omega0"] == pytest.approx(11.0)
    assert check_report((tmp_path / "out" / "report.html").read_text(), given) == []
    bad = run_cli(["report", csv, "--structure", "nosuch", "--out", tmp_path / "bad"])
    assert bad.rc == 2 and "--structure 'nosuch'" in bad.err and not (tmp_path / "bad").exists()


def test_the_measured_points_are_the_true_response(tracking: tuple[Recording, object, Path]) -> None:
    # oracle: scipy's frequency response of the true pilot at the forcing frequencies
    _, rep, _ = tracking
    frf = rep.results["model_selection"]["frf"]  # type: ignore[attr-defined]
    w = 2 * np.pi * BINS / (N * DT)
    assert np.allclose(frf["omega"], w, rtol=1e-12)
    _, h = signal.freqs(TRUE.num, TRUE.den, worN=w)
    h = h * np.exp(-1j * w * TRUE.tau)
    err = np.asarray(frf["mag_db"]) - 20 * np.log10(np.abs(h))
    assert np.all(np.abs(err) <= 4 * np.asarray(frf["mag_db_std"]) + 0.02), err  # within its stated sd
    assert np.all(np.asarray(frf["mag_db_std"]) < 0.2)
    assert frf["input"] == "e" and frf["output"] == "u"


def test_the_page_shows_the_table_the_choice_and_the_bode_plot(tracking: tuple[Recording, object, Path],
                                                              ) -> None:
    _, _, out = tracking
    html = (out / "report.html").read_text(encoding="utf-8")
    results = json.loads((out / "results.json").read_text())
    assert check_report(html, results) == []
    facts = read_page(html)
    assert "model-selection" in facts.section_ids
    keys = {k for k, _, _ in facts.numbers}
    assert {"model_selection.rows[0].bic", "model_selection.rows[1].aic", "model_selection.rows[1].loglik",
            "model_selection.rows[1].vaf", "model_selection.rows[1].median_db",
            "model_selection.rows[1].params.omega_nm.ci95[1]"} <= keys
    assert (out / "figures" / "compare_bode.png").stat().st_size > 20_000
    assert "precision (chosen)" in html and "No measured points" not in html
    assert results["model_selection"]["reason"] in html.replace("&#x27;", "'")


def test_signals_are_named_after_the_recording_s_columns(tracking: tuple[Recording, object, Path]) -> None:
    rec, rep, _ = tracking
    names = SignalNames.of(rec)
    assert (names.input, names.input_unit, names.output, names.output_unit) == ("e", "deg", "u", "")
    html = rep.html  # type: ignore[attr-defined]
    captions = html_lib.unescape(" ".join(re.findall(r"<figcaption>(.*?)</figcaption>", html, flags=re.S)))
    assert "The pilot's input (e) and output (u) against time" in captions
    assert "Measured u against the model's response on the measured e" in captions
    text = re.sub(r'src="data:[^"]*"', "", html).lower()  # the page without its images' bytes
    assert "altitude" not in text and "yoke" not in text
    assert rep.results["recordings"][0]["input_name"] == "e"  # type: ignore[attr-defined]


def test_step_trials_draw_the_models_only_and_say_why() -> None:
    from pilotmodel.model import PilotParams

    p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    t = np.arange(0.0, 30.0, 0.02)
    u = -np.where(t >= 1.0, 1.0, 0.0)
    rng = np.random.default_rng(2)
    y = simulate(p, t, u).y + 0.003 * rng.standard_normal(t.size)
    rec = Recording(t=t, u=u, y=y, provenance=Provenance(file="step.csv"))
    rep = make_report([rec], spec=ReportSpec(structures=("paper",)))
    sel = rep.results["model_selection"]
    assert sel["frf"] is None and sel["rows"][0]["median_db"] is None
    assert "No measured points" in rep.html and "no multisine forcing" in rep.html
    assert "compare_bode" in [f.name for f in rep.page.figures()]
    assert check_report(rep.html, rep.results) == []


def test_multisine_recordings_add_the_precision_model_by_default() -> None:
    from pilotmodel.report.pipeline import DEFAULT_STRUCTURES, MULTISINE_STRUCTURES, default_structures

    t, e, u = _multisine()
    assert default_structures([Recording(t=t, u=e, y=u)]) == MULTISINE_STRUCTURES
    assert "precision" in MULTISINE_STRUCTURES and "precision" not in DEFAULT_STRUCTURES
    step = np.where(t > 2.0, 1.0, 0.0)
    assert default_structures([Recording(t=t, u=step, y=simulate(TRUE, t, step).y)]) == DEFAULT_STRUCTURES


def test_no_structures_no_section_and_bad_names_refused() -> None:
    from pilotmodel.errors import ParameterError

    t, e, u = _multisine()
    rep = make_report([Recording(t=t, u=e, y=u)], spec=ReportSpec(structures=()))
    assert "model_selection" not in rep.results and "model-selection" not in read_page(rep.html).section_ids
    with pytest.raises(ParameterError, match="nosuch"):
        ReportSpec(structures=("paper", "nosuch"))
    with pytest.raises(ParameterError, match="twice"):
        ReportSpec(structures=("paper", "paper"))


def test_split_unit_and_the_paper_protocol() -> None:
    assert split_unit("e [deg]") == ("e", "deg")
    assert split_unit(" pitch error (deg) ") == ("pitch error", "deg")
    assert split_unit("u") == ("u", "") and split_unit("x[1]") == ("x", "1")
    t = np.arange(100) * 0.1
    dev = np.where(t > 1, -100.0, 0.0)
    paper = Recording(t=t, u=-dev / 100.0, y=np.zeros(100), channels={"altitude_dev_ft": dev})
    n = SignalNames.of(paper)
    assert (n.input, n.output, n.paper_protocol) == ("altitude deviation", "yoke", True)
    # a tracking recording carries an altitude channel too, but its input is not that deviation
    track = Recording(t=t, u=np.sin(t), y=np.zeros(100), channels={"altitude_dev_ft": dev})
    n = SignalNames.of(track)
    assert (n.input, n.output, n.paper_protocol) == ("input", "output", False)


def test_cli_report_structures_option(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    t, e, u = _multisine(seed=1)
    path = tmp_path / "lab.csv"
    path.write_text("time,e,u\n" + _rows(t, e, u))
    r = cli(["report", path, "--input-col", "e", "--output-col", "u", "--structures", "nosuch",
             "--out", tmp_path / "bad"])
    assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and "nosuch" in r.err
    assert not (tmp_path / "bad").exists()
    r = cli(["report", path, "--input-col", "e", "--output-col", "u", "--structures", "none", "--quiet",
             "--json", "--out", tmp_path / "none"])
    assert r.rc == 0, r.err
    assert "model_selection" not in json.loads(r.out)


@pytest.mark.jsbsim
def test_a_tracking_recording_from_the_simulator_is_not_drawn_as_altitude_and_yoke(tmp_path: Path,
                                                                                   cli) -> None:  # type: ignore[no-untyped-def]
    # a pitch-tracking run carries an altitude_dev_ft (and a yoke) channel, but its input is the tracking
    # error: the report used to draw that channel as "altitude deviation" and call the output "yoke"
    r = cli(["experiment", "--task", "tracking", "--trials", "1", "--window", "20.48", "--run-in", "4",
             "--tracking-rate", "50", "--sines", "6", "--quiet", "--out", tmp_path / "rec"])
    assert r.rc == 0, r.err
    r = cli(["report", tmp_path / "rec" / "track01.csv", "--structures", "paper", "--no-trials", "--quiet",
             "--out", tmp_path / "out"])
    assert r.rc == 0, r.err
    html = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    rec = results["recordings"][0]
    names = (rec["input_name"], rec["output_name"])
    assert names in {("e", "u"), ("input", "output")} and rec["paper_protocol"] is False
    captions = html_lib.unescape(" ".join(re.findall(r"<figcaption>(.*?)</figcaption>", html, flags=re.S)))
    assert f"The pilot's input ({names[0]}) and output ({names[1]}) against time" in captions
    text = re.sub(r'src="data:[^"]*"', "", html).lower()
    assert "altitude" not in text and "yoke" not in text and "fig. 6" not in text
    assert check_report(html, results) == []


def test_a_csv_header_names_the_signals_and_their_units(tmp_path: Path) -> None:
    from pilotmodel.io import ReadSpec, read_recording

    t, e, u = _multisine(seed=3)
    path = tmp_path / "lab.csv"
    path.write_text("time,e [deg],u\n" + _rows(t, e, u))
    rec = read_recording(path, ReadSpec(input_col="e [deg]", output_col="u"))
    names = SignalNames.of(rec)
    assert (names.input, names.input_unit, names.output, names.output_unit) == ("e", "deg", "u", "")
    assert (names.input_label, names.output_label, names.pair) == ("e (deg)", "u", "u/e")
    rep = make_report([rec], spec=ReportSpec(structures=()))
    assert rep.results["recordings"][0]["input_name"] == "e"
    assert rep.results["recordings"][0]["input_unit"] == "deg"
    assert "Measured u against the model" in html_lib.unescape(rep.html)


def test_a_window_report_shades_what_the_fit_left_out(tracking: tuple[Recording, object, Path]) -> None:
    """initial 'window': the report's numbers are the fit's (over the samples after the delay's bound),
    its figures start the model where the fit does, and every number is tied to results.json."""
    from pilotmodel.identify import FitSpec, fit

    rec, _, _ = tracking
    spec = FitSpec(structure="gain-nm", initial="window", bounds={"tau": (0.0, 0.4)})
    rep = make_report([rec], spec=ReportSpec(fit_spec=spec, structures=()))
    ref = fit([rec], spec)
    assert rep.content is not None
    assert ref.recordings[0].skipped == 10 and rep.content.skipped == (10,)
    assert rep.results["fit"]["n_samples"] == N - 10 == ref.n_samples
    assert rep.results["model"] == ref.values
    assert "The shaded start of a recording was not fitted" in rep.html
    assert check_report(rep.html, rep.results) == []
