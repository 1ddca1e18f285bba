"""The hostile inputs found by hand and by the fuzzers, kept as explicit cases.

Each runs the command line in-process under the fuzzing rules (``_harness``): no traceback,
exit 0 with finite output or exit 2 with one line, within a bound.  The messages must name
the parameter, the rule and the value.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from ._harness import Verdict, assert_clean, run
from ._pool import PAPER

MODEL_TEXTS = {
    "int400": '{"K": 1' + "0" * 400 + ', "T1": 1, "T2": 0.2, "T3": 1, "tau": 0.1}',
    "int5000": '{"K": 1' + "0" * 5000 + ', "T1": 1, "T2": 0.2, "T3": 1, "tau": 0.1}',
    "deep": "[" * 100_000 + "]" * 100_000,
    "deep_object": '{"a":' * 100_000 + "1" + "}" * 100_000,
}


def _refused(v: Verdict, *needles: str) -> None:
    assert_clean(v)
    assert v.rc == 2, v.describe()
    for n in needles:
        assert n in v.err, v.describe()


def _model(tmp_path: Path, name: str, **changes: float) -> Path:
    p = tmp_path / f"{name}.json"
    p.write_text(json.dumps({**PAPER, **changes}))
    return p


def _step_csv(tmp_path: Path, *, dt: float = 0.05) -> Path:
    t = np.arange(400) * dt
    u = (np.arange(400) >= 40).astype(float)
    y = 0.7 * (1 - np.exp(-np.maximum(np.arange(400) - 53, 0) * 0.05 / 0.7))
    p = tmp_path / "step.csv"
    p.write_text("time,input,output\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n"
                                                for a, b, c in zip(t, u, y, strict=True)))
    return p


# -- model validation ---------------------------------------------------------------------------

@pytest.mark.parametrize("params", [("1", "1e-200", "1e-200", "1", "0"), ("1", "1e-300", "1e-300", "1", "0"),
                                    ("1", "1e300", "1e300", "1", "0")])
def test_model_params_outside_the_coefficient_range(params: tuple[str, ...]) -> None:
    _refused(run(["model", "--params", *params]), "coefficients outside the float range", "T1=")


def test_model_coeffs_1e200_is_computed() -> None:
    v = run(["model", "--coeffs", "1e200", "1", "1", "1", "--json"])
    assert_clean(v)
    assert v.rc == 0
    out = json.loads(v.out)
    tc = out.get("time_constants") or out.get("params") or out
    assert float(tc["T1"]) == pytest.approx(1e200, rel=1e-12)
    assert float(tc["T2"]) == pytest.approx(1e-200, rel=1e-12)


@pytest.mark.parametrize("name", sorted(MODEL_TEXTS))
def test_model_json_numbers_and_nesting(tmp_path: Path, name: str) -> None:
    p = tmp_path / f"{name}.json"
    p.write_text(MODEL_TEXTS[name])
    _refused(run(["model", "--model", str(p)]), str(p))


def test_tiny_time_constants_everywhere(tmp_path: Path) -> None:
    m = _model(tmp_path, "tiny", T1=1e-300, T2=1e-300)
    rec = _step_csv(tmp_path)
    for argv in (["model", "--model", m], ["stability", m],
                 ["simulate", "--model", m, "--input", rec, "--out", tmp_path / "o.csv"],
                 ["experiment", "--pilot", m, "--trials", "1", "--quiet", "--out", tmp_path / "exp"],
                 ["report", rec, "--model", m, "--quiet", "--out", tmp_path / "r"]):
        _refused(run([str(a) for a in argv], bound_s=120), "T1=1e-300")


# -- stability ---------------------------------------------------------------------------------

@pytest.mark.parametrize(("change", "needle"), [({"K": 0.0}, "K = 0"), ({"T1": 1e300}, "time constant"),
                                                ({"tau": 1e6}, "delays up to 10 s")])
def test_stability_refuses_what_it_cannot_analyse(tmp_path: Path, change: dict[str, float],
                                                  needle: str) -> None:
    v = run(["stability", str(_model(tmp_path, "m", **change))], bound_s=60)
    _refused(v, needle)
    assert v.seconds < 30  # refused before the analysis, not after minutes of it


def test_stability_boundary_count_is_bounded(tmp_path: Path) -> None:
    _refused(run(["stability", str(_model(tmp_path, "m")), "--boundary", "1000000"]), "--boundary")


# -- simulate, files ----------------------------------------------------------------------------

def test_simulate_huge_time_step(tmp_path: Path) -> None:
    rec = _step_csv(tmp_path, dt=1e50)
    _refused(run(["simulate", "--model", str(_model(tmp_path, "m")), "--input", str(rec),
                  "--out", str(tmp_path / "o.csv")]), "time step")
    assert not (tmp_path / "o.csv").exists()


def test_simulate_huge_gain_is_refused_not_nan(tmp_path: Path) -> None:
    m = tmp_path / "big.json"
    m.write_text(json.dumps({"A1": 3.0, "A2": 2.0, "A3": 1e308, "A4": 1e308, "tau": 0.1}))
    rec = _step_csv(tmp_path)
    v = run(["simulate", "--model", str(m), "--input", str(rec), "--out", str(tmp_path / "o.csv")])
    assert_clean(v)  # exit 0 with NaN/inf written would fail here
    assert v.rc == 2 and not (tmp_path / "o.csv").exists(), v.describe()


def test_out_onto_fifo_device_and_link(tmp_path: Path) -> None:
    m, rec = _model(tmp_path, "m"), _step_csv(tmp_path)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for target, needle in ((fifo, "FIFO"), (Path("/dev/null"), "character device")):
        _refused(run(["simulate", "--model", str(m), "--input", str(rec), "--out", str(target)]), needle)
    assert fifo.is_fifo()
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    v = run(["simulate", "--model", str(m), "--input", str(rec), "--out", str(link)])
    assert_clean(v)
    assert v.rc == 0 and link.is_symlink() and real.read_text().startswith("time,input,output")


def test_fit_out_folder_names_the_users_path(tmp_path: Path) -> None:
    folder = tmp_path / "res"
    folder.mkdir()
    v = run(["fit", str(_step_csv(tmp_path)), "--quiet", "--out", str(folder)], bound_s=60)
    _refused(v, str(folder))
    assert ".tmp" not in v.err


# -- readers through the command line -----------------------------------------------------------------

def test_fit_step_trial_refuses_a_tracking_run(tmp_path: Path) -> None:
    from .tracking import write_tracking

    rec = write_tracking(tmp_path / "track.csv")
    v = run(["fit", str(rec), "--input-col", "e", "--output-col", "u", "--step-trial", "--quiet"], bound_s=60)
    _refused(v, "no step found")


def test_duplicate_output_column_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "dup.csv"
    rows = "".join(f"{k * 0.05!r},{float(k >= 20)},{0.1 * k},{-0.1 * k}\n" for k in range(200))
    p.write_text("time,input,output,output\n" + rows)
    _refused(run(["fit", str(p), "--quiet"]), "ambiguous")


# -- demo -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("value", ["nan", "inf", "-1"])
def test_demo_setup_seconds_refused_before_writing(tmp_path: Path, value: str) -> None:
    out = tmp_path / "demo"
    v = run(["demo", "--quick", "--quiet", "--out", str(out), f"--setup-seconds={value}"])
    _refused(v, "--setup-seconds")
    assert not out.exists()


# -- experiment settings ------------------------------------------------------------------------

@pytest.mark.parametrize(("extra", "needle"), [
    (["--pilot-spread=1e300", "--pilots=3"], "pilot_spread must be <= 3"),
    (["--drift-tau=1e300", "--trials=2"], "drift tau_s must be within"),
    (["--drift-K=1e300", "--trials=2"], "drift K_rel must be <= 1"),
    (["--remnant=1e300"], "remnant must be <= 10 yoke limits"),
    (["--sensor-noise=1e300"], "sensor_noise_ft must be <="),
    (["--duration=1e6"], "duration_s must be <= 3600"),
    (["--trials=100000"], "a campaign may record at most"),
    (["--drift-tau=0.9", "--trials=40", "--duration=20"], "pilot 1 trial 23: the delay"),
])
def test_experiment_settings_out_of_range(tmp_path: Path, extra: list[str], needle: str) -> None:
    out = tmp_path / "exp"
    v = run(["experiment", "--duration=8", "--rate=20", "--quiet", "--out", str(out), "--trials=1", *extra])
    _refused(v, needle)
    assert v.seconds < 20 and not out.exists()  # refused before flying


# -- Monte Carlo size -----------------------------------------------------------------------------

@pytest.mark.parametrize("command", ["report", "realize"])
@pytest.mark.parametrize("runs", ["10001", "1000000", "2147483648"])
def test_monte_carlo_beyond_its_bound_is_refused_at_once(tmp_path: Path, command: str, runs: str) -> None:
    # found by the CLI fuzzer: `report --monte-carlo=1000000` ran for hours (a million SPICE draws)
    rec = _step_csv(tmp_path)
    argv = ([command, str(rec), "--no-trials", "--quiet"] if command == "report"
            else [command, str(_model(tmp_path, "m")), "--input", str(rec)])
    v = run([*argv, "--out", str(tmp_path / "out"), f"--monte-carlo={runs}"], bound_s=20.0)
    _refused(v, "Monte Carlo" if command == "realize" else "--monte-carlo", "10000", runs)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["fit", "report"])
def test_run_of_a_text_recording_is_refused(tmp_path: Path, command: str) -> None:
    # --run picks a run of a .mat file's samples x runs variables; a CSV has one run, so it is an error,
    # not an option silently ignored
    rec = _step_csv(tmp_path)
    extra = ["--no-trials", "--quiet"] if command == "report" else []
    v = run([command, str(rec), *extra, "--out", str(tmp_path / "out"), "--run", "3"])
    _refused(v, "--run", "csv", "3")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("model", "needle"), [
    ({"num": [1.0], "den": [0.0, 0.0], "tau": 0.1}, "den=[0.0, 0.0]"),
    ({"num": [1.0, 2.0, 3.0, 4.0], "den": [1.0, 2.0], "tau": 0.1}, "proper"),
    ({"num": [1.0], "den": [1.0, 1.0], "tau": -1.0}, "-1.0"),
])
def test_plain_transfer_model_file_errors_name_the_file(tmp_path: Path, model: dict[str, object],
                                                        needle: str) -> None:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(model))
    v = run(["realize", str(path), "--topology", "cascade", "--out", str(tmp_path / "out")])
    _refused(v, str(path), needle)
    assert not (tmp_path / "out").exists()
