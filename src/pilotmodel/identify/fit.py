"""Fit the pilot model to recordings: global search, joint refinement, honest uncertainty.

Output error in the time domain.  Step 1 (``_grid``): for every lag pair on a log grid and
every delay on a one-sample grid, the numerator (K, K T3) and the nuisance parameters are
eliminated exactly by linear least squares; this global search needs no starting guess, finds
K of either sign and cannot be trapped by the delay.  Step 2 (``_refine``): the best grid
points of the distinct delay basins seed a joint refinement of every parameter with the
exact simulation (fractional delay included); the lowest cost wins.  Step 3 (``_noise``):
the covariance is the sandwich form under an AR model of the residuals, so coloured remnant
does not make the intervals too narrow; a moving-block bootstrap is available on request.
Other local optima that the data cannot reject (their cost within the 95 % likelihood-ratio
threshold of the best) widen the intervals to cover them (``_rivals``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from ..errors import ConvergenceError, DataError, ParameterError
from ..model import PilotParams
from ..progress import Progress
from ..signals import Recording
from ..simulation.discretize import split_delay
from ._assemble import snap_delay
from ._general import COARSE_TOL, POLISH_TOL, _coarse
from ._grid import grid_search, t_grid
from ._noise import ARModel, block_length, fit_ar, sandwich
from ._prep import Prepared, prepare
from ._refine import NAMES, Layout, Refined, _whitened, evaluate, initial_nuisance, refine
from .metrics import fit_metrics
from .result import FitResult, RecordingFit, metrics
from .spec import FitSpec

__all__ = ["fit", "fit_auto", "fit_local", "fit_trials"]



def _as_list(recordings: Recording | Sequence[Recording]) -> list[Recording]:
    if isinstance(recordings, Recording):
        return [recordings]
    recs = list(recordings)
    if not recs:
        raise ParameterError("fit needs at least one recording, got none")
    for i, r in enumerate(recs):
        if not isinstance(r, Recording):
            raise ParameterError(f"recordings[{i}] must be a Recording, got {type(r).__name__}")
    return recs


def _p2(arrays: Sequence[NDArray[np.float64]]) -> float:
    """A power of two near the largest magnitude (exact to divide by; 1 for zero or non-finite)."""
    m = max(float(np.max(np.abs(a))) for a in arrays)
    if not math.isfinite(m) or m == 0.0:
        return 1.0
    # within the normal range on both sides, so that neither the scale nor 1/scale overflows
    return math.ldexp(1.0, min(max(round(math.log2(m)), -1021), 1021))


def _scales(recs: Sequence[Recording]) -> tuple[float, float]:
    """(input scale, output scale): the fit runs on u/su and y/sy, so it does not depend on the
    data's units (K scales by sy/su, the time constants and the delay do not change) and the
    sums of squares neither overflow nor underflow."""
    for r in recs:
        where = r.provenance.file or "recording"
        for name, a in (("input", r.u), ("output", r.y)):
            if not np.all(np.isfinite(a)):
                raise DataError(f"{where}: the {name} has non-finite values")
    su, sy = _p2([r.u for r in recs]), _p2([r.y for r in recs])
    lo, hi = GAIN_SCALE_RANGE
    if not lo <= sy / su <= hi:
        where = recs[0].provenance.file or "recording"
        raise DataError(f"{where}: the output (~{sy:.3g}) over the input (~{su:.3g}) is outside "
                        f"[{lo:.0e}, {hi:.0e}], beyond which the gain's variance cannot be represented: "
                        "rescale one of them")
    return su, sy


#: The range of output scale / input scale the fit takes: the gain's variance, the ratio squared times
#: its variance on the normalized data, must neither overflow (above ~1e154) nor underflow to zero
#: (below ~1e-162), with room for the normalized variance's own spread.
GAIN_SCALE_RANGE = (1e-160, 1e150)


def _prepare_all(recs: list[Recording], spec: FitSpec, scale: tuple[float, float] = (1.0, 1.0)
                 ) -> list[Prepared]:
    su, sy = scale
    preps = []
    for r in recs:
        p = prepare(r, offsets=spec.offsets, estimate_initial=spec.initial != "rest",
                    skip=window_skip(spec, r, recs))
        if (su, sy) != (1.0, 1.0):
            p = Prepared(t_rel=p.t_rel, dt=p.dt, v=p.v / su, y=p.y / sy, u_ref=p.u_ref / su,
                         offsets=p.offsets, estimate_initial=p.estimate_initial, name=p.name, skip=p.skip)
        preps.append(p)
    n_shared = len(spec.free)
    for r, p in zip(recs, preps, strict=True):
        where = r.provenance.file or "recording"
        if not MIN_STEP_S <= p.dt:
            raise DataError(f"{where}: the time step {p.dt:.3g} s is below {MIN_STEP_S:g} s, far below any "
                            "pilot time constant: check the time column's unit")
        k = n_shared + len(p.nuisance_names)
        need = max(20, 4 * k)
        if p.n - p.skip < need:
            after = (f" after the first {p.skip} (the delay's upper bound, {p.skip * p.dt:.3g} s, left out "
                     "with initial 'window': narrow the delay's bound)") if p.skip else ""
            raise DataError(f"{where}: {p.n - p.skip} samples{after} are too few for the model: at least "
                            f"{need} needed for {k} parameters")
        if np.ptp(p.v) == 0:
            raise DataError(f"{where}: the input is constant ({r.u[0]!r}): nothing excites the pilot")
        if np.ptp(p.y) == 0:
            raise DataError(f"{where}: the output is constant ({r.y[0]!r}): no response to fit")
        tau_min = spec.fixed.get("tau", spec.bounds["tau"][0])
        if tau_min >= 0.9 * r.duration:
            raise DataError(f"{where}: the recording ({r.duration:.3g} s) is too short for a delay "
                            f"of {tau_min:.3g} s")
    return preps


def window_skip(spec: FitSpec, rec: Recording, recs: Sequence[Recording]) -> int:
    """The output samples at the start of ``rec`` left out of the criterion: with
    ``initial="window"``, ``ceil(tau_max / dt)`` (``tau_max`` the fixed delay, or the delay's upper
    bound as the fit caps it, 0.9 of the shortest recording), else 0.

    Examples
    --------
    >>> t = np.arange(1000) * 0.01
    >>> r = Recording(t=t, u=np.sin(t), y=np.cos(t))
    >>> window_skip(FitSpec(initial="window", bounds={"tau": (0.0, 0.5)}), r, [r])
    50
    >>> window_skip(FitSpec(initial="window", fixed={"tau": 0.2}), r, [r]), window_skip(FitSpec(), r, [r])
    (20, 0)
    """
    if spec.initial != "window":
        return 0
    if "tau" in spec.fixed:
        tau_max = float(spec.fixed["tau"])
    else:
        tau_max = min(float(spec.bounds["tau"][1]), 0.9 * min(r.duration for r in recs))
    return split_delay(tau_max, rec.dt).shift


#: The shortest sample step the fit takes, s (a pilot's time constants are 10 ms and more).
MIN_STEP_S = 1e-6

#: Parameters that scale with the gain (output unit per input unit); the others do not.
GAIN_PARAMS = ("K", "A3", "A4")


def _scaled_spec(spec: FitSpec, g: float) -> FitSpec:
    """The options for the fit on normalized data (gain bounds and fixed gains divided by g)."""
    if g == 1.0:
        return spec
    bounds = {k: ((lo / g, hi / g) if k in GAIN_PARAMS else (lo, hi)) for k, (lo, hi) in spec.bounds.items()}
    fixed = {k: (v / g if k in GAIN_PARAMS else v) for k, v in spec.fixed.items()}
    return spec.replace(bounds=bounds, fixed=fixed)


def _bounds_for(spec: FitSpec, dur: float) -> dict[str, tuple[float, float]]:
    b = dict(spec.bounds)
    lo, hi = b["tau"]
    b["tau"] = (lo, min(hi, 0.9 * dur))
    return b


def _start_vector(preps: list[Prepared], lay: Layout, th: dict[str, float],
                  bounds: dict[str, tuple[float, float]]) -> NDArray[np.float64]:
    th = dict(th)
    for k in lay.free:
        lo, hi = bounds[k]
        if k == "T3" and not th[k] > 0:
            th[k] = math.sqrt(lo * hi) if math.isfinite(hi) else 1.0
        th[k] = float(np.clip(th[k], lo, hi))
    if abs(th["K"]) < 1e-12:
        th["K"] = 1e-6
    return initial_nuisance(preps, lay, th)


def _global(preps: list[Prepared], spec: FitSpec, bounds: dict[str, tuple[float, float]],
            lay: Layout, *, whiten: Sequence[NDArray[np.float64]] | None = None,
            extra: Sequence[NDArray[np.float64]] = ()) -> tuple[Refined, int, list[Refined]]:
    """Grid search, then a refinement from each seed (and from ``extra`` start vectors).

    With ``whiten`` (AR noise-model filters), the grid runs on the prefiltered input and output
    (the lags commute with the filter; the nuisance regressors are then exact after the first
    p samples, which is enough to choose the seeds) and the refinements minimise the prediction
    errors exactly.
    """
    fixed = spec.fixed
    gpreps = preps
    if whiten is not None:
        gpreps = []
        for p, a in zip(preps, whiten, strict=True):
            filt = np.concatenate([[1.0], -np.asarray(a)])
            gpreps.append(Prepared(t_rel=p.t_rel, dt=p.dt, v=lfilter(filt, [1.0], p.v),
                                   y=lfilter(filt, [1.0], p.y), u_ref=p.u_ref, offsets=p.offsets,
                                   estimate_initial=p.estimate_initial, name=p.name))
    T1g = np.array([fixed["T1"]]) if "T1" in fixed else t_grid(*bounds["T1"], spec.grid_per_decade)
    T2g = np.array([fixed["T2"]]) if "T2" in fixed else t_grid(*bounds["T2"], spec.grid_per_decade)
    if "tau" in fixed:
        taus, tau_fixed = np.array([fixed["tau"]]), True
    else:
        lo, hi = bounds["tau"]
        step = spec.tau_step or max(min(p.dt for p in preps), 0.01)
        taus, tau_fixed = np.arange(lo, hi + 1e-9 * step, step), False
    # without a noise model the grid and the first refinements run on the grid's coarser samples
    # (the basins are the same); their best, and the optima near it, are then refined on every sample
    cpreps = [_coarse(p) for p in gpreps] if whiten is None else list(gpreps)
    coarse = any(c is not p for c, p in zip(cpreps, gpreps, strict=True))
    gtaus = taus
    if coarse and not tau_fixed:
        dtc = min(p.dt for p in cpreps)
        gtaus = np.unique(np.rint(taus / dtc)) * dtc
        gtaus = gtaus[(gtaus >= taus[0] - 1e-12) & (gtaus <= taus[-1] + 1e-12)]
        if gtaus.size < 2:
            gtaus = taus
    cands = grid_search(cpreps, T1_grid=T1g, T2_grid=T2g, taus=gtaus, tau_fixed=tau_fixed,
                        max_starts=spec.max_starts, t3_bounds=None if "T3" in fixed else bounds["T3"])
    best: Refined | None = None
    found: list[dict[str, float]] = []
    sols: list[Refined] = []
    step = float(gtaus[1] - gtaus[0]) if gtaus.size > 1 else 0.0

    def known(th: dict[str, float]) -> bool:
        a, b = max(th["T1"], th["T2"]), min(th["T1"], th["T2"])
        return any(abs(f["tau"] - th["tau"]) <= 5 * step + 1e-12 and 0.67 < f["T1"] / a < 1.5
                   and 0.67 < f["T2"] / b < 1.5 and 0.67 < f["T3"] / th["T3"] < 1.5 for f in found)

    seeds: list[NDArray[np.float64]] = []
    for c in cands:
        th = {"K": c.K, "T1": c.T1, "T2": c.T2, "T3": c.T3, "tau": c.tau}
        th.update(fixed)
        seeds.append(_start_vector(preps, lay, th, bounds))
    stage: list[Refined] = []
    for x0 in [*seeds, *extra]:
        th0 = lay.shared(x0)
        if th0["T3"] > 0 and known(th0):
            continue  # a seed in the basin of a solution already found
        if coarse:
            res = refine(cpreps, lay, x0, bounds, tol=COARSE_TOL)
        else:
            res = refine(preps, lay, x0, bounds, whiten=whiten)
        sol = lay.shared(res.x)
        found.append({"tau": sol["tau"], "T1": max(sol["T1"], sol["T2"]), "T2": min(sol["T1"], sol["T2"]),
                      "T3": sol["T3"]})
        stage.append(res)
    if coarse and stage:
        top = min(r.cost for r in stage)
        s2c = top / max(sum(p.n for p in cpreps) - lay.n, 1)
        near: list[Refined] = []
        for r in sorted(stage, key=lambda r: r.cost):
            if r.cost > top + POLISH_CHI2 * CHI2_95 * s2c or len(near) == POLISH_N:
                break
            th = _ordered(lay.shared(r.x), np.zeros((5, 5)), spec)[0]
            if not any(all(abs(th[k] - o[k]) <= 2e-2 * max(abs(o[k]), 1e-3) for k in NAMES) for o in
                       (_ordered(lay.shared(q.x), np.zeros((5, 5)), spec)[0] for q in near)):
                near.append(r)    # one refinement per basin
        stage = [refine(preps, lay, r.x, bounds, tol=POLISH_TOL) for r in near]
    for res in stage:
        sols.append(res)
        if best is None or res.cost < best.cost:
            best = res
    if best is None:  # pragma: no cover - the grid always yields a candidate
        raise ConvergenceError("the global search found no candidate")
    return best, len(cands), sols


def _split_fold(preps: list[Prepared], lay: Layout, bounds: dict[str, tuple[float, float]],
                best: Refined, spec: FitSpec) -> tuple[Refined, Refined]:
    """Escape the T1 = T2 fold: the model is symmetric in the two lags, so the gradient across
    T1 = T2 vanishes there and a refinement can stop on the fold while a split pair fits better
    (e.g. when the lead nearly cancels the fast lag).  When the lags came out within 5 %, restart
    from split pairs and keep the best.  Returns (best, the best split refinement)."""
    if "T1" in spec.fixed or "T2" in spec.fixed:
        return best, best
    th = lay.shared(best.x)
    a, b = max(th["T1"], th["T2"]), min(th["T1"], th["T2"])
    if a - b > 0.05 * a:
        return best, best
    lo2, hi1 = bounds["T2"][0], bounds["T1"][1]
    top = best
    split = best
    for f in (4.0, 15.0):
        start = dict(th, T1=min(a * 1.1, hi1), T2=max(a / f, lo2))
        res = refine(preps, lay, _start_vector(preps, lay, start, bounds), bounds)
        if split is best or res.cost < split.cost:
            split = res
        if res.cost < top.cost:
            top = res
    return top, split


def _cost(preps: list[Prepared], lay: Layout, x: NDArray[np.float64],
          whiten: Sequence[NDArray[np.float64]] | None) -> float:
    r, J = evaluate(preps, lay, x)
    if whiten is not None:
        r, _ = _whitened(preps, r, J[:, :1], whiten)
    return float(r @ r)


def fit(recordings: Recording | Sequence[Recording], spec: FitSpec | None = None, *,
        structure: str | None = None, progress: Progress | None = None) -> FitResult:
    """Fit a model structure (default ``paper``: ``K (T3 s + 1)/((T1 s + 1)(T2 s + 1)) e^(-tau s)``).

    Several recordings (of one pilot) share the structure's parameters; each has its own offsets
    and initial state.  No starting guess is needed: a global search over the denominator and the
    delay (numerator eliminated exactly) precedes a joint refinement (see the module docstring,
    and ``identify._general`` for the other structures).  The data are normalized internally, so
    the result does not depend on their units: scaling the input or the output scales K only.

    Parameters
    ----------
    recordings : Recording or sequence of Recording
        Input ``u`` (the stimulus, e.g. altitude deviation), output ``y`` (the yoke).
    spec : FitSpec, optional
        Bounds, fixed parameters, offsets, initial state, bootstrap (defaults: :class:`FitSpec`).
    structure : str, optional
        Overrides ``spec.structure``: ``paper``, ``coeffs``, ``precision``, ``gain-nm``,
        ``lead-nm`` or ``auto`` (every structure; the lowest BIC chosen, the table of all in
        ``FitResult.comparison``; a structure whose fit ends above one it contains is refitted
        from that fit, see ``identify.fit.repair_nested``).
    progress : callable, optional
        A :class:`~pilotmodel.progress.Progress`: ``progress(done, total, message)`` after each
        bootstrap draw (each structure with ``auto``).

    Returns
    -------
    FitResult

    Raises
    ------
    DataError
        Too few samples for the model, a constant input or output, a recording shorter than
        the delay.
    ParameterError
        Bad options or inputs.

    Notes
    -----
    Cost: ``sum_r sum_n (y_r[n] - yhat_r[n])^2``, the model simulated exactly for a
    piecewise-linear input with the exact fractional delay.  With ``initial="estimate"``,
    ``yhat = y_off + F[u - u[0]] + c1 e^(-t/T1) + c2 (e^(-t/T1) - e^(-t/T2))/(1/T2 - 1/T1)``;
    with ``initial="rest"``, ``yhat = y_off + F[u - u_off]`` from rest.

    Examples
    --------
    >>> import numpy as np
    >>> import pilotmodel as pm
    >>> t = np.arange(0, 40, 1 / 30)
    >>> u = -np.exp(-np.maximum(t - 3, 0) / 5) * (t >= 3)        # a drop, then the return
    >>> truth = pm.PilotParams(K=-0.9, T1=0.8, T2=0.12, T3=1.1, tau=0.45)
    >>> y = pm.simulate(truth, t, u).y + 0.005 * np.random.default_rng(1).standard_normal(t.size)
    >>> res = fit(pm.Recording(t=t, u=u, y=y + 0.2))            # with an output trim of 0.2
    >>> [round(getattr(res.params, k), 2) for k in ("K", "T1", "T2", "T3", "tau")]
    [-0.9, 0.8, 0.12, 1.1, 0.45]
    >>> round(res.recordings[0].output_offset, 2), res.n_samples
    (0.2, 1200)
    """
    spec = spec or FitSpec()
    if structure is not None:
        spec = spec.replace(structure=str(structure))
    recs = _as_list(recordings)
    scale = _scales(recs)
    if spec.structure == "auto":
        return _fit_auto(recs, spec, progress, scale)
    res = _fit_one(recs, spec, progress, scale)
    if spec.structure == "paper":
        res = _suggest(recs, spec, res, scale)
    return res


def _fit_one(recs: list[Recording], spec: FitSpec, progress: Progress | None,
             scale: tuple[float, float]) -> FitResult:
    if spec.structure == "paper" and spec.initial != "window":
        return _fit_paper(recs, spec, progress, scale)
    # a window (initial "window") of any structure, the paper's too, takes the general path: its
    # kernels leave the window's first samples out of the criterion (Prepared.skip)
    return _fit_general(recs, spec, scale)     # (FitSpec refuses a bootstrap here)


def _fit_paper(recs: list[Recording], spec: FitSpec, progress: Progress | None,
               scale: tuple[float, float]) -> FitResult:
    sspec = _scaled_spec(spec, scale[1] / scale[0])
    preps = _prepare_all(recs, sspec, scale)
    bounds = _bounds_for(sspec, min(r.duration for r in recs))
    lay = Layout.build(preps, sspec.fixed)
    best, n_starts, sols = _global(preps, sspec, bounds, lay)
    best, split = _split_fold(preps, lay, bounds, best, sspec)
    if split is not best:
        sols.append(split)
    method = f"global grid ({n_starts} start(s)) + joint refinement ({best.nfev} evaluations)"
    white_best = best
    best, how, rivals = _noise_refine(preps, lay, bounds, best, sspec, [s.x for s in sols])
    if best.whiten is None:
        rivals = [r for r in sols if r is not white_best]
    return _finish(recs, preps, spec, lay, bounds, best, method + how, progress, rivals, scale=scale)


def _taus(spec: FitSpec, bounds: dict[str, tuple[float, float]], preps: list[Prepared]
          ) -> NDArray[np.float64]:
    if "tau" in spec.fixed:
        return np.array([spec.fixed["tau"]])
    lo, hi = bounds["tau"]
    step = spec.tau_step or max(min(p.dt for p in preps), 0.01)
    return np.arange(lo, hi + 1e-9 * step, step)


def _fit_general(recs: list[Recording], spec: FitSpec, scale: tuple[float, float],
                 starts: Sequence[dict[str, float]] = ()) -> FitResult:
    from ._assemble import general_result
    from ._general import fit_structure
    g = scale[1] / scale[0]
    sspec = _scaled_spec(spec, g)
    preps = _prepare_all(recs, sspec, scale)
    bounds = _bounds_for(sspec, min(r.duration for r in recs))
    nstarts = [{k: (v / g if k in GAIN_PARAMS else v) for k, v in st.items()} for st in starts]
    gf = fit_structure(preps, sspec.structure, bounds=bounds, fixed=sspec.fixed,
                       taus=_taus(sspec, bounds, preps), noise=sspec.noise,
                       per_decade=sspec.grid_per_decade, max_starts=sspec.max_starts, starts=nstarts)
    if gf.structure.name == "paper":
        gf = _lags_in_order(gf, bounds)
    return general_result(recs, preps, spec, bounds, gf, scale)


def _lags_in_order(gf: Any, bounds: dict[str, tuple[float, float]]) -> Any:
    """The paper structure's fit with its lags named in order, T1 >= T2 (the model is symmetric in
    them; the general path's refinement may end with either first).  Only when both are free with
    the same bounds: a held lag keeps its value, and each lag stays within its own bounds."""
    v = gf.values
    if not v["T2"] > v["T1"] or not {"T1", "T2"} <= set(gf.free) or bounds["T1"] != bounds["T2"]:
        return gf
    vals = dict(v, T1=v["T2"], T2=v["T1"])
    free = list(gf.free)
    i1, i2 = free.index("T1"), free.index("T2")
    perm = list(range(len(free)))
    perm[i1], perm[i2] = i2, i1
    return dataclasses.replace(gf, values=vals, cov=gf.cov[np.ix_(perm, perm)])


#: Structures that contain others: (larger, smaller) pairs, the larger first to be checked.  A
#: larger structure reproduces the smaller one exactly or at a bound (gain-nm is lead-nm with
#: TL -> 0 and precision with TL = TI; lead-nm is precision with TI -> 0; gain-nm, lead-nm and
#: paper are coeffs; paper is precision with a fast double pole for its fast lag, nearly).
NESTED = (("lead-nm", "gain-nm"), ("precision", "gain-nm"), ("precision", "lead-nm"),
          ("precision", "paper"), ("coeffs", "gain-nm"), ("coeffs", "lead-nm"), ("coeffs", "paper"))


def _embed(big: str, small: FitResult, bounds: dict[str, tuple[float, float]]) -> dict[str, float]:
    """Start values of structure ``big`` reproducing the fit ``small`` (exactly or nearly)."""
    v = dict(small.values)
    if big == "coeffs":
        num, den = np.asarray(small.num, float), np.asarray(small.den, float)
        num = np.concatenate([np.zeros(max(0, 2 - num.size)), num])[-2:] / den[0]
        return {"A1": den[1] / den[0], "A2": den[2] / den[0], "A3": float(num[0]), "A4": float(num[1]),
                "tau": small.tau}
    if big == "lead-nm":
        return dict(v, TL=bounds["TL"][0])
    if small.structure == "gain-nm":
        return dict(v, TL=1.0, TI=1.0)
    if small.structure == "lead-nm":
        return dict(v, TI=bounds["TI"][0])
    # paper -> precision: the lead over the slow lag, the fast lag as a critically damped pair
    hi = bounds["omega_nm"][1]
    return {"K": v["K"], "TL": v["T3"], "TI": v["T1"], "omega_nm": min(1.0 / max(v["T2"], 1e-9), hi),
            "zeta_nm": 1.0, "tau": v["tau"]}


def repair_nested(recs: list[Recording], spec: FitSpec, results: Sequence[FitResult]) -> list[FitResult]:
    """Refit a structure whose output-error cost ended above that of a structure it contains.

    At its global optimum a structure fits at least as well as any structure nested in it, so a
    higher cost means its search missed the basin: it is refitted with the nested fit's
    parameters as one more start (see :data:`NESTED`), and the better of the two fits kept.
    Only with output-error fits (``noise`` "sandwich" or "white"), whose costs compare.
    """
    out = {r.structure: r for r in results}
    if spec.noise == "ar":
        return list(results)
    scale = _scales(recs)
    for big, small in NESTED:
        if big not in out or small not in out or out[big].cost <= out[small].cost * (1 + 1e-6):
            continue
        bspec = spec.for_structure(big)
        try:
            again = _fit_general(recs, bspec, scale, starts=[_embed(big, out[small], dict(bspec.bounds))])
        except (ConvergenceError, np.linalg.LinAlgError, ValueError):
            continue
        if again.cost < out[big].cost:
            from dataclasses import replace as dc_replace
            note = (f"refitted with the {small!r} fit as a start: the global search had ended at a cost "
                    f"above that fit's ({out[big].cost:.6g} against {out[small].cost:.6g}), which "
                    f"{big!r} contains")
            out[big] = dc_replace(again, warnings=(*again.warnings, note))
    return [out[r.structure] for r in results]


def _row(res: FitResult) -> dict[str, object]:
    return {"structure": res.structure, "params": res.values,
            "std": {k: float(res.std[k]) for k in res.names}, "loglik": res.loglik, "aic": res.aic,
            "bic": res.bic, "vaf": res.vaf, "fit_percent": res.fit_percent, "n_params": res.n_params,
            "warnings": len(res.warnings)}


def fit_auto(recordings: Recording | Sequence[Recording], spec: FitSpec | None = None, *,
             progress: Progress | None = None) -> tuple[FitResult, tuple[FitResult, ...]]:
    """``fit(structure="auto")`` and every structure's own fit behind its choice.

    For callers that tabulate the structures too (a report's model-selection table): the fits
    are made once.

    Returns
    -------
    (FitResult, tuple of FitResult)
        The chosen structure's fit with the table of all in ``comparison`` (what :func:`fit`
        returns), and each fitted structure's result in :data:`~pilotmodel.model.STRUCTURE_NAMES`
        order (the chosen one without the choice's notes).

    Examples
    --------
    >>> import numpy as np
    >>> import pilotmodel as pm
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.4, tau=0.1)
    >>> t = np.arange(0, 20, 0.02); u = np.sin(1.3 * t) + np.sin(3.1 * t) + np.sin(7.7 * t)
    >>> y = pm.simulate_tf(m.num, m.den, t, u, tau=m.tau).y
    >>> y = y + 0.01 * np.random.default_rng(0).standard_normal(t.size)
    >>> best, every = fit_auto(pm.Recording(t=t, u=u, y=y), FitSpec(noise="white"))
    >>> best.structure, [r.structure for r in every]
    ('gain-nm', ['paper', 'coeffs', 'precision', 'gain-nm', 'lead-nm'])
    """
    spec = (spec or FitSpec()).replace(structure="auto")
    recs = _as_list(recordings)
    results, failed = _fit_every(recs, spec, progress, _scales(recs))
    return _auto_choice(results, failed), tuple(results)


def _fit_auto(recs: list[Recording], spec: FitSpec, progress: Progress | None,
              scale: tuple[float, float]) -> FitResult:
    """Every structure fitted; the lowest BIC chosen; the table of all in ``comparison``."""
    return _auto_choice(*_fit_every(recs, spec, progress, scale))


def _fit_every(recs: list[Recording], spec: FitSpec, progress: Progress | None,
               scale: tuple[float, float]) -> tuple[list[FitResult], list[str]]:
    """Every structure's fit (``repair_nested`` applied), and the structures that failed."""
    from ..model import STRUCTURE_NAMES
    results: list[FitResult] = []
    failed: list[str] = []
    for i, name in enumerate(STRUCTURE_NAMES):
        try:
            results.append(_fit_one(recs, spec.for_structure(name), None, scale))
        except (ConvergenceError, np.linalg.LinAlgError) as exc:
            failed.append(f"{name}: {exc}")
        if progress is not None:
            progress(i + 1, len(STRUCTURE_NAMES), f"{name} fitted")
    if not results:
        raise ConvergenceError("no structure could be fitted: " + "; ".join(failed))
    return repair_nested(recs, spec, results), failed


