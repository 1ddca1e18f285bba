"""The one module that imports :mod:`jsbsim`: a trimmed aircraft ready to be flown.

Recipe and pitfalls (verified on jsbsim 1.3.3 with the c172p):
the position is set before the airspeed (setting the latitude after ``ic/vc-kts``
silently changes the airspeed), the engines are started before the trim, the
trim is JSBSim's full trim (``do_trim(1)``) and a failure raises
``jsbsim.TrimFailureError``.  Every message JSBSim logs (its start-up banner,
"udot doesn't appear to be trimmable", a missing file) is captured by a logger
of our own instead of going to stdout, and the text of the errors is put into
the exception we raise.  ``disable_output()`` stops aircraft that define
``<output>`` directives from writing stray files.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import check_positive
from ..errors import ConvergenceError, ExternalToolError, ParameterError, missing_dependency

__all__ = ["Aircraft", "AircraftLinearization", "TrimPoint", "available_aircraft", "jsbsim_version"]


def _jsbsim() -> ModuleType:
    try:
        import jsbsim
    except ImportError:
        raise missing_dependency("jsbsim", "flightsim") from None
    return jsbsim


def jsbsim_version() -> str:
    """The installed JSBSim version (raises MissingDependencyError when absent)."""
    return str(_jsbsim().__version__)


def _root() -> Path:
    return Path(_jsbsim().get_default_root_dir())


def available_aircraft() -> tuple[str, ...]:
    """Names of the aircraft shipped with the installed ``jsbsim`` package, sorted.

    Examples
    --------
    >>> "c172p" in available_aircraft()
    True
    """
    base = _root() / "aircraft"
    return tuple(sorted(p.name for p in base.iterdir() if (p / f"{p.name}.xml").is_file()))


def _check_aircraft(name: str) -> None:
    known = available_aircraft()
    if name not in known:
        near = [a for a in known if a[:2].lower() == name[:2].lower()][:8]
        hint = f"; similar: {', '.join(near)}" if near else f"; e.g. {', '.join(known[:8])}"
        raise ParameterError(
            f"aircraft {name!r} is not one of the {len(known)} aircraft shipped with jsbsim "
            f"{jsbsim_version()} (in {_root() / 'aircraft'}){hint}")


@contextlib.contextmanager
def _captured_log() -> Iterator[list[tuple[int, str]]]:
    """Route JSBSim's log records into a list for the duration of the block."""
    jsbsim = _jsbsim()

    class _Collect(jsbsim.FGLogger):  # type: ignore[misc, name-defined]
        def __init__(self, sink: list[tuple[int, str]]) -> None:
            super().__init__()
            self.sink = sink
            self.level = 0
            self.parts: list[str] = []

        def set_level(self, level: Any) -> None:
            self.level = int(level)
            self.parts = []

        def file_location(self, filename: str, line: int) -> None:
            self.parts.append(f"{filename}:{line}: ")

        def message(self, message: str) -> None:
            self.parts.append(message)

        def format(self, format: Any) -> None:
            pass

        def flush(self) -> None:
            if self.parts:
                self.sink.append((self.level, "".join(self.parts)))
            self.parts = []

    records: list[tuple[int, str]] = []
    old = jsbsim.get_logger()
    logger = _Collect(records)
    jsbsim.set_logger(logger)
    try:
        yield records
    finally:
        jsbsim.set_logger(old)


def _errors(records: list[tuple[int, str]]) -> str:
    level = int(_jsbsim().LogLevel.WARN)
    text = "; ".join(" ".join(m.split()) for lv, m in records if lv >= level and m.strip())
    return text[:300]


@dataclass(frozen=True, kw_only=True, slots=True)
class TrimPoint:
    """The trimmed flight condition (straight and level).

    Attributes
    ----------
    aircraft : str
    altitude_ft : float
        Altitude above sea level after the trim, ft (the reference).
    airspeed_kcas : float
        Calibrated airspeed after the trim, kt.
    throttle : float
        Trimmed throttle command (0..1), held for the whole test.
    pitch_trim : float
        Trimmed ``fcs/pitch-trim-cmd-norm``; the pilot's elevator command is a
        pure deviation from it.
    theta_deg, alpha_deg, elevator_deg : float
        Trimmed pitch attitude, angle of attack and elevator position, deg.
    vertical_speed_fpm : float
        Vertical speed after the trim, ft/min (≈ 0).
    """

    aircraft: str
    altitude_ft: float
    airspeed_kcas: float
    throttle: float
    pitch_trim: float
    theta_deg: float
    alpha_deg: float
    elevator_deg: float
    vertical_speed_fpm: float

    def to_dict(self) -> dict[str, Any]:
        """Fields as a dict (for JSON)."""
        return {k: getattr(self, k) for k in self.__slots__}  # type: ignore[attr-defined]


