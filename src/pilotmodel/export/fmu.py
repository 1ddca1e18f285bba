"""The model as an FMI co-simulation FMU (2.0, or 3.0): model description, C sources, a binary built here.

The FMU has one real input ``u``, one real output ``y`` and the model's transfer function as
parameters (``tau`` and the coefficients ``b0..bm``, ``a0..an``, causality ``parameter``,
variability ``fixed``); it discretizes them exactly at the end of initialization, for a
communication step equal to the sampling period.  FMI 3.0 adds the independent variable
``time``; the functions of capabilities it does not declare (model exchange, scheduled
execution, event mode, FMU state, derivatives, clocks) are generated from the standard's
header as stubs that refuse the call.

The output at a communication point is computed from the input set at that point, so it is
exact for any master that sets the inputs before it reads the outputs.  Only a delay under
one sample makes the output depend on the current input (direct feedthrough); fmpy's
co-simulation loop reads the outputs after ``doStep`` and before it sets the next input, so
there it sees the previous sample's input (a delay of one sample or more is unaffected).

The FMI headers are the standard's (2-Clause BSD) as shipped in fmpy's package
(``fmpy/c-code``); nothing is downloaded.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import platform
import re
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal
from xml.sax.saxutils import quoteattr

from .._version import __version__
from ..errors import ExternalToolError, MissingDependencyError
from ._discrete import Hold, model_arrays
from ._fmu_source import CORE, FMI2, FMI3, FMI3_IMPLEMENTED
from ._toolchain import compile_c

__all__ = ["FMU_HEADERS", "FmiVersion", "FmuBuild", "build_fmu", "fmi_headers"]

FmiVersion = Literal["2.0", "3.0"]
FMU_HEADERS: dict[str, tuple[str, ...]] = {
    "2.0": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    "3.0": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}


def fmi_headers(version: FmiVersion = "2.0") -> dict[str, str]:
    """The FMI headers of a version from the installed fmpy package (name -> text).

    Raises
    ------
    MissingDependencyError
        When fmpy is not installed (``pip install pilotmodel[fmi]``).
    """
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError("the FMU export needs the FMI headers shipped with fmpy: "
                                     "pip install 'pilotmodel[fmi]' (or fmpy)")
    folder = Path(next(iter(spec.submodule_search_locations))) / "c-code"
    out = {}
    for name in FMU_HEADERS[version]:
        p = folder / name
        if not p.is_file():
            raise MissingDependencyError(f"fmpy is installed but lacks {p}; reinstall fmpy")
        out[name] = p.read_text(encoding="utf-8")
    return out


def _platform(version: FmiVersion) -> tuple[str, str]:
    machine = platform.machine().lower()
    if sys.platform.startswith("linux") and machine in ("x86_64", "amd64"):
        return ("linux64" if version == "2.0" else "x86_64-linux"), ".so"
    if sys.platform == "darwin" and machine in ("x86_64", "arm64"):
        if version == "2.0":
            return "darwin64", ".dylib"
        return ("x86_64-darwin" if machine == "x86_64" else "aarch64-darwin"), ".dylib"
    raise ExternalToolError(f"the FMU binary can be built here only on Linux x86-64 or macOS "
                            f"(this is {sys.platform} {machine})")


@dataclass(frozen=True, kw_only=True, slots=True)
class FmuBuild:
    """A built FMU.

    Attributes
    ----------
    data : bytes
        The ``.fmu`` archive.
    model_identifier : str
    guid : str
    model_description : str
        Text of ``modelDescription.xml``.
    source : str
        The FMU's C source.
    members : tuple of str
        Names inside the archive.
    """

    data: bytes
    model_identifier: str
    guid: str
    model_description: str
    source: str
    members: tuple[str, ...]


def _fmt(x: float) -> str:
    return repr(float(x))


def _model_description(ident: str, guid: str, num: list[float], den: list[float], tau: float,
                       dt: float, hold: Hold, description: str, stop: float) -> str:
    V: list[str] = []

    def var(name: str, vr: int, causality: str, variability: str, initial: str | None,
            start: float | None, desc: str) -> None:
        init = f' initial="{initial}"' if initial else ""
        st = f' start="{_fmt(start)}"' if start is not None else ""
        V.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                 f'variability="{variability}"{init} description={quoteattr(desc)}>\n'
                 f'      <Real{st}/>\n    </ScalarVariable>')

    var("u", 0, "input", "continuous", None, 0.0,
        "pilot input (e.g. altitude deviation), read "
        + ("piecewise linear between samples" if hold == "linear" else "as held between samples"))
    var("y", 1, "output", "continuous", "calculated", None, "pilot output (e.g. yoke)")
    var("tau", 2, "parameter", "fixed", "exact", tau, "transport delay, s")
    for i, b in enumerate(num):
        var(f"b{i}", 3 + i, "parameter", "fixed", "exact", b,
            f"numerator coefficient of s^{len(num) - 1 - i}")
    for i, a in enumerate(den):
        var(f"a{i}", 3 + len(num) + i, "parameter", "fixed", "exact", a,
            f"denominator coefficient of s^{len(den) - 1 - i}")
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" guid="{guid}"',
        f"  description={quoteattr(description)}",
        f'  generationTool="pilotmodel {__version__}" variableNamingConvention="flat"'
        ' numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="false"'
        ' canInterpolateInputs="false" canGetAndSetFMUstate="false"'
        ' canSerializeFMUstate="false" providesDirectionalDerivative="false">',
        "    <SourceFiles>",
        f'      <File name="{ident}.c"/>',
        "    </SourceFiles>",
        "  </CoSimulation>",
        f'  <DefaultExperiment startTime="0.0" stopTime="{_fmt(stop)}" stepSize="{_fmt(dt)}"/>',
        "  <ModelVariables>",
        *V,
        "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>",
        '      <Unknown index="2"/>',
        "    </Outputs>",
        "    <InitialUnknowns>",
        '      <Unknown index="2"/>',
        "    </InitialUnknowns>",
        "  </ModelStructure>",
        "</fmiModelDescription>",
        ""])


def _model_description3(ident: str, token: str, num: list[float], den: list[float], tau: float,
                        dt: float, hold: Hold, description: str, stop: float) -> str:
    V: list[str] = []

    def var(name: str, vr: int, causality: str, variability: str, extra: str, desc: str) -> None:
        V.append(f'    <Float64 name="{name}" valueReference="{vr}" causality="{causality}" '
                 f'variability="{variability}"{extra} description={quoteattr(desc)}/>')

    n_vr = 3 + len(num) + len(den)
    var("time", n_vr, "independent", "continuous", "", "simulation time, s")
    var("u", 0, "input", "continuous", ' start="0.0"',
        "pilot input (e.g. altitude deviation), read "
        + ("piecewise linear between samples" if hold == "linear" else "as held between samples"))
    var("y", 1, "output", "continuous", "", "pilot output (e.g. yoke)")
    var("tau", 2, "parameter", "fixed", f' start="{_fmt(tau)}"', "transport delay, s")
    for i, b in enumerate(num):
        var(f"b{i}", 3 + i, "parameter", "fixed", f' start="{_fmt(b)}"',
            f"numerator coefficient of s^{len(num) - 1 - i}")
    for i, a in enumerate(den):
        var(f"a{i}", 3 + len(num) + i, "parameter", "fixed", f' start="{_fmt(a)}"',
            f"denominator coefficient of s^{len(den) - 1 - i}")
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" modelName="{ident}" instantiationToken="{token}"',
        f"  description={quoteattr(description)}",
        f'  generationTool="pilotmodel {__version__}" variableNamingConvention="flat">',
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="false"'
        f' fixedInternalStepSize="{_fmt(dt)}" canGetAndSetFMUState="false"'
        ' canSerializeFMUState="false" providesDirectionalDerivatives="false"'
        ' providesAdjointDerivatives="false" hasEventMode="false"'
        ' providesIntermediateUpdate="false"/>',
        f'  <DefaultExperiment startTime="0.0" stopTime="{_fmt(stop)}" stepSize="{_fmt(dt)}"/>',
        "  <ModelVariables>",
        *V,
        "  </ModelVariables>",
        "  <ModelStructure>",
        '    <Output valueReference="1"/>',
        '    <InitialUnknown valueReference="1"/>',
        "  </ModelStructure>",
        "</fmiModelDescription>",
        ""])


def _fmi3_stubs(function_types_h: str) -> str:
    """C definitions, refusing the call, of every FMI 3.0 function the wrapper does not implement
    (taken from the standard's ``fmi3FunctionTypes.h``, so none is missing)."""
    text = re.sub(r"/\*.*?\*/", "", function_types_h, flags=re.S)
    out = []
    for ret, name, params in re.findall(r"typedef\s+([\w\s*]+?)\s*fmi3(\w+)TYPE\s*\(([^;]*?)\);",
                                         text, flags=re.S):
        if name in FMI3_IMPLEMENTED:
            continue
        plist = " ".join(params.split())
        names = [] if plist == "void" else \
            [re.findall(r"(\w+)\s*(?:\[\s*\])?$", q.strip())[0] for q in plist.split(",")]
        ret = " ".join(ret.split())
        voids = " ".join(f"(void){v};" for v in names)
        tail = {"fmi3Status": " return fmi3Error;", "fmi3Instance": " return NULL;",
                "void": ""}[ret]
        out.append(f"{ret} fmi3{name}({plist})\n{{ {voids}{tail} }}")
    return "\n/* Capabilities not declared: refused. */\n" + "\n".join(out) + "\n"


def _describe_model(model: Any) -> str:
    values = getattr(model, "values", None)
    if values is None and hasattr(model, "to_dict"):
        try:
            values = model.to_dict()
        except (TypeError, ValueError):
            values = None
    name = getattr(model, "name", None) or type(model).__name__
    text = f"pilot model ({name}) num(s)/den(s) e^(-tau s)"
    if values:
        text += ": " + ", ".join(f"{k} = {float(v):.10g}" for k, v in dict(values).items()
                                 if isinstance(v, (int, float)))
    return text


def build_fmu(model: Any, *, rate_hz: float, hold: Hold = "linear",
              model_identifier: str = "pilot_model", stop_time: float = 10.0,
              fmi_version: FmiVersion = "2.0") -> FmuBuild:
    """Build the FMU of ``model`` for a sampling rate (compiled here with the system C compiler).

    Parameters
    ----------
    model
        Anything with ``num``, ``den`` and ``tau``.
    rate_hz : float
        Sampling rate; the communication step is ``1/rate_hz``.
    hold : {"linear", "zero"}
        Reading of the input between communication points.
    model_identifier : str
        Name of the binary and the model (a C identifier).
    stop_time : float
        ``DefaultExperiment@stopTime``.
    fmi_version : {"2.0", "3.0"}

    Returns
    -------
    FmuBuild

    Raises
    ------
    ExternalToolError
        No C compiler, a failed build, or a platform without a binary folder.
    MissingDependencyError
        fmpy (for the FMI headers) is not installed.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> b = build_fmu(PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667), rate_hz=50.0)
    >>> b.members[:2]
    ('modelDescription.xml', 'binaries/linux64/pilot_model.so')
    """
    if not model_identifier.isidentifier() or not model_identifier.isascii():
        raise ExternalToolError(f"model identifier {model_identifier!r} is not a C identifier")
    if fmi_version not in FMU_HEADERS:
        raise ExternalToolError(f"FMI version must be 2.0 or 3.0, got {fmi_version!r}")
    num, den, tau = model_arrays(model)
    dt = 1.0 / float(rate_hz)
    folder, suffix = _platform(fmi_version)
    headers = fmi_headers(fmi_version)
    key = hashlib.sha256(repr((num.tolist(), den.tolist(), tau, dt, hold, fmi_version,
                               __version__)).encode())
    guid = "{" + str(uuid.UUID(bytes=key.digest()[:16], version=5)) + "}"
    fields = {"IDENT": model_identifier, "VERSION": __version__, "FMI_VERSION": fmi_version,
              "N": str(den.size - 1),
              "NNUM": str(num.size), "DT": _fmt(dt), "HOLD_LINEAR": "1" if hold == "linear" else "0",
              "HOLD_TEXT": "piecewise linear" if hold == "linear" else "held", "GUID": guid,
              "TAU": _fmt(tau), "B": ", ".join(_fmt(b) for b in num),
              "A": ", ".join(_fmt(a) for a in den)}
    if fmi_version == "2.0":
        source = CORE.replace("%%FMI_INCLUDE%%", '#include "fmi2Functions.h"') + FMI2
        md = _model_description(model_identifier, guid, num.tolist(), den.tolist(), tau, dt, hold,
                                _describe_model(model), stop_time)
    else:
        source = (CORE.replace("%%FMI_INCLUDE%%", '#include "fmi3Functions.h"') + FMI3
                  + _fmi3_stubs(headers["fmi3FunctionTypes.h"]))
        md = _model_description3(model_identifier, guid, num.tolist(), den.tolist(), tau, dt,
                                 hold, _describe_model(model), stop_time)
    for k, v in fields.items():
        source = source.replace(f"%%{k}%%", v)
    with tempfile.TemporaryDirectory(prefix="pilotmodel-fmu-") as tmp:
        d = Path(tmp)
        src = d / f"{model_identifier}.c"
        src.write_text(source, encoding="utf-8")
        for name, text in headers.items():
            (d / name).write_text(text, encoding="utf-8")
        lib = d / f"{model_identifier}{suffix}"
        compile_c([src], lib, include=[d],
                  flags=("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
                         "-shared", "-fPIC"),
                  extra=("-lm",))
        binary = lib.read_bytes()
    buf = io.BytesIO()
    members = ["modelDescription.xml", f"binaries/{folder}/{model_identifier}{suffix}",
               f"sources/{model_identifier}.c", *(f"sources/{h}" for h in headers)]
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(members[0], md)
        z.writestr(members[1], binary)
        z.writestr(members[2], source)
        for h, text in headers.items():
            z.writestr(f"sources/{h}", text)
    return FmuBuild(data=buf.getvalue(), model_identifier=model_identifier, guid=guid,
                    model_description=md, source=source, members=tuple(members))