def _auto_choice(results: Sequence[FitResult], failed: Sequence[str]) -> FitResult:
    """The chosen fit, with the table of all in ``comparison`` and the choice in its warnings."""
    from dataclasses import replace as dc_replace

    best = choose(results)
    rows = []
    for r in results:
        row = _row(r)
        row["chosen"] = r is best
        row["delta_bic"] = r.bic - best.bic
        rows.append(row)
    others = sorted((r for r in results if r is not best), key=lambda r: r.bic)
    nxt = (f"next {others[0].structure!r}, BIC higher by {others[0].bic - best.bic:.2f}" if others
           else "the only one")
    notes = [f"structure {best.structure!r} chosen by the lowest BIC ({best.bic:.2f}; {nxt})"]
    notes += [f"structure not fitted: {f}" for f in failed]
    return dc_replace(best, comparison=tuple(rows), warnings=(*best.warnings, *notes))


#: Preference among structures whose BIC ties (the same fit): the more specific first.
TIE_ORDER = ("gain-nm", "lead-nm", "precision", "paper", "coeffs")

#: BIC differences below this are weak evidence (Kass and Raftery's scale): within it the
#: simpler structure is kept.
WEAK_BIC = 2.0


def choose(results: Sequence[Any]) -> Any:
    """The structure chosen among fits (anything with ``bic``, ``n_params``, ``structure``).

    The lowest BIC, except that structures within :data:`WEAK_BIC` of it count as tied and the
    one with the fewest parameters (then the more specific by :data:`TIE_ORDER`) is kept: the
    structures are nested (gain-nm in lead-nm; lead-nm and paper in coeffs, with as many
    parameters), so the wider one always fits at least as well and wins only by clear evidence.
    """
    pref = {n: i for i, n in enumerate(TIE_ORDER)}
    top = min(r.bic for r in results)
    tied = [r for r in results if r.bic - top < WEAK_BIC]
    return min(tied, key=lambda r: (_structure_size(r), pref.get(r.structure, len(pref))))


