"""Trial preparation for the altitude-step protocol: onset, window, offsets.

The paper's test (section III): the instructor drops the aircraft by 100 ft and the
pilot returns it with the elevator.  :func:`prepare_step_trial` finds the onset of that
step in the input, cuts the trial window around it, removes the pre-step levels of
input and output (trims), and refuses a recording that holds no step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from .._validate import as_float, check_nonnegative
from ..errors import DataError
from ..signals import Recording

__all__ = ["StepOnset", "find_step_onset", "prepare_step_trial"]

#: A step must exceed this many robust noise standard deviations of the input to count.
STEP_SNR = 10.0
#: A step reaches half its size within this many seconds of its onset (an altitude drop is
#: instantaneous; a tracking signal's swings are slower and are not steps).
STEP_MAX_RISE_S = 0.5


@dataclass(frozen=True, kw_only=True, slots=True)
class StepOnset:
    """Where a step starts in a signal.

    Attributes
    ----------
    index : int
        First sample of the step (the last pre-step sample is ``index - 1``).
    time : float
        Its time, s.
    level : float
        Pre-step level (median of the samples before the onset).
    size : float
        Signed size: the largest deviation from ``level`` (in the signal's unit).
    noise : float
        Robust noise standard deviation of the signal (from its sample-to-sample changes).
    """

    index: int
    time: float
    level: float
    size: float
    noise: float


def _robust_noise(u: NDArray[np.float64]) -> float:
    d = np.diff(u)
    if d.size == 0:
        return 0.0
    # median |sample-to-sample change| of white noise of sd s is 0.6745 sqrt(2) s; a step or a slow
    # trend barely moves the median
    return float(np.median(np.abs(d))) / (0.6744897501960817 * math.sqrt(2.0))


def find_step_onset(t: NDArray[np.float64], u: NDArray[np.float64], *,
                    min_step: float | None = None, lead: float = 1.0) -> StepOnset | None:
    """Find the first step of ``u`` (None when there is none).

    The pre-step level is the median of the first ``lead`` seconds (at least 3 samples);
    a step is a deviation from it larger than ``min_step`` (when given) and than
    :data:`STEP_SNR` robust noise standard deviations.  The onset is the first sample of
    the run of samples that leaves the level by more than 3 noise deviations (and 2 % of
    the step) and reaches half the largest deviation.  The signal must have held its level
    before the onset (90 % of the ``lead`` within that band) and reach half the step within
    :data:`STEP_MAX_RISE_S` s: a sine or a multisine is not a step.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 10, 0.1)
    >>> s = find_step_onset(t, np.where(t >= 3.0, -100.0, 0.0))
    >>> s.index, round(s.time, 6), s.size
    (30, 3.0, -100.0)
    >>> find_step_onset(t, np.zeros_like(t)) is None
    True
    """
    n = u.size
    if n < 4:
        return None
    dt = float((t[-1] - t[0]) / (n - 1))
    k = int(min(max(3, round(lead / dt)), max(3, n // 4)))
    level = float(np.median(u[:k]))
    dev = u - level
    i_peak = int(np.argmax(np.abs(dev)))
    peak = float(dev[i_peak])
    noise = _robust_noise(u)
    need = max(STEP_SNR * noise, 0.0 if min_step is None else float(min_step))
    if abs(peak) <= need or peak == 0.0:
        return None
    half = int(np.flatnonzero(np.abs(dev) >= 0.5 * abs(peak))[0])
    quiet = max(3.0 * noise, 0.02 * abs(peak))
    i = half
    while i > 0 and abs(dev[i - 1]) > quiet:
        i -= 1
    if i == 0:
        return None  # the signal never sits at a level before its excursion: no step onset
    # A step leaves a level the signal held (most of the lead before the onset within the quiet
    # band) and reaches half its size quickly; a tracking signal (a multisine, a sine, a ramp)
    # does neither, so it is not taken for a step.
    if i < 3 or ((half - i) * dt > STEP_MAX_RISE_S and half - i > 3):
        return None
    lead_dev = np.abs(dev[max(0, i - k):i])
    if np.count_nonzero(lead_dev <= quiet) < 0.9 * lead_dev.size:
        return None
    pre = u[:i]
    level = float(np.median(pre[-min(pre.size, k):]))
    return StepOnset(index=i, time=float(t[i]), level=level, size=peak, noise=noise)


def prepare_step_trial(recording: Recording, *, pre: float = 1.0, duration: float | None = None,
                       min_step: float | None = None, remove_offsets: bool = True) -> Recording:
    """Cut one altitude-step trial out of a recording.

    Parameters
    ----------
    recording : Recording
        Input ``u``: the altitude deviation (or altitude); output ``y``: the yoke.
    pre : float
        Seconds kept before the step onset (>= 0; clipped at the recording's start).
    duration : float, optional
        Seconds kept after the onset (default: to the end).
    min_step : float, optional
        Smallest step size to accept, in the input's unit (e.g. 20 for 20 ft).
    remove_offsets : bool
        Subtract the pre-step levels of input and output (medians before the onset).

    Returns
    -------
    Recording
        The window, offsets removed; ``provenance.notes`` say where the step was, which window
        was kept and which offsets were removed.

    Raises
    ------
    DataError
        When the input holds no step (the step protocol cannot be applied).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.signals import Recording
    >>> t = np.arange(0, 20, 0.05)
    >>> u = 3000.0 + np.where(t >= 5.0, -100.0, 0.0)
    >>> rec = Recording(t=t, u=u, y=0.1 + np.where(t >= 5.6, 0.4, 0.0))
    >>> trial = prepare_step_trial(rec, pre=1.0)
    >>> round(float(trial.t[0]), 6), float(trial.u[0]), float(trial.u[-1]), round(float(trial.y[-1]), 9)
    (4.0, 0.0, -100.0, 0.4)
    """
    pre = check_nonnegative("pre", pre)
    if duration is not None:
        duration = as_float("duration", duration)
        if duration <= 0:
            raise DataError(f"duration must be > 0 s, got {duration!r}")
    where = recording.provenance.file or "recording"
    onset = find_step_onset(recording.t, recording.u, min_step=min_step)
    if onset is None:
        dev = recording.u - np.median(recording.u[: max(3, recording.n_samples // 20)])
        raise DataError(
            f"{where}: no step found in the input (largest deviation {np.max(np.abs(dev)):.4g} "
            f"{recording.input_unit or 'units'}, noise {_robust_noise(recording.u):.3g}"
            + (f", min_step {min_step}" if min_step is not None else "")
            + "): the step protocol needs an altitude step with a quiet level before it"
        )
    t0 = onset.time - pre
    t1 = recording.t[-1] if duration is None else onset.time + duration
    win = recording.window(t0 - 1e-9 * recording.dt, t1 + 1e-9 * recording.dt)
    notes = list(recording.provenance.notes)
    unit = f" {recording.input_unit}" if recording.input_unit else ""
    notes.append(f"step onset at t = {onset.time:.6g} s (size {onset.size:.6g}{unit}); "
                 f"window [{win.t[0]:.6g}, {win.t[-1]:.6g}] s")
    u, y = win.u, win.y
    if remove_offsets:
        before = recording.t < onset.time
        u_off = onset.level
        y_off = float(np.median(recording.y[before][-max(3, round(pre / recording.dt)):]))
        u, y = u - u_off, y - y_off
        notes.append(f"pre-step offsets removed: input {u_off:.6g}, output {y_off:.6g}")
    prov = replace(recording.provenance, notes=tuple(notes))
    return win.replace(u=u, y=y, provenance=prov)
