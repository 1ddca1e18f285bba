"""Export targets (C, FMU, MATLAB/Octave script): build the files, write them, check them by running.

One function per target builds its files in memory (:func:`export_files` dispatches);
:func:`write_export` writes them all or nothing; :func:`check_export` runs them on a
recorded input (compiled C through a harness, the FMU in fmpy, the script in GNU Octave)
and compares with :func:`pilotmodel.simulation.simulate_tf` — the toolkit's exact
simulation — reporting the difference and the cost.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._json import dumps
from .._version import __version__
from ..errors import ExternalToolError, MissingDependencyError, ParameterError
from ..simulation import simulate_tf
from ._discrete import DiscreteFilter, Hold, discretize, model_arrays
from ._toolchain import find_compiler, run_c_filter
from .c_code import Precision, c_module
from .fixed import FixedDesign
from .fmu import FmiVersion, build_fmu
from .octave import octave_script

__all__ = ["TARGETS", "Check", "Export", "Target", "check_export", "check_rate", "export_files",
           "reference_vector", "write_export"]

Target = Literal["c", "fmu", "octave"]
TARGETS: tuple[str, ...] = ("c", "fmu", "octave")

#: What each realization promises against the exact simulation (relative to the output scale).
TOLERANCE = {"double": 1e-12, "float": 1e-5, "fmu": 1e-9, "octave": 1e-9}


def check_rate(num: ArrayLike, den: ArrayLike, rate_hz: float) -> None:
    """Refuse a sampling rate that aliases the model's dynamics.

    Rule: the rate must be above twice the frequency of the fastest pole or zero
    (``|p| / (2 pi)`` Hz): the Nyquist frequency of the samples must lie above every
    corner of the model, or the recorded input cannot carry the band the model acts on.

    Raises
    ------
    ParameterError
        Naming the pole or zero, its frequency and the rate it needs.

    Examples
    --------
    >>> check_rate([7.1587, 5.2381], [1.0, 6.4286, 7.1429], 1.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: --rate 1 Hz aliases ... needs a rate above 1.592 Hz ...
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"--rate must be a positive number of Hz, got {rate_hz!r}")
    poles = np.roots(np.trim_zeros(np.asarray(den, float), "f"))
    nn = np.trim_zeros(np.asarray(num, float), "f")
    zeros = np.roots(nn) if nn.size > 1 else np.zeros(0)
    best, kind = 0.0, ""
    for kind_i, roots in (("pole", poles), ("zero", zeros)):
        if roots.size:
            w = float(np.max(np.abs(roots)))
            if w > best:
                best, kind = w, kind_i
    need = 2.0 * best / (2.0 * math.pi)
    if best > 0 and rate_hz <= need:
        raise ParameterError(f"--rate {rate_hz:g} Hz aliases the model's dynamics: its fastest "
                             f"{kind} ({best:.4g} rad/s, {best / (2 * math.pi):.4g} Hz) needs a rate "
                             f"above {need:.4g} Hz (twice its frequency)")


@dataclass(frozen=True, kw_only=True, slots=True)
class Export:
    """The files of one export, in memory, and what they realize.

    Attributes
    ----------
    target : {"c", "fmu", "octave"}
    files : dict
        Relative file name -> bytes.
    filter : DiscreteFilter
    precision : str
        ``double``/``float``/``q15``/``q31`` for C; ``double`` otherwise.
    fixed : FixedDesign or None
    model : object
        The exported model.
    summary : dict
        Plain-data description (also written as ``export.json``).
    """

    target: Target
    files: dict[str, bytes]
    filter: DiscreteFilter
    precision: str
    fixed: FixedDesign | None
    model: Any
    summary: dict[str, Any] = field(default_factory=dict)


