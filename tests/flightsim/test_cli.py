"""``pilotmodel experiment`` and ``pilotmodel stability``: files, round trips, reproducibility, errors."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pilotmodel.cli import main
from pilotmodel.cli._experiment import PAPER_PILOT, write_experiment
from pilotmodel.flightsim import CHANNELS, ExperimentSpec, run_experiment
from pilotmodel.io import read_csv, read_xplane, write_model
from pilotmodel.model import PilotParams

pytestmark = pytest.mark.jsbsim

PILOT = PilotParams(K=0.8, T1=0.8, T2=0.2, T3=1.4, tau=0.55)
SHORT = ["--trials", "2", "--duration", "25", "--seed", "23", "--quiet"]


@pytest.fixture
def pilot_file(tmp_path: Path) -> Path:
    p = tmp_path / "pilot.json"
    write_model(p, PILOT)
    return p


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_experiment_writes_trials_and_truth(tmp_path: Path, pilot_file: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc, stdout, _ = _run(["experiment", "--pilot", str(pilot_file), *SHORT, "--json", "--out", str(out)],
                         capsys)
    assert rc == 0
    summary = json.loads(stdout)
    assert sorted(p.name for p in out.iterdir()) == [
        "p01_trial01.csv", "p01_trial01.txt", "p01_trial02.csv", "p01_trial02.txt", "truth.json"]
    assert [r["name"] for r in summary["trials"]] == ["p01_trial01", "p01_trial02"]
    assert all(r["return_time_s"] < 20 for r in summary["trials"])
    header = (out / "p01_trial01.csv").read_text().splitlines()[0].split(",")
    assert header == ["time", "input", "output", *CHANNELS]
    truth = json.loads((out / "truth.json").read_text())
    assert truth["input_scale_ft"] == 100.0
    for name in ("p01_trial01", "p01_trial02"):
        assert {k: truth["trials"][name][k] for k in PILOT.to_dict()} == PILOT.to_dict()
    assert truth["settings"]["seed"] == 23 and truth["settings"]["aircraft"] == "c172p"
    assert truth["files"]["p01_trial02"] == {"csv": "p01_trial02.csv", "xplane": "p01_trial02.txt"}


def test_csv_and_xplane_round_trip(tmp_path: Path) -> None:
    """The files read back: CSV bit for bit, X-Plane Data.txt to its 5 printed decimals."""
    spec = ExperimentSpec(n_trials=1, duration_s=20.0, sensor_noise_ft=0.5, seed=5)
    exp = run_experiment(spec, PILOT)
    files = write_experiment(exp, tmp_path)
    rec = exp.trials[0].recording
    back = read_csv(files[0])
    assert np.array_equal(back.t, rec.t) and np.array_equal(back.u, rec.u) and np.array_equal(back.y, rec.y)
    for ch in CHANNELS:
        assert np.array_equal(back.channels[ch], rec.channels[ch])
    xp = read_xplane(files[1])
    assert np.max(np.abs(xp.t - rec.t)) <= 5e-6
    assert np.max(np.abs(xp.y - rec.y)) <= 5e-6                                   # _elev,yoke1
    assert np.max(np.abs(xp.channels["altitude_ft"] - rec.channels["altitude_ft"])) <= 5e-6
    assert np.max(np.abs(xp.channels["pitch_deg"] - rec.channels["pitch_deg"])) <= 5e-6
    # the X-Plane reader's input is the altitude deviation from its estimate of the pre-step level
    # (in ft): the same signal as altitude_dev_ft up to a constant offset and the 5 printed decimals
    off = xp.u - rec.channels["altitude_dev_ft"]
    assert np.max(np.abs(off - off.mean())) <= 1e-5 and abs(off.mean()) < 2.0


def test_same_seed_same_bytes(tmp_path: Path, pilot_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("a", "b"):
        assert _run(["experiment", "--pilot", str(pilot_file), *SHORT, "--out", str(tmp_path / name)],
                    capsys)[0] == 0
    for f in (tmp_path / "a").iterdir():
        assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes(), f.name
    assert _run(["experiment", "--pilot", str(pilot_file), *SHORT, "--seed", "24",
                 "--out", str(tmp_path / "c")], capsys)[0] == 0
    first = (tmp_path / "a" / "p01_trial01.csv").read_bytes()
    assert first != (tmp_path / "c" / "p01_trial01.csv").read_bytes()


def test_options_reach_the_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    rc, stdout, err = _run(["experiment", "--trials", "1", "--pilots", "2", "--duration", "12",
                            "--rate", "30", "--remnant", "0", "--drop", "80", "--event", "9:-30",
                            "--drift-tau", "0.01",
                            "--out", str(out)], capsys)
    assert rc == 0
    assert "p02_trial01" in stdout and "experiment" in err          # table on stdout, progress on stderr
    truth = json.loads((out / "truth.json").read_text())
    s = truth["settings"]
    assert (s["rate_hz"], s["remnant"], s["drop_ft"], s["n_pilots"]) == (30.0, 0.0, 80.0, 2)
    assert s["events"] == [{"time_s": 5.0, "delta_ft": 80.0}, {"time_s": 9.0, "delta_ft": -30.0}]
    assert truth["pilot"] == PAPER_PILOT.to_dict()                 # default: the paper's pilot
    rec = read_csv(out / "p01_trial01.csv")
    assert rec.rate_hz == pytest.approx(30.0) and rec.n_samples == 361


@pytest.mark.parametrize(("args", "needle"), [
    (["--aircraft", "c152"], "c152"),
    (["--aircraft", "pa28"], "trim failed"),
    (["--trials", "0"], "n_trials"),
    (["--remnant", "-1"], "remnant"),
    (["--pilot", "missing.json"], "missing.json"),
    (["--pitch-gain", "0", "--yoke-gain", "0.8", "--duration", "90"], "diverged"),
    (["--event", "nonsense"], "--event"),
])
def test_experiment_failures(tmp_path: Path, cli: Callable[..., Any], args: list[str], needle: str) -> None:
    out = tmp_path / "out"
    r = cli(["experiment", *args, "--out", str(out)], cwd=tmp_path)
    assert r.rc == 2, r.err
    lines = [ln for ln in r.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.err, r.err
    assert r.out == ""
    assert not out.exists() or not any(out.iterdir())        # no half-written trial
    assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["out"])   # nothing stray either


def test_out_must_be_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "file.txt"
    f.write_text("x")
    rc, _, err = _run(["experiment", "--trials", "1", "--duration", "8", "--quiet", "--out", str(f)], capsys)
    assert rc == 2 and "not a folder" in err and f.read_text() == "x"


def test_stability_command(pilot_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(["stability", str(pilot_file)], capsys)
    assert rc == 0 and "STABLE" in out and "critical K" in out
    rc, out, _ = _run(["stability", str(pilot_file), "--json"], capsys)
    d = json.loads(out)
    assert d["stable"] is True and d["K_critical"] > PILOT.K and d["tau_critical"] > PILOT.tau
    assert d["pilot"] == PILOT.to_dict() and d["aircraft"] == "c172p"
    rc, out, _ = _run(["stability", str(pilot_file), "--pitch-gain", "0", "--json"], capsys)
    assert json.loads(out)["stable"] is False


def test_stability_failures(tmp_path: Path, pilot_file: Path, cli: Callable[..., Any]) -> None:
    r = cli(["stability", str(pilot_file), "--aircraft", "nope"], cwd=tmp_path)
    assert r.rc == 2 and "nope" in r.err and len(r.err.strip().splitlines()) == 1
    bad = tmp_path / "bad.json"
    bad.write_text('{"K": 1, "T1": -2, "T2": 0.1, "T3": 1, "tau": 0.2}')
    r = cli(["stability", str(bad)], cwd=tmp_path)
    assert r.rc == 2 and "T1" in r.err and "Traceback" not in r.err


def test_stability_boundary_option(pilot_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(["stability", str(pilot_file), "--boundary", "5", "--json"], capsys)
    d = json.loads(out)
    assert rc == 0 and len(d["boundary"]["tau"]) == 5
    assert d["boundary"]["tau"][2] == pytest.approx(d["tau_critical"])
    assert d["boundary"]["K_critical"][2] == pytest.approx(PILOT.K, rel=1e-6)
    rc, out, _ = _run(["stability", str(pilot_file), "--boundary", "3"], capsys)
    assert rc == 0 and "critical gain versus delay" in out
    rc, _, err = _run(["stability", str(pilot_file), "--boundary", "1"], capsys)
    assert rc == 2 and "--boundary" in err


def test_stability_of_a_precision_model_pilot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A fitted pilot of another structure (the JSON `fit` writes) goes into the loop analysis too;
    the critical delay is where the boundary curve passes through the pilot's own gain."""
    from pilotmodel.model import get_structure

    m = get_structure("precision").model(K=0.7, TL=1.3, TI=0.7, omega_nm=10.0, zeta_nm=0.3, tau=0.3)
    f = tmp_path / "precision.json"
    f.write_text(json.dumps(m.to_dict()))
    rc, out, _ = _run(["stability", str(f), "--json", "--boundary", "3"], capsys)
    assert rc == 0
    d = json.loads(out)
    assert d["stable"] is True and d["pilot"]["structure"] == "precision"
    assert d["K_critical"] > 0.7 and d["tau_critical"] > 0.3
    assert len(d["boundary"]["tau"]) == 3 and d["boundary"]["K_critical"][0] > d["boundary"]["K_critical"][-1]
    rc, out, _ = _run(["stability", str(f)], capsys)
    assert rc == 0 and "critical tau" in out


