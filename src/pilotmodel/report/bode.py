"""Bode figures of the measured frequency response with each model's curve.

The measured points (:class:`~pilotmodel.identify.frf.FRF`) are drawn with error bars of one
standard deviation (magnitude in dB, phase in degrees); each model (anything with ``num``,
``den``, ``tau`` or a ``freqresp``: PilotParams, StructureModel, a fit's ``params``) as a
curve with its exact delay.  Like :mod:`pilotmodel.report.plots`, every function takes the axes
as ``ax=`` and returns them; nothing calls ``pyplot``.

Examples
--------
>>> import numpy as np
>>> from pilotmodel.identify.frf import FRF
>>> from pilotmodel.model import get_structure
>>> from pilotmodel.report.plots import figure_png, new_figure
>>> m = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.2)
>>> w = np.geomspace(0.4, 18.0, 10)
>>> f = FRF(omega=w, H=m.freqresp(w), var=np.full(10, 0.01), n_runs=1, bins=np.arange(10))
>>> canvas = new_figure(nrows=2)
>>> ax_mag, ax_ph = bode(f, {"gain-nm": m}, ax=(canvas.axes[0], canvas.axes[1]))
>>> figure_png(canvas.figure)[:4]
b'\\x89PNG'
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..identify.frf import FRF
from ..model import as_structure_model
from .plots import COLORS, _legend, _style

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

__all__ = ["bode", "plot_frf_magnitude", "plot_frf_phase"]

_CURVES = ("#1f5fa8", "#d1495b", "#2a9d8f", "#e9a03b", "#6c4ab6", "#5c677d")
#: Line styles, so that models with the same response (the paper's two forms of one fit) stay visible.
_STYLES = ("-", "--", "-.", ":", (0, (6, 2, 1, 2, 1, 2)), (0, (1, 1)))


def _line(i: int) -> dict[str, Any]:
    return {"color": _CURVES[i % len(_CURVES)], "linestyle": _STYLES[i % len(_STYLES)],
            "linewidth": 2.2 if i == 0 else 1.6}


def _grid(frf: FRF | None, omega: NDArray[np.float64] | None) -> NDArray[np.float64]:
    if omega is not None:
        return np.asarray(omega, dtype=float)
    if frf is not None and frf.omega.size:
        return np.geomspace(frf.omega.min() / 2.0, frf.omega.max() * 2.0, 400)
    return np.geomspace(0.1, 50.0, 400)


def _response(model: Any, w: NDArray[np.float64]) -> NDArray[np.complex128]:
    if hasattr(model, "freqresp"):
        return np.asarray(model.freqresp(w), dtype=np.complex128)
    return np.asarray(as_structure_model(model).freqresp(w), dtype=np.complex128)


def plot_frf_magnitude(frf: FRF | None = None, models: Mapping[str, Any] | None = None, *, ax: Axes,
                       omega: NDArray[np.float64] | None = None) -> Axes:
    """|H| in dB against frequency (log axis): measured points with ±1 sd bars, model curves."""
    w = _grid(frf, omega)
    for i, (name, m) in enumerate((models or {}).items()):
        ax.semilogx(w, 20 * np.log10(np.abs(_response(m, w))), label=name, **_line(i))
    if frf is not None:
        ax.errorbar(frf.omega, frf.mag_db, yerr=frf.mag_db_std, fmt="o", color=COLORS["measured"],
                    ecolor=COLORS["measured"], markersize=4.5, capsize=2.5, label="measured", zorder=5)
        ax.set_xscale("log")
    ax.set_ylabel("|H| (dB)")
    name = f"{frf.output_name}/{frf.input_name}" if frf is not None else "H"
    ax.set_title(f"Frequency response {name}")
    _style(ax)
    _legend(ax)
    return ax


def plot_frf_phase(frf: FRF | None = None, models: Mapping[str, Any] | None = None, *, ax: Axes,
                   omega: NDArray[np.float64] | None = None) -> Axes:
    """Phase in degrees (unwrapped) against frequency: measured points with ±1 sd bars, model curves.

    Each curve is unwrapped and shifted by whole turns to sit nearest the measured phase.
    """
    w = _grid(frf, omega)
    for i, (name, m) in enumerate((models or {}).items()):
        ph = np.degrees(np.unwrap(np.angle(_response(m, w))))
        if frf is not None and frf.omega.size:
            at = np.interp(frf.omega[0], w, ph)
            ph = ph + 360.0 * np.round((frf.phase_deg[0] - at) / 360.0)
        ax.semilogx(w, ph, label=name, **_line(i))
    if frf is not None:
        ax.errorbar(frf.omega, frf.phase_deg, yerr=frf.phase_deg_std, fmt="o", color=COLORS["measured"],
                    ecolor=COLORS["measured"], markersize=4.5, capsize=2.5, label="measured", zorder=5)
        ax.set_xscale("log")
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("phase (deg)")
    _style(ax)
    return ax


def bode(frf: FRF | None = None, models: Mapping[str, Any] | None = None, *, ax: tuple[Axes, Axes],
         omega: NDArray[np.float64] | None = None) -> tuple[Axes, Axes]:
    """A Bode figure on the pair of axes ``ax = (magnitude, phase)``; returns them."""
    mag, ph = ax
    plot_frf_magnitude(frf, models, ax=mag, omega=omega)
    plot_frf_phase(frf, models, ax=ph, omega=omega)
    return mag, ph