def _structure_size(r: Any) -> int:
    """The structure's own parameter count (not the noise model's coefficients, which
    ``n_params`` also counts with the default estimator)."""
    names = getattr(getattr(r, "result", r), "names", None)
    return len(names) if names else int(r.n_params)


def _suggest(recs: list[Recording], spec: FitSpec, res: FitResult, scale: tuple[float, float]) -> FitResult:
    """When ``paper`` ends on T1 = T2 or tau on a bound, name the structure the data prefer (BIC)."""
    from dataclasses import replace as dc_replace

    p = res.params
    lo, hi = spec.bounds["tau"]
    hi = min(hi, 0.9 * min(r.duration for r in recs))
    fold = "T1" not in spec.fixed and "T2" not in spec.fixed and abs(p.T1 - p.T2) <= 0.02 * max(p.T1, p.T2)
    tol = 1e-3 * (hi - lo)
    tau_edge = "tau" not in spec.fixed and (abs(p.tau - lo) <= tol or abs(p.tau - hi) <= tol)
    if not (fold or tau_edge):
        return res
    dt = min(r.dt for r in recs)
    # a quick look (coarse grid, one start): enough to tell which structure the data prefer
    quick = spec.replace(grid_per_decade=4, max_starts=1, bootstrap=0,
                         tau_step=max(spec.tau_step or 0.0, 4 * dt, 0.04))
    others = []
    for name in ("gain-nm", "lead-nm", "precision"):
        try:
            others.append(_fit_one(recs, quick.for_structure(name), None, scale))
        except (ConvergenceError, np.linalg.LinAlgError, ParameterError, DataError):
            continue
    pick = choose([res, *others])
    why = "T1 = T2" if fold else f"tau on its bound ({p.tau:.4g} s)"
    if pick is res:
        msg = (f"the 'paper' fit ends on {why}; no other structure fits these data clearly better "
               "(BIC, a coarse search)")
    else:
        d = res.bic - pick.bic
        how = (f"the data prefer the {pick.structure!r} structure (BIC lower by {d:.2f}, a coarse search)"
               if d >= WEAK_BIC else
               f"the {pick.structure!r} structure fits as well (BIC difference {d:+.2f}, weak evidence) "
               "without this boundary")
        msg = (f"the 'paper' fit ends on {why}: {how}; ask for it with --structure {pick.structure} "
               f"(structure={pick.structure!r} in the API), or --structure auto")
    return dc_replace(res, warnings=(*res.warnings, msg))


