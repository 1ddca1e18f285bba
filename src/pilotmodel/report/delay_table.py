"""The error of rational (Padé) delay approximations, as a report shows it.

For each order n the model with the [n/n] Padé approximant of e^(−sτ) is
compared with the model with the exact delay:

- phase error (degrees) of the approximant at the model's pole frequency ω0
  and at 2ω0 — the Padé approximant is all-pass, so the phase is all it changes;
- the unit-step response: largest and RMS error, in % of the exact step
  response's peak |y|;
- the response to a given input (the measured recording): RMS error in % of
  the exact response's range.

Both responses are exact simulations of the same input
(:func:`pilotmodel.simulation.simulate_tf`), so the table measures the
approximation alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..delay import pade
from ..errors import ParameterError
from ..model import PilotModel
from ..simulation import simulate, simulate_tf

__all__ = ["delay_error_table"]


def delay_error_table(model: PilotModel, *, orders: Sequence[int] = (1, 2, 3, 4, 5, 6),
                      t: ArrayLike | None = None, u: ArrayLike | None = None,
                      target_percent: float = 5.0) -> dict[str, Any]:
    """Error of the model with Padé delays of several orders against the exact delay.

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
        the peak) is reported as ``chosen_order`` (None when no order meets it).

    Returns
    -------
    dict
        ``{"rows": [{"order", "phase_error_deg_at_omega0", "phase_error_deg_at_2omega0",
        "step_max_error_percent", "step_rms_error_percent", "recording_rms_error_percent"}, ...],
        "omega0", "target_percent", "chosen_order"}``.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> tab = delay_error_table(PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667),
    ...                         orders=(1, 4))
    >>> [row["order"] for row in tab["rows"]], tab["rows"][1]["step_rms_error_percent"] < 3.0
    ([1, 4], True)
    """
    if not orders or any(isinstance(n, bool) or int(n) < 1 for n in orders):
        raise ParameterError(f"orders must be integers >= 1, got {list(orders)!r}")
    c = model.to_coeffs()
    omega0 = math.sqrt(c.A2)
    tau = c.tau
    horizon = tau + 12.0 / max(min(abs(p.real) for p in c.poles()), 1e-3)
    ts = np.linspace(0.0, horizon, 3001)
    step = np.ones_like(ts)
    exact_step = simulate(model, ts, step, initial="rest").y
    peak = float(np.max(np.abs(exact_step))) or 1.0
    rec_exact = None
    if t is not None and u is not None:
        tt = np.asarray(t, dtype=float)
        uu = np.asarray(u, dtype=float)
        rec_exact = simulate(model, tt, uu).y
        rec_range = float(np.ptp(rec_exact)) or 1.0
    rows = []
    chosen = None
    for n in orders:
        num, den = pade(tau, int(n))
        bnum = np.polymul(c.num, num)
        bden = np.polymul(c.den, den)
        phase = []
        for w in (omega0, 2.0 * omega0):
            z = np.exp(-1j * w * tau)
            approx = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
            phase.append(float(np.degrees(np.angle(approx / z))))
        e = simulate_tf(bnum, bden, ts, step).y - exact_step
        row: dict[str, Any] = {
            "order": int(n),
            "phase_error_deg_at_omega0": phase[0],
            "phase_error_deg_at_2omega0": phase[1],
            "step_max_error_percent": 100.0 * float(np.max(np.abs(e))) / peak,
            "step_rms_error_percent": 100.0 * float(np.sqrt(np.mean(e * e))) / peak,
            "recording_rms_error_percent": None,
        }
        if rec_exact is not None:
            er = simulate_tf(bnum, bden, tt, uu).y - rec_exact
            row["recording_rms_error_percent"] = 100.0 * float(np.sqrt(np.mean(er * er))) / rec_range
        if chosen is None and row["step_rms_error_percent"] <= target_percent:
            chosen = int(n)
        rows.append(row)
    return {"rows": rows, "omega0": omega0, "target_percent": float(target_percent), "chosen_order": chosen}
