"""`pilotmodel realize` end to end (real ngspice, one short run) and its error paths."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from pilotmodel.cli import main as cli_main
from tests.conftest import PAPER_COEFFS_DICT as PAPER_JSON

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
    # every op-amp's peak on the recording's input against its swing (TL072: 15 V rails - 1.5 V)
    sw = summary["swing"]
    assert len(sw["opamps"]) == summary["n_opamps"] and sw["within_swing"] is True
    assert all(row["swing_v"] == 13.5 and 0 < row["peak_v"] < 13.5 for row in sw["opamps"])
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
    assert "largest op-amp output" in r.out and "noise gain" in r.out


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




def _write(path: Path, obj: dict[str, float]) -> Path:
    path.write_text(json.dumps(obj))
    return path


@pytest.mark.parametrize(
    ("model", "extra", "needles"),
    [
        # a lag of 1e300 s: no resistor and capacitor reach it (and its step input would never settle)
        ({"K": 1.0, "T1": 1e300, "T2": 0.2, "T3": 1.0, "tau": 0.1}, [], ["natural frequency", "rad/s"]),
        ({"K": 1.0, "T1": 1e300, "T2": 0.2, "T3": 1.0, "tau": 0.1}, ["--input", "in.csv"],
         ["natural frequency"]),
        # a delay of 1e6 s (it ran past 60 s at 7 GB): beyond the delay approximations' bound
        ({**PAPER_JSON, "tau": 1e6}, [], ["tau must be at most", "1e+06 s"]),
        ({**PAPER_JSON, "tau": 1e6}, ["--input", "in.csv"], ["tau must be at most"]),
        # 5000 s is within it, but its step input would be a transient of 2.5e6 points
        ({**PAPER_JSON, "tau": 5000.0}, [], ["1,000,000 points", "tau = 5000 s"]),
        (PAPER_JSON, ["--delay-order", "1000"], ["delay_order", "at most 20", "1000"]),
        (PAPER_JSON, ["--monte-carlo", "3", "--seed", "-1"], ["--seed", "-1"]),
        # an input of 1e308 printed 20-100 warning lines before its error
        (PAPER_JSON, ["--input", "big.csv", "--spice"], ["max |u| = 1e+308", "supply"]),
    ],
    ids=["T1=1e300", "T1=1e300-input", "tau=1e6", "tau=1e6-input", "tau=5000", "delay-order-1000",
         "seed-1", "input-1e308"],
)
def test_hostile_models_and_options_are_one_line_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    model: dict[str, float], extra: list[str], needles: list[str]
) -> None:
    """In-process through the CLI's main() (what the entry point runs), for speed."""
    rows = [f"{i * 0.02:.2f},{1.0 if i >= 25 else 0.0}" for i in range(301)]
    (tmp_path / "in.csv").write_text("time,input\n" + "\n".join(rows) + "\n")
    big = [r.replace(",1.0", ",1e308") for r in rows]
    (tmp_path / "big.csv").write_text("time,input\n" + "\n".join(big) + "\n")
    _write(tmp_path / "m.json", model)
    monkeypatch.chdir(tmp_path)
    try:
        rc = cli_main(["realize", "m.json", "--out", "o", *extra])
    except SystemExit as exc:  # argparse refuses an option value by exiting
        rc = int(exc.code or 0)
    err = capsys.readouterr().err
    assert rc == 2, (rc, err[-500:])
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err[-2000:]
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert not (tmp_path / "o").exists()


def test_a_delay_within_rounding_of_zero_is_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """tau = 1e-30 crashed (the Padé poles at 2/tau overflowed) while tau = 0 worked: both now give
    the same circuit, without a delay section or a delay line in the decks."""
    outs = {}
    for tau in (0.0, 1e-30):
        out = tmp_path / f"o{tau:g}"
        model = _write(tmp_path / f"m{tau:g}.json", {**PAPER_JSON, "tau": tau})
        rc = cli_main(["realize", str(model), "--out", str(out), "--json"])
        captured = capsys.readouterr()
        assert rc == 0, captured.err
        outs[tau] = json.loads(captured.out)
        assert "Tdel" not in (out / "laplace.cir").read_text()
    a, b = outs[0.0], outs[1e-30]
    assert a["delay"]["approximation"]["order"] == b["delay"]["approximation"]["order"] == 0
    assert [s["kind"] for s in a["stages"]] == [s["kind"] for s in b["stages"]]
    assert a["realized"]["coefficients"] == b["realized"]["coefficients"]
    assert b["target"]["coefficients"]["tau"] == 0.0