def fit_local(recordings: Recording | Sequence[Recording], start: PilotParams,
              spec: FitSpec | None = None) -> FitResult:
    """Local refinement only, started at ``start`` (no global search).

    For checks and benchmarks (e.g. the globality test: a fit started at the true
    parameters); :func:`fit` needs no start.
    """
    spec = spec or FitSpec()
    if spec.structure != "paper":
        raise ParameterError(f"fit_local fits the 'paper' structure only, got {spec.structure!r}")
    recs = _as_list(recordings)
    scale = _scales(recs)
    g = scale[1] / scale[0]
    sspec = _scaled_spec(spec, g)
    preps = _prepare_all(recs, sspec, scale)
    bounds = _bounds_for(sspec, min(r.duration for r in recs))
    lay = Layout.build(preps, sspec.fixed)
    th = start.to_dict()
    th["K"] = th["K"] / g
    th.update(sspec.fixed)
    best = refine(preps, lay, _start_vector(preps, lay, th, bounds), bounds)
    best, how, _ = _noise_refine(preps, lay, bounds, best, sspec)
    return _finish(recs, preps, spec, lay, bounds, best, f"local refinement ({best.nfev} evaluations){how}",
                   None, scale=scale)


def fit_for_table(recordings: Recording | Sequence[Recording], spec: FitSpec) -> FitResult:
    """:func:`fit` of one structure without the boundary suggestion of the ``paper`` fit (which
    fits other structures to name the one the data prefer): for tables that fit them all anyway."""
    if spec.structure == "auto":
        raise ParameterError("fit_for_table fits one named structure, got 'auto'")
    recs = _as_list(recordings)
    return _fit_one(recs, spec, None, _scales(recs))


