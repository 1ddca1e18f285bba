"""The abscissa of a pilot's trend: trial number, session number, or order of the recordings."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError

__all__ = ["STEP_NAME", "Axis", "AxisChoice", "pick_axis", "trend_x"]

#: The abscissa of a trend.
Axis = Literal["trial", "session", "order"]
#: What the user may ask for: an axis, or "auto".
AxisChoice = Literal["auto", "trial", "session", "order"]

_NUM = re.compile(r"[-+]?\d+(?:\.\d+)?")
#: What one step of each axis is called in the findings ("per trial", "per recording").
STEP_NAME = {"trial": "trial", "session": "session", "order": "recording"}


def _number(text: str) -> float | None:
    m = _NUM.search(str(text))
    return float(m.group()) if m else None


def trend_x(rows: Sequence[Mapping[str, Any]], by: str) -> tuple[NDArray[np.float64], Axis]:
    """The trend's abscissa for one pilot's rows, and what it is ("trial", "session" or "order").

    ``by`` "trial" or "session" takes the first number in each row's trial (session) name; when a
    name holds no number, or ``by`` is "order", the rows are ranked by session, then trial (1, 2…).

    Examples
    --------
    >>> rows = [{"file": "a.csv", "session": "", "trial": "run 3"},
    ...         {"file": "b.csv", "session": "", "trial": "run 1"}]
    >>> trend_x(rows, "trial")
    (array([3., 1.]), 'trial')
    >>> trend_x(rows, "order")
    (array([2., 1.]), 'order')
    """
    trial = [_number(r["trial"]) for r in rows]
    sess = [_number(r["session"]) for r in rows]
    if by == "trial" and all(v is not None for v in trial):
        return np.array(trial, dtype=float), "trial"
    if by == "session" and all(v is not None for v in sess):
        return np.array(sess, dtype=float), "session"

    def key(i: int) -> tuple[float, str, float, str, str]:
        r = rows[i]
        s, t = sess[i], trial[i]
        return (s if s is not None else math.inf, str(r["session"]),
                t if t is not None else math.inf, str(r["trial"]), str(r["file"]))

    order = sorted(range(len(rows)), key=key)
    x = np.empty(len(rows))
    x[order] = np.arange(1, len(rows) + 1, dtype=float)
    return x, "order"


def pick_axis(by: str, groups: Mapping[str, Sequence[Mapping[str, Any]]]) -> Axis:
    """The axis to use: ``by`` itself, or for "auto" the trial number (order when pilots have sessions).

    Examples
    --------
    >>> groups = {"p1": [{"session": "s1", "trial": "1"}, {"session": "s2", "trial": "1"}]}
    >>> pick_axis("auto", groups), pick_axis("trial", groups)
    ('order', 'trial')
    """
    if by not in ("auto", "trial", "session", "order"):
        raise ParameterError(f"--by must be auto, trial, session or order, got {by!r}")
    if by == "trial":
        return "trial"
    if by == "session":
        return "session"
    if by == "order":
        return "order"
    multi_session = any(len({r["session"] for r in rows}) > 1 for rows in groups.values())
    if multi_session:
        return "order"
    if all(_number(r["trial"]) is not None for rows in groups.values() for r in rows):
        return "trial"
    return "order"
