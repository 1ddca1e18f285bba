"""The result of a fit: :class:`FitResult` (estimates, uncertainty, metrics, warnings)."""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from statistics import NormalDist
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from .._display import html_block, html_table, interval_text, one_line
from ..errors import ParameterError
from ..model import PARAMETERS, as_structure_model, get_structure
from .spec import FitSpec, FrozenMap

M = TypeVar("M")

__all__ = ["FitResult", "RecordingFit"]


@dataclass(frozen=True, kw_only=True, slots=True)
class RecordingFit:
    """What the fit found on one recording besides the shared parameters.

    Attributes
    ----------
    file : str
        The recording's file ("" when made in memory).
    n_samples : int
    output_offset : float
        Constant added to the model output (output unit); 0 when offsets are off.
    input_offset : float
        Input level the model treats as zero (input unit): estimated with ``initial="rest"``
        and offsets on; ``u[0]`` (the level held before the record) with ``initial="estimate"``.
    initial_output, initial_slope : float
        The free response of the state at ``t[0]``: its value and slope (output unit, per s);
        0 when the initial state is not estimated.  With ``initial="window"``: of the state at the
        first sample fitted (after ``skipped``).
    fit_percent, vaf, rmse : float
        This recording's NRMSE fit (%), VAF (%) and RMSE (output unit).
    y_model, residuals : ndarray
        Model output and ``y - y_model`` on this recording's samples.
    skipped : int
        Output samples at the start left out of the criterion (``initial="window"``: the delay's
        upper bound); the fit, VAF and RMSE are over the others.  ``n_samples`` counts them all.
    """

    file: str
    n_samples: int
    output_offset: float
    input_offset: float
    initial_output: float
    initial_slope: float
    fit_percent: float
    vaf: float
    rmse: float
    y_model: NDArray[np.float64]
    residuals: NDArray[np.float64]
    skipped: int = 0

    def to_dict(self) -> dict[str, Any]:
        out = {"file": self.file, "n_samples": self.n_samples, "output_offset": self.output_offset,
               "input_offset": self.input_offset, "initial_output": self.initial_output,
               "initial_slope": self.initial_slope, "fit_percent": self.fit_percent,
               "vaf": self.vaf, "rmse": self.rmse}
        if self.skipped:
            out["skipped"] = self.skipped
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class FitResult(Generic[M]):
    """Estimates of a pilot model from one or several recordings, with their uncertainty.

    Attributes
    ----------
    params : PilotParams or StructureModel
        The estimate: a :class:`~pilotmodel.model.PilotParams` for the ``paper`` structure
        (canonical, T1 >= T2 unless a lag was fixed), a :class:`~pilotmodel.model.StructureModel`
        for the others.  Either has ``num``, ``den`` and ``tau``.
    std : dict of str to float
        Standard errors of the structure's parameters (K, T1, T2, T3, tau for ``paper``; 0 for
        fixed parameters).  From the Jacobian with
        the sandwich covariance under an AR model of the residuals (or from the bootstrap,
        when it was asked for).
    ci95 : dict of str to (float, float)
        95 % confidence intervals (Wald from ``std``; bootstrap percentiles with a bootstrap).
        When another local optimum fits within the 95 % likelihood-ratio threshold
        (cost higher by less than 3.84 s^2), the interval is the hull of the best basin's and
        of that basin's part under the threshold, and a warning names the rival; see
        :meth:`conf_int` for the best basin's Wald interval alone.  Time constants and the
        delay are clipped at 0.
    fit_percent : float
        NRMSE fit, 100 (1 - ||y - y_model|| / ||y - mean(y)||), %, as MATLAB reports it.
    vaf : float
        Variance accounted for, 100 (1 - var(y - y_model) / var(y)), %.
    rmse : float
        Root mean square of the residuals (output unit).
    aic, bic : float
        Gaussian log-likelihood criteria, ``-2 loglik + 2k`` and ``-2 loglik + (k - k0) ln N``,
        k counting every estimated parameter (offsets, initial states and AR noise
        coefficients included), k0 the initial state's coefficients (not charged ln N: their
        information does not grow with N); computed in :mod:`pilotmodel.identify.metrics`.
    n_samples : int
        Samples in the criterion, all recordings together (with ``initial="window"`` less each
        recording's ``skipped``).
    warnings : tuple of str
        Identifiability warnings (T1 ~ T2, T3 ~ a lag, a parameter on its bound, an interval
        wider than the estimate) and fit problems.
    recordings : tuple of RecordingFit
        Per recording: offsets, initial state, metrics, model output and residuals.
    cov : ndarray, shape (n, n)
        Covariance of the structure's parameters in :attr:`names` order; zero rows/columns for
        fixed parameters.
    spec : FitSpec
        The options used.
    cost : float
        Residual sum of squares at the estimate.
    n_params : int
        Number of estimated parameters (shared and per recording).
    noise : dict
        The residual model used for the intervals: AR order and innovation variance per
        recording.
    method : str
        How the estimate was found (global grid + refinement, starts, evaluations).
    bootstrap : dict or None
        Bootstrap summary (draws, block length, failures) when one was run.
    structure : str
        The structure fitted (``paper``, ``coeffs``, ``precision``, ``gain-nm``, ``lead-nm``).
    loglik : float
        Gaussian log-likelihood at the estimate (the objective's errors).
    comparison : tuple of dict
        With ``structure="auto"``: one row per structure fitted (structure, parameters,
        log-likelihood, AIC, BIC, VAF, n_params), the chosen one marked; else empty.

    Examples
    --------
    >>> import numpy as np
    >>> import pilotmodel as pm
    >>> from pilotmodel.identify import fit
    >>> t = np.arange(0, 30, 0.02)
    >>> u = np.where(t > 2, -1.0, 0.0) + 0.3 * np.sin(0.7 * t) * (t > 2)
    >>> true = pm.PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> y = pm.simulate(true, t, u).y + 0.001 * np.random.default_rng(0).standard_normal(t.size)
    >>> res = fit(pm.Recording(t=t, u=u, y=y))
    >>> round(res.params.K, 2), round(res.params.T1, 2), round(res.params.tau, 2)
    (0.73, 0.7, 0.67)
    >>> sorted(res.to_dict())[:5]
    ['K', 'T1', 'T2', 'T3', 'aic']
    """

    params: M
    std: Mapping[str, float]
    ci95: Mapping[str, tuple[float, float]]
    fit_percent: float
    vaf: float
    rmse: float
    aic: float
    bic: float
    n_samples: int
    warnings: tuple[str, ...]
    recordings: tuple[RecordingFit, ...]
    cov: NDArray[np.float64]
    spec: FitSpec
    cost: float
    n_params: int
    noise: Mapping[str, Any] = field(default_factory=dict)
    method: str = ""
    bootstrap: Mapping[str, Any] | None = None
    structure: str = "paper"
    loglik: float = math.nan
    comparison: tuple[Mapping[str, Any], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", FrozenMap(self.std))
        object.__setattr__(self, "ci95", FrozenMap(self.ci95))
        object.__setattr__(self, "noise", FrozenMap(self.noise))
        if self.bootstrap is not None:
            object.__setattr__(self, "bootstrap", FrozenMap(self.bootstrap))
        object.__setattr__(self, "comparison", tuple(FrozenMap(r) for r in self.comparison))
        cov = np.array(self.cov, dtype=float)
        cov.setflags(write=False)
        object.__setattr__(self, "cov", cov)

    # -- the structure -----------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """The structure's parameter names, in order (``tau`` last)."""
        return get_structure(self.structure).names

    @property
    def model(self) -> Any:
        """The estimate as a model (PilotParams for ``paper``; a StructureModel otherwise)."""
        return self.params

    @property
    def values(self) -> dict[str, float]:
        """The estimates by name."""
        return {k: float(v) for k, v in as_structure_model(self.params).values.items()}

    @property
    def num(self) -> NDArray[np.float64]:
        """Numerator of the estimate (descending powers of s)."""
        return np.asarray(self.params.num, dtype=np.float64)  # type: ignore[attr-defined]

    @property
    def den(self) -> NDArray[np.float64]:
        """Denominator of the estimate (descending powers of s)."""
        return np.asarray(self.params.den, dtype=np.float64)  # type: ignore[attr-defined]

    @property
    def tau(self) -> float:
        """Delay estimate, s."""
        return float(self.params.tau)  # type: ignore[attr-defined]

    # -- views -------------------------------------------------------------------
    @property
    def y_model(self) -> tuple[NDArray[np.float64], ...]:
        """Model output on each recording."""
        return tuple(r.y_model for r in self.recordings)

    @property
    def residuals(self) -> tuple[NDArray[np.float64], ...]:
        """``y - y_model`` on each recording."""
        return tuple(r.residuals for r in self.recordings)

    @property
    def offsets(self) -> tuple[dict[str, float], ...]:
        """Input and output offsets of each recording."""
        return tuple({"input": r.input_offset, "output": r.output_offset} for r in self.recordings)

    @property
    def initial_state(self) -> tuple[dict[str, float], ...]:
        """Free response at each recording's start: value and slope."""
        return tuple({"output": r.initial_output, "slope": r.initial_slope} for r in self.recordings)

    def conf_int(self, alpha: float = 0.05) -> dict[str, tuple[float, float]]:
        """Confidence intervals at level 1 - alpha from the standard errors (Wald).

        Time constants and the delay are clipped at 0.  For ``alpha = 0.05`` with a bootstrap,
        use :attr:`ci95` (percentile intervals).
        """
        if not 0.0 < alpha < 1.0:
            raise ParameterError(f"alpha must be in (0, 1), got {alpha!r}")
        z = NormalDist().inv_cdf(1.0 - alpha / 2.0)
        out: dict[str, tuple[float, float]] = {}
        vals = self.values
        for k in self.names:
            v, s = vals[k], self.std[k]
            lo, hi = v - z * s, v + z * s
            if PARAMETERS[k].rule != "any":
                lo = max(lo, 0.0)
            out[k] = (lo, hi)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The CLI's ``--json`` object.

        Keys: the structure's parameters (``K, T1, T2, T3, tau`` for ``paper``), ``std, ci95,
        fit_percent, vaf, rmse, aic, bic, n_samples, warnings`` (the contract), ``structure``,
        ``params`` (the named estimates), ``num``, ``den``, ``tau``, ``loglik``, plus
        ``coefficients`` (``paper``), ``derived`` (``coeffs``: omega0, zeta), ``recordings``
        (offsets, initial state and metrics per recording), ``cov``, ``n_params``, ``cost``,
        ``noise``, ``method``, ``spec``, ``bootstrap`` and, with ``auto``, ``comparison``.
        """
        sm = as_structure_model(self.params)
        out: dict[str, Any] = dict(self.values)
        out["std"] = {k: float(self.std[k]) for k in self.names}
        out["ci95"] = {k: [float(a), float(b)] for k, (a, b) in self.ci95.items()}
        out.update(fit_percent=self.fit_percent, vaf=self.vaf, rmse=self.rmse, aic=self.aic,
                   bic=self.bic, n_samples=self.n_samples, warnings=list(self.warnings))
        out.update(structure=self.structure, params=dict(self.values), num=sm.num.tolist(),
                   den=sm.den.tolist(), tau=sm.tau, loglik=self.loglik)
        if self.structure == "paper":
            out["coefficients"] = self.params.to_coeffs().to_dict()  # type: ignore[attr-defined]
        derived = sm.derived()
        if derived:
            out["derived"] = derived
        out["recordings"] = [r.to_dict() for r in self.recordings]
        out["cov"] = {"names": list(self.names), "matrix": self.cov.tolist()}
        out.update(n_params=self.n_params, cost=self.cost, noise=dict(self.noise), method=self.method,
                   spec=self.spec.to_dict(),
                   bootstrap=None if self.bootstrap is None else dict(self.bootstrap))
        if self.comparison:
            out["comparison"] = [dict(r) for r in self.comparison]
        return out

    def _rows(self) -> list[tuple[str, str, str, str, str]]:
        rows = []
        vals = self.values
        for k in self.names:
            v, s = vals[k], self.std[k]
            lo, hi = self.ci95[k]
            fixed = k in self.spec.fixed
            rows.append((k, f"{v:.5g}", "fixed" if fixed else f"{s:.3g}",
                         "" if fixed else interval_text(lo, hi, 5), PARAMETERS[k].unit))
        return rows

    def summary(self) -> str:
        """A text report: estimates, intervals, metrics, per-recording offsets, warnings."""
        formula = get_structure(self.structure).formula
        lines = [f"Pilot model fit ({self.structure})  F(s) = {formula}",
                 f"  recordings: {len(self.recordings)}   samples: {self.n_samples}   "
                 f"parameters: {self.n_params}   method: {self.method}",
                 f"  {'param':6s} {'estimate':>11s} {'std':>10s}   95% interval         unit"]
        for k, v, s, ci, u in self._rows():
            lines.append(f"  {k:6s} {v:>11s} {s:>10s}   {ci:20s} {u}")
        lines.append(f"  fit {self.fit_percent:.2f} % (NRMSE)   VAF {self.vaf:.2f} %   "
                     f"RMSE {self.rmse:.4g}   AIC {self.aic:.2f}   BIC {self.bic:.2f}")
        orders = self.noise.get("ar_order", [])
        if orders:
            kind = "AR(" + ", ".join(map(str, orders)) + ")" if any(orders) else "white"
            lines.append(f"  noise model: {kind}, {self.noise.get('covariance', 'white')} covariance"
                         + (f"; bootstrap of {self.bootstrap['draws']} draws" if self.bootstrap else ""))
        for r in self.recordings:
            left = f" (the first {r.skipped} not fitted: a window's start)" if r.skipped else ""
            lines.append(f"  {r.file or 'recording'}: n={r.n_samples}{left} fit {r.fit_percent:.1f} % "
                         f"offsets in {r.input_offset:.4g} out {r.output_offset:.4g}; initial "
                         f"output {r.initial_output:.4g} slope {r.initial_slope:.4g}")
        if self.comparison:
            lines.append("  structures compared (lowest BIC chosen):")
            for row in self.comparison:
                mark = "*" if row.get("chosen") else " "
                lines.append(f"   {mark} {row['structure']:10s} loglik {row['loglik']:12.2f}  "
                             f"AIC {row['aic']:12.2f}  BIC {row['bic']:12.2f}  VAF {row['vaf']:6.2f} %  "
                             f"k={row['n_params']}")
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        vals = self.values
        est = [(k, f"{vals[k]:.5g} ± {self.std[k]:.2g}") for k in self.names]
        return one_line("FitResult", [*est, ("fit %", self.fit_percent), ("n_samples", self.n_samples),
                                      ("", f"{len(self.recordings)} recording(s)"),
                                      ("", f"{len(self.warnings)} warning(s)")])

    def _repr_html_(self) -> str:
        """Estimates, intervals and metrics as HTML tables, warnings as a list (Jupyter's display)."""
        metrics = [("fit (NRMSE)", self.fit_percent, "%"), ("VAF", self.vaf, "%"), ("RMSE", self.rmse, ""),
                   ("AIC", self.aic, ""), ("BIC", self.bic, ""), ("samples", self.n_samples, ""),
                   ("recordings", len(self.recordings), ""), ("estimated parameters", self.n_params, "")]
        return html_block(
            f"Pilot model fit ({self.structure}): F(s) = {get_structure(self.structure).formula}",
            html_table(self._rows(), header=("parameter", "estimate", "std", "95 % interval", "unit")),
            html_table(metrics, header=("metric", "value", "unit")),
            notes=tuple(f"warning: {w}" for w in self.warnings))

    def summary_html(self) -> str:
        """The same report as an HTML fragment (a table and lists; no scripts or styles)."""
        e = html.escape
        head = "".join(f"<th>{h}</th>" for h in ("parameter", "estimate", "std", "95 % interval", "unit"))
        body = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>" for row in self._rows())
        metrics = (f"<p>fit {self.fit_percent:.2f} % (NRMSE), VAF {self.vaf:.2f} %, RMSE {self.rmse:.4g}, "
                   f"AIC {self.aic:.2f}, BIC {self.bic:.2f}; {self.n_samples} samples, "
                   f"{len(self.recordings)} recording(s), {self.n_params} parameters.</p>")
        warn = ""
        if self.warnings:
            warn = "<ul class=\"warnings\">" + "".join(f"<li>{e(w)}</li>" for w in self.warnings) + "</ul>"
        return (f"<div class=\"pilotmodel-fit\"><table><thead><tr>{head}</tr></thead>"
                f"<tbody>{body}</tbody></table>{metrics}{warn}</div>")


def metrics(y: NDArray[np.float64], yhat: NDArray[np.float64]) -> tuple[float, float, float]:
    """(fit_percent, vaf, rmse) of one output."""
    r = y - yhat
    dev = y - y.mean()
    den = float(np.linalg.norm(dev))
    fitp = 100.0 * (1.0 - float(np.linalg.norm(r)) / den) if den > 0 else math.nan
    vy = float(np.var(y))
    vaf = 100.0 * (1.0 - float(np.var(r)) / vy) if vy > 0 else math.nan
    return fitp, vaf, float(np.sqrt(np.mean(r * r)))