def export_files(model: Any, *, to: Target, rate_hz: float, precision: Precision = "double",
                 input_range: tuple[float, float] = (-1.0, 1.0), hold: Hold = "linear",
                 name: str = "pilot_model", fmi_version: FmiVersion = "2.0") -> Export:
    """Build the files exporting ``model`` to a target.

    Parameters
    ----------
    model
        Anything with ``num``, ``den`` and ``tau`` (PilotParams, PilotCoeffs, any structure).
    to : {"c", "fmu", "octave"}
    rate_hz : float
        Sampling rate, Hz.
    precision : {"double", "float", "q15", "q31"}
        Arithmetic of the C code (the FMU and the script run in double).
    input_range : (lo, hi)
        Fixed point: the input range the scaling guarantees.
    hold : {"linear", "zero"}
        Reading of the input samples.
    name : str
        FMU model identifier and script name.
    fmi_version : {"2.0", "3.0"}
        FMI version of the FMU.

    Returns
    -------
    Export

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> e = export_files(p, to="c", rate_hz=50.0)
    >>> sorted(e.files)
    ['export.json', 'pilot_filter.c', 'pilot_filter.h', 'pilot_filter_vector.csv']
    """
    if to not in TARGETS:
        raise ParameterError(f"--to must be one of {', '.join(TARGETS)}, got {to!r}")
    num, den, tau = model_arrays(model)
    check_rate(num, den, rate_hz)
    if to != "c" and precision != "double":
        raise ParameterError(f"--precision {precision} applies to --to c only (the {to} export "
                             "runs in double)")
    f = discretize(num, den, tau, rate_hz=rate_hz, hold=hold)
    files: dict[str, bytes] = {}
    fixed = None
    summary: dict[str, Any] = {
        "pilotmodel": __version__, "target": to, "precision": precision, "rate_hz": rate_hz,
        "dt": f.dt, "hold": hold, "num": num.tolist(), "den": den.tolist(), "tau": tau,
        "order": f.order, "delay_whole_samples": f.delay_samples, "delay_fractional": f.lag}
    if to == "c":
        m = c_module(f, precision=precision, input_range=input_range)
        files.update({k: v.encode() for k, v in m.files().items()})
        fixed = m.fixed
        if fixed is not None:
            summary["fixed_point"] = fixed.summary()
        summary["interface"] = {"type": "pilot_filter", "init": "void pilot_filter_init(pilot_filter *f)",
                                "step": "double pilot_filter_step(pilot_filter *f, double u)"}
        vec, tol = reference_vector(f, input_range if fixed is not None else (-1.0, 1.0))
        files["pilot_filter_vector.csv"] = vec.encode()
        summary["test_vector"] = {
            "file": "pilot_filter_vector.csv", "columns": ["input", "expected_output"],
            "reference": "pilotmodel.simulate_tf (exact), from rest",
            "tolerance": tol if fixed is None else fixed.error_bound_double,
            "tolerance_is": "relative to max |expected_output|" if fixed is None
            else "absolute (the fixed-point error bound)"}
    elif to == "fmu":
        b = build_fmu(model, rate_hz=rate_hz, hold=hold, model_identifier=name,
                      fmi_version=fmi_version)
        files[f"{name}.fmu"] = b.data
        summary["fmu"] = {"fmi_version": fmi_version, "kind": "co-simulation",
                          "model_identifier": name, "guid": b.guid, "members": list(b.members),
                          "step_size": f.dt, "input": "u", "output": "y",
                          "parameters": ["tau", *(f"b{i}" for i in range(num.size)),
                                         *(f"a{i}" for i in range(den.size))]}
    else:
        files[f"{name}.m"] = octave_script(f, name=name, model=model).encode()
    summary["files"] = sorted([*files, "export.json"])
    files["export.json"] = (dumps(summary) + "\n").encode()
    return Export(target=to, files=files, filter=f, precision=precision, fixed=fixed, model=model,
                  summary=summary)


def reference_vector(f: DiscreteFilter, input_range: tuple[float, float] = (-1.0, 1.0)
                ) -> tuple[str, float]:
    """A test vector for the C module: CSV ``input,expected_output`` and its tolerance.

    The input (within ``input_range``) is a step from rest at the first sample, a ramp and a
    sine, long enough to pass the delay and let the slowest mode settle (at most 5000
    samples); the expected output is the exact simulation.  The tolerance returned is the
    double promise (1e-12 of the output scale); fixed-point targets use their error bound.
    """
    poles = np.roots(f.den) if f.den.size > 1 else np.zeros(0)
    slow = float(np.min(np.abs(poles[poles != 0]))) if np.any(poles != 0) else 1.0
    n = int(min(5000, f.delay_samples + 1 + math.ceil(24.0 / slow * f.rate_hz)))
    n = max(n, 60)
    k = np.arange(n)
    lo, hi = input_range
    amp = 0.5 * min(abs(lo), abs(hi)) if lo < 0 < hi else 0.25 * (hi - lo)
    mid = 0.5 * (lo + hi) if not lo < 0 < hi else 0.0
    third = n // 3
    u = np.where(k < third, amp, 0.0)
    ramp = (k >= third) & (k < 2 * third)
    u[ramp] = amp - 2 * amp * (k[ramp] - third) / max(third, 1)
    u[k >= 2 * third] = 0.8 * amp * np.sin(2 * np.pi * (k[k >= 2 * third] - 2 * third)
                                            / max(n / 6, 2))
    u = u + mid
    y = simulate_tf(f.num, f.den, k * f.dt, u, tau=f.tau, hold=f.hold).y
    lines = ["input,expected_output"]
    lines += [f"{a!r},{b!r}" for a, b in zip(u.tolist(), np.asarray(y).tolist(), strict=True)]
    return "\n".join(lines) + "\n", TOLERANCE["double"]


