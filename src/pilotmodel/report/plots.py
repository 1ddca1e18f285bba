"""Figures of a report, drawn with matplotlib's object API on the Agg canvas.

Every plotting function takes the axes to draw on as ``ax=`` and returns it;
nothing here calls ``pyplot`` (no global figure state, never ``show()``).
Make a figure with :func:`new_figure`, draw on its axes, and turn it into PNG
bytes with :func:`figure_png`.  matplotlib is imported only in this module and
only when a figure is made; without it, :class:`~pilotmodel.errors.MissingDependencyError`
names the ``plot`` extra.

Examples
--------
>>> import numpy as np
>>> canvas = new_figure(nrows=1)
>>> t = np.linspace(0.0, 10.0, 101)
>>> ax = plot_overlay(t, {"ideal": np.sin(t), "state space": np.sin(t)}, ax=canvas.axes[0])
>>> figure_png(canvas.figure)[:4]
b'\\x89PNG'
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..delay import pade
from ..errors import DataError, missing_dependency
from ..model import TransferModel, freqresp
from ..signals import Recording
from .names import SignalNames

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "COLORS",
    "Canvas",
    "bode_omega",
    "figure_png",
    "new_figure",
    "plot_bode_magnitude",
    "plot_bode_phase",
    "plot_difference",
    "plot_fit",
    "plot_histogram",
    "plot_overlay",
    "plot_parameter_trials",
    "plot_recording",
    "plot_residual_correlation",
    "plot_residuals",
]

#: The report's palette: measured data, model, comparison curves, accents.
COLORS: Mapping[str, str] = {
    "measured": "#8d99ae",
    "model": "#1f5fa8",
    "second": "#e8590c",
    "third": "#2b8a3e",
    "fourth": "#862e9c",
    "input": "#c92a2a",
    "grid": "#e3e7ee",
    "ink": "#1d2430",
    "truth": "#2b8a3e",
}
_CYCLE = (COLORS["model"], COLORS["second"], COLORS["third"], COLORS["fourth"], "#495057", "#f08c00")
_DASHES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1)))


@dataclass(frozen=True, kw_only=True, slots=True)
class Canvas:
    """A new figure and its axes (row-major), from :func:`new_figure`.

    Examples
    --------
    >>> c = new_figure(nrows=2, sharex=True)
    >>> len(c.axes), c.figure.get_size_inches().tolist()
    (2, [9.0, 6.4])
    """

    figure: Figure
    axes: tuple[Axes, ...]


def _matplotlib() -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure as MplFigure
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise missing_dependency("matplotlib", "plot") from None
    return MplFigure, FigureCanvasAgg


def new_figure(*, nrows: int = 1, ncols: int = 1, width: float = 9.0, height: float | None = None,
               sharex: bool = False, height_ratios: Sequence[float] | None = None) -> Canvas:
    """Make a figure on the Agg canvas with a grid of axes.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    width, height : float
        Size in inches; ``height`` defaults to 3.2 in per row (2.6 in from the third row).
    sharex : bool
        Share the time (or frequency) axis between rows.
    height_ratios : sequence of float, optional
        Relative row heights.

    Examples
    --------
    >>> canvas = new_figure(nrows=1, ncols=2, width=8.0, height=3.0)
    >>> len(canvas.axes), canvas.figure.get_size_inches().tolist()
    (2, [8.0, 3.0])
    """
    mpl_figure, canvas_cls = _matplotlib()
    if height is None:
        height = 3.2 * nrows if nrows <= 2 else 2.6 * nrows
    fig = mpl_figure(figsize=(width, height), layout="constrained")
    canvas_cls(fig)
    grid = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False,
                        gridspec_kw={"height_ratios": list(height_ratios)} if height_ratios else None)
    axes = tuple(ax for row in grid for ax in row)
    for ax in axes:
        _style(ax)
    return Canvas(figure=fig, axes=axes)


def figure_png(fig: Figure, *, dpi: int = 110) -> bytes:
    """Render a figure to PNG bytes (Agg), white background.

    Examples
    --------
    >>> canvas = new_figure()
    >>> _ = canvas.axes[0].plot([0, 1], [0, 1])
    >>> figure_png(canvas.figure, dpi=50)[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return buf.getvalue()


def _style(ax: Axes) -> None:
    ax.grid(True, color=COLORS["grid"], linewidth=0.8)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    for side in ("left", "bottom"):
        ax.spines[side].set_color("#9aa3b2")
    ax.tick_params(colors="#3d4657", labelsize=9)
    ax.title.set_fontsize(11)
    ax.xaxis.label.set_fontsize(10)
    ax.yaxis.label.set_fontsize(10)


def _legend(ax: Axes, loc: Any = "best") -> None:
    ax.legend(loc=loc, fontsize=8.5, frameon=True, framealpha=0.9, edgecolor="#d9dee7")


def _same_length(t: NDArray[np.float64], name: str, y: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(y, dtype=float)
    if arr.shape != t.shape:
        raise DataError(f"{name} has shape {arr.shape} but t has {t.shape}")
    return arr


def plot_recording(recording: Recording, *, ax: Axes, input_label: str | None = None,
                   output_label: str | None = None, names: SignalNames | None = None) -> Axes:
    """The pilot's input and output against time (for the paper's protocol, its Fig. 6).

    The input is drawn on ``ax``'s left axis, the output on a twin right axis, each labelled
    with the recording's own signal names and units (:class:`~pilotmodel.report.names.SignalNames`).
    For the paper's drop test (the input is the altitude deviation) the ``altitude_dev_ft``
    channel is drawn, in ft.

    Parameters
    ----------
    recording : Recording
    ax : Axes
    input_label, output_label : str, optional
        Axis labels; default from the signals' names and units.
    names : SignalNames, optional
        The signals' names (default: :meth:`SignalNames.of` the recording).

    Returns
    -------
    Axes
        ``ax``.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.signals import Recording
    >>> t = np.arange(0.0, 20.0, 0.05)
    >>> rec = Recording(t=t, u=np.sin(t), y=np.cos(t), input_unit="deg")
    >>> ax = plot_recording(rec, ax=new_figure().axes[0], names=SignalNames(input="e", output="u",
    ...                                                                       input_unit="deg"))
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('time (s)', 'input: e (deg)')
    """
    sig = names if names is not None else SignalNames.of(recording)
    t = recording.t
    if sig.paper_protocol and "altitude_dev_ft" in recording.channels:
        u = np.asarray(recording.channels["altitude_dev_ft"])
        ulab = input_label or f"{sig.input} (ft)"
    else:
        u = recording.u
        ulab = input_label or _role("input", sig.input, sig.input_label)
    ylab = output_label or _role("output", sig.output, sig.output_label)
    ax.plot(t, u, color=COLORS["input"], linewidth=1.6, label=ulab)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ulab, color=COLORS["input"])
    right = ax.twinx()
    right.plot(t, recording.y, color=COLORS["model"], linewidth=1.1, label=ylab)
    right.set_ylabel(ylab, color=COLORS["model"])
    right.spines["top"].set_visible(False)
    right.tick_params(labelsize=9, colors="#3d4657")
    _align_zero(ax, right)
    lines = ax.get_lines() + right.get_lines()
    ax.legend(lines, [str(ln.get_label()) for ln in lines], loc="best", fontsize=8.5, framealpha=0.9)
    ax.set_xlim(t[0], t[-1])
    return ax


def _role(role: str, name: str, label: str) -> str:
    """``input: e (deg)``; a signal called by its role alone is not named twice (``input (deg)``)."""
    return label if name == role else f"{role}: {label}"


def _align_zero(left: Axes, right: Axes) -> None:
    """Scale two y axes so that both zeros sit at the same height."""
    lo1, hi1 = left.get_ylim()
    lo2, hi2 = right.get_ylim()
    if not (lo1 < 0 < hi1 or lo2 < 0 < hi2):
        return
    f1 = -lo1 / (hi1 - lo1) if hi1 > lo1 else 0.5
    f2 = -lo2 / (hi2 - lo2) if hi2 > lo2 else 0.5
    f = min(max(max(f1, f2), 0.05), 0.95)
    for ax, lo, hi in ((left, lo1, hi1), (right, lo2, hi2)):
        span = max(-lo / f if f > 0 else 0.0, hi / (1.0 - f) if f < 1 else 0.0)
        ax.set_ylim(-f * span, (1.0 - f) * span)


def plot_fit(t: ArrayLike, measured: ArrayLike, model: ArrayLike, *, ax: Axes,
             measured_label: str = "measured output", model_label: str = "fitted model",
             ylabel: str = "output", skip: int = 0) -> Axes:
    """The measured output against the fitted model's response on the same input.

    ``skip``: the first samples were not fitted (a window of a running experiment): the model is
    drawn from there on and the start is shaded.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> ax = plot_fit(t, np.sin(t), 0.98 * np.sin(t), ax=new_figure().axes[0])
    >>> len(ax.lines)
    2
    """
    tt = np.asarray(t, dtype=float)
    ax.plot(tt, _same_length(tt, "measured", measured), color=COLORS["measured"], linewidth=0.9,
            label=measured_label)
    k = _skip(tt, skip, ax)
    ax.plot(tt[k:], _same_length(tt, "model", model)[k:], color=COLORS["model"], linewidth=1.8,
            label=model_label)
    ax.set_ylabel(ylabel)
    ax.set_xlim(tt[0], tt[-1])
    _legend(ax)
    return ax


def _skip(tt: NDArray[np.float64], skip: int, ax: Axes) -> int:
    """Shade the first ``skip`` samples (not fitted) and return where the fitted part starts."""
    k = int(min(max(skip, 0), tt.size - 1))
    if k:
        ax.axvspan(tt[0], tt[k], color="#adb5bd", alpha=0.25, linewidth=0, label="not fitted (window start)")
    return k


def plot_residuals(t: ArrayLike, residuals: ArrayLike, *, ax: Axes, label: str = "residual",
                   skip: int = 0) -> Axes:
    """Residuals (measured − model) against time, with a ±2σ band (``skip``: as in :func:`plot_fit`).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> ax = plot_residuals(t, 0.01 * np.cos(t), ax=new_figure().axes[0])
    >>> ax.lines[0].get_ydata().size
    101
    """
    tt = np.asarray(t, dtype=float)
    r = _same_length(tt, "residuals", residuals)
    k = _skip(tt, skip, ax)
    s = float(np.std(r[k:]))
    ax.fill_between(tt, -2 * s, 2 * s, color=COLORS["model"], alpha=0.08, linewidth=0, label="±2σ")
    ax.plot(tt[k:], r[k:], color=COLORS["second"], linewidth=0.7, label=label)
    ax.axhline(0.0, color="#495057", linewidth=0.8)
    ax.set_ylabel(label)
    ax.set_xlabel("time (s)")
    ax.set_xlim(tt[0], tt[-1])
    _legend(ax, "upper right")
    return ax


def _xcorr(a: NDArray[np.float64], b: NDArray[np.float64], lags: NDArray[np.int64]) -> NDArray[np.float64]:
    """Normalised cross-correlation sum(a[k] b[k+lag]) / (N std(a) std(b)) at the given lags."""
    a = a - a.mean()
    b = b - b.mean()
    n = a.size
    scale = n * float(np.std(a)) * float(np.std(b))
    if scale == 0:
        return np.zeros(lags.size)
    out = np.empty(lags.size)
    for i, lag in enumerate(lags):
        out[i] = float(a[: n - lag] @ b[lag:]) / scale if lag >= 0 else float(a[-lag:] @ b[: n + lag]) / scale
    return out


def plot_residual_correlation(residuals: ArrayLike, u: ArrayLike, dt: float, *, ax: Axes,
                              max_lag_s: float = 5.0) -> Axes:
    """Residual analysis as in system identification: the residuals' autocorrelation and their
    cross-correlation with the input, against lag (s), with the ±1.96/√N band of white noise.

    A good model leaves residuals uncorrelated with past inputs (cross-correlation inside the band
    for positive lags); autocorrelation outside the band shows coloured noise (remnant).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> ax = plot_residual_correlation(rng.standard_normal(500), rng.standard_normal(500), 0.02,
    ...                                ax=new_figure().axes[0], max_lag_s=1.0)
    >>> ax.get_xlabel()
    'lag (s)'
    """
    r = np.asarray(residuals, dtype=float).ravel()
    x = np.asarray(u, dtype=float).ravel()
    if r.shape != x.shape or r.size < 10:
        raise DataError(f"residuals and input must have the same length >= 10, got {r.size} and {x.size}")
    n_lag = int(min(max_lag_s / dt, r.size // 4))
    lags = np.arange(1, n_lag + 1)  # lag 0 of the autocorrelation is 1 by definition: not drawn
    xlags = np.arange(-n_lag, n_lag + 1)
    band = 1.96 / np.sqrt(r.size)
    auto = _xcorr(r, r, lags)
    cross = _xcorr(x, r, xlags)
    ax.axhspan(-band, band, color=COLORS["model"], alpha=0.1, linewidth=0, label="±1.96/√N (white)")
    ax.plot(lags * dt, auto, color=COLORS["second"], linewidth=1.4, label="residual autocorrelation")
    ax.plot(xlags * dt, cross, color=COLORS["model"], linewidth=1.4,
            label="input → residual cross-correlation")
    top = 1.25 * max(4.0 * band, float(np.max(np.abs(auto), initial=0.0)), float(np.max(np.abs(cross))))
    ax.set_ylim(-min(top, 1.05), min(top, 1.05))
    ax.axhline(0.0, color="#495057", linewidth=0.8)
    ax.axvline(0.0, color="#495057", linewidth=0.6, linestyle=":")
    ax.set_xlabel("lag (s)")
    ax.set_ylabel("correlation")
    ax.set_xlim(-n_lag * dt, n_lag * dt)
    _legend(ax, "upper right")
    return ax


def plot_overlay(t: ArrayLike, series: Mapping[str, ArrayLike], *, ax: Axes, ylabel: str = "",
                 xlabel: str = "time (s)") -> Axes:
    """Several responses on one time axis (e.g. ideal TF vs state space, SPICE vs model).

    Curves get the report's colours and different dash patterns with
    decreasing widths, so that two identical responses both stay visible.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 5.0, 51)
    >>> ax = plot_overlay(t, {"exact": np.exp(-t), "circuit": np.exp(-1.01 * t)}, ax=new_figure().axes[0])
    >>> [line.get_label() for line in ax.lines]
    ['exact', 'circuit']
    """
    tt = np.asarray(t, dtype=float)
    n = len(series)
    for i, (label, y) in enumerate(series.items()):
        ax.plot(tt, _same_length(tt, label, y), color=_CYCLE[i % len(_CYCLE)],
                linestyle=_DASHES[i % len(_DASHES)], linewidth=2.6 - 1.4 * i / max(n - 1, 1), label=label)
    ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.set_xlim(tt[0], tt[-1])
    _legend(ax)
    return ax


def plot_difference(t: ArrayLike, difference: ArrayLike, *, ax: Axes, label: str = "difference",
                    ylabel: str = "difference") -> Axes:
    """A difference signal against time (e.g. state space − ideal).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 5.0, 51)
    >>> ax = plot_difference(t, 1e-3 * np.sin(t), ax=new_figure().axes[0], label="circuit − model")
    >>> ax.lines[0].get_label()
    'circuit − model'
    """
    tt = np.asarray(t, dtype=float)
    d = _same_length(tt, label, difference)
    ax.plot(tt, d, color=COLORS["second"], linewidth=1.0, label=label)
    ax.axhline(0.0, color="#495057", linewidth=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(tt[0], tt[-1])
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    _legend(ax, "upper right")
    return ax


def bode_omega(model: TransferModel, n: int = 500) -> NDArray[np.float64]:
    """A frequency grid (rad/s) two decades around the model's poles and zero.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> w = bode_omega(p, n=200)
    >>> w.size, bool(w[0] < 1 / p.T1 < 1 / p.T2 < w[-1])
    (200, True)
    """
    num = np.trim_zeros(np.asarray(model.num, float), "f")
    den = np.trim_zeros(np.asarray(model.den, float), "f")
    marks = [abs(p) for p in np.roots(den) if abs(p) > 0]
    marks += [abs(z) for z in (np.roots(num) if num.size > 1 else ()) if abs(z) > 0]
    if model.tau > 0:
        marks.append(1.0 / model.tau)
    lo = min(marks) if marks else 1.0
    hi = max(marks) if marks else 1.0
    return np.logspace(np.log10(lo) - 1.5, np.log10(hi) + 1.0, n)


def plot_bode_magnitude(model: TransferModel, *, ax: Axes, omega: ArrayLike | None = None) -> Axes:
    """|F(jω)| in dB; a Padé all-pass has magnitude 1, so one curve stands for all.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> ax = plot_bode_magnitude(p, ax=new_figure().axes[0])
    >>> ax.get_ylabel(), ax.get_xscale()
    ('magnitude (dB)', 'log')
    """
    w = bode_omega(model) if omega is None else np.asarray(omega, dtype=float)
    mag = 20.0 * np.log10(np.abs(freqresp(model.num, model.den, 0.0, w)))
    ax.semilogx(w, mag, color=COLORS["model"], linewidth=2.0, label="|F(jω)| (delay and Padé: |·| = 1)")
    ax.set_ylabel("magnitude (dB)")
    ax.set_xlim(w[0], w[-1])
    _legend(ax, "lower left")
    return ax


def plot_bode_phase(model: TransferModel, *, ax: Axes, orders: Sequence[int] = (1, 2, 4),
                    omega: ArrayLike | None = None, floor_deg: float = -720.0) -> Axes:
    """Phase of F(jω) with the exact delay, without it, and with Padé approximants of the delay.

    The axis stops at ``floor_deg`` (the exact delay's phase falls without bound).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> ax = plot_bode_phase(p, ax=new_figure().axes[0], orders=(2, 4))
    >>> len(ax.lines)            # no delay, exact delay, and one line per Padé order
    4
    """
    w = bode_omega(model) if omega is None else np.asarray(omega, dtype=float)
    rational = freqresp(model.num, model.den, 0.0, w)
    tau = float(model.tau)
    exact = rational * np.exp(-1j * w * tau)
    ax.semilogx(w, np.degrees(np.unwrap(np.angle(rational))), color="#495057", linewidth=1.2,
                linestyle=":", label="no delay")
    ax.semilogx(w, np.degrees(np.unwrap(np.angle(exact))), color=COLORS["model"], linewidth=2.6,
                label=f"exact delay e^(−{tau:.3g}s)")
    for i, n in enumerate(orders):
        num, den = pade(tau, int(n))
        s = 1j * w
        approx = rational * np.polyval(num, s) / np.polyval(den, s)
        ax.semilogx(w, np.degrees(np.unwrap(np.angle(approx))), color=_CYCLE[(i + 1) % len(_CYCLE)],
                    linestyle=_DASHES[(i + 1) % len(_DASHES)], linewidth=1.4, label=f"Padé [{n}/{n}]")
    ax.set_ylim(bottom=floor_deg, top=max(ax.get_ylim()[1], 30.0))
    ax.set_ylabel("phase (deg)")
    ax.set_xlabel("ω (rad/s)")
    ax.set_xlim(w[0], w[-1])
    _legend(ax, "lower left")
    return ax


def plot_histogram(values: ArrayLike, *, ax: Axes, xlabel: str, limit: float | None = None,
                   bins: int = 30, label: str = "runs") -> Axes:
    """A histogram of values (e.g. the Monte Carlo error), with an optional limit line.

    Examples
    --------
    >>> import numpy as np
    >>> errors = np.random.default_rng(0).uniform(0.0, 0.03, 200)
    >>> ax = plot_histogram(errors, ax=new_figure().axes[0], xlabel="NRMSE", limit=0.02)
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('NRMSE', 'count')
    """
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise DataError("histogram: no finite values to plot")
    ax.hist(v, bins=min(bins, max(5, v.size // 4)), color=COLORS["model"], alpha=0.85,
            edgecolor="white", label=f"{label} (n = {v.size})")
    if limit is not None:
        ax.axvline(limit, color=COLORS["second"], linewidth=2.0, linestyle="--", label=f"limit {limit:.3g}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    _legend(ax, "upper right")
    return ax


def plot_parameter_trials(values: ArrayLike, *, ax: Axes, name: str, low: ArrayLike | None = None,
                          high: ArrayLike | None = None, truth: float | None = None,
                          labels: Sequence[str] | None = None, unit: str = "",
                          pooled: float | None = None) -> Axes:
    """One parameter across trials with its 95 % intervals (learning or fatigue).

    Parameters
    ----------
    values : array_like
        The estimate of each trial.
    low, high : array_like, optional
        The interval of each trial.
    truth : float, optional
        A known true value (simulated pilots), drawn as a line.
    pooled : float, optional
        The joint estimate over all trials, drawn as a dashed line.
    labels : sequence of str, optional
        Tick labels (trial names).

    Examples
    --------
    >>> ax = plot_parameter_trials([0.62, 0.58, 0.55], ax=new_figure().axes[0], name="tau",
    ...                            low=[0.6, 0.56, 0.53], high=[0.64, 0.6, 0.57], truth=0.6, unit="s")
    >>> "truth" in [line.get_label() for line in ax.lines]
    True
    """
    v = np.asarray(values, dtype=float)
    x = np.arange(1, v.size + 1)
    if low is not None and high is not None:
        lo = np.asarray(low, dtype=float)
        hi = np.asarray(high, dtype=float)
        yerr = np.vstack([np.maximum(v - lo, 0.0), np.maximum(hi - v, 0.0)])
        ax.errorbar(x, v, yerr=yerr, fmt="o", color=COLORS["model"], ecolor=COLORS["model"], elinewidth=1.4,
                    capsize=4, markersize=6, label="trial, 95 % CI")
    else:
        ax.plot(x, v, "o", color=COLORS["model"], markersize=6, label="trial")
    if v.size > 1:
        ax.plot(x, v, color=COLORS["model"], linewidth=0.8, alpha=0.5)
    if pooled is not None:
        ax.axhline(pooled, color=COLORS["fourth"], linestyle="--", linewidth=1.2, label="joint fit")
    if truth is not None:
        ax.axhline(truth, color=COLORS["truth"], linewidth=1.6, label="truth")
    ax.set_xticks(x)
    if labels is not None:
        ax.set_xticklabels(list(labels), rotation=0, fontsize=8)
    ax.set_xlim(0.5, v.size + 0.5)
    ax.set_title(f"{name}" + (f" ({unit})" if unit else ""))
    return ax
