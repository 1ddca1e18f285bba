"""The error of rational (Padé) delay approximations, as a report shows it.

For each order n the model with the [n/n] Padé approximant of e^(−sτ) is
compared with the model with the exact delay:

- phase error (degrees) of the approximant at the model's pole frequency ω0
  and at 2ω0 — the Padé approximant is all-pass, so the phase is all it changes;
- the unit-step response: largest and RMS error, in % of the exact step
  response's peak |y|;
- the response to a given input (the measured recording): RMS error in % of
  the exact response's range.

The figures come from :mod:`pilotmodel.delay` (exact simulations of both
responses on the same input, so the table measures the approximation alone).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import delay
from ..errors import ParameterError
from ..model import PilotModel

__all__ = ["delay_error_table"]


def delay_error_table(model: PilotModel, *, orders: Sequence[int] = (1, 2, 3, 4, 5, 6),
                      t: ArrayLike | None = None, u: ArrayLike | None = None,
                      target_percent: float = 5.0) -> dict[str, Any]:
    """Error of the model with Padé delays of several orders against the exact delay.

    A thin view of :func:`pilotmodel.delay.delay_error_table` and
    :func:`pilotmodel.delay.choose_delay` as the report's JSON rows, in percent.

    Parameters
    ----------
    model : PilotParams or PilotCoeffs
    orders : sequence of int
        Padé orders to tabulate (>= 1).
    t, u : array_like, optional
        A recording's time (s, uniform) and input, for the "recording" column.
        Without them the column is None.
    target_percent : float
        The smallest order whose step-response RMS error is at most this (% of
        the peak) is reported as ``chosen_order``.

    Returns
    -------
    dict
        ``{"rows": [{"order", "phase_error_deg_at_omega0", "phase_error_deg_at_2omega0",
        "step_max_error_percent", "step_rms_error_percent", "recording_rms_error_percent"}, ...],
        "omega0", "target_percent", "chosen_order", "choice"}``.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> tab = delay_error_table(PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667),
    ...                         orders=(1, 4))
    >>> [row["order"] for row in tab["rows"]], tab["rows"][1]["step_rms_error_percent"] < 5.0
    ([1, 4], True)
    """
    if not orders or any(isinstance(n, bool) or int(n) < 1 for n in orders):
        raise ParameterError(f"orders must be integers >= 1, got {list(orders)!r}")
    c = model.to_coeffs()
    omega0 = math.sqrt(c.A2)
    tt = None if t is None else np.asarray(t, dtype=float)
    uu = None if u is None else np.asarray(u, dtype=float)
    table = delay.delay_error_table(model, [int(n) for n in orders], omega=(omega0, 2.0 * omega0),
                                    recording_t=tt, recording_u=uu)
    rows = []
    for row in table:
        rec = None
        if row.recording_rms is not None and row.recording_range:
            rec = 100.0 * row.recording_rms / row.recording_range
        rows.append({
            "order": int(row.order),
            "phase_error_deg_at_omega0": float(row.phase_error_deg[0]),
            "phase_error_deg_at_2omega0": float(row.phase_error_deg[1]),
            "step_max_error_percent": 100.0 * row.step_max_rel,
            "step_rms_error_percent": 100.0 * row.step_rms_rel,
            "recording_rms_error_percent": rec,
        })
    choice = delay.choose_delay(model, target=target_percent / 100.0)
    return {"rows": rows, "omega0": omega0, "target_percent": float(target_percent),
            "chosen_order": int(choice.approximation.order), "choice": choice.reason}
