"""What a live session is asked to do (:class:`SessionSpec`) and what it did (:class:`Summary`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from ..errors import ParameterError
from .channels import VERSIONS
from .events import InstructorEvent
from .net import Address

__all__ = ["SessionSpec", "Summary"]


@dataclass(frozen=True, kw_only=True, slots=True)
class SessionSpec:
    """What a recording session listens to, writes and does.

    Attributes
    ----------
    out_dir : Path
        Output folder (``recording.csv``, ``Data.txt``, ``summary.json``).
    xplane : (host, port) or None
        X-Plane's receive address, for RREF subscriptions and DREF writes; when given, only
        datagrams from that host are recorded (others are counted as ``foreign``).
    duration_s : float or None
        Stop when the recording spans this many seconds of its time (None: until idle
        or interrupted).
    wait_s : float
        Stop when no usable packet came for this long (wall clock).
    events : tuple of InstructorEvent
        The instructor's displacements (need ``xplane``).
    version : int
        X-Plane version (9-12) for the DATA set table.
    source : {"data", "rref"}
        Rows from DATA packets, or from RREF subscriptions to the datarefs of
        :data:`~pilotmodel.xplane.channels.DATAREF_CHANNELS` (needs ``xplane``).
    rref_rate_hz : int
        Subscription rate.
    max_gap_s : float
        A step between rows longer than this marks the trial.
    reference_ft : float or None
        Reference altitude of the input (None: the first row's altitude).
    input_scale_ft : float
        Feet of altitude error per unit of input.
    time_cell : str
        The DATA cell used as the row time.
    overwrite : bool
        Replace a recording already in ``out_dir``.
    select : bool
        Send ``DSEL`` for the data sets of the pilot test (times, speeds, VVI, joystick,
        surfaces, attitude, position, local position) at the start and every 5 s, so no set
        needs ticking in X-Plane's Data Output screen (needs ``xplane``).
    capture : Path or None
        Also append every datagram received, as it arrives, to this packet capture
        (:func:`pilotmodel.xplane.replay.read_stream` reads it back, even cut short).

    Examples
    --------
    >>> from pilotmodel.xplane.events import parse_event
    >>> spec = SessionSpec(out_dir="rec", xplane=("127.0.0.1", 49000), duration_s=60,
    ...                    events=(parse_event("drop=100ft@10s"),))
    >>> spec.events[0].delta_m
    -30.48
    >>> SessionSpec(out_dir="rec", events=spec.events)   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: --event needs --xplane HOST:PORT ...
    """

    out_dir: Path
    xplane: Address | None = None
    duration_s: float | None = None
    wait_s: float = 10.0
    events: tuple[InstructorEvent, ...] = ()
    version: int = 11
    source: Literal["data", "rref"] = "data"
    rref_rate_hz: int = 50
    max_gap_s: float = 0.5
    reference_ft: float | None = None
    input_scale_ft: float = 100.0
    time_cell: str = "_real,_time"
    overwrite: bool = False
    select: bool = False
    capture: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        object.__setattr__(self, "events", tuple(sorted(self.events, key=lambda e: e.time_s)))
        if self.version not in VERSIONS:
            raise ParameterError(f"--xplane-version must be one of {VERSIONS}, got {self.version!r}")
        if self.source not in ("data", "rref"):
            raise ParameterError(f"source must be 'data' or 'rref', got {self.source!r}")
        for name in ("wait_s", "max_gap_s", "input_scale_ft"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ParameterError(f"--duration must be a finite number of seconds > 0, "
                                 f"got {self.duration_s!r}")
        if not 1 <= self.rref_rate_hz <= 1000:
            raise ParameterError(f"--rref-rate must be 1..1000 Hz, got {self.rref_rate_hz!r}")
        if self.capture is not None:
            object.__setattr__(self, "capture", Path(self.capture))
        if self.xplane is None and (self.events or self.source == "rref" or self.select):
            what = "--event" if self.events else ("--rref" if self.source == "rref" else "--select")
            raise ParameterError(f"{what} needs --xplane HOST:PORT (X-Plane's receive port, 49000 by "
                                 "default) to send its packets to")


@dataclass(frozen=True, kw_only=True, slots=True)
class Summary:
    """What a session received, wrote and did (``summary.json``, ``--json``)."""

    rows: int
    packets: int
    counts: Mapping[str, int]
    duration_s: float
    nominal_dt_s: float | None
    longest_gap_s: float
    marked: tuple[str, ...]
    events: tuple[Mapping[str, Any], ...]
    reference_ft: float | None
    columns: tuple[str, ...]
    files: tuple[str, ...]
    time_source: str
    stopped: str
    notes: tuple[str, ...] = field(default_factory=tuple)
    settings: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return {"rows": self.rows, "packets": self.packets, "counts": dict(self.counts),
                "duration_s": self.duration_s, "nominal_dt_s": self.nominal_dt_s,
                "longest_gap_s": self.longest_gap_s, "marked": list(self.marked), "trial_ok": not self.marked,
                "events": [dict(e) for e in self.events], "reference_ft": self.reference_ft,
                "columns": list(self.columns), "files": list(self.files), "time_source": self.time_source,
                "stopped": self.stopped, "notes": list(self.notes), "settings": dict(self.settings)}
