"""The Bode figure: measured points with their error bars, each model's curve (exact delay)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from pilotmodel.identify.frf import FRF
from pilotmodel.model import PilotParams, get_structure
from pilotmodel.report.bode import bode
from pilotmodel.report.plots import new_figure


def test_bode_draws_points_bars_and_curves() -> None:
    m = get_structure("precision").model(K=3.0, TL=0.5, TI=1.5, omega_nm=11.0, zeta_nm=0.2, tau=0.25)
    p = PilotParams(K=2.0, T1=1.0, T2=0.2, T3=0.6, tau=0.3)
    w = np.geomspace(0.4, 18.0, 10)
    f = FRF(omega=w, H=m.freqresp(w) * 1.05, var=np.full(10, 0.04), n_runs=2, bins=np.arange(10),
            input_name="e", output_name="u")
    canvas = new_figure(nrows=2)
    mag, ph = bode(f, {"precision": m, "paper": p}, ax=(canvas.axes[0], canvas.axes[1]))
    assert mag is canvas.axes[0] and ph is canvas.axes[1]
    curve = mag.lines[0]
    x, y = curve.get_xdata(), curve.get_ydata()
    np.testing.assert_allclose(y, 20 * np.log10(np.abs(m.freqresp(x))), rtol=1e-12)
    # the error bars: one container per panel, ten points, half-length = the stated std
    bars = mag.containers[0]
    np.testing.assert_allclose(bars.lines[0].get_ydata(), f.mag_db, rtol=1e-12)
    seg = bars.lines[2][0].get_segments()
    np.testing.assert_allclose([s[1][1] - s[0][1] for s in seg], 2 * f.mag_db_std, rtol=1e-9)
    assert "u/e" in mag.get_title() and {t.get_text() for t in mag.get_legend().get_texts()} >= {
        "precision", "paper", "measured"}
    # phase curves are shifted by whole turns next to the measured points
    ph0 = np.interp(w[0], ph.lines[0].get_xdata(), ph.lines[0].get_ydata())
    assert abs(ph0 - f.phase_deg[0]) < 180.0
