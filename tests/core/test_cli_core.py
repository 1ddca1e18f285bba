"""The `model` and `simulate` commands: every form, JSON, files, one-line errors with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pilotmodel import PilotParams, simulate
from pilotmodel.cli import build_parser, main

from ..conftest import run_cli


def _gains(d: dict) -> tuple[float, float]:
    return d["decomposition"]["bandpass_center_gain"], d["decomposition"]["lowpass_dc_gain"]


def test_model_coeffs_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--coeffs", "6.4286", "7.1429", "7.1587", "5.2381", "--tau", "0.66667",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    p = d["params"]
    assert p["K"] == pytest.approx(0.7333, abs=5e-5) and p["T1"] == pytest.approx(0.7, abs=5e-5)
    assert p["T2"] == pytest.approx(0.2, abs=5e-5) and p["T3"] == pytest.approx(1.3667, abs=5e-5)
    bp, lp = _gains(d)
    assert bp == pytest.approx(1.1135, abs=1e-4) and lp == pytest.approx(0.7333, abs=1e-4)
    assert d["tau"] == 0.66667 and len(d["poles"]) == 2


def test_model_params_and_file_forms(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--params", "0.7333", "0.7", "0.2", "1.3667", "0.66667", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)["coefficients"]
    assert c["A1"] == pytest.approx(6.4286, abs=1e-3) and c["A4"] == pytest.approx(5.2381, abs=1e-3)
    f = tmp_path / "m.json"
    f.write_text(json.dumps({"A1": 6.4286, "A2": 7.1429, "A3": 7.1587, "A4": 5.2381, "tau": 0.66667}))
    assert main(["model", "--model", str(f)]) == 0
    text = capsys.readouterr().out
    assert "K  = 0.73333" in text and "band-pass centre gain" in text


def test_complex_poles_printed_without_params(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--coeffs", "1", "4", "1", "2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["params"] is None and "complex poles" in d["params_note"]


@pytest.mark.parametrize(("args", "needle"), [
    (["model", "--params", "0.7333", "0.7", "0", "1.3667", "0.66667"], "T2"),
    (["model", "--coeffs", "6", "-7", "7", "5"], "A2"),
    (["model", "--params", "1", "1", "1", "1", "1", "--tau", "1"], "--tau"),
    (["model", "--model", "/no/such/model.json"], "no such file"),
    (["model"], "required"),
    (["model", "--params", "1", "x", "1", "1", "1"], "invalid float"),
])
def test_model_errors_one_line_exit_2(args: list[str], needle: str) -> None:
    r = run_cli(args)
    assert r.rc == 2
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.err


def test_simulate_writes_exact_csv(tmp_path: Path) -> None:
    t = np.arange(0.0, 10.0, 0.01)
    u = np.where(t >= 1.0, -1.0, 0.0) * np.exp(-np.clip(t - 1.0, 0, None) / 4.0)
    rec = tmp_path / "rec.csv"
    rows = "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), u.tolist(), strict=True))
    rec.write_text("time,alt\n" + rows)
    model = tmp_path / "m.json"
    model.write_text(json.dumps({"K": 0.7333, "T1": 0.7, "T2": 0.2, "T3": 1.3667, "tau": 0.66667}))
    out = tmp_path / "out.csv"
    r = run_cli(["simulate", "--model", model, "--input", rec, "--input-col", "alt", "--out", out])
    assert r.rc == 0, r.err
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data.dtype.names == ("time", "input", "output")
    ref = simulate(PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667), t, u).y
    np.testing.assert_array_equal(data["output"], ref)  # repr round trip is exact


def test_simulate_takes_every_structure(tmp_path: Path) -> None:
    """A precision-model JSON (as `fit --structure precision` writes it) simulates exactly;
    the oracle is scipy's lsim of the rational part on a fine grid, delayed by whole samples."""
    from scipy import signal

    from pilotmodel.io import write_model
    from pilotmodel.model import get_structure

    m = get_structure("precision").model(K=0.42, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.2)
    write_model(tmp_path / "p.json", m)
    t = np.arange(0.0, 12.0, 0.01)
    u = np.sin(1.1 * t) + 0.5 * np.sin(4.3 * t)
    rows = "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), u.tolist(), strict=True))
    (tmp_path / "rec.csv").write_text("time,e\n" + rows)
    out = tmp_path / "out.csv"
    r = run_cli(["simulate", "--model", tmp_path / "p.json", "--input", tmp_path / "rec.csv",
                 "--input-col", "e", "--out", out, "--json"])
    assert r.rc == 0, r.err
    assert json.loads(r.out)["tau"] == 0.2
    got = np.genfromtxt(out, delimiter=",", names=True)["output"]
    tf = np.arange(0.0, 12.0, 0.001)
    _, y, _ = signal.lsim((m.num, m.den), np.interp(tf - 0.2, t, u, left=0.0), tf)
    np.testing.assert_allclose(got, y[::10], atol=2e-4 * np.max(np.abs(y)))


def test_simulate_errors_leave_no_file(tmp_path: Path) -> None:
    model = tmp_path / "m.json"
    model.write_text(json.dumps({"K": 1, "T1": 0.7, "T2": 0.2, "T3": 1.3, "tau": 0.1}))
    bad = tmp_path / "nonuni.csv"
    bad.write_text("time,input\n0,0\n0.01,1\n0.02,1\n0.035,1\n0.04,1\n0.05,1\n")
    out = tmp_path / "out.csv"
    for args, needle in [
        (["--input", bad], "uniform"),
        (["--input", tmp_path / "missing.csv"], "no such file"),
        (["--input", bad, "--input-col", "nope"], "nope"),
    ]:
        r = run_cli(["simulate", "--model", model, *args, "--out", out])
        assert r.rc == 2 and len(r.err.strip().splitlines()) == 1 and needle in r.err, r.err
        assert not out.exists() and not list(tmp_path.glob(".out.csv*"))
    r = run_cli(["simulate", "--model", model, "--input", bad, "--resample", "--out", out, "--json"])
    assert r.rc == 0 and out.exists() and "deviation" in r.out


def test_every_command_has_help(capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    names = list(sub.choices)  # type: ignore[union-attr]
    assert {"model", "simulate"} <= set(names)
    for name in names:
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0
        assert f"usage: pilotmodel {name}" in capsys.readouterr().out, name
