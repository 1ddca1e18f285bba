"""What a report states, as typed values built from the toolkit's own results.

The report pipeline turns each stage's result — :class:`~pilotmodel.identify.FitResult`,
:class:`~pilotmodel.simulation.Verification`, the delay error rows of
:mod:`pilotmodel.delay`, the circuit :class:`~pilotmodel.circuits.realize.Realization` —
into the frozen facts below.  ``results.json`` is their ``to_dict()``; the page
(:mod:`pilotmodel.report.page`) shows their attributes, each number tied to its
``results.json`` path so the checker (:mod:`pilotmodel.report.check`) can compare.

Fit measures are read from the fit (:class:`~pilotmodel.identify.FitResult` and its
per-recording :class:`~pilotmodel.identify.RecordingFit`); for a model given instead of
fitted they come from :func:`pilotmodel.identify.result.metrics`, the identification's
own formulas (NRMSE fit %, VAF %, RMSE).  A given model has no likelihood, so no AIC/BIC.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .. import delay
from ..delay import DelayChoice, DelayErrorRow
from ..errors import ParameterError, RealizabilityError
from ..identify import FitResult
from ..identify.compare import Comparison
from ..identify.frf import FRF
from ..identify.result import metrics
from ..model import (
    PilotCoeffs,
    PilotModel,
    PilotParams,
    StructureModel,
    as_structure_model,
    get_structure,
    parameter_unit,
)
from ..signals import Recording
from ..simulation import Verification
from .names import SignalNames

__all__ = [
    "MIN_FRF_POINTS",
    "NO_FRF_REASON",
    "PARAM_NAMES",
    "RECOVERY_TOLERANCE",
    "DelayTable",
    "FitFacts",
    "Goodness",
    "ModelForms",
    "ModelSelection",
    "ParamEstimate",
    "RecordingFacts",
    "Recovery",
    "ReportModel",
    "SelectionRow",
    "StateSpaceCheck",
    "TrialRow",
    "Trials",
    "model_entry",
    "params_of",
]

#: The five parameters of the paper's time-constant form, in the paper's order (units from
#: :func:`pilotmodel.model.parameter_unit`, the one table of names and units).
PARAM_NAMES = ("K", "T1", "T2", "T3", "tau")

#: Identification tolerances used to judge recovery against a known truth
#: (relative for K, T1, T2, T3; seconds for tau) — those of the project's identification issue.
RECOVERY_TOLERANCE: Mapping[str, float] = {"K": 0.10, "T1": 0.15, "T2": 0.25, "T3": 0.15, "tau": 0.03}

Source = Literal["fit", "given"]

#: The models a report takes: the paper's two forms or a model of any other structure.
ReportModel = PilotModel | StructureModel


def params_of(model: ReportModel) -> PilotParams | None:
    """The time-constant form of a model (canonical, T1 ≥ T2), or None for complex poles.

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> params_of(PilotCoeffs(A1=1.0, A2=7.0, A3=2.0, A4=5.0, tau=0.3)) is None   # complex poles
    True
    """
    if isinstance(model, PilotParams):
        return model.canonical()
    if isinstance(model, StructureModel):     # precision, gain-nm, lead-nm: another form
        return None
    try:
        return model.to_params()
    except (RealizabilityError, ValueError):
        return None


def model_entry(model: ReportModel) -> dict[str, float]:
    """``{"K", "T1", "T2", "T3", "tau"}`` of a model (coefficients when it has no such form).

    Examples
    --------
    >>> from pilotmodel.model import PilotCoeffs
    >>> sorted(model_entry(PilotCoeffs(A1=1.0, A2=7.0, A3=2.0, A4=5.0, tau=0.3)))
    ['A1', 'A2', 'A3', 'A4', 'tau']
    """
    if isinstance(model, StructureModel):
        return {k: float(v) for k, v in model.values.items()}
    p = params_of(model)
    if p is not None:
        return {k: float(getattr(p, k)) for k in PARAM_NAMES}
    c = model.to_coeffs()
    return {k: float(getattr(c, k)) for k in ("A1", "A2", "A3", "A4", "tau")}


def _short_name(path: str) -> str:
    return path.replace("\\", "/").rsplit("/", 1)[-1] if path else ""


@dataclass(frozen=True, kw_only=True, slots=True)
class RecordingFacts:
    """What a report says about one recording: file, grid, units, ranges.

    Examples
    --------
    >>> import numpy as np
    >>> from pilotmodel.signals import Provenance, Recording
    >>> rec = Recording(t=np.arange(0.0, 10.0, 0.02), u=-np.ones(500), y=np.zeros(500), input_unit="100 ft",
    ...                 provenance=Provenance(file="/data/p01_trial01.csv", pilot="p01"))
    >>> f = RecordingFacts.of(rec)
    >>> f.name, f.n_samples, round(f.rate_hz, 6), f.input_min, f.input_unit, f.signals.input
    ('p01_trial01.csv', 500, 50.0, -1.0, '100 ft', 'input')
    """

    name: str
    file: str
    pilot: str
    trial: str
    format: str
    n_samples: int
    rate_hz: float
    duration_s: float
    input_unit: str
    output_unit: str
    input_min: float
    input_max: float
    output_min: float
    output_max: float
    notes: tuple[str, ...] = ()
    altitude_dev_min_ft: float | None = None
    signals: SignalNames = field(default_factory=lambda: SignalNames(input="input", output="output"))

    @classmethod
    def of(cls, recording: Recording, name: str | None = None) -> RecordingFacts:
        """The facts of ``recording``; ``name`` defaults to its file name (or trial)."""
        prov = recording.provenance
        names = SignalNames.of(recording)  # units too: a "name [unit]" column gives its unit
        alt = None
        if "altitude_dev_ft" in recording.channels:
            dev = np.asarray(recording.channels["altitude_dev_ft"], dtype=float)
            dev = dev[np.isfinite(dev)]
            if dev.size:
                alt = float(np.min(dev))
        return cls(name=name or _short_name(prov.file) or prov.trial or "recording", file=prov.file,
                   pilot=prov.pilot, trial=prov.trial, format=prov.fmt, n_samples=recording.n_samples,
                   rate_hz=recording.rate_hz, duration_s=recording.duration,
                   input_unit=names.input_unit, output_unit=names.output_unit,
                   input_min=float(np.min(recording.u)), input_max=float(np.max(recording.u)),
                   output_min=float(np.min(recording.y)), output_max=float(np.max(recording.y)),
                   notes=tuple(prov.notes), altitude_dev_min_ft=alt, signals=names)

    def renamed(self, name: str) -> RecordingFacts:
        """The same facts under another name (to tell recordings with one file name apart)."""
        return replace(self, name=name)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``altitude_dev_min_ft`` only when the recording has that channel)."""
        out: dict[str, Any] = {
            "file": self.file, "name": self.name, "pilot": self.pilot, "trial": self.trial,
            "format": self.format, "n_samples": self.n_samples, "rate_hz": self.rate_hz,
            "duration_s": self.duration_s, "input_unit": self.input_unit, "output_unit": self.output_unit,
            "input_min": self.input_min, "input_max": self.input_max, "output_min": self.output_min,
            "output_max": self.output_max, "notes": list(self.notes), **self.signals.to_dict()}
        if self.altitude_dev_min_ft is not None:
            out["altitude_dev_min_ft"] = self.altitude_dev_min_ft
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class Goodness:
    """NRMSE fit (%), VAF (%) and RMSE of a model output on one recording (or all together).

    Examples
    --------
    >>> import numpy as np
    >>> y = np.array([0.0, 1.0, 0.0, -1.0])
    >>> g = Goodness.of(y, 0.9 * y, name="trial 1")
    >>> round(g.fit_percent, 6), round(g.vaf, 6), g.to_dict()["name"]
    (90.0, 99.0, 'trial 1')
    """

    fit_percent: float
    vaf: float
    rmse: float
    n_samples: int
    name: str = ""

    @classmethod
    def of(cls, y: NDArray[np.float64], y_model: NDArray[np.float64], *, name: str = "") -> Goodness:
        """The identification's own formulas (:func:`pilotmodel.identify.result.metrics`).

        Examples
        --------
        >>> import numpy as np
        >>> g = Goodness.of(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.0, 2.0, 3.0]))
        >>> g.fit_percent, g.vaf, g.rmse
        (100.0, 100.0, 0.0)
        """
        ym = np.asarray(y, dtype=float).ravel()
        yh = np.asarray(y_model, dtype=float).ravel()
        fitp, vaf, rmse = metrics(ym, yh)
        return cls(fit_percent=fitp, vaf=vaf, rmse=rmse, n_samples=int(ym.size), name=name)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``name`` only when set)."""
        out: dict[str, Any] = {"name": self.name} if self.name else {}
        out.update(fit_percent=self.fit_percent, vaf=self.vaf, rmse=self.rmse, n_samples=self.n_samples)
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class ParamEstimate:
    """One parameter's estimate with its standard error and 95 % interval.

    Examples
    --------
    >>> est = ParamEstimate(name="tau", value=0.667, std=0.002, ci95=(0.663, 0.671))
    >>> est.unit, est.to_dict()
    ('s', {'value': 0.667, 'std': 0.002, 'ci95': [0.663, 0.671], 'unit': 's'})
    """

    name: str
    value: float
    std: float | None = None
    ci95: tuple[float, float] | None = None

    @property
    def unit(self) -> str:
        """Unit from the one parameter table (:func:`pilotmodel.model.parameter_unit`)."""
        return parameter_unit(self.name)

    def to_dict(self) -> dict[str, Any]:
        """``{"value", "std", "ci95", "unit"}`` (std/ci95 only when known)."""
        out: dict[str, Any] = {"value": self.value}
        if self.std is not None:
            out["std"] = self.std
        if self.ci95 is not None:
            out["ci95"] = [self.ci95[0], self.ci95[1]]
        out["unit"] = self.unit
        return out


def _estimates(result: FitResult[Any]) -> tuple[ParamEstimate, ...]:
    if isinstance(result.params, StructureModel):       # the structure's own named parameters
        return tuple(ParamEstimate(name=k, value=float(result.values[k]),
                                   std=None if result.std.get(k) is None else float(result.std[k]),
                                   ci95=None if result.ci95.get(k) is None
                                   else (float(result.ci95[k][0]), float(result.ci95[k][1])))
                     for k in result.names)
    params = params_of(result.params)
    if params is None:  # pragma: no cover - a paper-structure fit always returns real lags
        raise RealizabilityError("the fit returned a model with no time-constant form")
    out = []
    for k in PARAM_NAMES:
        std = result.std.get(k)
        ci = result.ci95.get(k)
        out.append(ParamEstimate(name=k, value=float(getattr(params, k)),
                                 std=None if std is None else float(std),
                                 ci95=None if ci is None else (float(ci[0]), float(ci[1]))))
    return tuple(out)


@dataclass(frozen=True, kw_only=True, slots=True)
class FitFacts:
    """How well the model (fitted or given) explains the recordings.

    For a fit every number is the fit's own (:class:`~pilotmodel.identify.FitResult`); for
    a given model the fit measures come from the identification's formulas, and there are
    no estimates, intervals or information criteria.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> import numpy as np
    >>> from pilotmodel.signals import Recording
    >>> from pilotmodel.simulation import simulate
    >>> t = np.arange(0.0, 10.0, 0.05)
    >>> u = np.where(t >= 1.0, 1.0, 0.0)
    >>> rec = Recording(t=t, u=u, y=simulate(p, t, u).y)
    >>> facts = FitFacts.of_model([rec], [simulate(p, t, u).y], ["trial 1"])
    >>> facts.overall.fit_percent, facts.params is None, facts.aic is None    # a given model
    (100.0, True, True)
    """

    overall: Goodness
    per_recording: tuple[Goodness, ...]
    warnings: tuple[str, ...] = ()
    params: tuple[ParamEstimate, ...] | None = None
    aic: float | None = None
    bic: float | None = None
    method: str | None = None
    recordings: tuple[Mapping[str, Any], ...] = ()
    noise: Mapping[str, Any] | None = None

    @classmethod
    def of_fit(cls, result: FitResult[Any], names: Sequence[str]) -> FitFacts:
        """The facts of a fit (every figure read from ``result``)."""
        per = tuple(Goodness(fit_percent=rf.fit_percent, vaf=rf.vaf, rmse=rf.rmse, n_samples=rf.n_samples,
                             name=n) for rf, n in zip(result.recordings, names, strict=True))
        keep = ("file", "output_offset", "input_offset", "initial_output", "initial_slope")
        recs = tuple({k: v for k, v in rf.to_dict().items() if k in keep} for rf in result.recordings)
        overall = Goodness(fit_percent=result.fit_percent, vaf=result.vaf, rmse=result.rmse,
                           n_samples=result.n_samples)
        return cls(overall=overall, per_recording=per, warnings=tuple(str(w) for w in result.warnings),
                   params=_estimates(result), aic=result.aic, bic=result.bic, method=result.method,
                   recordings=recs, noise=dict(result.noise))

    @classmethod
    def of_model(cls, recordings: Sequence[Recording], outputs: Sequence[NDArray[np.float64]],
                 names: Sequence[str]) -> FitFacts:
        """The facts of a given model's outputs on the recordings."""
        y_all = np.concatenate([r.y for r in recordings])
        overall = Goodness.of(y_all, np.concatenate(list(outputs)))
        per = tuple(Goodness.of(r.y, o, name=n) for r, o, n in zip(recordings, outputs, names, strict=True))
        return cls(overall=overall, per_recording=per)

    def estimate(self, name: str) -> ParamEstimate:
        """The estimate of parameter ``name`` (KeyError for a given model)."""
        for p in self.params or ():
            if p.name == name:
                return p
        raise KeyError(f"no estimate of {name!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the overall measures, ``params`` and the fit's details for a fit."""
        out: dict[str, Any] = {}
        if self.params is not None:
            out["params"] = {p.name: p.to_dict() for p in self.params}
        out.update(fit_percent=self.overall.fit_percent, vaf=self.overall.vaf, rmse=self.overall.rmse)
        if self.params is not None:
            out.update(aic=self.aic, bic=self.bic)
        out["n_samples"] = self.overall.n_samples
        out["warnings"] = list(self.warnings)
        if self.params is not None:
            out.update(method=self.method, recordings=[dict(r) for r in self.recordings],
                       noise=dict(self.noise or {}))
        out["per_recording"] = [g.to_dict() for g in self.per_recording]
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class ModelForms:
    """The model's other forms: coefficients, BP2 + LP2 decomposition, poles, zero, DC gain.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> forms = ModelForms.of(p)
    >>> round(forms.coeffs.A1, 4), round(forms.Q, 4), round(forms.dc_gain, 4), round(forms.zero, 4)
    (6.4286, 0.4157, 0.7333, -0.7317)
    """

    coeffs: PilotCoeffs | None
    omega0: float | None
    Q: float | None
    bandpass_center_gain: float | None
    lowpass_dc_gain: float | None
    f0_hz: float | None
    poles: tuple[complex, ...]
    zero: float
    dc_gain: float
    structure: str = "paper"
    num: tuple[float, ...] = ()
    den: tuple[float, ...] = ()
    tau: float = 0.0

    @classmethod
    def of(cls, model: ReportModel) -> ModelForms:
        """The forms of ``model``; any structure (the coefficients and the BP2 + LP2 split where
        the model is second order, as the paper's eq. (2) is; a third-order precision model has
        none).

        Examples
        --------
        >>> from pilotmodel.model import get_structure
        >>> m = get_structure("precision").model(K=0.42, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3, tau=0.22)
        >>> f = ModelForms.of(m)
        >>> f.coeffs is None, len(f.poles), round(f.zero, 4), round(f.dc_gain, 4), f.to_dict()["structure"]
        (True, 3, -2.0, 0.42, 'precision')
        """
        sm = as_structure_model(model)
        num = np.trim_zeros(np.asarray(sm.num, float), "f")
        den = np.trim_zeros(np.asarray(sm.den, float), "f")
        zeros = np.roots(num) if num.size > 1 else np.zeros(0)
        zero = float(zeros[0].real) if zeros.size == 1 else math.inf
        common: dict[str, Any] = {
            "poles": tuple(complex(p) for p in sm.poles()), "zero": zero, "dc_gain": float(sm.dc_gain),
            "structure": sm.name, "num": tuple(float(v) for v in sm.num),
            "den": tuple(float(v) for v in sm.den), "tau": float(sm.tau)}
        if isinstance(model, PilotParams | PilotCoeffs):
            c = model.to_coeffs()
        elif den.size == 3 and num.size <= 2:      # second order: the paper's coefficient form
            b = np.concatenate([np.zeros(2 - num.size), num]) / den[0]
            c = PilotCoeffs(A1=float(den[1] / den[0]), A2=float(den[2] / den[0]), A3=float(b[0]),
                            A4=float(b[1]), tau=float(sm.tau))
        else:
            return cls(coeffs=None, omega0=None, Q=None, bandpass_center_gain=None, lowpass_dc_gain=None,
                       f0_hz=None, **common)
        d = c.decomposition()
        return cls(coeffs=c, omega0=float(d.omega0), Q=float(d.Q),
                   bandpass_center_gain=float(d.bandpass_center_gain),
                   lowpass_dc_gain=float(d.lowpass_dc_gain), f0_hz=float(d.f0_hz), **common)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``structure``, ``num``, ``den``, ``tau``, ``coefficients``, ``decomposition``
        (null where the model is not second order), ``poles``, ``zero``, ``dc_gain``)."""
        dec = None
        if self.coeffs is not None:
            dec = {"omega0": self.omega0, "f0_hz": self.f0_hz, "Q": self.Q,
                   "bandpass_center_gain": self.bandpass_center_gain,
                   "lowpass_dc_gain": self.lowpass_dc_gain, "tau": float(self.coeffs.tau)}
        return {
            "structure": self.structure, "num": list(self.num), "den": list(self.den), "tau": self.tau,
            "coefficients": (None if self.coeffs is None
                             else {k: float(v) for k, v in self.coeffs.to_dict().items()}),
            "decomposition": dec,
            "poles": [{"re": p.real, "im": p.imag} for p in self.poles],
            "zero": self.zero,
            "dc_gain": self.dc_gain,
        }


@dataclass(frozen=True, kw_only=True, slots=True)
class Recovery:
    """Recovered parameters against a known truth (simulated pilots).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> rec = Recovery.of(p, p.with_(K=0.75, tau=0.67))
    >>> round(rec.errors_percent["K"], 2), round(rec.errors["tau"], 5), rec.within_tolerance
    (2.28, 0.00333, True)
    """

    truth: PilotParams
    errors: Mapping[str, float]
    tolerance: Mapping[str, float] = field(default_factory=lambda: dict(RECOVERY_TOLERANCE))

    @classmethod
    def of(cls, truth: PilotParams, estimate: PilotParams) -> Recovery:
        """Errors: relative for K, T1, T2, T3; absolute (s) for tau."""
        errs = {}
        for k in PARAM_NAMES:
            d = float(getattr(estimate, k)) - float(getattr(truth, k))
            errs[k] = d if k == "tau" else d / float(getattr(truth, k))
        return cls(truth=truth, errors=errs)

    @property
    def errors_percent(self) -> dict[str, float]:
        """Errors in % (tau stays in seconds)."""
        return {k: (v if k == "tau" else 100.0 * v) for k, v in self.errors.items()}

    @property
    def tolerance_percent(self) -> dict[str, float]:
        """Tolerances in % (tau stays in seconds)."""
        return {k: (v if k == "tau" else 100.0 * v) for k, v in self.tolerance.items()}

    @property
    def within_tolerance(self) -> bool:
        """Every parameter within its tolerance."""
        return all(abs(self.errors[k]) <= self.tolerance[k] for k in PARAM_NAMES)


@dataclass(frozen=True, kw_only=True, slots=True)
class TrialRow:
    """One trial's own fit.

    Examples
    --------
    >>> row = TrialRow(name="trial 2", params=(ParamEstimate(name="tau", value=0.61),),
    ...                fit_percent=93.5, vaf=99.5)
    >>> row.estimate("tau").value, row.to_dict()["tau"]
    (0.61, {'value': 0.61, 'unit': 's'})
    """

    name: str
    params: tuple[ParamEstimate, ...]
    fit_percent: float
    vaf: float
    warnings: tuple[str, ...] = ()

    def estimate(self, name: str) -> ParamEstimate:
        """The estimate of parameter ``name``."""
        return next(p for p in self.params if p.name == name)

    def to_dict(self) -> dict[str, Any]:
        """JSON form: name, one entry per parameter, fit_percent, vaf, warnings."""
        return {"name": self.name, **{p.name: p.to_dict() for p in self.params},
                "fit_percent": self.fit_percent, "vaf": self.vaf, "warnings": list(self.warnings)}


@dataclass(frozen=True, kw_only=True, slots=True)
class Trials:
    """The fits trial by trial and, with three or more, the least-squares trend of tau, T1 and K.

    Examples
    --------
    >>> rows = tuple(TrialRow(name=f"trial {i}", params=(ParamEstimate(name="tau", value=0.7 - 0.05 * i),),
    ...                       fit_percent=90.0, vaf=99.0) for i in range(3))
    >>> round(Trials(rows=rows).slope("tau"), 6), Trials(rows=rows[:2]).slope("tau")
    (-0.05, None)
    """

    rows: tuple[TrialRow, ...]

    @classmethod
    def of(cls, results: Sequence[FitResult[Any]], names: Sequence[str]) -> Trials:
        """One row per trial fit."""
        return cls(rows=tuple(TrialRow(name=n, params=_estimates(r), fit_percent=r.fit_percent, vaf=r.vaf,
                                       warnings=tuple(str(w) for w in r.warnings))
                              for r, n in zip(results, names, strict=True)))

    def slope(self, name: str) -> float | None:
        """Least-squares slope of parameter ``name`` per trial (None with fewer than three, or
        when the structure has no such parameter)."""
        if len(self.rows) < 3 or not all(any(p.name == name for p in row.params) for row in self.rows):
            return None
        x = np.arange(len(self.rows), dtype=float)
        return float(np.polyfit(x, [row.estimate(name).value for row in self.rows], 1)[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``rows`` and the slopes ``tau_slope_s_per_trial``, ``T1_slope_s_per_trial``,
        ``K_slope_per_trial``."""
        out: dict[str, Any] = {"rows": [r.to_dict() for r in self.rows]}
        for k in ("tau", "T1", "K"):
            s = self.slope(k)
            if s is not None:
                out[f"{k}_slope{'_s' if k != 'K' else ''}_per_trial"] = s
        return out