def write_export(e: Export, out: str | os.PathLike[str]) -> list[Path]:
    """Write the files into the folder ``out``: all of them or, on any error, none.

    The files are written into a new folder beside ``out`` first; it is renamed to ``out``
    (or its files moved into an existing ``out``) only when all are written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "c"
    >>> [f.name for f in write_export(export_files(p, to="c", rate_hz=50.0), out)]
    ['export.json', 'pilot_filter.c', 'pilot_filter.h', 'pilot_filter_vector.csv']
    """
    target = Path(out)
    if target.exists() and not target.is_dir():
        raise ParameterError(f"--out {target} is a file; give a folder")
    parent = target.parent if str(target.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=parent))
    try:
        for name, data in e.files.items():
            p = tmp / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        if not target.exists():
            os.rename(tmp, target)
        else:
            for name in e.files:
                (target / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(tmp / name, target / name)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [target / n for n in sorted(e.files)]


@dataclass(frozen=True, kw_only=True, slots=True)
class Check:
    """An exported realization run on a recorded input, against the exact simulation.

    Attributes
    ----------
    target, precision : str
    n_samples : int
    max_abs_diff : float
        Largest |exported - simulate|.
    max_rel_diff : float
        The same relative to the output scale max |simulate|.
    tolerance : float
        What the realization promises (relative): 1e-12 double C, 1e-5 float C, the
        reported bound for fixed point (as a fraction of the scale), 1e-9 FMU and script.
    passed : bool
    ns_per_step : float or None
        C: mean wall time of one compiled step (ns).
    simulate_ns_per_sample : float
        pilotmodel's exact simulation of the whole recording, per sample (ns), best of 3.
    python_step_ns : float
        The same recursion one sample at a time in Python (ns per sample).
    saturations : int or None
        Fixed point: saturation events (0 when the scaling holds).
    details : dict
        Target-specific facts (FMU validation problems, Octave messages, wall times).
    """

    target: str
    precision: str
    n_samples: int
    max_abs_diff: float
    max_rel_diff: float
    tolerance: float
    passed: bool
    ns_per_step: float | None
    simulate_ns_per_sample: float
    python_step_ns: float
    saturations: int | None
    details: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON)."""
        return {"target": self.target, "precision": self.precision, "n_samples": self.n_samples,
                "max_abs_diff": self.max_abs_diff, "max_rel_diff": self.max_rel_diff,
                "tolerance": self.tolerance, "passed": self.passed,
                "ns_per_step": self.ns_per_step,
                "simulate_ns_per_sample": self.simulate_ns_per_sample,
                "python_step_ns": self.python_step_ns, "saturations": self.saturations,
                "details": self.details}


def _best_of(fn: Callable[[], object], n: int = 3) -> float:
    best = math.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def find_octave() -> str:
    """``octave-cli`` (or ``octave``) on PATH.

    Raises
    ------
    ExternalToolError
        When GNU Octave is not installed.
    """
    for name in ("octave-cli", "octave"):
        p = shutil.which(name)
        if p:
            return p
    raise ExternalToolError("GNU Octave not found (octave-cli or octave on PATH); install it, "
                            "e.g. apt-get install octave octave-control")


def _run_fmu(e: Export, t: NDArray[np.float64], u: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], dict[str, Any]]:
    try:
        import fmpy  # type: ignore[import-untyped]
        from fmpy.validation import validate_fmu  # type: ignore[import-untyped]
    except ImportError:
        raise MissingDependencyError("checking the FMU needs fmpy: pip install 'pilotmodel[fmi]'") \
            from None
    name = next(n for n in e.files if n.endswith(".fmu"))
    with tempfile.TemporaryDirectory(prefix="pilotmodel-fmu-check-") as tmp:
        path = Path(tmp) / name
        path.write_bytes(e.files[name])
        problems = validate_fmu(str(path))
        t0 = time.perf_counter()
        sig = np.array(list(zip((t - t[0]).tolist(), u.tolist(), strict=True)),
                       dtype=[("time", float), ("u", float)])
        res = fmpy.simulate_fmu(str(path), start_time=0.0, stop_time=float(t[-1] - t[0]),
                                output_interval=e.filter.dt, input=sig, output=["y"])
        wall = time.perf_counter() - t0
    y = np.interp(t - t[0], np.asarray(res["time"], float), np.asarray(res["y"], float))
    return y, {"validation_problems": list(problems), "fmpy_wall_s": wall,
               "fmpy_rows": len(res)}


def _run_octave(e: Export, t: NDArray[np.float64], u: NDArray[np.float64], timeout: float
                ) -> tuple[NDArray[np.float64], dict[str, Any]]:
    exe = find_octave()
    name = next(n for n in e.files if n.endswith(".m"))
    with tempfile.TemporaryDirectory(prefix="pilotmodel-octave-") as tmp:
        d = Path(tmp)
        (d / name).write_bytes(e.files[name])
        with open(d / "recording.csv", "w", encoding="utf-8") as fh:
            fh.write("time,input\n")
            fh.writelines(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), u.tolist(), strict=True))
        env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
        t0 = time.perf_counter()
        try:
            p = subprocess.run([exe, "--norc", "--quiet", "--no-window-system", name,
                                "recording.csv", "out.csv"], cwd=d, capture_output=True,
                               text=True, timeout=timeout, env=env, check=False)
        except subprocess.TimeoutExpired:
            raise ExternalToolError(f"GNU Octave timed out after {timeout:g} s") from None
        wall = time.perf_counter() - t0
        # Octave's exit status tells; Debian's build prints a harmless message on stderr at exit.
        if p.returncode != 0 or not (d / "out.csv").is_file():
            msg = next((ln for ln in p.stderr.splitlines() if ln.startswith("error:")
                        and "execution_exception" not in ln), f"exit {p.returncode}")
            raise ExternalToolError(f"the exported script failed in GNU Octave: {msg}")
        data = np.loadtxt(d / "out.csv", delimiter=",", skiprows=1, ndmin=2)
    return data[:, 2], {"octave_wall_s": wall, "octave_messages": p.stdout.strip().splitlines()}


def check_export(e: Export, t: ArrayLike, u: ArrayLike, *, timing: bool = True,
                 sanitize: bool = False, timeout: float = 300.0) -> Check:
    """Run an export on a recorded input and compare it with the exact simulation.

    Parameters
    ----------
    e : Export
    t, u : array_like
        Uniform sample times at the export's rate, and the input.
    timing : bool
        Time the compiled C step and the Python simulation.
    sanitize : bool
        C: build with address and undefined-behaviour sanitizers.

    Returns
    -------
    Check

    Raises
    ------
    ExternalToolError
        No compiler / Octave, or the realization failed to build or run.
    ParameterError
        When the recording's rate is not the export's.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> t = np.arange(500) / 50.0
    >>> c = check_export(export_files(p, to="c", rate_hz=50.0), t, np.sin(t), timing=False)
    >>> c.passed, c.max_rel_diff < 1e-12
    (True, True)
    """
    tt = np.asarray(t, dtype=float).ravel()
    uu = np.asarray(u, dtype=float).ravel()
    f = e.filter
    if tt.size >= 2:
        dt = (tt[-1] - tt[0]) / (tt.size - 1)
        if abs(dt - f.dt) > 1e-6 * f.dt:
            raise ParameterError(f"the recording is sampled at {1 / dt:.6g} Hz but the export at "
                                 f"{f.rate_hz:.6g} Hz (--rate)")
    ref = simulate_tf(f.num, f.den, tt, uu, tau=f.tau, hold=f.hold).y
    scale = float(np.max(np.abs(ref))) or 1.0
    sim_s = _best_of(lambda: simulate_tf(f.num, f.den, tt, uu, tau=f.tau, hold=f.hold))
    step_s = _best_of(lambda: f.run(uu), 1)
    details: dict[str, Any] = {}
    ns = None
    sat = None
    if e.target == "c":
        find_compiler()
        run = run_c_filter({k: v.decode() for k, v in e.files.items() if k.endswith((".c", ".h"))},
                           uu, sanitize=sanitize,
                           timing_reps=max(1, int(2e6) // max(uu.size, 1)) if timing else 0,
                           timeout=timeout)
        y, ns, sat = run.y, run.ns_per_step, run.saturations
        if e.fixed is not None:
            tol = e.fixed.error_bound_double / scale
            details["error_bound"] = e.fixed.error_bound_double
        else:
            tol = TOLERANCE[e.precision]
    elif e.target == "fmu":
        y, details = _run_fmu(e, tt, uu)
        tol = TOLERANCE["fmu"]
    else:
        y, details = _run_octave(e, tt, uu, timeout)
        tol = TOLERANCE["octave"]
    diff = float(np.max(np.abs(y - ref))) if y.size else 0.0
    passed = diff / scale <= tol and (sat in (None, 0)) and not details.get("validation_problems")
    return Check(target=e.target, precision=e.precision, n_samples=int(uu.size),
                 max_abs_diff=diff, max_rel_diff=diff / scale, tolerance=tol, passed=bool(passed),
                 ns_per_step=ns, simulate_ns_per_sample=sim_s / max(uu.size, 1) * 1e9,
                 python_step_ns=step_s / max(uu.size, 1) * 1e9, saturations=sat, details=details)
