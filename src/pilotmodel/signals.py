"""The :class:`Recording` value: one pilot response trial on a uniform time grid."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._display import html_block, html_table, one_line
from ._validate import frozen_array, uniform_step
from .errors import DataError

__all__ = ["Provenance", "Recording", "TimeResponse"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Provenance:
    """Where a recording came from.

    Attributes
    ----------
    file : str
        Path of the source file ("" when made in memory).
    pilot, session, trial : str
        Identifiers; "" when unknown.
    fmt : str
        The reader that produced it: "csv", "xplane", "mat", "jsbsim", "memory".
    notes : tuple of str
        What was done to the data on the way in (dropped NaNs, resampling…).
    """

    file: str = ""
    pilot: str = ""
    session: str = ""
    trial: str = ""
    fmt: str = "memory"
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True, slots=True)
class Recording:
    """A pilot response recording on a uniform time grid.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time in seconds, uniform and strictly increasing.
    u : ndarray, shape (n,)
        Pilot input: the stimulus the pilot sees (e.g. altitude deviation).
    y : ndarray, shape (n,)
        Pilot output: the pilot's action (e.g. yoke position).
    input_unit, output_unit : str
        Units of ``u`` and ``y``.
    input_name, output_name : str
        The signals' names as the source calls them (the column or variable read as ``u`` and
        ``y``, e.g. ``"e"`` and ``"u"`` for a tracking recording); "" when unknown.
    channels : mapping of str to ndarray
        Further columns on the same grid (altitude_ft, pitch_deg, …).
    provenance : Provenance
        File, pilot, session and trial.

    Examples
    --------
    >>> import numpy as np
    >>> rec = Recording(t=np.arange(5) * 0.1, u=np.zeros(5), y=np.ones(5))
    >>> rec.dt, rec.n_samples, round(rec.rate_hz, 6)
    (0.1, 5, 10.0)

    A recording pickles and deep-copies (for multiprocessing and Dask); the copy is read-only too:

    >>> import copy, pickle
    >>> back = pickle.loads(pickle.dumps(rec))
    >>> back == rec, back.y.flags.writeable, copy.deepcopy(rec) == rec
    (True, False, True)
    """

    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    input_unit: str = ""
    output_unit: str = ""
    input_name: str = ""
    output_name: str = ""
    channels: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)

    def __post_init__(self) -> None:
        where = f"{self.provenance.file}: " if self.provenance.file else ""
        t = frozen_array("t", self.t)
        u = frozen_array("u", self.u)
        y = frozen_array("y", self.y)
        for name, arr in (("u", u), ("y", y)):
            if arr.shape != t.shape:
                raise DataError(f"{where}{name} has {arr.size} samples but t has {t.size}")
        try:
            uniform_step(t)
        except DataError as exc:
            raise DataError(f"{where}{exc}") from None
        chans: dict[str, NDArray[np.float64]] = {}
        for key, val in dict(self.channels).items():
            arr = frozen_array(f"channel {key!r}", val, finite=False)
            if arr.shape != t.shape:
                raise DataError(f"{where}channel {key!r} has {arr.size} samples but t has {t.size}")
            chans[str(key)] = arr
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "channels", MappingProxyType(chans))

    def __eq__(self, other: object) -> bool:
        """Equal when every array is equal element for element (NaN equals NaN in channels) and
        the units, channel names and provenance are the same."""
        if not isinstance(other, Recording):
            return NotImplemented
        return (self.input_unit == other.input_unit and self.output_unit == other.output_unit
                and self.input_name == other.input_name and self.output_name == other.output_name
                and self.provenance == other.provenance and list(self.channels) == list(other.channels)
                and all(np.array_equal(a, b) for a, b in ((self.t, other.t), (self.u, other.u),
                                                          (self.y, other.y)))
                and all(np.array_equal(self.channels[k], other.channels[k], equal_nan=True)
                        for k in self.channels))

    __hash__ = None  # type: ignore[assignment]  # holds arrays: not hashable

    def __getstate__(self) -> dict[str, Any]:
        """The fields for pickling (the read-only channel view travels as a plain dict)."""
        state = {name: getattr(self, name) for name in self.__slots__}
        state["channels"] = dict(self.channels)
        return state

    def __setstate__(self, state: Mapping[str, Any]) -> None:
        """Rebuild from :meth:`__getstate__`'s fields: arrays read-only, channels a read-only view."""
        for name, value in state.items():
            if isinstance(value, np.ndarray):
                value = _readonly(value)
            elif name == "channels":
                value = MappingProxyType({k: _readonly(v) for k, v in dict(value).items()})
            object.__setattr__(self, name, value)

    @property
    def dt(self) -> float:
        """Sampling step in seconds."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def rate_hz(self) -> float:
        """Sampling rate in Hz."""
        return 1.0 / self.dt

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Length of the recording in seconds (t[-1] - t[0])."""
        return float(self.t[-1] - self.t[0])

    def __repr__(self) -> str:
        return one_line("Recording", [("n_samples", self.n_samples), ("dt", self.dt),
                                      ("duration", self.duration), ("channels", len(self.channels)),
                                      ("file", self.provenance.file or "(memory)")])

    def _repr_html_(self) -> str:
        """Grid, signals, channels and provenance as an HTML table (Jupyter's display)."""
        p = self.provenance
        rows = [("samples", self.n_samples, ""), ("step", self.dt, "s"), ("rate", self.rate_hz, "Hz"),
                ("duration", self.duration, "s"),
                (f"input u ({self.input_name})" if self.input_name else "input u", self.u, self.input_unit),
                (f"output y ({self.output_name})" if self.output_name else "output y", self.y,
                 self.output_unit),
                *((f"channel {k}", v, "") for k, v in self.channels.items()),
                *((k, v, "") for k, v in (("file", p.file), ("format", p.fmt), ("pilot", p.pilot),
                                           ("session", p.session), ("trial", p.trial)) if v)]
        return html_block("Recording", html_table(rows, header=("", "value", "unit")), notes=p.notes)

    def replace(self, *, t: NDArray[np.float64] | None = None, u: NDArray[np.float64] | None = None,
                y: NDArray[np.float64] | None = None, input_unit: str | None = None,
                output_unit: str | None = None, input_name: str | None = None,
                output_name: str | None = None, channels: Mapping[str, NDArray[np.float64]] | None = None,
                provenance: Provenance | None = None) -> Recording:
        """Return a copy with the given fields changed (validated again; the original is untouched).

        Examples
        --------
        >>> import numpy as np
        >>> rec = Recording(t=np.arange(3) * 0.1, u=np.zeros(3), y=np.ones(3), input_name="e")
        >>> rec.replace(y=2 * rec.y, output_name="u").y.tolist(), rec.y.tolist()
        ([2.0, 2.0, 2.0], [1.0, 1.0, 1.0])
        """
        given: dict[str, Any] = {"t": t, "u": u, "y": y, "input_unit": input_unit, "output_unit": output_unit,
                                 "input_name": input_name, "output_name": output_name,
                                 "channels": channels, "provenance": provenance}
        return replace(self, **{k: v for k, v in given.items() if v is not None})

    def window(self, start: float, stop: float) -> Recording:
        """Return the samples with ``start <= t <= stop`` (seconds)."""
        keep = (self.t >= start) & (self.t <= stop)
        if np.count_nonzero(keep) < 2:
            raise DataError(f"window [{start}, {stop}] s holds fewer than 2 samples")
        return self.replace(
            t=self.t[keep], u=self.u[keep], y=self.y[keep],
            channels={k: v[keep] for k, v in self.channels.items()},
        )


def _readonly(arr: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(arr, dtype=np.float64, copy=not arr.flags.owndata)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, kw_only=True, slots=True)
class TimeResponse:
    """A time response: the input and output of a simulation on a time grid.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time in seconds.
    u : ndarray, shape (n,) or (m, n)
        Input(s); one row per trial when 2-D.
    y : ndarray, same shape as ``u``
        Output(s).
    label : str
        What produced it ("exact", "state-space", "step", …).
    notes : tuple of str
        What was done on the way (e.g. resampling and its largest deviation).
    """

    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    label: str = ""
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = frozen_array("t", self.t)
        u = frozen_array("u", self.u, ndim=(1, 2))
        y = frozen_array("y", self.y, ndim=(1, 2))
        if u.shape[-1] != t.size or y.shape != u.shape:
            raise DataError(f"response shapes disagree: t {t.shape}, u {u.shape}, y {y.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "y", y)

    @property
    def outputs(self) -> NDArray[np.float64]:
        """The output array (alias of ``y``)."""
        return self.y
