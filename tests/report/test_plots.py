"""Report figures: each function draws on the axes it is given and returns them; PNGs are real images."""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.errors import DataError
from pilotmodel.report import plots
from pilotmodel.signals import Recording
from tests.conftest import PAPER_PARAMS as PAPER


def _rec() -> Recording:
    t = np.arange(0.0, 20.0, 0.02)
    u = np.where(t > 2.0, 1.0, 0.0)
    return Recording(t=t, u=u, y=0.5 * u, channels={"altitude_dev_ft": -100.0 * u})


def test_every_plot_returns_its_axes_and_draws() -> None:
    rec = _rec()
    canvas = plots.new_figure(nrows=4, ncols=2)
    ax = canvas.axes
    assert plots.plot_recording(rec, ax=ax[0]) is ax[0]
    assert plots.plot_fit(rec.t, rec.y, rec.y * 0.9, ax=ax[1]) is ax[1]
    assert plots.plot_residuals(rec.t, rec.y * 0.1, ax=ax[2]) is ax[2]
    assert plots.plot_overlay(rec.t, {"a": rec.y, "b": rec.y}, ax=ax[3]) is ax[3]
    assert plots.plot_difference(rec.t, rec.y * 1e-12, ax=ax[4]) is ax[4]
    assert plots.plot_bode_magnitude(PAPER, ax=ax[5]) is ax[5]
    assert plots.plot_histogram(np.linspace(0, 1, 50), ax=ax[6], xlabel="e", limit=0.5) is ax[6]
    assert plots.plot_parameter_trials([1.0, 1.1], ax=ax[7], name="K", low=[0.9, 1.0], high=[1.1, 1.2],
                                       truth=1.0) is ax[7]
    for a in ax:
        assert a.has_data()
    png = plots.figure_png(canvas.figure)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_recording_plot_shows_the_altitude_channel_in_feet() -> None:
    canvas = plots.new_figure()
    ax = plots.plot_recording(_rec(), ax=canvas.axes[0])
    assert "ft" in ax.get_ylabel()
    assert np.min(ax.get_lines()[0].get_ydata()) == -100.0


def test_bode_phase_curves_are_the_model_with_exact_and_pade_delays() -> None:
    canvas = plots.new_figure()
    w = np.logspace(-2, 1, 200)
    ax = plots.plot_bode_phase(PAPER, ax=canvas.axes[0], orders=(2,), omega=w, floor_deg=-1e4)
    lines = {ln.get_label(): np.asarray(ln.get_ydata()) for ln in ax.get_lines()}
    exact = next(v for k, v in lines.items() if str(k).startswith("exact"))
    no_delay = lines["no delay"]
    # exact delay: the rational phase minus omega*tau (degrees), to rounding
    np.testing.assert_allclose(exact, no_delay - np.degrees(w * PAPER.tau), atol=1e-9)
    # Padé [2/2]: close to the exact phase at low frequency only
    pade2 = lines["Padé [2/2]"]
    assert abs(pade2[0] - exact[0]) < 1e-6 and abs(pade2[-1] - exact[-1]) > 10.0


def test_mismatched_series_are_refused() -> None:
    canvas = plots.new_figure()
    with pytest.raises(DataError, match="model has shape"):
        plots.plot_fit(np.arange(5.0), np.zeros(5), np.zeros(4), ax=canvas.axes[0])
    with pytest.raises(DataError, match="no finite values"):
        plots.plot_histogram([np.nan], ax=canvas.axes[0], xlabel="x")


def test_residual_correlation_against_numpy_correlate() -> None:
    rng = np.random.default_rng(0)
    u = rng.standard_normal(2000)
    r = np.convolve(u, [0.0, 0.0, 0.5], mode="full")[:2000] + 0.1 * rng.standard_normal(2000)
    canvas = plots.new_figure()
    ax = plots.plot_residual_correlation(r, u, 0.02, ax=canvas.axes[0], max_lag_s=0.2)
    auto, cross = (np.asarray(ln.get_ydata()) for ln in ax.get_lines()[:2])
    a, b = r - r.mean(), u - u.mean()
    full = np.correlate(a, b, mode="full") / (a.size * a.std() * b.std())  # sum a[k+m] b[k] at lag m
    mid = a.size - 1
    # cross-correlation at lag m is sum u[k] r[k+m]: the planted 2-sample delay shows at m = +2 only
    np.testing.assert_allclose(cross, full[mid - 10: mid + 11], rtol=1e-12, atol=1e-15)
    assert np.argmax(np.abs(cross)) == 12 and abs(cross[12]) > 0.9
    assert auto.size == 10 and np.max(np.abs(auto)) < 0.1  # lags 1..10: the residual is white
    with pytest.raises(DataError, match="same length"):
        plots.plot_residual_correlation(r[:5], u[:5], 0.02, ax=canvas.axes[0])
