"""The FMI 2.0 co-simulation FMU built here, validated and simulated by fmpy."""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from pilotmodel.export import build_fmu
from pilotmodel.simulation import simulate_tf

from .conftest import MODELS, walk


def _simulate(path: Path, t: np.ndarray, u: np.ndarray, **kw: object) -> np.ndarray:
    sig = np.array(list(zip(t.tolist(), u.tolist(), strict=True)),
                   dtype=[("time", float), ("u", float)])
    res = fmpy.simulate_fmu(str(path), start_time=0.0, stop_time=float(t[-1]),
                            output_interval=float(t[1] - t[0]), input=sig, output=["y"], **kw)
    assert np.allclose(res["time"], t, rtol=0, atol=1e-9)
    return np.asarray(res["y"], float)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("fmu")
    out = {}
    for name, m in MODELS.items():
        p = d / f"{name}.fmu"
        p.write_bytes(build_fmu(m, rate_hz=50.0).data)
        out[name] = p
    return out


@pytest.mark.parametrize("name", sorted(MODELS))
def test_fmu_valid_and_exact(name: str, fmus: dict[str, Path],
                             step_recording: tuple[np.ndarray, np.ndarray]) -> None:
    """fmpy's compliance checker finds no problem; fmpy's co-simulation at the sampling period
    matches pilotmodel's exact simulation within 1e-9 of the output scale on two recordings."""
    assert validate_fmu(str(fmus[name])) == []
    m = MODELS[name]
    md = fmpy.read_model_description(str(fmus[name]))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "pilot_model"
    assert {v.name: v.causality for v in md.modelVariables}["u"] == "input"
    params = [v.name for v in md.modelVariables if v.causality == "parameter"]
    assert params == ["tau", *(f"b{i}" for i in range(m.num.size)),
                      *(f"a{i}" for i in range(m.den.size))]
    for t, u in (step_recording, (np.arange(1500) / 50.0, walk(1500))):
        t = t - t[0]
        ref = simulate_tf(m.num, m.den, t, u, tau=m.tau).y
        y = _simulate(fmus[name], t, u)
        assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_fmu_parameters_are_live(fmus: dict[str, Path]) -> None:
    """The parameters are real FMU parameters: set before initialization (a new delay, a
    doubled numerator), the FMU discretizes the changed model exactly."""
    m = MODELS["paper"]
    t = np.arange(1000) / 50.0
    u = walk(1000, seed=9)
    y = _simulate(fmus["paper"], t, u, start_values={"tau": 0.3, "b0": 2 * m.num[0]})
    num = m.num.copy()
    num[0] *= 2
    ref = simulate_tf(num, m.den, t, u, tau=0.3).y
    assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_fmu_layout_and_step_size(fmus: dict[str, Path]) -> None:
    """The archive holds the description, the sources with the FMI headers and the Linux
    x86-64 binary; a communication step other than the sampling period is refused."""
    with zipfile.ZipFile(fmus["complex"]) as z:
        names = set(z.namelist())
    assert {"modelDescription.xml", "binaries/linux64/pilot_model.so", "sources/pilot_model.c",
            "sources/fmi2Functions.h"} <= names
    t = np.arange(200) / 25.0  # 25 Hz: twice the FMU's step
    with pytest.raises(Exception, match="fmi2DoStep"):
        _simulate(fmus["complex"], t, np.ones_like(t))
