"""The FMI 2.0 co-simulation FMU built here, validated and simulated by fmpy."""

from __future__ import annotations

import subprocess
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


_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env; (void)name; (void)status; (void)category;
    fprintf(stderr, "%s\n", message);
}

int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vu = 0, vy = 1, vtau = 2;
    double u[4000], y, tau = argc > 2 ? atof(argv[2]) : -1.0, dt = atof(argv[1]);
    int n = 0, k, pass;
    fmi2Component c = fmi2Instantiate("driver", fmi2CoSimulation, GUID, "", &cb, fmi2False,
                                      fmi2False);
    if (!c) return 2;
    while (n < 4000 && scanf("%lf", &u[n]) == 1) n++;
    for (pass = 0; pass < 2; ++pass) {  /* the second pass after fmi2Reset */
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 3;
        if (tau >= 0.0 && fmi2SetReal(c, &vtau, 1, &tau) != fmi2OK) return 3;
        if (fmi2EnterInitializationMode(c) != fmi2OK) return 3;
        if (n) fmi2SetReal(c, &vu, 1, &u[0]);
        if (fmi2ExitInitializationMode(c) != fmi2OK) return 4;
        for (k = 0; k < n; ++k) {
            fmi2SetReal(c, &vu, 1, &u[k]);
            fmi2GetReal(c, &vy, 1, &y);
            printf("%.17g\n", y);
            if (fmi2DoStep(c, k * dt, dt, fmi2True) != fmi2OK) return 5;
        }
        if (fmi2DoStep(c, n * dt, 2 * dt, fmi2True) != fmi2Error) return 6;  /* wrong step */
        if (fmi2SetReal(c, &vtau, 1, &tau) != fmi2Error) return 7;          /* fixed now */
        fmi2Terminate(c);
        fmi2Reset(c);
    }
    fmi2FreeInstance(c);
    return 0;
}
"""


def test_fmu_source_under_sanitizers(tmp_path: Path) -> None:
    """The FMU's C source, driven through the FMI 2.0 calls by a C program built with
    -fsanitize=address,undefined (leaks checked): exact outputs twice (after fmi2Reset), a
    new delay set as a parameter, a wrong step and a late parameter refused."""
    from pilotmodel.export._toolchain import STRICT_FLAGS, compile_c
    from pilotmodel.export.fmu import fmi_headers

    m = MODELS["raw4"]  # fourth order, den not monic
    b = build_fmu(m, rate_hz=50.0)
    (tmp_path / "pilot_model.c").write_text(b.source)
    for h, text in fmi_headers().items():
        (tmp_path / h).write_text(text)
    (tmp_path / "driver.c").write_text(_DRIVER)
    exe = tmp_path / "driver"
    compile_c([tmp_path / "driver.c", tmp_path / "pilot_model.c"], exe, include=[tmp_path],
              flags=(*STRICT_FLAGS, "-O1", "-fsanitize=address,undefined",
                     "-fno-sanitize-recover=all", f'-DGUID="{b.guid}"'), extra=("-lm",))
    u = walk(1200, seed=4)
    t = np.arange(u.size) / 50.0
    for tau in (m.tau, 0.0, 0.5151):
        p = subprocess.run([str(exe), "0.02", repr(tau)], input="\n".join(map(repr, u.tolist())),
                           capture_output=True, text=True, timeout=120, check=False)
        assert p.returncode == 0, p.stderr[-600:]
        y = np.array(p.stdout.split(), float)
        ref = simulate_tf(m.num, m.den, t, u, tau=tau).y
        assert np.array_equal(y[:u.size], y[u.size:])
        assert np.max(np.abs(y[:u.size] - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_fmi3(tmp_path: Path) -> None:
    """FMI 3.0 costs one more wrapper: valid for fmpy's checker, exact in fmpy's co-simulation
    (parameters live too), and it exports every function of the standard's header."""
    import re
    import shutil

    from pilotmodel.export.fmu import fmi_headers

    m = MODELS["precision"]
    p = tmp_path / "m3.fmu"
    p.write_bytes(build_fmu(m, rate_hz=50.0, fmi_version="3.0").data)
    assert validate_fmu(str(p)) == []
    md = fmpy.read_model_description(str(p))
    assert md.fmiVersion == "3.0"
    t = np.arange(1500) / 50.0
    u = walk(1500)
    y = _simulate(p, t, u, start_values={"tau": 0.31})
    ref = simulate_tf(m.num, m.den, t, u, tau=0.31).y
    assert np.max(np.abs(y - ref)) <= 1e-9 * np.max(np.abs(ref))
    with zipfile.ZipFile(p) as z:
        so = tmp_path / "lib.so"
        so.write_bytes(z.read("binaries/x86_64-linux/pilot_model.so"))
    nm = shutil.which("nm")
    assert nm
    exported = set(re.findall(r" T (fmi3\w+)", subprocess.run(
        [nm, "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout))
    declared = set(re.findall(r"fmi3(\w+)TYPE\s*\(", fmi_headers("3.0")["fmi3FunctionTypes.h"]))
    assert {f"fmi3{n}" for n in declared} == exported and len(exported) >= 70


def test_fmi2_exports_all_functions(fmus: dict[str, Path], tmp_path: Path) -> None:
    """The FMI 2.0 binary exports the 34 functions of a co-simulation FMU (nm -D)."""
    import re
    import shutil

    with zipfile.ZipFile(fmus["paper"]) as z:
        so = tmp_path / "lib.so"
        so.write_bytes(z.read("binaries/linux64/pilot_model.so"))
    nm = shutil.which("nm")
    assert nm
    exported = set(re.findall(r" T (fmi2\w+)", subprocess.run(
        [nm, "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout))
    assert len(exported) == 34 and {"fmi2DoStep", "fmi2Instantiate", "fmi2GetReal"} <= exported


def test_fmu_zero_order_hold(tmp_path: Path) -> None:
    """Exported with the held reading of the samples, the FMU matches simulate(hold='zero')."""
    m = MODELS["complex"]
    p = tmp_path / "zoh.fmu"
    p.write_bytes(build_fmu(m, rate_hz=50.0, hold="zero").data)
    t = np.arange(1000) / 50.0
    u = walk(1000, seed=12)
    ref = simulate_tf(m.num, m.den, t, u, tau=m.tau, hold="zero").y
    assert np.max(np.abs(_simulate(p, t, u) - ref)) <= 1e-9 * np.max(np.abs(ref))
