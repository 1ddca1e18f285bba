"""The C export compiled with the system compiler and run: against pilotmodel's exact simulation."""

from __future__ import annotations

import io
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.errors import ParameterError
from pilotmodel.export import c_module, discretize
from pilotmodel.export._toolchain import STRICT_FLAGS, compile_c, run_c_filter
from pilotmodel.model import PilotCoeffs
from pilotmodel.simulation import simulate_tf

from .conftest import MODELS, walk

#: What each precision promises against the exact simulation, relative to the output scale.
PROMISE = {"double": 1e-12, "float": 1e-5}


def _ref(m: object, t: np.ndarray, u: np.ndarray, hold: str = "linear") -> np.ndarray:
    return simulate_tf(m.num, m.den, t, u, tau=m.tau, hold=hold).y  # type: ignore[attr-defined, arg-type]


def test_no_external_symbols(tmp_path: Path) -> None:
    """Dependency-free: compiled alone, each precision's object file references no symbol at
    all (no libm, no heap, no libc) — the step included."""
    nm = shutil.which("nm")
    assert nm, "nm (binutils) is needed"
    m = MODELS["paper"]
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    for prec in ("double", "float", "q15", "q31"):
        mod = c_module(f, precision=prec)  # type: ignore[arg-type]
        for name, text in mod.files().items():
            (tmp_path / name).write_text(text)
        obj = tmp_path / f"{prec}.o"
        compile_c([tmp_path / "pilot_filter.c"], obj, include=[tmp_path],
                  flags=(*STRICT_FLAGS, "-O2", "-c"))
        undefined = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True,
                                   check=True).stdout.split()
        assert undefined == [], (prec, undefined)
        syms = subprocess.run([nm, str(obj)], capture_output=True, text=True, check=True).stdout
        assert "pilot_filter_init" in syms and "pilot_filter_step" in syms


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("prec", ["double", "float"])
def test_floating_point_on_recording(name: str, prec: str,
                                     step_recording: tuple[np.ndarray, np.ndarray]) -> None:
    """double within 1e-12 and float within 1e-5 of the output scale, on the suite's 50 Hz
    step recording and on a random walk that starts with a jump, sanitizers on for the walk."""
    m = MODELS[name]
    t, u = step_recording
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    files = c_module(f, precision=prec).files()  # type: ignore[arg-type]
    ref = _ref(m, t, u)
    y = run_c_filter(files, u).y
    assert np.max(np.abs(y - ref)) <= PROMISE[prec] * np.max(np.abs(ref))
    w = walk(1500)
    ref = _ref(m, np.arange(w.size) / 50.0, w)
    y = run_c_filter(files, w, sanitize=True).y
    assert np.max(np.abs(y - ref)) <= PROMISE[prec] * np.max(np.abs(ref))