@dataclass(frozen=True, kw_only=True, slots=True)
class StateSpaceCheck:
    """The state-space realization against the ideal transfer function (paper Fig. 8).

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> import numpy as np
    >>> from pilotmodel.simulation import verify
    >>> t = np.arange(0.0, 10.0, 0.01)
    >>> check = StateSpaceCheck(verification=verify(p, t, np.where(t >= 1.0, 1.0, 0.0)), recording="step")
    >>> round(check.peak_output, 4), check.to_dict()["max_abs_diff"] < 1e-9   # the lead overshoots K
    (1.0716, True)
    """

    verification: Verification
    recording: str

    @property
    def peak_output(self) -> float:
        """Peak |y| of the ideal response."""
        return float(np.max(np.abs(self.verification.ideal.y)))

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        v = self.verification
        return {"form": v.form, "max_abs_diff": v.max_abs_diff, "relative_max_diff": v.relative_diff,
                "peak_output": self.peak_output, "recording": self.recording}


def _recording_error_percent(row: DelayErrorRow) -> float | None:
    if row.recording_rms is not None and row.recording_range:
        return 100.0 * row.recording_rms / row.recording_range
    return None


@dataclass(frozen=True, kw_only=True, slots=True)
class DelayTable:
    """Error of the model with Padé delays of several orders against the exact delay.

    Rows come from :func:`pilotmodel.delay.delay_error_table` at ``omega0`` and ``2 omega0``
    (the model's pole frequency); the suggested order from :func:`pilotmodel.delay.choose_delay`.

    Examples
    --------
    >>> from pilotmodel.model import PilotParams
    >>> p = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)
    >>> tab = DelayTable.of(p, orders=(2, 3))
    >>> round(tab.omega0, 4), [r.order for r in tab.rows], tab.target_percent
    (2.6726, [2, 3], 5.0)
    """

    rows: tuple[DelayErrorRow, ...]
    omega0: float
    target_percent: float
    choice: DelayChoice

    @classmethod
    def of(cls, model: ReportModel, *, orders: Sequence[int] = (1, 2, 3, 4, 5, 6),
           recording: Recording | None = None, target_percent: float = 5.0) -> DelayTable:
        """The table of ``model`` for Padé ``orders`` (>= 1), on ``recording``'s input when given.

        Examples
        --------
        >>> from pilotmodel.model import PilotParams
        >>> tab = DelayTable.of(PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667),
        ...                     orders=(1, 4))
        >>> [r.order for r in tab.rows], tab.rows[1].step_rms_rel < 0.05, tab.chosen_order
        ([1, 4], True, 3)
        """
        if not orders or any(isinstance(n, bool) or int(n) < 1 for n in orders):
            raise ParameterError(f"orders must be integers >= 1, got {list(orders)!r}")
        den = np.trim_zeros(np.asarray(model.den, float), "f")
        # the poles' geometric-mean frequency (sqrt(A2) for the paper's second order)
        omega0 = float(abs(den[-1] / den[0]) ** (1.0 / (den.size - 1))) if den.size > 1 and den[-1] else 1.0
        rows = delay.delay_error_table(model, [int(n) for n in orders], omega=(omega0, 2.0 * omega0),
                                       recording=recording)
        choice = delay.choose_delay(model, target=target_percent / 100.0)
        return cls(rows=rows, omega0=omega0, target_percent=float(target_percent), choice=choice)

    @property
    def chosen_order(self) -> int:
        """The smallest order whose step RMS error is within the target."""
        return int(self.choice.approximation.order)

    @staticmethod
    def row_entry(row: DelayErrorRow) -> dict[str, Any]:
        """One row as the report shows it (in percent)."""
        return {"order": int(row.order),
                "phase_error_deg_at_omega0": float(row.phase_error_deg[0]),
                "phase_error_deg_at_2omega0": float(row.phase_error_deg[1]),
                "step_max_error_percent": 100.0 * row.step_max_rel,
                "step_rms_error_percent": 100.0 * row.step_rms_rel,
                "recording_rms_error_percent": _recording_error_percent(row)}

    def to_dict(self) -> dict[str, Any]:
        """``{"rows": [...], "omega0", "target_percent", "chosen_order", "choice"}``."""
        return {"rows": [self.row_entry(r) for r in self.rows], "omega0": self.omega0,
                "target_percent": self.target_percent, "chosen_order": self.chosen_order,
                "choice": self.choice.reason}