def fit_trials(recordings: Sequence[Recording], spec: FitSpec | None = None) -> tuple[FitResult, ...]:
    """Fit each recording on its own (per-trial estimates); same options for all."""
    return tuple(fit(r, spec) for r in _as_list(recordings))


# -- assembling the result ------------------------------------------------------------------

def _noise_models(r: NDArray[np.float64], blocks: Sequence[int], white: bool) -> list[ARModel]:
    out, at = [], 0
    for n in blocks:
        rr = r[at: at + n]
        at += n
        out.append(ARModel(a=np.zeros(0), sigma2=float(rr @ rr / rr.size)) if white else fit_ar(rr))
    return out


def _noise_refine(preps: list[Prepared], lay: Layout, bounds: dict[str, tuple[float, float]],
                  best: Refined, spec: FitSpec, others: Sequence[NDArray[np.float64]] = ()
                  ) -> tuple[Refined, str, list[Refined]]:
    """With ``noise="ar"``: fit an AR model to the output-error residuals and, when they are
    coloured, refine again on the prediction errors (the Gaussian likelihood with that noise
    model, as a prediction-error method does), re-estimating the AR model once more."""
    if spec.noise != "ar":
        return best, "", []
    models = _noise_models(best.residuals, [p.n for p in preps], white=False)
    if all(m.order == 0 for m in models):
        return best, "", []
    # the likelihood with the noise model may have its optimum in another basin: search again
    extra = [best.x, *(x for x in others if x is not best.x)]
    best, _, sols = _global(preps, spec, bounds, lay, whiten=[m.a for m in models], extra=extra)
    models = _noise_models(best.residuals, [p.n for p in preps], white=False)
    first = best
    best = refine(preps, lay, best.x, bounds, whiten=[m.a for m in models])
    # rivals: the other basins' optima, refined again with the final noise model when their
    # cost is near enough to matter (see _rivals)
    s2 = first.cost / max(sum(first.blocks) - lay.n, 1)
    near = [r for r in sols if r is not first and r.cost - first.cost <= 2 * CHI2_95 * s2]
    rivals = [refine(preps, lay, r.x, bounds, whiten=[m.a for m in models]) for r in near]
    orders = ", ".join(str(a.size) for a in best.whiten or ())
    return best, f"; AR({orders}) noise model, prediction-error refinement", rivals