def test_experiment_flies_a_pilot_of_any_structure(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """--pilot takes the JSON of any structure; complex-pole coefficients are flown as they are."""
    from pilotmodel.model import PilotCoeffs, get_structure

    m = get_structure("lead-nm").model(K=0.6, TL=0.8, omega_nm=9.0, zeta_nm=0.35, tau=0.35)
    f = tmp_path / "lead.json"
    f.write_text(json.dumps(m.to_dict()))
    rc, out, _ = _run(["experiment", "--pilot", str(f), "--trials", "1", "--duration", "15", "--quiet",
                       "--json", "--out", str(tmp_path / "a")], capsys)
    assert rc == 0
    truth = json.loads((tmp_path / "a" / "truth.json").read_text())
    assert truth["pilot"]["structure"] == "lead-nm" and truth["trials"]["p01_trial01"]["TL"] == 0.8
    assert json.loads(out)["trials"][0]["omega_nm"] == 9.0
    c = PilotCoeffs(A1=3.0, A2=25.0, A3=4.0, A4=20.0, tau=0.3)            # poles -1.5 +- 4.77j
    g = tmp_path / "complex.json"
    g.write_text(json.dumps(c.to_dict()))
    rc, out, _ = _run(["experiment", "--pilot", str(g), "--trials", "1", "--duration", "15", "--quiet",
                       "--out", str(tmp_path / "b")], capsys)
    assert rc == 0 and "p01_trial01" in out
    assert json.loads((tmp_path / "b" / "truth.json").read_text())["pilot"]["structure"] == "coeffs"