@dataclass(frozen=True, kw_only=True, slots=True)
class SelectionRow:
    """One structure's line of the model-selection table (a compare row's fit, typed).

    Examples
    --------
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.2)
    >>> row = SelectionRow(structure="gain-nm", model=m, params=(ParamEstimate(name="K", value=2.0),),
    ...                    loglik=10.0, aic=-14.0, bic=-12.0, n_params=3, vaf=95.0)
    >>> row.to_dict()["params"]["K"], row.vaf_validation
    ({'value': 2.0, 'unit': ''}, None)
    """

    structure: str
    model: Any
    params: tuple[ParamEstimate, ...]
    loglik: float
    aic: float
    bic: float
    n_params: int
    vaf: float
    vaf_validation: float | None = None
    median_db: float | None = None
    warnings: tuple[str, ...] = ()
    formula: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the named estimates (value, std, ci95, unit) and the criteria."""
        return {"structure": self.structure, "formula": self.formula,
                "params": {p.name: p.to_dict() for p in self.params},
                "loglik": self.loglik, "aic": self.aic, "bic": self.bic, "n_params": self.n_params,
                "vaf": self.vaf, "vaf_validation": self.vaf_validation, "median_db": self.median_db,
                "warnings": list(self.warnings)}


#: Fewest forcing frequencies a measured frequency response is shown with: a multisine has several
#: sines; one or two "lines" in the input's spectrum of a step trial are not forcing.
MIN_FRF_POINTS = 3

#: Why a Bode figure has no measured points (no multisine forcing found in the recordings).
NO_FRF_REASON = ("the recordings have no multisine forcing (no line in the input's spectrum on whole "
                 "periods of the record, as in the paper's step trials), so there is no measured frequency "
                 "response to draw: the figure shows the fitted models only")


@dataclass(frozen=True, kw_only=True, slots=True)
class ModelSelection:
    """The model-selection table of :func:`pilotmodel.identify.compare.compare` and its choice.

    Attributes
    ----------
    rows : tuple of SelectionRow
        One per structure fitted, in the order asked.
    chosen, reason : str
        The structure chosen and why (compare's own words).
    frf : FRF, optional
        The measured frequency response (None without multisine forcing), its signals named
        after the recording's.
    n_identification, n_validation : int
        Recordings fitted and recordings used only for validation.
    identification, validation : tuple of str
        Their names.

    Examples
    --------
    >>> from pilotmodel.model import get_structure
    >>> m = get_structure("gain-nm").model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.2)
    >>> row = SelectionRow(structure="gain-nm", model=m, params=(), loglik=1.0, aic=-1.0, bic=0.0,
    ...                    n_params=3, vaf=90.0)
    >>> sel = ModelSelection(rows=(row,), chosen="gain-nm", reason="lowest BIC", n_identification=1)
    >>> sel.best.structure, sel.to_dict()["frf"], sel.frf_note == NO_FRF_REASON
    ('gain-nm', None, True)
    """

    rows: tuple[SelectionRow, ...]
    chosen: str
    reason: str
    frf: FRF | None = None
    n_identification: int = 0
    n_validation: int = 0
    identification: tuple[str, ...] = ()
    validation: tuple[str, ...] = ()

    @classmethod
    def of(cls, comparison: Comparison, *, signals: SignalNames | None = None,
           identification: Sequence[str] = (), validation: Sequence[str] = ()) -> ModelSelection:
        """The facts of a comparison (every number read from its rows' :class:`FitResult`).

        A measured response at fewer than :data:`MIN_FRF_POINTS` frequencies (no multisine) is not
        shown: the rows' median |ΔH| against it are left out, and so is that clause of the reason.
        """
        frf = comparison.frf
        reason = comparison.reason
        if frf is not None and frf.omega.size < MIN_FRF_POINTS:
            best = next((r for r in comparison.rows if r.structure == comparison.chosen), None)
            if best is not None and best.median_db is not None:
                reason = reason.replace(f"; median miss of the measured frequency response "
                                        f"{best.median_db:.2f} dB", "")
            frf = None
        rows = []
        for r in comparison.rows:
            res = r.result
            ests = []
            for k in res.names:
                std = res.std.get(k)
                ci = res.ci95.get(k)
                ests.append(ParamEstimate(name=k, value=float(res.values[k]),
                                          std=None if std is None else float(std),
                                          ci95=None if ci is None else (float(ci[0]), float(ci[1]))))
            vv, md = r.vaf_validation, (r.median_db if frf is not None else None)
            rows.append(SelectionRow(structure=r.structure, model=res.params, params=tuple(ests),
                                     loglik=float(res.loglik), aic=float(res.aic), bic=float(res.bic),
                                     n_params=int(res.n_params), vaf=float(res.vaf),
                                     vaf_validation=None if vv is None else float(vv),
                                     median_db=None if md is None else float(md),
                                     warnings=tuple(str(w) for w in res.warnings),
                                     formula=get_structure(r.structure).formula))
        if frf is not None and signals is not None:
            frf = replace(frf, input_name=signals.input, output_name=signals.output)
        return cls(rows=tuple(rows), chosen=comparison.chosen, reason=reason, frf=frf,
                   n_identification=comparison.n_identification, n_validation=comparison.n_validation,
                   identification=tuple(identification), validation=tuple(validation))

    @property
    def best(self) -> SelectionRow:
        """The chosen structure's row."""
        return next(r for r in self.rows if r.structure == self.chosen)

    @property
    def fitted_to(self) -> str:
        """The identification recordings' names, comma-separated."""
        return ", ".join(self.identification)

    @property
    def validated_on(self) -> str:
        """The validation recordings' names, comma-separated."""
        return ", ".join(self.validation)

    @property
    def frf_note(self) -> str | None:
        """Why there are no measured points (None when there are)."""
        return None if self.frf is not None else NO_FRF_REASON

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``chosen``, ``reason``, ``rows``, the recordings, ``frf`` (measured points or null)."""
        out: dict[str, Any] = {
            "chosen": self.chosen, "reason": self.reason, "rows": [r.to_dict() for r in self.rows],
            "n_identification": self.n_identification, "n_validation": self.n_validation,
            "identification": list(self.identification), "validation": list(self.validation),
            "fitted_to": self.fitted_to, "validated_on": self.validated_on,
            "frf": None if self.frf is None else self.frf.to_dict()}
        if self.frf is None:
            out["frf_note"] = NO_FRF_REASON
        return out