def _shared_cov(cov: NDArray[np.float64], lay: Layout) -> NDArray[np.float64]:
    full = np.zeros((5, 5))
    idx = [NAMES.index(k) for k in lay.free]
    nf = len(lay.free)
    full[np.ix_(idx, idx)] = cov[:nf, :nf]
    return full


def _covariance(best: Refined, lay: Layout, spec: FitSpec) -> tuple[NDArray[np.float64], list[ARModel]]:
    """Covariance of the shared parameters (5 x 5, in the refinement's T1/T2 order) and the
    AR models of what the noise model left in the prediction errors."""
    n_ar = sum(a.size for a in best.whiten or ())
    N_eff = sum(best.blocks)
    models = _noise_models(best.wres, best.blocks, white=spec.noise == "white")
    blocks, at = [], 0
    for n in best.blocks:
        blocks.append(best.wjac[at: at + n])
        at += n
    return _shared_cov(sandwich(blocks, models, N_eff / max(N_eff - lay.n - n_ar, 1)), lay), models


def _ordered(th: dict[str, float], cov: NDArray[np.float64], spec: FitSpec
             ) -> tuple[dict[str, float], NDArray[np.float64]]:
    """T1 >= T2 (the convention), the covariance permuted to match."""
    if "T1" not in spec.fixed and "T2" not in spec.fixed and th["T1"] < th["T2"]:
        th = dict(th, T1=th["T2"], T2=th["T1"])
        perm = [0, 2, 1, 3, 4]
        cov = cov[np.ix_(perm, perm)]
    return th, cov


