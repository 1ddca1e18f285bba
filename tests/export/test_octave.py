"""The MATLAB/Octave script run in GNU Octave (with the control package from Debian)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.export import discretize, integrator_synthesis, octave_script
from pilotmodel.simulation import simulate_tf

from .conftest import MODELS, walk

OCTAVE = shutil.which("octave-cli") or shutil.which("octave")


def _run(script: str, t: np.ndarray, u: np.ndarray, d: Path) -> subprocess.CompletedProcess[str]:
    (d / "pilot_model.m").write_text(script)
    with open(d / "rec.csv", "w") as fh:
        fh.write("time,input\n")
        fh.writelines(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), u.tolist(), strict=True))
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}  # headless: no figure
    assert OCTAVE, "GNU Octave is needed (apt-get install octave octave-control; make setup)"
    return subprocess.run([OCTAVE, "--norc", "--quiet", "--no-window-system", "pilot_model.m",
                           "rec.csv", "out.csv"], cwd=d, capture_output=True, text=True,
                          timeout=120, env=env, check=False)


@pytest.mark.parametrize("name", ["paper", "precision"])
def test_octave_runs_the_exact_filter(name: str, tmp_path: Path) -> None:
    """GNU Octave runs the script headless on a recording: its output is within 1e-9 of the
    output scale of pilotmodel's exact simulation, and the control package's own c2d puts the
    discrete poles where the carried filter has them."""
    m = MODELS[name]
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    t = np.arange(1500) / 50.0
    u = walk(1500)
    p = _run(octave_script(f, model=m), t, u, tmp_path)
    assert p.returncode == 0, p.stderr[-400:]
    out = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    ref = simulate_tf(m.num, m.den, t, u, tau=m.tau).y
    assert np.max(np.abs(out[:, 2] - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert np.array_equal(out[:, 1], u)
    line = next(s for s in p.stdout.splitlines() if s.startswith("control c2d poles"))
    assert float(line.rsplit(" ", 1)[1]) < 1e-12


def test_octave_refuses_a_recording_at_another_rate(tmp_path: Path) -> None:
    m = MODELS["complex"]
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    t = np.arange(100) / 100.0
    p = _run(octave_script(f), t, np.ones_like(t), tmp_path)
    assert p.returncode == 1 and "sampled at 0.01 s, the filter at 0.02 s" in p.stderr


def test_matlab_part_and_integrator_synthesis() -> None:
    """The MATLAB branch builds tf with InputDelay and the integrator-synthesis ss; that
    realization has the model's transfer function (checked with scipy)."""
    from scipy import signal
    m = MODELS["precision"]
    s = octave_script(discretize(m.num, m.den, m.tau, rate_hz=50.0))
    assert "sys_tf = tf(num, den, 'InputDelay', tau);" in s
    assert "sys_ss = ss(A_int, B_int, C_int, D_int, 'InputDelay', tau);" in s
    A, B, C, D = integrator_synthesis(m.num, m.den)
    b, a = signal.ss2tf(A, B, C, [[D]])
    assert np.allclose(a, m.den / m.den[0], rtol=1e-13)
    want = np.concatenate([np.zeros(b.shape[1] - m.num.size), m.num / m.den[0]])
    assert np.allclose(b[0], want, rtol=1e-12, atol=1e-12 * np.max(np.abs(want)))
    # A chain of integrators: ones on the superdiagonal, the feedback in the first column.
    assert np.array_equal(A[:-1, 1:], np.eye(A.shape[0] - 1))
