"""The instructor's events: ``drop=100ft@10s`` lowers the aircraft by 100 ft 10 s into the recording.

The paper's instructor lowered the aircraft by 100 ft and the pilot flew it back.  Over
UDP the event is one ``DREF`` write of the OpenGL vertical position
``sim/flightmodel/position/local_y`` (m; writable, where ``elevation`` and ``latitude``
are not): ``local_y + delta`` with ``delta = -30.48 m`` for a 100 ft drop.  X-Plane's
aircraft then continues from the new height with its velocities kept ("Positioning
Aircraft in X-Plane", developer.x-plane.com/article/movingtheplane: reposition once; a
repeated write while the physics runs makes them fight).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ..errors import ParameterError

__all__ = ["InstructorEvent", "parse_event"]

_SYNTAX = re.compile(r"^(drop|climb)=([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)(ft|m)@"
                     r"([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)s$")
_MAX_FT = 10_000.0


@dataclass(frozen=True, kw_only=True, slots=True)
class InstructorEvent:
    """An altitude displacement at a time of the recording.

    Attributes
    ----------
    time_s : float
        Seconds after the recording's first row (>= 0).
    delta_ft : float
        Signed displacement, ft (negative: the aircraft is lowered).
    text : str
        The event as written on the command line.
    """

    time_s: float
    delta_ft: float
    text: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_s) and self.time_s >= 0.0):
            raise ParameterError(f"event time must be a finite number of seconds >= 0, got {self.time_s!r}")
        if not (math.isfinite(self.delta_ft) and 0.0 < abs(self.delta_ft) <= _MAX_FT):
            raise ParameterError(f"event displacement must be non-zero and at most {_MAX_FT:g} ft, "
                                 f"got {self.delta_ft!r}")

    @property
    def delta_m(self) -> float:
        """The displacement in metres (what is added to ``local_y``)."""
        return self.delta_ft * 0.3048


def parse_event(text: str) -> InstructorEvent:
    """Parse ``drop=AMOUNT(ft|m)@TIMEs`` or ``climb=AMOUNT(ft|m)@TIMEs``.

    Examples
    --------
    >>> parse_event("drop=100ft@10s")
    InstructorEvent(time_s=10.0, delta_ft=-100.0, text='drop=100ft@10s')
    >>> round(parse_event("climb=30m@2.5s").delta_ft, 3)
    98.425
    >>> parse_event("drop=100@10")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: --event 'drop=100@10': expected drop=AMOUNT(ft|m)@TIMEs ...
    """
    s = text.strip().lower().replace(" ", "")
    m = _SYNTAX.match(s)
    if not m:
        raise ParameterError(f"--event {text!r}: expected drop=AMOUNT(ft|m)@TIMEs or climb=..., "
                             "e.g. drop=100ft@10s")
    kind, amount, unit, when = m.groups()
    size = float(amount) * (1.0 if unit == "ft" else 1.0 / 0.3048)
    try:
        return InstructorEvent(time_s=float(when), delta_ft=-size if kind == "drop" else size, text=text)
    except ParameterError as exc:
        raise ParameterError(f"--event {text!r}: {exc}") from None