def _rivals(best: Refined, rivals: Sequence[Refined], lay: Layout, spec: FitSpec,
            ci95: dict[str, tuple[float, float]], g: float = 1.0
            ) -> tuple[dict[str, tuple[float, float]], list[str]]:
    """Extend the intervals over other local optima that the data cannot reject.

    The 95 % profile-likelihood interval of a parameter holds every value whose profiled
    cost exceeds the minimum by at most ``chi2_1(0.95) s^2`` (Wilks; ``s^2`` the prediction
    errors' variance).  When the cost has a second basin (e.g. a lead that cancels the slow
    lag against one that cancels the fast lag), the profile dips again there, and the part of
    that basin under the threshold belongs to the interval too: for a basin whose minimum
    lies ``d s^2`` above the best (d < 3.84), locally quadratic with standard error ``se``,
    that part is ``theta_b +- 1.96 se sqrt(1 - d/3.84)``.  The interval reported is the hull.
    A Wald interval of the best basin alone misses the truth whenever the truth's basin is
    the one the noise made second best, which is common for poorly identifiable lead-lag
    pairs under slow coloured remnant (BENCHMARKS.md, Identification).
    """
    s2 = best.cost / max(sum(best.blocks) - lay.n - sum(a.size for a in best.whiten or ()), 1)
    out = dict(ci95)
    notes: list[str] = []
    th_b, _ = _ordered(lay.shared(best.x), np.zeros((5, 5)), spec)
    th_b["K"] *= g
    gv = np.array([g, 1.0, 1.0, 1.0, 1.0])
    for r in rivals:
        d = (r.cost - best.cost) / s2 if s2 > 0 else math.inf
        if not 0.0 <= d < CHI2_95:
            continue
        th_r, cov_r = _ordered(lay.shared(r.x), _covariance(r, lay, spec)[0], spec)
        th_r["K"] *= g
        cov_r = cov_r * np.outer(gv, gv)
        if all(abs(th_r[k] - th_b[k]) <= 1e-3 * max(abs(th_b[k]), 1e-3) for k in NAMES):
            continue  # the same optimum
        shrink = math.sqrt(1.0 - d / CHI2_95)
        for i, k in enumerate(NAMES):
            half = Z_95 * math.sqrt(max(cov_r[i, i], 0.0)) * shrink
            lo, hi = th_r[k] - half, th_r[k] + half
            if k != "K":
                lo = max(lo, 0.0)
            out[k] = (min(out[k][0], lo), max(out[k][1], hi))
        notes.append("another local optimum fits almost as well (" + ", ".join(
            f"{k} = {th_r[k]:.4g}" for k in NAMES) + f"; cost higher by {d:.2f} s^2, under the 95 % "
            "likelihood-ratio threshold 3.84 s^2): the data cannot tell the two apart, and the 95 % "
            "intervals span both")
    return out, notes


def _finish(recs: list[Recording], preps: list[Prepared], spec: FitSpec, lay: Layout,
            bounds: dict[str, tuple[float, float]], best: Refined, method: str,
            progress: Progress | None, rivals: Sequence[Refined] = (),
            scale: tuple[float, float] = (1.0, 1.0)) -> FitResult:
    """Assemble the result; ``preps``, ``bounds`` and ``best`` are on the normalized data
    (input / su, output / sy), everything reported is in the data's own units."""
    su, sy = scale
    g = sy / su
    gv = np.array([g, 1.0, 1.0, 1.0, 1.0])
    x = best.x
    th = lay.shared(x)
    N = sum(p.n for p in preps)
    k = lay.n
    n_ar = sum(a.size for a in best.whiten or ())
    N_eff = sum(best.blocks)
    cov, models = _covariance(best, lay, spec)
    cov = cov * np.outer(gv, gv)
    # per-recording pieces, computed in the (possibly unswapped) basis of the refinement
    per: list[RecordingFit] = []
    at = 0
    for i, (r, p) in enumerate(zip(recs, preps, strict=True)):
        nu = lay.nuisance(x, i)
        res_n = best.residuals[at: at + p.n]
        at += p.n
        fp, vaf, rmse = metrics(p.y, p.y - res_n)   # on the normalized output: no overflow
        rmse *= sy
        res = res_n * sy
        yhat = p.y * sy - res
        y_off = float(nu[0]) * sy if p.offsets else 0.0
        if p.estimate_initial:
            c1, c2 = float(nu[-2]), float(nu[-1])
            init_out, init_slope, u_off = c1 * sy, (-c1 / th["T1"] + c2) * sy, p.u_ref * su
        else:
            init_out, init_slope = 0.0, 0.0
            u_off = (p.u_ref + float(nu[-1])) * su if p.offsets else 0.0
        per.append(RecordingFit(file=r.provenance.file, n_samples=p.n, output_offset=y_off,
                                input_offset=u_off, initial_output=init_out, initial_slope=init_slope,
                                fit_percent=fp, vaf=vaf, rmse=rmse, y_model=yhat, residuals=res))
    th["K"] *= g
    th["tau"] = snap_delay(th["tau"], bounds["tau"])
    swapped = "T1" not in spec.fixed and "T2" not in spec.fixed and th["T1"] < th["T2"]
    if swapped:
        th["T1"], th["T2"] = th["T2"], th["T1"]
        perm = [0, 2, 1, 3, 4]
        cov = cov[np.ix_(perm, perm)]
    params = PilotParams(**{k_: th[k_] for k_ in NAMES})
    std = {k_: float(math.sqrt(max(cov[i, i], 0.0))) for i, k_ in enumerate(NAMES)}
    warnings: list[str] = []
    if not best.converged:
        warnings.append(f"the refinement stopped before converging ({best.message})")
    if not all(math.isfinite(s) for s in std.values()) or any(
            cov[i, i] <= 0 for i, k_ in enumerate(NAMES) if k_ in lay.free):
        warnings.append("the Jacobian is singular: some parameters are not identifiable from these data")
    boot = None
    ci95 = _wald(params, std)
    # multisine inputs: the lines' profile likelihood
    from ._assemble import widened_at_lines
    ci95 = widened_at_lines(recs, spec, "paper", {k_: th[k_] for k_ in NAMES}, cov, lay.free, ci95)
    ci95, rival_notes = _rivals(best, rivals, lay, spec, ci95, g)
    warnings += rival_notes
    if spec.bootstrap:
        boot, std_b, ci_b = _bootstrap(preps, lay, bounds, best, models, spec, progress)
        std_b["K"] *= g
        ci_b["K"] = (ci_b["K"][0] * g, ci_b["K"][1] * g)
        boot["jacobian_std"] = std
        boot["jacobian_ci95"] = {k_: list(v) for k_, v in ci95.items()}
        # a percentile interval must hold the estimate itself
        ci95 = {k_: (min(lo, getattr(params, k_)), max(hi, getattr(params, k_)))
                for k_, (lo, hi) in ci_b.items()}
        std = std_b
    k_all = k + n_ar  # AR coefficients of the noise model count as parameters too
    innov = None
    if spec.noise == "sandwich":   # the likelihood of the residuals under their AR model
        innov = [(m.sigma2, n) for m, n in zip(models, best.blocks, strict=True)]
        k_all += sum(m.order for m in models)
    n_init = sum(2 for p in preps if p.estimate_initial)   # c1, c2: not charged in the BIC (metrics)
    fm = fit_metrics([p.y for p in preps], [rf.residuals / sy for rf in per], cost=best.cost,
                     n_eff=N_eff, n_params=k_all, y_scale=sy, innovations=innov, n_transient=n_init)
    ubounds = dict(bounds)
    ubounds["K"] = (bounds["K"][0] * g, bounds["K"][1] * g)
    warnings += _identifiability(params, std, cov, ci95, lay, ubounds, spec)
    if fm.fit_percent < 0:
        warnings.append(f"fit {fm.fit_percent:.1f} %: the model explains less than the output's mean does")
    noise = {"model": "AR" if best.whiten is not None else "white",
             "ar_order": [a.size for a in best.whiten] if best.whiten is not None else [0] * len(preps),
             "ar_coefficients": [a.tolist() for a in best.whiten] if best.whiten is not None else [],
             "innovation_variance": [float(best.wres[a: a + n] @ best.wres[a: a + n] / n) * sy * sy
                                     for a, n in zip(np.cumsum((0, *best.blocks))[:-1], best.blocks,
                                                     strict=True)],
             "leftover_ar_order": [m.order for m in models],
             "covariance": "white" if spec.noise == "white" or all(m.order == 0 for m in models)
             else "sandwich"}
    return FitResult(params=params, std=std, ci95=ci95, fit_percent=fm.fit_percent, vaf=fm.vaf,
                     rmse=fm.rmse, aic=fm.aic, bic=fm.bic, n_samples=N, warnings=tuple(warnings),
                     recordings=tuple(per), cov=cov, spec=spec, cost=best.cost * sy * sy,
                     n_params=k_all, noise=noise, method=method, bootstrap=boot, structure="paper",
                     loglik=fm.loglik)