@dataclass(frozen=True, kw_only=True, slots=True)
class AircraftLinearization:
    """JSBSim's own linear model of the aircraft about the trim, ``x' = A x + B u``, ``y = C x + D u``.

    From ``jsbsim.FGLinearization`` (numerical differentiation of the full
    nonlinear model by JSBSim itself).  States are JSBSim's (``Vt`` ft/s,
    ``Alpha`` rad, ``Theta`` rad, ``Q`` rad/s, ``Rpm0``, lateral states, ``Alt``
    ft); inputs ``ThtlCmd``, ``DaCmd``, ``DeCmd`` (= ``fcs/elevator-cmd-norm``,
    positive nose down), ``DrCmd``.

    Attributes
    ----------
    A, B, C, D : ndarray
        The state-space matrices (read-only).
    x_names, u_names, y_names : tuple of str
        Names of the states, inputs and outputs.
    x_units : tuple of str
        Units of the states.
    trim : TrimPoint
        The flight condition it was taken at.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    x_names: tuple[str, ...]
    u_names: tuple[str, ...]
    y_names: tuple[str, ...]
    x_units: tuple[str, ...]
    trim: TrimPoint

    def index(self, name: str, *, kind: str = "x") -> int:
        """Position of a state (``kind="x"``), input ("u") or output ("y") by name."""
        names = {"x": self.x_names, "u": self.u_names, "y": self.y_names}[kind]
        if name not in names:
            raise ParameterError(f"JSBSim's linear model has no {kind} named {name!r} (it has {names})")
        return names.index(name)


_READ = {
    "h": "position/h-sl-ft",
    "agl": "position/h-agl-ft",
    "theta": "attitude/theta-deg",
    "elev": "fcs/elevator-pos-deg",
    "vc": "velocities/vc-kts",
    "hdot": "velocities/h-dot-fps",
    "alpha": "aero/alpha-deg",
    "wow": "gear/wow",
}


class Aircraft:
    """A JSBSim aircraft trimmed in straight and level flight, ready to be stepped.

    It owns one ``FGFDMExec`` (never reused for another model: reloading one
    breaks JSBSim's property ties).  JSBSim's log goes to :attr:`log`, not stdout.

    Parameters
    ----------
    aircraft : str
        A name from :func:`available_aircraft`.
    altitude_ft, speed_kcas : float
        Trim condition: altitude above sea level, ft, and calibrated airspeed, kt.
    dt : float
        JSBSim's integration step, s.
    latitude_deg, longitude_deg : float
        Position.

    Raises
    ------
    ParameterError
        Unknown aircraft.
    ExternalToolError
        JSBSim could not load the aircraft.
    ConvergenceError
        The trim failed (e.g. "udot doesn't appear to be trimmable").
    """

    def __init__(self, aircraft: str, *, altitude_ft: float, speed_kcas: float, dt: float,
                 latitude_deg: float = 47.0, longitude_deg: float = -122.0) -> None:
        _check_aircraft(aircraft)
        self.dt = check_positive("dt", dt)
        self.log: list[tuple[int, str]] = []
        # disable_output() does not stop c172x's output.xml from creating JSBout172B.csv at
        # run_ic (seen on jsbsim 1.3.3), so JSBSim's output path is a scratch folder removed
        # with this object (close() or garbage collection).
        self._scratch = tempfile.TemporaryDirectory(prefix="pilotmodel-jsbsim-", ignore_cleanup_errors=True)
        try:
            self._start(aircraft, altitude_ft=altitude_ft, speed_kcas=speed_kcas,
                        latitude_deg=latitude_deg, longitude_deg=longitude_deg)
        except BaseException:
            self._scratch.cleanup()
            raise

    def _start(self, aircraft: str, *, altitude_ft: float, speed_kcas: float, latitude_deg: float,
               longitude_deg: float) -> None:
        jsbsim = _jsbsim()
        with _captured_log() as log:
            try:
                fdm = jsbsim.FGFDMExec(None)
                fdm.set_debug_level(0)
                fdm.set_output_path(self._scratch.name)   # an aircraft's own <output> files land here
                fdm.disable_output()
                if not fdm.load_model(aircraft):
                    raise ExternalToolError(f"JSBSim could not load aircraft {aircraft!r}: {_errors(log)}")
                fdm.disable_output()        # again: the model's own <output> directives load with it
                fdm.set_dt(self.dt)
                fdm["ic/lat-geod-deg"] = float(latitude_deg)       # position first (pitfall 1)
                fdm["ic/long-gc-deg"] = float(longitude_deg)
                fdm["ic/h-sl-ft"] = float(altitude_ft)
                fdm["ic/vc-kts"] = float(speed_kcas)
                fdm["ic/gamma-deg"] = 0.0
                fdm["ic/psi-true-deg"] = 0.0
                fdm.run_ic()
                fdm["propulsion/set-running"] = -1
                fdm["fcs/mixture-cmd-norm"] = 1.0
                fdm["fcs/throttle-cmd-norm"] = 0.7
                fdm.run()
                try:
                    fdm.do_trim(1)
                except jsbsim.TrimFailureError:
                    why = _errors(log) or "no reason given"
                    raise ConvergenceError(
                        f"JSBSim trim failed for aircraft {aircraft!r} at {altitude_ft:g} ft, "
                        f"{speed_kcas:g} KCAS ({why}): it cannot hold straight and level flight "
                        "there; try another speed or altitude") from None
            except jsbsim.BaseError as exc:
                raise ExternalToolError(f"JSBSim failed on aircraft {aircraft!r}: {exc}; {_errors(log)}") \
                    from None
            finally:
                self.log.extend(log)
        self._fdm = fdm
        self.aircraft = aircraft
        pm = fdm.get_property_manager()
        self.nodes = {k: pm.get_node(v) for k, v in _READ.items()}
        self.elevator_cmd = pm.get_node("fcs/elevator-cmd-norm")
        self.trim = TrimPoint(
            aircraft=aircraft, altitude_ft=self.read("h"), airspeed_kcas=self.read("vc"),
            throttle=float(fdm["fcs/throttle-cmd-norm"]), pitch_trim=float(fdm["fcs/pitch-trim-cmd-norm"]),
            theta_deg=self.read("theta"), alpha_deg=self.read("alpha"), elevator_deg=self.read("elev"),
            vertical_speed_fpm=60.0 * self.read("hdot"),
        )
        bad = [k for k, v in self.trim.to_dict().items() if isinstance(v, float) and not math.isfinite(v)]
        if bad or abs(self.trim.airspeed_kcas - speed_kcas) > 1.0 or abs(self.trim.vertical_speed_fpm) > 60.0:
            raise ConvergenceError(
                f"JSBSim trim of {aircraft!r} at {altitude_ft:g} ft, {speed_kcas:g} KCAS ended off the "
                f"condition (airspeed {self.trim.airspeed_kcas:.4g} kt, vertical speed "
                f"{self.trim.vertical_speed_fpm:.4g} ft/min)")

    def close(self) -> None:
        """Release JSBSim and remove its scratch folder (the property nodes go with it)."""
        self.nodes = {}
        self._fdm = None
        self._scratch.cleanup()

    def __enter__(self) -> Aircraft:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def fdm(self) -> Any:
        """The underlying ``jsbsim.FGFDMExec``."""
        return self._fdm

    def read(self, key: str) -> float:
        """Read one of the recorded quantities (keys of ``_READ``)."""
        return float(self.nodes[key].get_double_value())

    def shift_altitude(self, delta_ft: float) -> None:
        """The instructor's event: change the altitude at once, velocities kept (pitfall 8)."""
        self._fdm["position/h-sl-ft"] = self.read("h") + float(delta_ft)

    def run(self) -> None:
        """Advance JSBSim by one step, its log captured."""
        with _captured_log() as log:
            self._fdm.run()
        self.log.extend(log)

    @contextlib.contextmanager
    def captured(self) -> Iterator[None]:
        """Capture JSBSim's log around many ``fdm.run()`` calls made directly (fast loops)."""
        with _captured_log() as log:
            try:
                yield
            finally:
                self.log.extend(log)

    def linearize(self) -> AircraftLinearization:
        """JSBSim's own numerical linearization about the current (trimmed) state."""
        jsbsim = _jsbsim()
        with _captured_log() as log:
            try:
                lin = jsbsim.FGLinearization(self._fdm)
                mats = [np.array(m, dtype=np.float64) for m in (
                    lin.system_matrix, lin.input_matrix, lin.output_matrix, lin.feedforward_matrix)]
                names = (tuple(lin.x_names), tuple(lin.u_names), tuple(lin.y_names), tuple(lin.x_units))
            except jsbsim.BaseError as exc:
                raise ExternalToolError(f"JSBSim could not linearize {self.aircraft!r}: {exc}; "
                                        f"{_errors(log)}") from None
        self.log.extend(log)
        for m in mats:
            if not np.all(np.isfinite(m)):
                raise ConvergenceError(f"JSBSim's linearization of {self.aircraft!r} holds non-finite values")
            m.setflags(write=False)
        return AircraftLinearization(A=mats[0], B=mats[1], C=mats[2], D=mats[3], x_names=names[0],
                                     u_names=names[1], y_names=names[2], x_units=names[3], trim=self.trim)

