"""Verification: the circuit in ngspice against the exact model and the rational-delay model.

The transient is resampled by ngspice (``linearize``) onto a uniform grid that
contains every input sample, so the references are exact for the same
piecewise-linear input: the exact model (true delay) and the model with the chosen
rational delay, both from :mod:`pilotmodel.circuits.references` (the one simulator,
:mod:`pilotmodel.simulation`), from the steady state of the first input sample
(ngspice's operating point).  Errors are NRMSE: RMS of the
difference divided by the range (max - min) of the reference output.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import frozen_array
from ..errors import ExternalToolError, ParameterError
from ..model import freqresp
from .design import Design
from .ngspice import SpiceRun, SpiceRunner
from .opamps import OpAmpModel
from .references import exact_output, rational_output
from .spice import Deck, TranSettings, design_deck

__all__ = [
    "SPICE_MAX_STEP",
    "AcComparison",
    "SpiceVerification",
    "model_outputs",
    "nrmse",
    "parse_wrdata",
    "spice_grid",
    "tran_settings",
    "verify_spice",
]

#: Largest step of the ngspice output grid (and of its integration) in the verification, s.
SPICE_MAX_STEP = 2e-3


def nrmse(y: ArrayLike, ref: ArrayLike) -> float:
    """RMS of ``y - ref`` divided by the range of ``ref`` (a fraction; inf for a flat ``ref``).

    Examples
    --------
    >>> round(nrmse([0.0, 1.0, 2.1], [0.0, 1.0, 2.0]), 6)  # 0.1/sqrt(3) of a range of 2
    0.028868
    """
    a, b = np.asarray(y, float), np.asarray(ref, float)
    rng = float(np.ptp(b))
    return float(np.sqrt(np.mean((a - b) ** 2)) / rng) if rng > 0 else math.inf


def parse_wrdata(text: str, *, what: str) -> NDArray[np.float64]:
    """The numeric table of a ``wrdata`` file (header line of vector names skipped).

    Examples
    --------
    >>> parse_wrdata("time v(out)\\n0 0\\n0.5 0.25\\n1 1\\n", what="tran.txt").tolist()
    [[0.0, 0.0], [0.5, 0.25], [1.0, 1.0]]
    """
    try:
        arr = np.loadtxt(io.StringIO(text), skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ExternalToolError(f"ngspice output {what} is not a numeric table: {exc}") from None
    if arr.shape[0] < 2:
        raise ExternalToolError(f"ngspice output {what} has {arr.shape[0]} rows, expected many")
    return arr


def spice_grid(t: ArrayLike, *, max_step: float = SPICE_MAX_STEP) -> tuple[float, int]:
    """Output step for ngspice and the number of sub-steps per input sample.

    The step divides the input's sampling step, so every PWL corner is a grid point.

    Examples
    --------
    >>> import numpy as np
    >>> spice_grid(np.arange(0.0, 1.0, 0.01), max_step=0.004)   # 3 steps per input sample
    (0.0033333333333333335, 3)
    """
    tt = np.asarray(t, float)
    dt = float(tt[1] - tt[0])
    m = max(1, math.ceil(dt / max_step - 1e-9))
    return dt / m, m


@dataclass(frozen=True, kw_only=True, slots=True)
class AcComparison:
    """AC sweep of the circuit against the model's frequency response.

    ``h_*`` are complex; ``max_rel_dev_*`` are max |h_spice - h_ref| / max |h_ref|;
    ``max_gain_error_db`` and ``max_phase_error_deg`` against the rational model;
    ``dc_group_delay_*`` (s) from the phase slope at the lowest frequencies of the sweep, for
    the circuit, the rational-delay model and the exact model (F's own group delay plus tau);
    ``phase_vs_exact_deg`` is the circuit's phase minus the exact model's at 1, 2, 5 rad/s.
    Made by :func:`verify_spice` (with ``ac=True``), whose example shows the transient.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, realize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> rz = realize(p, SynthesisSpec(delay_order=2))               # runs ngspice
    >>> ac = rz.checks.spice.ac
    >>> isinstance(ac, AcComparison), ac.max_gain_error_db < 0.5
    (True, True)
    """

    f_hz: NDArray[np.float64]
    h_spice: NDArray[np.complex128]
    h_rational: NDArray[np.complex128]
    h_exact: NDArray[np.complex128]
    max_rel_dev_vs_rational: float
    max_gain_error_db: float
    max_phase_error_deg: float
    dc_group_delay_spice: float = math.nan
    dc_group_delay_rational: float = math.nan
    dc_group_delay_exact: float = math.nan
    phase_vs_exact_deg: tuple[tuple[float, float], ...] = ()

    def to_dict(self) -> dict[str, object]:
        """Summary figures."""
        return {
            "dc_group_delay_spice": self.dc_group_delay_spice,
            "dc_group_delay_rational": self.dc_group_delay_rational,
            "dc_group_delay_exact": self.dc_group_delay_exact,
            "phase_vs_exact_deg": {f"{w:g}": e for w, e in self.phase_vs_exact_deg},
            "max_rel_dev_vs_rational": self.max_rel_dev_vs_rational,
            "max_gain_error_db": self.max_gain_error_db,
            "max_phase_error_deg": self.max_phase_error_deg,
            "f_min_hz": float(self.f_hz[0]),
            "f_max_hz": float(self.f_hz[-1]),
            "n_points": int(self.f_hz.size),
        }


@dataclass(frozen=True, kw_only=True, slots=True)
class SpiceVerification:
    """The ngspice transient beside the exact and the rational-delay model, and the AC sweep.

    Attributes
    ----------
    t, u : ndarray
        Uniform output grid (s, from 0) and the input on it.
    y_spice, y_rational, y_exact : ndarray
        Circuit output, F(s) P(s) model, exact F(s) e^(-s tau) model.
    nrmse_vs_rational, nrmse_vs_exact : float
        Fractions of the reference output's range.
    max_abs_vs_rational, max_abs_vs_exact : float
        Output units.
    ac : AcComparison or None
    deck : Deck
    log : str
    elapsed : float
        ngspice wall time, s.
    opamp_peaks : tuple of (str, float)
        (node, max |v|) of each op-amp output ngspice wrote (a deck built with
        ``probe_opamps=True``; the output node always): the levels measured on the input.

    Made by :func:`verify_spice` (example there); :meth:`to_dict` is the ``spice`` block of
    summary.json.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, realize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> rz = realize(p, SynthesisSpec(delay_order=2))               # runs ngspice
    >>> v = rz.checks.spice
    >>> isinstance(v, SpiceVerification), v.y_spice.shape == v.y_exact.shape == v.t.shape
    (True, True)
    >>> v.nrmse_vs_rational < 0.005, v.nrmse_vs_exact < 0.1      # the Padé delay costs the most
    (True, True)
    """

    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y_spice: NDArray[np.float64]
    y_rational: NDArray[np.float64]
    y_exact: NDArray[np.float64]
    nrmse_vs_rational: float
    nrmse_vs_exact: float
    max_abs_vs_rational: float
    max_abs_vs_exact: float
    ac: AcComparison | None
    deck: Deck
    log: str
    elapsed: float
    opamp_peaks: tuple[tuple[str, float], ...] = ()

    def to_dict(self) -> dict[str, object]:
        """Summary figures (the ``spice`` block of summary.json)."""
        out: dict[str, object] = {
            "nrmse_vs_rational": self.nrmse_vs_rational,
            "nrmse_vs_exact": self.nrmse_vs_exact,
            "max_abs_vs_rational": self.max_abs_vs_rational,
            "max_abs_vs_exact": self.max_abs_vs_exact,
            "output_range": float(np.ptp(self.y_exact)),
            "n_points": int(self.t.size),
            "t_step": float(self.t[1] - self.t[0]),
            "t_stop": float(self.t[-1]),
            "ngspice_seconds": self.elapsed,
            "delay_gap_nrmse": nrmse(self.y_rational, self.y_exact),
            "opamp_peaks_v": dict(self.opamp_peaks),
        }
        if self.ac is not None:
            out["ac"] = self.ac.to_dict()
        return out


def tran_settings(t: NDArray[np.float64], *, max_step: float = SPICE_MAX_STEP) -> TranSettings:
    """Transient settings covering ``t`` on a grid that contains every input sample.

    Examples
    --------
    >>> import numpy as np
    >>> tr = tran_settings(np.arange(0.0, 2.0 + 1e-9, 0.01), max_step=0.01)
    >>> tr.tstep, tr.tstop
    (0.01, 2.0)
    """
    h, _ = spice_grid(t, max_step=max_step)
    return TranSettings(tstep=h, tstop=float(t[-1] - t[0]))


def verify_spice(
    design: Design,
    t: ArrayLike,
    u: ArrayLike,
    *,
    runner: SpiceRunner,
    opamp: OpAmpModel,
    ac: bool = True,
    max_step: float = SPICE_MAX_STEP,
    title: str = "pilotmodel ARC realization",
    deck: Deck | None = None,
) -> SpiceVerification:
    """Run the design in SPICE on the input ``u(t)`` and compare with the models.

    Parameters
    ----------
    design : Design
    t, u : array_like
        Uniform input samples (s; any start, shifted to 0).
    runner : SpiceRunner
        :class:`~pilotmodel.circuits.ngspice.NgspiceRunner` or a fake.
    opamp : OpAmpModel
        The op-amp part and its model in the deck.
    ac : bool
        Also run and compare the AC sweep (0.001 .. 100 Hz).
    max_step : float
        Largest output/integration step, s.
    deck : Deck, optional
        A deck already built for the same input (else built here).

    Returns
    -------
    SpiceVerification

    Examples
    --------
    A fake runner answering as a perfect circuit (the model with the same rational delay):

    >>> import numpy as np
    >>> from pilotmodel.circuits import FakeSpiceRunner, OpAmpModel, SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> def perfect(deck):
    ...     g = deck.spec.grid()
    ...     y = model_outputs(d, g, np.interp(g, deck.spec.t, deck.spec.u))["rational"]
    ...     return {"tran.txt": "time in out\\n" + "\\n".join(f"{a} 0 {b}" for a, b in zip(g, y))}
    >>> t = np.arange(0.0, 6.0, 0.01)
    >>> v = verify_spice(d, t, (t >= 0.3).astype(float), runner=FakeSpiceRunner(respond=perfect),
    ...                  opamp=OpAmpModel.named("TL072"), ac=False)
    >>> v.nrmse_vs_rational < 1e-9, 0.01 < v.nrmse_vs_exact < 0.1
    (True, True)
    """
    tt = frozen_array("t", t)
    uu = frozen_array("u", u)
    if tt.shape != uu.shape or tt.size < 2:
        raise ParameterError(f"t and u must be 1-D of the same length >= 2, got {tt.shape} and {uu.shape}")
    tran = tran_settings(tt, max_step=max_step)
    if deck is None:
        deck = design_deck(
            design,
            opamp=opamp,
            t=tt,
            u=uu,
            tran=tran,
            ac=(1e-3, 100.0) if ac else None,
            title=title,
        )
    run: SpiceRun = runner.run(deck)
    text = run.outputs["tran.txt"]
    tab = parse_wrdata(text, what="tran.txt")
    ts, ys = tab[:, 0], tab[:, 2]
    names = text.split("\n", 1)[0].split()
    peaks = [("out", float(np.max(np.abs(ys))))]
    if len(names) == tab.shape[1]:  # v(xdut.<node>) columns of a deck built with probe_opamps
        peaks += [(n[2:-1].split(".", 1)[-1], float(np.max(np.abs(tab[:, i]))))
                  for i, n in enumerate(names) if i > 2 and n.startswith("v(") and n.endswith(")")]
    n = round(tran.tstop / tran.tstep) + 1
    grid = np.asarray(np.arange(n) * tran.tstep, dtype=np.float64)
    # ngspice's linearized grid equals ours; interpolate anyway to be robust to a last-point rounding
    y_spice = np.interp(grid, ts, ys)
    u_grid = np.asarray(np.interp(grid, tt - tt[0], uu), dtype=np.float64)
    y_exact, y_rat = exact_output(design, grid, u_grid), rational_output(design, grid, u_grid)
    acc = None
    if ac and "ac.txt" in run.outputs:
        at = parse_wrdata(run.outputs["ac.txt"], what="ac.txt")
        f = at[:, 0]
        hs = at[:, 1] + 1j * at[:, 2]
        w = 2 * np.pi * f
        num, den = design.target_transfer()
        hr = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        he = freqresp(design.target.num, design.target.den, design.target.tau, w)
        dev = float(np.max(np.abs(hs - hr)) / np.max(np.abs(hr)))
        gain_db = float(np.max(np.abs(20 * np.log10(np.abs(hs) / np.abs(hr)))))
        ph = float(np.max(np.abs(np.degrees(np.angle(hs / hr)))))
        low = slice(0, min(8, w.size))
        gds = [-np.polyfit(w[low], np.unwrap(np.angle(h[low])), 1)[0] for h in (hs, hr, he)]
        at_w = (1.0, 2.0, 5.0)
        dph = np.degrees(np.unwrap(np.angle(hs / he)))
        pve = tuple((x, float(np.interp(x, w, dph))) for x in at_w if w[0] <= x <= w[-1])
        acc = AcComparison(
            f_hz=f,
            h_spice=hs,
            h_rational=hr,
            h_exact=he,
            max_rel_dev_vs_rational=dev,
            max_gain_error_db=gain_db,
            max_phase_error_deg=ph,
            dc_group_delay_spice=float(gds[0]),
            dc_group_delay_rational=float(gds[1]),
            dc_group_delay_exact=float(gds[2]),
            phase_vs_exact_deg=pve,
        )
    for a in (grid, u_grid, y_spice, y_exact, y_rat):
        a.setflags(write=False)
    return SpiceVerification(
        t=grid,
        u=u_grid,
        y_spice=y_spice,
        y_rational=y_rat,
        y_exact=y_exact,
        nrmse_vs_rational=nrmse(y_spice, y_rat),
        nrmse_vs_exact=nrmse(y_spice, y_exact),
        max_abs_vs_rational=float(np.max(np.abs(y_spice - y_rat))),
        max_abs_vs_exact=float(np.max(np.abs(y_spice - y_exact))),
        ac=acc,
        deck=deck,
        log=run.log,
        elapsed=run.elapsed,
        opamp_peaks=tuple(peaks),
    )


def model_outputs(design: Design, t: ArrayLike, u: ArrayLike) -> Mapping[str, NDArray[np.float64]]:
    """Exact and rational-delay model outputs on ``u(t)`` (for fakes and reports).

    Returns
    -------
    dict
        ``{"exact": ..., "rational": ...}``, from the steady state of ``u[0]``
        (see :mod:`pilotmodel.circuits.references`).

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> design = synthesize(p, SynthesisSpec(delay_order=2))
    >>> t = np.arange(0.0, 15.0, 0.01)
    >>> u = (t >= 0.5).astype(float)
    >>> out = model_outputs(design, t, u)
    >>> sorted(out), round(float(out["exact"][-1]), 3)
    (['exact', 'rational'], 0.733)
    """
    tt = np.asarray(t, float) - float(np.asarray(t, float)[0])
    uu = np.asarray(u, float)
    return {"exact": exact_output(design, tt, uu), "rational": rational_output(design, tt, uu)}
