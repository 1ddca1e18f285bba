"""`pilotmodel realize` end to end (real ngspice, one short run) and its error paths."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from ..conftest import DATA, run_cli

pytestmark = pytest.mark.ngspice

MODEL = DATA / "circuits" / "model.json"
REC = DATA / "circuits" / "recording.csv"


def test_realize_spice_json_and_deck_runs_as_is(tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = run_cli(
        [
            "realize",
            MODEL,
            "--out",
            out,
            "--spice",
            "--json",
            "--delay-order",
            "2",
            "--monte-carlo",
            "4",
            "--input",
            REC,
        ]
    )
    assert r.rc == 0, r.err
    summary = json.loads(r.out)
    assert summary["spice"]["nrmse_vs_rational"] <= 0.01
    assert summary["spice"]["nrmse_vs_exact"] > summary["spice"]["nrmse_vs_rational"]
    assert summary["monte_carlo"]["n_runs"] == 4 and 0.0 <= summary["monte_carlo"]["yield"] <= 1.0
    assert summary["delay"]["approximation"]["order"] == 2
    assert set(summary["comparison"]) == {"paper", "state-variable"}
    for name in ("circuit.cir", "bom.csv", "summary.json", "input.pwl", "schematic.svg", "montecarlo.csv"):
        assert (out / name).is_file(), name
    # the deck runs as it is in its folder
    p = subprocess.run(
        ["ngspice", "-b", "circuit.cir"], cwd=out, capture_output=True, text=True, timeout=120, check=False
    )
    assert not [ln for ln in (p.stdout + p.stderr).splitlines() if "error" in ln.lower()]
    assert (out / "tran.txt").is_file()


def test_realize_without_spice_prints_text(tmp_path: Path) -> None:
    r = run_cli(["realize", MODEL, "--out", tmp_path / "o", "--topology", "state-variable", "--quiet"])
    assert r.rc == 0, r.err
    assert "state-variable topology" in r.out and "realized coefficients" in r.out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["realize", "missing.json", "--out", "o"], "missing.json"),
        (["realize", str(MODEL), "--out", "o", "--series", "E7"], "series"),
        (["realize", str(MODEL), "--out", "o", "--delay-order", "-1"], "delay-order"),
        (["realize", str(MODEL), "--out", "o", "--input", "nope.csv"], "nope.csv"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    r = run_cli(args, cwd=tmp_path)
    assert r.rc == 2
    assert len(r.err.strip().splitlines()) == 1 and needle in r.err and "Traceback" not in r.err
    assert not (tmp_path / "o").exists()


def test_input_without_output_column_and_complex_poles_in_ngspice(tmp_path: Path) -> None:
    model = tmp_path / "m.json"
    model.write_text(json.dumps({"A1": 2.0, "A2": 9.0, "A3": 3.0, "A4": 6.0, "tau": 0.3}))  # Q = 1.5
    rec = tmp_path / "in.csv"
    rows = ["time,input"] + [f"{i * 0.02:.2f},{1.0 if i >= 25 else 0.0}" for i in range(301)]
    rec.write_text("\n".join(rows) + "\n")
    r = run_cli(["realize", model, "--out", tmp_path / "o", "--input", rec, "--spice", "--json", "--no-ac"])
    assert r.rc == 0, r.err
    s = json.loads(r.out)
    assert s["target"]["has_real_poles"] is False
    assert s["spice"]["nrmse_vs_rational"] < 0.01
    assert not s["warnings"]
    # a bipolar-input LM358 (20 nA) on these impedances: the bias-current check warns, and ngspice shows
    # the DC error it predicted (tens of mV per stage on a 0.67 output)
    r = run_cli(
        [
            "realize",
            model,
            "--out",
            tmp_path / "o2",
            "--input",
            rec,
            "--spice",
            "--json",
            "--no-ac",
            "--opamp",
            "LM358",
        ]
    )
    assert r.rc == 0, r.err
    s = json.loads(r.out)
    assert any("bias current" in w for w in s["warnings"])
    assert s["spice"]["nrmse_vs_rational"] > 0.01
