"""Assemble a :class:`FitResult` for a structure fitted by ``_general`` (units restored)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .._display import interval_text
from ..signals import Recording
from ._general import GeneralFit, wald
from ._prep import Prepared
from ._profile import NO_PROFILE_NOTE, line_likelihood_intervals, output_error_line_intervals
from .metrics import fit_metrics
from .result import FitResult, RecordingFit, metrics
from .spec import FitSpec

__all__ = ["general_result", "open_interval_note", "snap_delay", "widened_at_lines"]

#: Parameters that scale with the gain (output unit per input unit).
GAIN_PARAMS = ("K", "A3", "A4")


def snap_delay(tau: float, bounds: tuple[float, float]) -> float:
    """A delay within rounding (1e-9 s) of a bound is that bound (a fit at tau = 0 can end at
    4.9e-40 s, which downstream code would take for a real, tiny delay)."""
    lo, hi = bounds
    if abs(tau - lo) <= 1e-9:
        return float(lo)
    if math.isfinite(hi) and abs(tau - hi) <= 1e-9:
        return float(hi)
    return float(tau)


def open_interval_note(k: str, v: float, ci: tuple[float, float], bounds: tuple[float, float]) -> str:
    """The warning for an interval that the data do not close: an infinite end, or an upper end
    on the parameter's finite upper bound (not the estimate's own); "" when it is closed.

    Examples
    --------
    >>> open_interval_note("A4", 0.54, (-1.96, float("inf")), (-float("inf"), float("inf")))
    'the 95 % interval of A4 is unbounded above [-1.96, unbounded]: these data do not bound A4'
    >>> open_interval_note("A1", 4.7, (3.6, 1e4), (1e-4, 1e4))[-46:]
    '(1e+04): these data do not bound A1 from above'
    >>> open_interval_note("K", 2.0, (1.8, 2.2), (-float("inf"), float("inf")))
    ''
    """
    a, b = ci
    hi = bounds[1]
    if math.isinf(a) or math.isinf(b):
        side = "below and above" if math.isinf(a) and math.isinf(b) else "below" if math.isinf(a) else "above"
        return (f"the 95 % interval of {k} is unbounded {side} {interval_text(a, b)}: these data do not "
                f"bound {k}")
    if math.isfinite(hi) and b >= hi and abs(v - hi) > 1e-6 * max(abs(hi), 1e-9):
        return (f"the 95 % interval of {k} [{a:.4g}, {b:.4g}] reaches its upper bound ({hi:.4g}): these data "
                f"do not bound {k} from above")
    return ""


def _identifiability(st_name: str, values: Mapping[str, float], std: Mapping[str, float],
                     ci95: Mapping[str, tuple[float, float]], free: Sequence[str],
                     bounds: Mapping[str, tuple[float, float]]) -> list[str]:
    out: list[str] = []
    for k in free:
        lo, hi = bounds[k]
        v = values[k]
        span = (hi - lo) if math.isfinite(hi - lo) else abs(v) + 1.0
        tol = max(1e-4 * span, 1e-9)
        # bounds that span decades (A2: 1e-6 to 1e6) are judged in the log: 1e-4 of the span in
        # the value is 100, and A2 = 51 is not on its bound 1e-6
        logs = lo > 0 and math.isfinite(hi) and hi / lo > 1e4
        for side, b in (("lower", lo), ("upper", hi)):
            near = (v > 0 and abs(math.log(v / b)) <= 1e-4 * math.log(hi / lo)) if logs else abs(v - b) <= tol
            if math.isfinite(b) and near:
                out.append(f"{k} = {v:.4g} is on its {side} bound ({b:.4g}): the best fit may lie "
                           "outside; widen the bounds or fix it")
        a, b2 = ci95[k]
        note = open_interval_note(k, v, (a, b2), (lo, hi))
        if note:
            out.append(note)
        elif b2 - a > 2 * abs(v) and v != 0:
            out.append(f"the 95 % interval of {k} [{a:.4g}, {b2:.4g}] is wider than the estimate "
                       f"{v:.4g}: {k} is poorly determined by these data")
    if "TL" in values and "TI" in values and abs(values["TL"] - values["TI"]) <= 0.05 * values["TI"]:
        out.append(f"TL = {values['TL']:.4g} s is close to TI = {values['TI']:.4g} s: the lead cancels "
                   "the lag; a simpler structure (gain-nm) may do")
    return out


def widened_at_lines(recs: Sequence[Recording], spec: FitSpec, structure: str, values: Mapping[str, float],
                     cov: NDArray[np.float64], free: Sequence[str], ci95: Mapping[str, tuple[float, float]],
                     bounds: Mapping[str, tuple[float, float]] | None = None
                     ) -> dict[str, tuple[float, float]]:
    """``ci95`` of an output-error fit, replaced by the likelihood-ratio region at the input's lines.

    When every recording's input is a multisine on whole periods (and the fit is output error:
    ``spec.noise`` "sandwich" or "white"), each free parameter's interval becomes the
    likelihood-ratio interval of the line criterion weighted by the remnant's variance at the
    neighbouring bins, over its local minima within the threshold, and holding the estimate
    (:func:`~pilotmodel.identify._profile.line_likelihood_intervals`), each parameter's threshold
    calibrated for its small sample by a parametric bootstrap at the lines, seeded by the data
    (:func:`~pilotmodel.identify._line_calibration.line_lr_calibration`: with F(1, nu)'s 3.93 for all,
    lead-nm K, paper K and precision omega_nm covered 91-92.5 % on the benchmark); where that cannot be
    formed (a line's variance unreadable), the hull of ``ci95`` and the sandwich-adjusted
    uniform-weight profile (:func:`~pilotmodel.identify._profile.output_error_line_intervals`).
    Why: measured on the open-loop structures benchmark (BENCHMARKS.md, model structures), the
    Wald/log intervals and their hull with the uniform-weight profile covered the coeffs
    structure's truth in 84.5 % (a second basin near pole-zero cancellation, skewed misses);
    the hull with the Wald interval made paper over-cover.  Every other input keeps ``ci95``.
    In every case an end past 1e100 (on data of unit size) or not finite is reported as infinite
    (on the line path: the parameter's bound, infinite where it has none; :func:`_honest_ends`).

    Parameters
    ----------
    recs : sequence of Recording
        The recordings fitted.
    spec : FitSpec
    structure : str
    values : mapping of str to float
        The estimate (every parameter, the recordings' units).
    cov : ndarray
        Its covariance (the structure's order, every parameter).
    free : sequence of str
        The free parameters.
    ci95 : mapping of str to (float, float)
        The intervals so far.
    bounds : mapping of str to (float, float), optional
        Parameter bounds (recordings' units; default: the parameter table's, any gain unbounded).

    Returns
    -------
    dict of str to (float, float)

    Examples
    --------
    A step trial is not a line spectrum: the intervals stay as they are.

    >>> t = np.arange(500) * 0.01
    >>> r = Recording(t=t, u=(t > 1).astype(float), y=(t > 1.2).astype(float))
    >>> widened_at_lines([r], FitSpec(), "gain-nm", {"K": 1.0, "omega_nm": 10.0, "zeta_nm": 0.5, "tau": 0.2},
    ...                  np.eye(4) * 1e-4, ["K", "tau"], {"K": (0.9, 1.1), "tau": (0.18, 0.22)})["K"]
    (0.9, 1.1)
    """
    from ..model import PARAMETERS, get_structure

    out = dict(ci95)

    def bound(k: str) -> tuple[float, float]:
        if bounds is not None and k in bounds:
            return bounds[k]
        return (-math.inf, math.inf) if k in GAIN_PARAMS else PARAMETERS[k].bounds

    # on data of unit size (the gains scaled with them), so that no input or output scale overflows
    # and the intervals do not depend on the recordings' units
    su = max((float(np.max(np.abs(r.u))) for r in recs), default=0.0)
    sy = max((float(np.max(np.abs(r.y))) for r in recs), default=0.0)
    unit = 0.0 < su < math.inf and 0.0 < sy < math.inf
    gi = {k: (su / sy if unit and k in GAIN_PARAMS else 1.0) for k in free}
    if spec.noise not in ("sandwich", "white") or not free or not unit or any(
            NO_PROFILE_NOTE in r.provenance.notes for r in recs):
        return _honest_ends(out, free, bound, gi, clip=False)
    st = get_structure(structure)
    names = list(st.names)
    idx = [names.index(k) for k in free]

    order = [("T1", "T2")] if structure == "paper" else []
    g = np.array([gi[k] for k in free])
    vals = {k: float(v) * (su / sy if k in GAIN_PARAMS else 1.0) for k, v in values.items()}
    lo = np.array([bound(k)[0] for k in free], dtype=float) * g
    hi = np.array([bound(k)[1] for k in free], dtype=float) * g
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            li = line_likelihood_intervals(
                [np.asarray(r.u, float) / su for r in recs], [np.asarray(r.y, float) / sy for r in recs],
                [r.dt for r in recs], structure, vals, list(free), lo, hi, order=order)
    except (FloatingPointError, ValueError, np.linalg.LinAlgError):
        li = None
    if li is not None:
        # the likelihood-ratio region of the weighted line criterion, holding the estimate
        for k in free:
            a, b = li.lower[k] / gi[k], li.upper[k] / gi[k]
            out[k] = (min(a, float(values[k])), max(b, float(values[k])))
        return _honest_ends(out, free, bound, gi)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            prof = output_error_line_intervals(
                [np.asarray(r.u, float) / su for r in recs], [np.asarray(r.y, float) / sy for r in recs],
                [r.dt for r in recs], st.freqresp, vals, list(free),
                (np.asarray(cov, float)[np.ix_(idx, idx)] * g[:, None]) * g[None, :], lo, hi, order=order)
    except (FloatingPointError, ValueError, np.linalg.LinAlgError):
        return _honest_ends(out, free, bound, gi, clip=False)     # the Wald interval stands
    if prof is not None:
        out.update({k: (min(a / gi[k], out[k][0]), max(b / gi[k], out[k][1])) for k, (a, b) in prof.items()
                    if math.isfinite(a) or math.isfinite(b)})
    return _honest_ends(out, free, bound, gi)


#: An interval end past this size (and finite) is an overflow of the log-scale interval, not a
#: measurement: it is reported as infinite (or the parameter's bound, where the ends are clipped).
_ABSURD = 1e100


def _honest_ends(ci95: dict[str, tuple[float, float]], free: Sequence[str],
                 bound: Callable[[str], tuple[float, float]], unit: Mapping[str, float], clip: bool = True
                 ) -> dict[str, tuple[float, float]]:
    """``ci95`` with an end past 1e100 in size on data of unit size (``unit``: each parameter's
    factor to those units) or not finite (the log-scale interval of an estimate near 0,
    ``v exp(z s / v)``, overflows) reported as infinite: the data do not bound the parameter
    there, and the fit's warning says so (:func:`_identifiability`); ``clip``: every end within
    the bounds too (an open side then ends on the bound).  Without ``clip`` an open side stays
    infinite: a Wald interval can reach past a bound, and the intervals are never narrower than
    it (:meth:`FitResult.conf_int`)."""
    out = dict(ci95)
    for k in free:
        a, b = out[k]
        blo, bhi = bound(k)
        if not math.isfinite(a) or abs(a * unit[k]) > _ABSURD:
            a = -math.inf
        if not math.isfinite(b) or abs(b * unit[k]) > _ABSURD:
            b = math.inf
        if clip:
            a, b = max(a, blo), min(b, bhi)
        out[k] = (float(a), float(b))
    return out


def general_result(recs: Sequence[Recording], preps: Sequence[Prepared], spec: FitSpec,
                   bounds: Mapping[str, tuple[float, float]], gf: GeneralFit,
                   scale: tuple[float, float]) -> FitResult:
    """The :class:`FitResult` of ``gf`` (fitted on data divided by ``scale`` = (su, sy))."""
    su, sy = scale
    g = sy / su
    st = gf.structure
    names = st.names
    vals = dict(gf.values)
    for k in GAIN_PARAMS:
        if k in vals:
            vals[k] *= g
    vals["tau"] = snap_delay(vals["tau"], bounds["tau"])
    gains = np.array([g if k in GAIN_PARAMS else 1.0 for k in gf.free])
    cov_free = gf.cov * np.outer(gains, gains) if gf.free else np.zeros((0, 0))
    cov = np.zeros((len(names), len(names)))
    idx = [names.index(k) for k in gf.free]
    cov[np.ix_(idx, idx)] = cov_free
    std = {k: float(math.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(names)}
    ci95 = wald(vals, std)
    ubounds = {k: ((lo * g, hi * g) if k in GAIN_PARAMS else (lo, hi)) for k, (lo, hi) in bounds.items()}
    ci95 = widened_at_lines(recs, spec, st.name, vals, cov, gf.free, ci95, ubounds)
    per: list[RecordingFit] = []
    for r, p, res, yhat, nu, fr in zip(recs, preps, gf.residuals, gf.y_model, gf.nuisance,
                                       gf.free_response, strict=True):
        yh = yhat * sy
        rr = res * sy
        k0 = p.skip
        fp, vaf, rmse = metrics(p.y[k0:], yhat[k0:])   # on the normalized output: no overflow
        rmse *= sy
        y_off = float(nu[0]) * sy if p.offsets else 0.0
        if p.estimate_initial:
            f = fr[k0:] * sy        # a window's: the free response of the state where its fit starts
            init_out = float(f[0])
            init_slope = float((-3 * f[0] + 4 * f[1] - f[2]) / (2 * p.dt)) if f.size > 2 else 0.0
            u_off = p.u_ref * su
        else:
            init_out = init_slope = 0.0
            u_off = (p.u_ref + float(nu[-1])) * su if p.offsets else 0.0
        per.append(RecordingFit(file=r.provenance.file, n_samples=p.n, output_offset=y_off,
                                input_offset=u_off,
                                initial_output=init_out, initial_slope=init_slope, fit_percent=fp, vaf=vaf,
                                rmse=rmse, y_model=yh, residuals=rr, skipped=k0))
    n_ar = sum(a.size for a in gf.whiten or ())
    k_all = len(gf.free) + gf.n_nuisance + n_ar
    innov = None
    if spec.noise == "sandwich":   # the likelihood of the residuals under their AR model
        innov = [(m.sigma2, p.n - p.skip) for m, p in zip(gf.leftover, preps, strict=True)]
        k_all += sum(m.order for m in gf.leftover)
    n_init = sum(nu.size - (1 if p.offsets else 0) for nu, p in zip(gf.nuisance, preps, strict=True)
                 if p.estimate_initial)     # the initial state's coefficients: not charged in the BIC
    used = [(p.y[p.skip:], r[p.skip:]) for r, p in zip(gf.residuals, preps, strict=True)]  # a window's
    fm = fit_metrics([y for y, _ in used], [r for _, r in used], cost=gf.cost, n_eff=gf.n_eff,
                     n_params=k_all, y_scale=sy, innovations=innov, n_transient=n_init)
    warnings: list[str] = []
    if not gf.converged:
        warnings.append(f"the refinement stopped before converging ({gf.message})")
    if any(cov[i, i] <= 0 for i, k in enumerate(names) if k in gf.free):
        warnings.append("the Jacobian is singular: some parameters are not identifiable from these data")
    warnings += _identifiability(st.name, vals, std, ci95, gf.free, ubounds)
    if fm.fit_percent < 0:
        warnings.append(f"fit {fm.fit_percent:.1f} %: the model explains less than the output's mean does")
    model = st.model(vals).to_pilot()
    noise = {"model": "AR" if gf.whiten is not None else "white",
             "ar_order": [a.size for a in gf.whiten] if gf.whiten is not None else [0] * len(preps),
             "ar_coefficients": [a.tolist() for a in gf.whiten] if gf.whiten is not None else [],
             "innovation_variance": [m.sigma2 * sy * sy for m in gf.leftover],
             "leftover_ar_order": [m.order for m in gf.leftover],
             "covariance": "white" if spec.noise == "white" or all(m.order == 0 for m in gf.leftover)
             else "sandwich"}
    how = "; AR noise model, prediction-error refinement" if gf.whiten is not None else ""
    method = (f"global grid ({gf.n_grid} points, {gf.n_starts} start(s)) + variable-projection "
              f"refinement ({gf.nfev} evaluations){how}")
    return FitResult(params=model, std=std, ci95=ci95, fit_percent=fm.fit_percent, vaf=fm.vaf, rmse=fm.rmse,
                     aic=fm.aic, bic=fm.bic, n_samples=sum(p.n - p.skip for p in preps),
                     warnings=tuple(warnings),
                     recordings=tuple(per), cov=cov, spec=spec, cost=gf.cost * sy * sy, n_params=k_all,
                     noise=noise, method=method, structure=st.name, loglik=fm.loglik)
