"""``pilotmodel export``: files written, --check on a recording, one-line errors with no output."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pilotmodel.cli import _export, main
from pilotmodel.export import TARGETS
from pilotmodel.export.c_code import PRECISIONS

from ..conftest import DATA, run_cli

MODEL = DATA / "circuits" / "model.json"
REC = DATA / "circuits" / "recording.csv"


def test_choices_match_the_implementation() -> None:
    assert _export.TARGETS == TARGETS and _export.PRECISIONS == PRECISIONS


@pytest.mark.parametrize(("to", "precision", "promise"), [
    ("c", "double", 1e-12), ("c", "float", 1e-5), ("c", "q31", None), ("fmu", "double", 1e-9),
    ("octave", "double", 1e-9)])
def test_export_and_check(to: str, precision: str, promise: float | None, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    """Each target is written and, with --check, run on the recording: the JSON reports the
    difference from the exact simulation (within the promise) and the cost."""
    out = tmp_path / "out"
    args = ["export", str(MODEL), "--to", to, "--rate", "50", "--out", str(out), "--precision",
            precision, "--check", str(REC), "--json", "--quiet"]
    if (to, precision) == ("c", "double"):  # the real entry point, in a fresh process
        r = run_cli(args)
        assert r.rc == 0, r.err
        text = r.out
    else:
        assert main(args) == 0
        text = capsys.readouterr().out
    s = json.loads(text)
    c = s["check"]
    assert c["passed"] and c["n_samples"] == 1501
    assert c["max_rel_diff"] <= (promise if promise is not None else c["tolerance"])
    assert s["delay_whole_samples"] == 33 and s["delay_fractional"] is True
    assert (out / "export.json").is_file()
    if to == "c":
        assert {p.name for p in out.iterdir()} == {"pilot_filter.h", "pilot_filter.c",
                                                     "export.json", "pilot_filter_vector.csv"}
        assert c["ns_per_step"] > 0 and c["simulate_ns_per_sample"] > 0
        if precision == "q31":
            assert c["saturations"] == 0
            assert c["max_abs_diff"] <= s["fixed_point"]["error_bound_double_interface"]
    elif to == "fmu":
        assert (out / "pilot_model.fmu").is_file() and c["details"]["validation_problems"] == []
    else:
        assert (out / "pilot_model.m").is_file()


def test_text_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(MODEL), "--to", "c", "--rate", "50", "--out", str(tmp_path / "o"),
                 "--precision", "q15", "--input-range=-2:2", "--quiet"]) == 0
    assert "q15: input range -2:2, error bound" in capsys.readouterr().out


def _refused(args: list[object], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """Run in-process (fast): exit 2, one line on stderr, no traceback, no output folder."""
    out = tmp_path / "never"
    rc = main(["export", *map(str, args), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists() and not any(p.name.startswith(".never") for p in tmp_path.iterdir())
    return err


def test_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A rate that aliases the dynamics, a delay under one sample at fixed point, a model file
    of the wrong kind, a bad range, a recording at another rate: one line, exit 2, no output."""
    err = _refused([MODEL, "--to", "c", "--rate", "1.5"], tmp_path, capsys)
    assert "aliases the model's dynamics" in err and "above 1.592 Hz" in err
    small = tmp_path / "small.json"
    small.write_text(json.dumps({"K": 1.0, "T1": 0.5, "T2": 0.1, "T3": 0.2, "tau": 0.01}))
    err = _refused([small, "--to", "c", "--rate", "50", "--precision", "q31"], tmp_path, capsys)
    assert "under one sample" in err and "tau >= 1/rate" in err
    err = _refused([REC, "--to", "c", "--rate", "50"], tmp_path, capsys)
    assert "recording.csv" in err
    err = _refused([MODEL, "--to", "c", "--rate", "50", "--precision", "q15", "--input-range",
                    "3"], tmp_path, capsys)
    assert "--input-range" in err
    err = _refused([MODEL, "--to", "c", "--rate", "100", "--check", REC], tmp_path, capsys)
    assert "sampled at 50 Hz" in err


def test_missing_compiler(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                          monkeypatch: pytest.MonkeyPatch) -> None:
    """Without a C compiler the FMU (which must be built) and a C check are refused cleanly."""
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    err = _refused([MODEL, "--to", "fmu", "--rate", "50"], tmp_path, capsys)
    assert "no C compiler found" in err
    err = _refused([MODEL, "--to", "c", "--rate", "50", "--check", REC], tmp_path, capsys)
    assert "no C compiler found" in err


def test_fmi3_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "f3"
    assert main(["export", str(MODEL), "--to", "fmu", "--fmi", "3.0", "--rate", "50", "--out",
                 str(out), "--check", str(REC), "--json", "--quiet"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["fmu"]["fmi_version"] == "3.0" and s["check"]["passed"]
    assert s["check"]["max_rel_diff"] <= 1e-9 and s["check"]["details"]["validation_problems"] == []
