"""`pilotmodel fit --structure`, `fit --domain frequency`, `frf`, `compare`: JSON keys and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.cli import main
from pilotmodel.io import read_transfer_model
from pilotmodel.model import STRUCTURE_NAMES, get_structure

from .tracking import tracking_recording

PILOT = get_structure("lead-nm").model(K=1.2, TL=0.4, omega_nm=12.0, zeta_nm=0.25, tau=0.2)


@pytest.fixture
def track_csv(tmp_path: Path) -> Path:
    rec, _ = tracking_recording(PILOT, remnant=0.15, seed=4, n=4096, dt=0.02)
    p = tmp_path / "track.csv"
    np.savetxt(p, np.column_stack([rec.t, rec.u, rec.y, rec.channels["ft"]]), delimiter=",",
               header="time,e,u,ft", comments="")
    return p


def cols(path: Path) -> list[str]:
    return [str(path), "--input-col", "e", "--output-col", "u"]


def test_fit_structure_json_and_model_file(track_csv: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.json"
    assert main(["fit", *cols(track_csv), "--structure", "lead-nm", "--json", "--out", str(out)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["structure"] == "lead-nm" and set(obj["params"]) == {"K", "TL", "omega_nm", "zeta_nm", "tau"}
    for k in ("K", "TL", "omega_nm", "zeta_nm", "tau", "std", "ci95", "fit_percent", "vaf", "rmse", "aic",
              "bic", "n_samples", "warnings", "num", "den", "loglik"):
        assert k in obj
    assert obj["omega_nm"] == pytest.approx(12.0, rel=0.1)
    model = read_transfer_model(out)
    assert model.structure.name == "lead-nm" and model.tau == pytest.approx(obj["tau"])


def test_fit_auto_prints_the_table(track_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fit", *cols(track_csv), "--structure", "auto", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert [r["structure"] for r in obj["comparison"]] == list(STRUCTURE_NAMES)
    assert obj["structure"] in ("lead-nm", "precision")


def test_frf_command_and_frequency_domain_fit(track_csv: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "frf.json"
    assert main(["frf", *cols(track_csv), "--forcing-col", "ft", "--json", "--out", str(out)]) == 0
    obj = json.loads(capsys.readouterr().out)
    for k in ("omega", "mag_db", "phase_deg", "re", "im", "mag_db_std", "phase_deg_std", "n_runs"):
        assert k in obj
    assert len(obj["omega"]) == 10 and obj["n_runs"] == 1 and json.loads(out.read_text()) == obj
    assert main(["frf", *cols(track_csv)]) == 0
    assert "u/e" in capsys.readouterr().out
    assert main(["fit", *cols(track_csv), "--domain", "frequency", "--forcing-col", "ft",
                 "--structure", "lead-nm", "--json"]) == 0
    fr = json.loads(capsys.readouterr().out)
    assert fr["domain"] == "frequency" and fr["tau"] == pytest.approx(0.2, abs=0.05)


def test_compare_command(track_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec, _ = tracking_recording(PILOT, remnant=0.15, seed=5, n=4096, dt=0.02)
    val = tmp_path / "val.csv"
    np.savetxt(val, np.column_stack([rec.t, rec.u, rec.y]), delimiter=",", header="time,e,u", comments="")
    assert main(["compare", *cols(track_csv), "--validate", str(val), "--structures", "gain-nm,lead-nm",
                 "--json", "--quiet"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["chosen"] == "lead-nm" and [r["structure"] for r in obj["rows"]] == ["gain-nm", "lead-nm"]
    assert all(r["vaf_validation"] is not None and r["median_db"] is not None for r in obj["rows"])


def test_compare_takes_the_fit_options(track_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """compare's fits are fit's: its default noise model (output error, sandwich intervals), and
    --fix, --bound and --initial as fit takes them (each structure the parameters it has)."""
    from pilotmodel.identify import FitSpec, fit
    from pilotmodel.io import ReadSpec, read_recording

    rec = read_recording(track_csv, ReadSpec(input_col="e", output_col="u"))
    assert main(["compare", *cols(track_csv), "--structures", "gain-nm,lead-nm", "--fix", "omega_nm=12",
                 "--bound", "tau=0:0.5", "--initial", "window", "--json", "--quiet"]) == 0
    obj = json.loads(capsys.readouterr().out)
    rows = {r["structure"]: r for r in obj["rows"]}
    ref = fit(rec, FitSpec(structure="lead-nm", fixed={"omega_nm": 12.0}, bounds={"tau": (0.0, 0.5)},
                           initial="window"))
    assert rows["lead-nm"]["params"]["omega_nm"] == 12.0 == rows["gain-nm"]["params"]["omega_nm"]
    assert rows["lead-nm"]["params"]["TL"] == pytest.approx(ref.values["TL"], rel=1e-9)
    assert rows["lead-nm"]["loglik"] == pytest.approx(ref.loglik, rel=1e-12)
    assert main(["compare", *cols(track_csv), "--structures", "lead-nm", "--json", "--quiet"]) == 0
    plain = json.loads(capsys.readouterr().out)["rows"][0]
    assert plain["loglik"] == pytest.approx(fit(rec, FitSpec(structure="lead-nm")).loglik, rel=1e-12)


@pytest.mark.parametrize("args", [
    ["--structure", "nope"],
    ["--bound", "T1=1e-300:1e300"],
    ["--bootstrap", "5", "--seed", "-1"],
    ["--structure", "gain-nm", "--fix", "T1=0.5"],
    ["--structure", "gain-nm", "--bootstrap", "5"],
    ["--domain", "frequency", "--bootstrap", "5"],
])
def test_bad_options_are_one_line_errors(track_csv: Path, args: list[str],
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fit", *cols(track_csv), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err


def test_compare_unknown_structure_is_refused(track_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", *cols(track_csv), "--structures", "paper,bogus"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_cli_structure_list_matches_the_model() -> None:
    from pilotmodel.cli._compare import STRUCTURES
    assert STRUCTURES == STRUCTURE_NAMES


def test_model_command_any_structure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--structure", "gain-nm", "--set", "K=2,omega_nm=10", "--set", "zeta_nm=0.3",
                 "--set", "tau=0.2", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["structure"] == "gain-nm" and obj["den"] == [1.0, 6.0, 100.0] and obj["dc_gain"] == 2.0
    p = tmp_path / "m.json"
    p.write_text(json.dumps(obj))
    assert main(["model", "--model", str(p)]) == 0
    assert "omega_nm" in capsys.readouterr().out
    assert main(["model", "--structure", "gain-nm", "--set", "K=2"]) == 2
    assert "missing omega_nm" in capsys.readouterr().err
