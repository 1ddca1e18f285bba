"""`pilotmodel fit`: JSON schema, model file, options, and one-line errors with exit status 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pilotmodel.cli import main
from pilotmodel.io import read_model, write_csv, write_xplane
from pilotmodel.model import PilotParams

from .conftest import PAPER, TOL, errors, make_recording

KEYS = ("K", "T1", "T2", "T3", "tau", "std", "ci95", "fit_percent", "vaf", "rmse", "aic", "bic",
        "n_samples", "warnings")


@pytest.fixture
def rec_csv(tmp_path: Path) -> Path:
    p = tmp_path / "trial_01.csv"
    write_csv(p, make_recording(PAPER, kind="double", fs=30, duration=30, snr_db=30, seed=3))
    return p


def test_json_schema_and_model_file(rec_csv: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "model.json"
    assert main(["fit", str(rec_csv), "--json", "--out", str(out)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert all(k in obj for k in KEYS)
    for k in ("K", "T1", "T2", "T3", "tau"):
        assert obj["std"][k] >= 0
        lo, hi = obj["ci95"][k]
        assert lo <= obj[k] <= hi
    assert obj["n_samples"] == 900 and obj["files"] == [str(rec_csv)]
    model = read_model(out)
    assert errors(model, PAPER)["tau"] == pytest.approx(obj["tau"] - PAPER.tau)
    saved = json.loads(out.read_text())
    assert "std" in saved and "ci95" in saved and "coefficients" in saved


def test_text_fix_and_initial(rec_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fit", str(rec_csv), "--fix", "tau=0.66667", "--initial", "rest", "--no-offsets"]) == 0
    text = capsys.readouterr().out
    assert "tau" in text and "fixed" in text and "fit" in text


def test_per_trial_and_xplane(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recs = []
    for i in range(2):
        r = make_recording(PAPER, kind="step", fs=20, duration=30, snr_db=40, seed=20 + i)
        r = r.replace(u=-100.0 * r.u, input_unit="ft")  # altitude deviation in ft
        p = tmp_path / f"Data_{i}.txt"
        write_xplane(p, r)
        recs.append(p)
    outdir = tmp_path / "models"
    assert main(["fit", *map(str, recs), "--per-trial", "--json", "--quiet", "--out", str(outdir)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert len(obj["trials"]) == 2
    for t in obj["trials"]:
        truth = PAPER.with_(K=-PAPER.K / 100.0)
        est = {k: t[k] for k in ("K", "T1", "T2", "T3", "tau")}
        err = errors(PilotParams(**est), truth)
        assert all(abs(err[k]) <= TOL[k] for k in TOL), err
    assert sorted(p.name for p in outdir.iterdir()) == ["Data_0.json", "Data_1.json"]


@pytest.mark.parametrize(
    ("text", "args", "needle"),
    [
        ("time,input\n0,0\n1,1\n", [], "no output column"),
        ("time,input,output\n0,0,0\n1,abc,1\n", [], "line 3"),
        ("", [], "empty file"),
        ("time,input,output\n" + "".join(f"{k},{k % 2},{k}\n" for k in range(5)), [], "too few"),
        ("time,input,output\n0,0,0\n1,1,1\n", ["--fix", "tau=x"], "--fix"),
        ("time,input,output\n0,0,0\n1,1,1\n", ["--fix", "Q=1"], "NAME=VALUE"),
        ("time,input,output\n0,0,0\n1,1,1\n", ["--bound", "tau=1"], "LO:HI"),
        ("time,input,output\n" + "".join(f"{k},{k % 2},{k}\n" for k in range(50)), ["--step-trial"],
         "no step found"),
    ],
)
def test_errors_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str,
                                    args: list[str], needle: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    out = tmp_path / "never.json"
    assert main(["fit", str(p), *args, "--json", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in cap.err
    assert cap.out == "" and not out.exists()


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--help"])
    assert exc.value.code == 0
    assert "--per-trial" in capsys.readouterr().out