#: Coarse-stage optima whose cost is within this many chi2_1(0.95) noise variances of the best
#: are refined on every sample: rival optima that could widen the intervals are among them (a
#: cost difference grows with the samples, so a rival within chi2_1(0.95) on every sample is
#: within about 1/q of it on every q-th) ...
POLISH_CHI2 = 1.0

#: ... at most this many.
POLISH_N = 3

#: chi-square quantile (1 degree of freedom, 0.95) and the normal quantile (0.975).
CHI2_95 = 3.841458820694124
Z_95 = 1.959963984540054


def _wald(params: PilotParams, std: dict[str, float]) -> dict[str, tuple[float, float]]:
    # the intervals of every structure (Wald widened to the log-scale one: _general.wald)
    from ._general import wald
    return wald({k: float(getattr(params, k)) for k in NAMES}, std)


def _identifiability(params: PilotParams, std: dict[str, float], cov: NDArray[np.float64],
                     ci95: dict[str, tuple[float, float]], lay: Layout,
                     bounds: dict[str, tuple[float, float]], spec: FitSpec) -> list[str]:
    out: list[str] = []
    v = params.to_dict()
    for k in lay.free:
        lo, hi = bounds[k]
        span = (hi - lo) if math.isfinite(hi - lo) else abs(v[k]) + 1.0
        tol = max(1e-4 * span, 1e-9)
        for side, b in (("lower", lo), ("upper", hi)):
            if math.isfinite(b) and abs(v[k] - b) <= tol:
                out.append(f"{k} = {v[k]:.4g} is on its {side} bound ({b:.4g}): the best fit may lie "
                           "outside; widen the bounds or fix it")
    i1, i2, i3 = 1, 2, 3

    def sd_diff(i: int, j: int) -> float:
        return math.sqrt(max(cov[i, i] + cov[j, j] - 2 * cov[i, j], 0.0))

    if "T1" in lay.free and "T2" in lay.free:
        d = abs(v["T1"] - v["T2"])
        if d <= 1.96 * sd_diff(i1, i2) or d <= 0.05 * max(v["T1"], v["T2"]):
            out.append(f"T1 = {v['T1']:.4g} s and T2 = {v['T2']:.4g} s are close: the two lags are hard "
                       "to tell apart with these data")
    for name, i in (("T1", i1), ("T2", i2)):
        if "T3" in lay.free and name in lay.free:
            d = abs(v["T3"] - v[name])
            if d <= 1.96 * sd_diff(i3, i) or d <= 0.05 * v[name]:
                out.append(f"T3 = {v['T3']:.4g} s is close to {name} = {v[name]:.4g} s: the lead nearly "
                           f"cancels that lag, so both are poorly determined")
    from ._assemble import open_interval_note

    for k in lay.free:
        lo, hi = ci95[k]
        note = open_interval_note(k, v[k], (lo, hi), bounds[k])
        if note:        # a side the data do not close (the same words as every structure's)
            out.append(note)
        elif hi - lo > 2 * abs(v[k]) and v[k] != 0:
            out.append(f"the 95 % interval of {k} [{lo:.4g}, {hi:.4g}] is wider than the estimate "
                       f"{v[k]:.4g}: {k} is poorly determined by these data")
    return out


def _bootstrap(preps: list[Prepared], lay: Layout, bounds: dict[str, tuple[float, float]],
               best: Refined, models: list[ARModel], spec: FitSpec, progress: Progress | None
               ) -> tuple[dict[str, object], dict[str, float], dict[str, tuple[float, float]]]:
    rng = np.random.default_rng(spec.seed)
    N_max = max(p.n for p in preps)
    L = block_length(_noise_models(best.residuals, [p.n for p in preps], white=False), N_max)
    draws: list[list[float]] = []
    failed = 0
    yhat_all = [p.y - best.residuals[a: a + p.n]
                for p, a in zip(preps, np.cumsum([0] + [p.n for p in preps])[:-1], strict=True)]
    res_all = [p.y - yh for p, yh in zip(preps, yhat_all, strict=True)]
    for b in range(spec.bootstrap):
        boot_preps = []
        for p, yh, r in zip(preps, yhat_all, res_all, strict=True):
            rc = r - r.mean()
            nb = -(-p.n // L)
            starts = rng.integers(0, p.n - L + 1, size=nb)
            rs = np.concatenate([rc[s: s + L] for s in starts])[: p.n]
            boot_preps.append(Prepared(t_rel=p.t_rel, dt=p.dt, v=p.v, y=yh + rs, u_ref=p.u_ref,
                                       offsets=p.offsets, estimate_initial=p.estimate_initial, name=p.name))
        try:
            res = refine(boot_preps, lay, best.x.copy(), bounds, whiten=best.whiten)
        except (ValueError, np.linalg.LinAlgError):
            failed += 1
            continue
        th = lay.shared(res.x)
        if "T1" not in spec.fixed and "T2" not in spec.fixed and th["T1"] < th["T2"]:
            th["T1"], th["T2"] = th["T2"], th["T1"]
        draws.append([th[k] for k in NAMES])
        if progress is not None:
            progress(b + 1, spec.bootstrap, "bootstrap refits")
    arr = np.array(draws) if draws else np.zeros((0, 5))
    if arr.shape[0] < 2:
        raise ConvergenceError(f"bootstrap: only {arr.shape[0]} of {spec.bootstrap} refits succeeded")
    std = {k: float(np.std(arr[:, i], ddof=1)) for i, k in enumerate(NAMES)}
    ci = {k: (float(np.percentile(arr[:, i], 2.5)), float(np.percentile(arr[:, i], 97.5)))
          for i, k in enumerate(NAMES)}
    info: dict[str, object] = {"draws": int(arr.shape[0]), "failed": failed, "block_length": L,
                               "method": "moving-block residual bootstrap, refits from the estimate"}
    return info, std, ci
