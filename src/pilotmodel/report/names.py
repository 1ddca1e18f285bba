"""The names and units of a recording's input and output, as its source calls them.

Reports, figure labels and captions name the pilot's input and output after the recording's
own columns: a tracking recording read from ``e [deg], u`` columns is drawn as ``e (deg)`` and
``u``, never as the paper's "altitude deviation" and "yoke".  The names come from the
recording (``Recording.input_name``/``output_name`` where the reader set them, the column name
as written; a ``name [unit]`` or ``name (unit)`` header gives the unit when the recording has
none); a recording that does not name its signals is called "input" and "output".

The paper's protocol is recognised from the data, not from a name: a recording whose input is
the ``altitude_dev_ft`` channel scaled (the altitude-drop test flown in JSBSim, or its CSV
copy) keeps the paper's names, altitude deviation and yoke.

Examples
--------
>>> import numpy as np
>>> from pilotmodel.signals import Recording
>>> t = np.arange(5) * 0.1
>>> names = SignalNames.of(Recording(t=t, u=np.sin(t), y=np.cos(t), input_unit="deg"))
>>> names.input, names.output, names.input_label, names.paper_protocol
('input', 'output', 'input (deg)', False)
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..signals import Recording

__all__ = ["GENERIC_NAMES", "SignalNames", "split_unit"]

#: Names that say nothing about the signal (a reader's defaults): replaced by the paper's names
#: for paper-protocol recordings.
GENERIC_NAMES = frozenset({"", "input", "output"})

_UNIT = re.compile(r"^\s*(?P<name>.*?\S)\s*(?:\[(?P<sq>[^\[\]]*)\]|\((?P<rd>[^()]*)\))\s*$")


def split_unit(column: str) -> tuple[str, str]:
    """``("e", "deg")`` from a column header ``"e [deg]"`` or ``"e (deg)"``; ``(column, "")`` otherwise.

    Examples
    --------
    >>> split_unit("e [deg]"), split_unit("u (yoke)"), split_unit("pitch_deg")
    (('e', 'deg'), ('u', 'yoke'), ('pitch_deg', ''))
    """
    m = _UNIT.match(column)
    if m is None:
        return column.strip(), ""
    unit = m.group("sq") if m.group("sq") is not None else m.group("rd")
    return m.group("name"), (unit or "").strip()


def _is_paper_protocol(recording: Recording) -> bool:
    """The input is the ``altitude_dev_ft`` channel times a constant (the paper's drop test)."""
    dev = recording.channels.get("altitude_dev_ft")
    if dev is None:
        return False
    d = np.asarray(dev, dtype=float)
    u = np.asarray(recording.u, dtype=float)
    if not (np.all(np.isfinite(d)) and np.any(d) and np.any(u)):
        return False
    scale = float(d @ u) / float(u @ u)
    return bool(np.max(np.abs(d - scale * u)) <= 1e-6 * float(np.max(np.abs(d))))


@dataclass(frozen=True, kw_only=True, slots=True)
class SignalNames:
    """What a report calls a recording's input and output.

    Attributes
    ----------
    input, output : str
        The signals' names ("e", "u"; "altitude deviation", "yoke" for the paper's protocol;
        "input", "output" when the recording does not name them).
    input_unit, output_unit : str
        Their units ("" when unknown).
    paper_protocol : bool
        The input is the altitude deviation of the paper's drop test (its ``altitude_dev_ft``
        channel, in ft, is what the recording figure draws).

    Examples
    --------
    >>> names = SignalNames(input="e", output="u", input_unit="deg", output_unit="")
    >>> names.input_label, names.output_label, names.pair
    ('e (deg)', 'u', 'u/e')
    """

    input: str
    output: str
    input_unit: str = ""
    output_unit: str = ""
    paper_protocol: bool = False

    @classmethod
    def of(cls, recording: Recording) -> SignalNames:
        """The names of ``recording``'s signals (see the module docstring).

        Examples
        --------
        >>> import numpy as np
        >>> from pilotmodel.signals import Recording
        >>> t = np.arange(4) * 0.5
        >>> rec = Recording(t=t, u=[0.0, -1.0, -1.0, -0.5], y=np.zeros(4), input_unit="100 ft",
        ...                 channels={"altitude_dev_ft": [0.0, 100.0, 100.0, 50.0]})
        >>> n = SignalNames.of(rec)
        >>> n.input, n.output, n.paper_protocol
        ('altitude deviation', 'yoke', True)
        """
        in_name, in_unit = split_unit(recording.input_name)
        out_name, out_unit = split_unit(recording.output_name)
        paper = _is_paper_protocol(recording)
        if paper:
            in_name = in_name if in_name.lower() not in GENERIC_NAMES else "altitude deviation"
            out_name = out_name if out_name.lower() not in GENERIC_NAMES else "yoke"
        return cls(input=in_name or "input", output=out_name or "output",
                   input_unit=recording.input_unit or in_unit, output_unit=recording.output_unit or out_unit,
                   paper_protocol=paper)

    @property
    def input_label(self) -> str:
        """``name (unit)`` of the input (the name alone without a unit)."""
        return _label(self.input, self.input_unit)

    @property
    def output_label(self) -> str:
        """``name (unit)`` of the output; a unit that starts with the name is not repeated."""
        return _label(self.output, self.output_unit)

    @property
    def pair(self) -> str:
        """``output/input``: the frequency response's name (``u/e``)."""
        return f"{self.output}/{self.input}"

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"input_name": self.input, "output_name": self.output, "paper_protocol": self.paper_protocol}


def _label(name: str, unit: str) -> str:
    if not unit:
        return name
    if unit.lower().startswith(name.lower()):
        return unit
    return f"{name} [{unit}]" if "(" in unit else f"{name} ({unit})"