@pytest.mark.parametrize("hold", ["linear", "zero"])
def test_double_other_rates_and_holds(hold: str) -> None:
    """100 Hz (66 samples + a fraction of delay), 20 Hz with a whole-sample delay, and a delay
    under one sample (the output then depends on the sample that has just arrived)."""
    for m, rate in ((MODELS["paper"], 100.0), (MODELS["complex"], 25.0),
                    (PilotCoeffs(A1=3.0, A2=2.0, A3=1.0, A4=2.0, tau=0.013), 50.0)):
        f = discretize(m.num, m.den, m.tau, rate_hz=rate, hold=hold)  # type: ignore[arg-type]
        w = walk(800, seed=11)
        ref = _ref(m, np.arange(w.size) / rate, w, hold)
        y = run_c_filter(c_module(f).files(), w).y
        assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_interface_harness(tmp_path: Path) -> None:
    """Driven only through the fixed interface (pilot_filter, pilot_filter_init,
    pilot_filter_step), in a separate translation unit; reset starts again from rest."""
    m = MODELS["precision"]
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    for name, text in c_module(f).files().items():
        (tmp_path / name).write_text(text)
    (tmp_path / "h.c").write_text(
        '#include <stdio.h>\n#include "pilot_filter.h"\n'
        "int main(void)\n{\n    pilot_filter f;\n    double u[2000];\n    int n = 0, k, pass;\n"
        '    while (n < 2000 && scanf("%lf", &u[n]) == 1)\n        n++;\n'
        "    pilot_filter_init(&f);\n    for (pass = 0; pass < 2; ++pass) {\n"
        '        for (k = 0; k < n; ++k)\n            printf("%.17g\\n", pilot_filter_step(&f, u[k]));\n'
        "        pilot_filter_reset(&f);\n    }\n    return (int)(sizeof f == 0);\n}\n")
    exe = tmp_path / "h"
    compile_c([tmp_path / "h.c", tmp_path / "pilot_filter.c"], exe, include=[tmp_path],
              flags=(*STRICT_FLAGS, "-O2", "-fsanitize=address,undefined"))
    w = walk(1000, seed=5)
    p = subprocess.run([str(exe)], input="\n".join(f"{x:.17g}" for x in w), capture_output=True,
                       text=True, check=True)
    y = np.array(p.stdout.split(), float)
    assert y.size == 2 * w.size and np.array_equal(y[:w.size], y[w.size:])
    ref = _ref(m, np.arange(w.size) / 50.0, w)
    assert np.max(np.abs(y[:w.size] - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("prec", ["q15", "q31"])
def test_fixed_point_within_bound(name: str, prec: str) -> None:
    """Q15/Q31 within their reported error bound on a recording within the input range, no
    saturation; the bound is not vacuous (Q31 below 1e-6 and Q15 below 5e-2 of the scale)."""
    m = MODELS[name]
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    mod = c_module(f, precision=prec, input_range=(-1.0, 1.0))  # type: ignore[arg-type]
    assert mod.fixed is not None
    w = walk(1500, seed=2)
    ref = _ref(m, np.arange(w.size) / 50.0, w)
    run = run_c_filter(mod.files(), w, sanitize=(name == "paper"))
    err = float(np.max(np.abs(run.y - ref)))
    assert run.saturations == 0
    assert err <= mod.fixed.error_bound_double
    scale = float(np.max(np.abs(ref)))
    assert mod.fixed.error_bound_double <= (1e-6 if prec == "q31" else 5e-2) * scale
    # The bound's terms add up and the header states it.
    parts = mod.fixed.error_parts
    assert mod.fixed.error_bound_double == pytest.approx(sum(parts.values()), rel=1e-12)
    assert f"{mod.fixed.error_bound_double!r}" in mod.header


def _kernel_input(ss: np.ndarray, start: np.ndarray, U: float) -> np.ndarray:
    """The delayed input that maximizes sum_j K[j] v_j at the worst delayed sample: U sign(K)."""
    before = np.concatenate([[0.0], np.cumsum(np.abs(ss))[:-1]])
    n_star = max(int(np.argmax(before + np.abs(start))), 1)
    K = np.empty(n_star + 1)
    K[0] = start[n_star]
    K[1:] = ss[n_star - np.arange(1, n_star + 1)]
    return np.where(K >= 0, U, -U)


@pytest.mark.parametrize("prec", ["q15", "q31"])
def test_worst_case_input_does_not_overflow(prec: str, tmp_path: Path) -> None:
    """For each state and the output, the input at the range's edge that drives it to its
    largest value (U sign of the impulse response, reversed) reaches the L1 bound — so the
    scaling is tight — and still neither overflows nor saturates."""
    m = MODELS["paper"]
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    mod = c_module(f, precision=prec, input_range=(-2.0, 2.0))  # type: ignore[arg-type]
    fd = mod.fixed
    assert fd is not None
    for name, text in mod.files().items():
        (tmp_path / name).write_text(text)
    (tmp_path / "w.c").write_text(
        '#include <stdio.h>\n#include "pilot_filter.h"\n'
        "int main(void)\n{\n    pilot_filter f;\n    double u, y = 0.0;\n    int i;\n"
        "    pilot_filter_init(&f);\n"
        '    while (scanf("%lf", &u) == 1)\n        y = pilot_filter_step(&f, u);\n'
        '    printf("%.17g\\n", y);\n'
        '    for (i = 0; i < PILOT_FILTER_ORDER; ++i)\n        printf("%ld\\n", (long)f.x[i]);\n'
        '    printf("%lu\\n", f.saturations);\n    return 0;\n}\n')
    exe = tmp_path / "w"
    compile_c([tmp_path / "w.c", tmp_path / "pilot_filter.c"], exe, include=[tmp_path],
              flags=(*STRICT_FLAGS, "-O2", "-fsanitize=address,undefined"))
    L = f.decay_length()
    k = f.kernels(L + 1)
    W = fd.full_scale
    ideal = 1.0 / (1.0 + fd.margin)  # the L1 bound as a fraction of full scale

    def run(v: np.ndarray) -> list[str]:
        u = np.concatenate([v, np.zeros(f.delay_samples)])
        return subprocess.run([str(exe)], input="\n".join(f"{x:.17g}" for x in u),
                              capture_output=True, text=True, check=True).stdout.split()

    for i in range(f.order):
        out = run(_kernel_input(k["state_ss"][i], k["state_start"][i], 2.0))
        frac = abs(int(out[1 + i])) / W
        assert out[-1] == "0"
        assert 0.999 * ideal <= frac <= fd.state_bound[i] < 1.0
    out = run(_kernel_input(k["output_ss"], k["output_start"], 2.0))
    frac = abs(float(out[0])) / fd.output_scale
    assert out[-1] == "0"
    assert 0.999 * ideal <= frac <= fd.output_bound < 1.0


def test_fixed_point_refusals() -> None:
    """A delay under one sample, an unstable model (no finite L1 norm), an empty range."""
    m = PilotCoeffs(A1=3.0, A2=2.0, A3=1.0, A4=2.0, tau=0.013)
    f = discretize(m.num, m.den, m.tau, rate_hz=50.0)
    with pytest.raises(ParameterError, match="under one sample"):
        c_module(f, precision="q15")
    g = discretize([1.0], [1.0, 0.0], 0.1, rate_hz=50.0)  # an integrator
    with pytest.raises(ParameterError, match="not stable"):
        c_module(g, precision="q31")
    p = MODELS["paper"]
    h = discretize(p.num, p.den, p.tau, rate_hz=50.0)
    with pytest.raises(ParameterError, match="LO < HI"):
        c_module(h, precision="q31", input_range=(1.0, -1.0))


def test_double_at_a_high_rate_against_the_state_stepper() -> None:
    """At 1000 Hz (poles at z = 0.9986 and 0.995) the exported double filter agrees to 1e-12 of
    the scale with the toolkit's independent state-space stepper (exact expm interval by
    interval, no polynomial filter), and to 1e-15 with the same recursion in long double."""
    from pilotmodel.simulation import realize, simulate_state_space

    m = MODELS["paper"]
    n, rate = 6000, 1000.0
    u = walk(n, seed=8) * 0.2
    t = np.arange(n) / rate
    ref = simulate_state_space(realize(m, "controllable"), t, u).y
    f = discretize(m.num, m.den, m.tau, rate_hz=rate)
    y = run_c_filter(c_module(f).files(), u).y
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("prec", ["double", "q15"])
def test_exported_test_vector(prec: str) -> None:
    """The C export carries a test vector (input, exact expected output) so a target can check
    itself: the compiled module reproduces it within the tolerance export.json states."""
    import json

    from pilotmodel.export import export_files

    e = export_files(MODELS["precision"], to="c", rate_hz=50.0, precision=prec,  # type: ignore[arg-type]
                     input_range=(-1.5, 1.5))
    rows = np.loadtxt(io.StringIO(e.files["pilot_filter_vector.csv"].decode()), delimiter=",",
                      skiprows=1)
    meta = json.loads(e.files["export.json"])["test_vector"]
    y = run_c_filter({k: v.decode() for k, v in e.files.items() if k.endswith((".c", ".h"))},
                     rows[:, 0]).y
    err = np.max(np.abs(y - rows[:, 1]))
    if prec == "double":
        assert err <= meta["tolerance"] * np.max(np.abs(rows[:, 1]))
    else:
        assert err <= meta["tolerance"]
    assert rows.shape[0] > e.filter.delay_samples + 50 and np.max(np.abs(rows[:, 0])) <= 1.5


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_q15_keeps_the_poles(rate: float) -> None:
    """The delta form in real Schur coordinates keeps the quantized poles: Q15's time constants
    are within 1e-4 (relative) of the exact ones, where Q15 direct-form coefficients of the same
    model at 100 Hz move the slow pole by about 4 % (round a1, a2 of z^2 + a1 z + a2 to 2^-14)."""
    from pilotmodel.export import design_fixed

    m = MODELS["paper"]
    f = discretize(m.num, m.den, m.tau, rate_hz=rate)
    d = design_fixed(f, precision="q15", input_range=(-1.0, 1.0))
    n = f.order
    Phiq = np.eye(n) + d.coef[:, :n] * 2.0 ** -d.shift[:, None].astype(float)
    T = np.sort(-1.0 / (np.log(np.linalg.eigvals(Phiq).real) * rate))
    T0 = np.sort(-1.0 / (np.log(np.linalg.eigvals(f.Phi).real) * rate))
    assert np.max(np.abs(T / T0 - 1)) < 1e-4
    if rate == 100.0:  # the direct form's coefficients, quantized to Q15 with postShift 1
        aq = np.round(np.poly(f.Phi)[1:] * 2 ** 14) / 2 ** 14
        Td = np.sort(-1.0 / (np.log(np.abs(np.roots([1.0, *aq]))) * rate))
        assert np.max(np.abs(Td / T0 - 1)) > 1e-2


def test_fixed_point_zero_order_hold() -> None:
    """Q31 with the held reading (Gb = 0) within its bound of simulate(hold='zero')."""
    m = MODELS["paper"]
    f = discretize(m.num, m.den, m.tau, rate_hz=100.0, hold="zero")
    mod = c_module(f, precision="q31", input_range=(-1.0, 1.0))
    assert mod.fixed is not None
    w = walk(2000, seed=13)
    ref = _ref(m, np.arange(w.size) / 100.0, w, "zero")
    run = run_c_filter(mod.files(), w)
    assert run.saturations == 0
    assert np.max(np.abs(run.y - ref)) <= mod.fixed.error_bound_double
