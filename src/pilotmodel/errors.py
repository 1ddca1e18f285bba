"""One exception tree and one warning tree for the whole toolkit.

Every error raised on purpose by pilotmodel subclasses :class:`PilotModelError`
*and* the matching built-in exception, so callers may catch either.  Messages
name the parameter, file or line, the rule broken and the value received, e.g.
``recording.csv line 214: column 'output' is not a number ('1,02')``.  The
command line turns any :class:`PilotModelError` into one line on stderr and
exit status 2.
"""

from __future__ import annotations

__all__ = [
    "ConvergenceError",
    "DataError",
    "ExternalToolError",
    "FileFormatError",
    "IdentifiabilityWarning",
    "MissingDependencyError",
    "ParameterError",
    "PilotModelError",
    "PilotModelWarning",
    "RealizabilityError",
]


class PilotModelError(Exception):
    """Root of every error that pilotmodel raises on purpose."""


class ParameterError(PilotModelError, ValueError):
    """A parameter value breaks a rule (non-finite, out of range, wrong shape)."""


class DataError(PilotModelError, ValueError):
    """A signal or recording breaks a rule (non-uniform time, NaN, too short)."""


class FileFormatError(PilotModelError, ValueError):
    """A file cannot be read: missing, empty, wrong format, bad cell."""


class RealizabilityError(PilotModelError, ValueError):
    """A model or circuit cannot be realized as asked (e.g. complex poles as lags)."""


class ConvergenceError(PilotModelError, RuntimeError):
    """A numerical procedure failed to converge or diverged."""


class ExternalToolError(PilotModelError, RuntimeError):
    """An external program or engine (ngspice, JSBSim) failed or is missing."""


class MissingDependencyError(PilotModelError, ImportError):
    """An optional dependency is not installed; the message names the extra."""


class PilotModelWarning(UserWarning):
    """Root of every warning that pilotmodel issues."""


class IdentifiabilityWarning(PilotModelWarning):
    """A fitted parameter is poorly determined by the data."""


def missing_dependency(package: str, extra: str) -> MissingDependencyError:
    """Return the error for a missing optional dependency.

    Parameters
    ----------
    package : str
        The import name that failed, e.g. ``"jsbsim"``.
    extra : str
        The pilotmodel extra that installs it, e.g. ``"flightsim"``.
    """
    return MissingDependencyError(
        f"optional dependency '{package}' is not installed: "
        f"install it with  pip install 'pilotmodel[{extra}]'"
    )
