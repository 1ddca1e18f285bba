"""Model selection: every structure fitted to the same recordings, one table, the choice and its reason.

For each structure: the estimates with their 95 % intervals, the log-likelihood, AIC and BIC on
the identification data (:func:`~pilotmodel.identify.fit`), the output-error VAF on those data
and on validation recordings not used in the fit (only the offsets and the initial state are
estimated there, the model held), and, where the recordings carry multisine forcing, the median
miss in dB against the measured frequency response (:mod:`pilotmodel.identify.frf`).  The
structure with the lowest BIC is chosen.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._display import interval_text
from ..errors import ConvergenceError, DataError, ParameterError, PilotModelError
from ..model import PARAMETERS, STRUCTURE_NAMES, as_structure_model, get_structure
from ..progress import Progress
from ..signals import Recording
from ..simulation.discretize import split_delay
from ._general import _Problem
from ._prep import prepare
from .fit import WEAK_BIC, choose, fit_for_table, repair_nested
from .frf import FRF, measure_frf, median_error_db
from .result import FitResult
from .spec import FitSpec

__all__ = ["Comparison", "ComparisonRow", "compare", "validation_vaf"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ComparisonRow:
    """One structure's line of the table."""

    structure: str
    result: FitResult = field(repr=False)
    vaf_validation: float | None
    median_db: float | None

    @property
    def loglik(self) -> float:
        return self.result.loglik

    @property
    def aic(self) -> float:
        return self.result.aic

    @property
    def bic(self) -> float:
        return self.result.bic

    @property
    def vaf(self) -> float:
        return self.result.vaf

    @property
    def n_params(self) -> int:
        return self.result.n_params

    def to_dict(self) -> dict[str, Any]:
        r = self.result
        return {"structure": self.structure, "params": r.values, "std": {k: float(r.std[k]) for k in r.names},
                "ci95": {k: list(v) for k, v in r.ci95.items()}, "loglik": r.loglik, "aic": r.aic,
                "bic": r.bic, "n_params": r.n_params, "vaf": r.vaf, "vaf_validation": self.vaf_validation,
                "median_db": self.median_db, "num": r.num.tolist(), "den": r.den.tolist(), "tau": r.tau,
                "warnings": list(r.warnings)}


@dataclass(frozen=True, kw_only=True, slots=True)
class Comparison:
    """The table of :func:`compare` and its choice."""

    rows: tuple[ComparisonRow, ...]
    chosen: str
    reason: str
    frf: FRF | None = None
    n_identification: int = 0
    n_validation: int = 0

    @property
    def best(self) -> FitResult:
        """The chosen structure's fit."""
        return next(r.result for r in self.rows if r.structure == self.chosen)

    def to_dict(self) -> dict[str, Any]:
        return {"chosen": self.chosen, "reason": self.reason, "rows": [r.to_dict() for r in self.rows],
                "n_identification": self.n_identification, "n_validation": self.n_validation,
                "frf": None if self.frf is None else self.frf.to_dict()}

    def summary(self) -> str:
        lines = [f"Model structures compared on {self.n_identification} recording(s)"
                 + (f", validated on {self.n_validation}" if self.n_validation else ""),
                 f"  {'structure':10s} {'loglik':>12s} {'AIC':>11s} {'BIC':>11s} {'VAF id':>7s} "
                 f"{'VAF val':>7s} {'|dH| dB':>8s}"]
        for r in self.rows:
            mark = "*" if r.structure == self.chosen else " "
            vv = "" if r.vaf_validation is None else f"{r.vaf_validation:7.2f}"
            md = "" if r.median_db is None else f"{r.median_db:8.3f}"
            lines.append(f" {mark}{r.structure:10s} {r.loglik:12.2f} {r.aic:11.2f} {r.bic:11.2f} "
                         f"{r.vaf:7.2f} {vv:>7s} {md:>8s}")
        for r in self.rows:
            res = r.result
            parts = []
            for k in res.names:
                lo, hi = res.ci95[k]
                unit = PARAMETERS[k].unit
                parts.append(f"{k} {res.values[k]:.4g} {interval_text(lo, hi)}{(' ' + unit) if unit else ''}")
            lines.append(f"  {r.structure}: " + "; ".join(parts))
        lines.append(f"  chosen: {self.chosen} ({self.reason})")
        return "\n".join(lines)


def validation_vaf(model: Any, recordings: Sequence[Recording], spec: FitSpec | None = None) -> float:
    """Output-error VAF (%) of a fixed model on recordings it was not fitted to.

    Only the nuisance terms (output offset, the initial state's free response) are estimated,
    by linear least squares; the model's parameters are held.

    Examples
    --------
    >>> import numpy as np
    >>> import pilotmodel as pm
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.4, tau=0.1)
    >>> t = np.arange(0, 20, 0.01); u = np.sin(1.3 * t) + np.sin(3.1 * t)
    >>> y = pm.simulate_tf(m.num, m.den, t, u, tau=m.tau).y + 0.5
    >>> round(validation_vaf(m, [pm.Recording(t=t, u=u, y=y)]), 6)
    100.0
    """
    spec = spec or FitSpec()
    sm = as_structure_model(model)
    num_res, dev = 0.0, 0.0
    for r in recordings:
        # a window's first samples (those its unknown earlier input drives: the model's own delay)
        # are left out, as in the fit
        skip = split_delay(float(sm.tau), r.dt).shift if spec.initial == "window" else 0
        p = prepare(r, offsets=spec.offsets, estimate_initial=spec.initial != "rest", skip=skip)
        prob = _Problem([p], sm.structure, (), dict(sm.values), None)
        _, parts = prob.solve(np.zeros(0))
        res = parts[0][0][skip:]
        y = p.y[skip:]
        num_res += float(res.size * np.var(res))
        dev += float(np.sum((y - y.mean()) ** 2))
    return 100.0 * (1.0 - num_res / dev) if dev > 0 else math.nan


def _reusable(recs: Sequence[Recording], fitted: Sequence[FitResult]) -> dict[str, FitResult]:
    """The fits of ``fitted`` by structure, each checked to be of these recordings."""
    sizes = [int(r.y.size) for r in recs]
    out: dict[str, FitResult] = {}
    for res in fitted:
        got = [f.n_samples for f in res.recordings]
        if got != sizes:
            raise ParameterError(f"fitted: the {res.structure!r} fit was made on recordings of {got} "
                                 f"samples, not on these ({sizes})")
        out[res.structure] = res
    return out


def compare(recordings: Recording | Sequence[Recording], *, validate: Sequence[Recording] = (),
            structures: Sequence[str] | None = None, spec: FitSpec | None = None,
            forcing: str | None = None, progress: Progress | None = None,
            fitted: Sequence[FitResult] = ()) -> Comparison:
    """Fit every structure (or those named) and tabulate them; the lowest BIC is chosen.

    The fits are those of ``fit(structure="auto")``: a structure whose output-error cost ends
    above that of a structure it contains is refitted from that fit (``identify.fit.repair_nested``),
    and the choice is ``identify.fit.choose``'s.

    Parameters
    ----------
    recordings : Recording or sequence of Recording
        Identification data.
    validate : sequence of Recording
        Validation data (not used in the fit): output-error VAF of each fitted model.
    structures : sequence of str, optional
        Structure names (default: all of :data:`pilotmodel.model.STRUCTURE_NAMES`).
    spec : FitSpec, optional
        Fit options shared by the structures (bounds and fixed values apply where the
        structure has the parameter).
    forcing : str, optional
        Forcing channel for the frequency response (default: the input's line spectrum); the
        column of |dH| is left empty when no forcing line is found.
    fitted : sequence of FitResult, optional
        Fits of these same recordings already made by :func:`~pilotmodel.identify.fit` (a
        report's main fit): a structure whose fit is here, made with the options ``spec`` gives
        that structure, is taken as it is instead of being fitted again.  A fit of other data
        (another number of recordings or samples) is refused.
    """
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    names = list(structures) if structures else list(STRUCTURE_NAMES)
    for n in names:
        get_structure(n)
    spec = spec or FitSpec()
    frf: FRF | None = None
    try:
        frf = measure_frf(recs, forcing=forcing)
    except DataError:
        if forcing is not None:
            raise
        frf = None
    done = _reusable(recs, fitted)
    fits = []
    failed: list[str] = []
    for i, n in enumerate(names):
        own = spec.for_structure(n)
        if n in done and done[n].spec == own:
            fits.append(done[n])
            if progress is not None:
                progress(i + 1, len(names), n)
            continue
        try:
            fits.append(fit_for_table(recs, own))   # the table names the preferred one
        except (ConvergenceError, np.linalg.LinAlgError) as exc:
            failed.append(f"{n} ({exc})")
        if progress is not None:
            progress(i + 1, len(names), n)
    rows = []
    for res in repair_nested(recs, spec, fits):     # a structure fitting worse than one it contains
        vv = validation_vaf(res.params, validate, spec) if validate else None
        md = median_error_db(frf, res.params) if frf is not None else None
        rows.append(ComparisonRow(structure=res.structure, result=res, vaf_validation=vv, median_db=md))
    if not rows:
        raise PilotModelError("no structure could be fitted: " + "; ".join(failed))
    best = choose(rows)
    top = min(r.bic for r in rows)
    others = sorted((r for r in rows if r is not best), key=lambda r: r.bic)
    if best.bic == top:
        reason = "lowest BIC"
        if others:
            reason += f", {others[0].bic - best.bic:.2f} below {others[0].structure!r}"
    else:
        low = min(rows, key=lambda r: r.bic)
        reason = (f"BIC within {WEAK_BIC:g} of the lowest ({low.structure!r}, {best.bic - top:.2f} lower): "
                  f"weak evidence, so the structure with fewer parameters ({len(best.result.names)} against "
                  f"{len(low.result.names)}) or the more specific one is kept")
    if best.vaf_validation is not None:
        top_v = max(r.vaf_validation for r in rows if r.vaf_validation is not None)
        reason += f"; validation VAF {best.vaf_validation:.2f} % (best {top_v:.2f} %)"
    if best.median_db is not None:
        reason += f"; median miss of the measured frequency response {best.median_db:.2f} dB"
    if failed:
        reason += "; not fitted: " + ", ".join(failed)
    return Comparison(rows=tuple(rows), chosen=best.structure, reason=reason, frf=frf,
                      n_identification=len(recs), n_validation=len(validate))
