"""The numbers of a report, as the JSON-ready tree written to ``results.json``.

Each function here turns one stage's result into plain dicts, lists, floats
and strings.  The page builder (:mod:`pilotmodel.report.build`) shows numbers
only by looking them up in this tree (:func:`lookup`), so every number on the
page is one of ``results.json``.

Goodness of fit, as MATLAB's System Identification Toolbox reports it:

- fit percent (NRMSE fit) ``100 (1 − ‖y − ŷ‖ / ‖y − mean(y)‖)``;
- VAF ``100 (1 − var(y − ŷ) / var(y))``;
- RMSE ``sqrt(mean((y − ŷ)^2))``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DataError, RealizabilityError
from ..model import PilotCoeffs, PilotModel, PilotParams
from ..signals import Recording

__all__ = [
    "PARAM_NAMES",
    "PARAM_UNITS",
    "goodness_of_fit",
    "jsonable",
    "lookup",
    "model_entry",
    "params_of",
    "recording_entry",
]

#: The five parameters of the time-constant form, in the paper's order.
PARAM_NAMES = ("K", "T1", "T2", "T3", "tau")
#: Their units.
PARAM_UNITS: Mapping[str, str] = {"K": "", "T1": "s", "T2": "s", "T3": "s", "tau": "s"}

_PATH = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def lookup(results: Mapping[str, Any], key: str) -> Any:
    """Return the value at a dotted path of a results tree.

    Paths are written ``a.b.c`` with list items as ``[i]``, e.g.
    ``"fit.params.K.value"`` or ``"trials.rows[2].tau.value"``.

    Raises
    ------
    KeyError
        When the path does not exist (a programming error in a report builder).

    Examples
    --------
    >>> lookup({"fit": {"rows": [{"K": 1.5}]}}, "fit.rows[0].K")
    1.5
    """
    node: Any = results
    for name, index in _PATH.findall(key):
        if name:
            if not isinstance(node, Mapping) or name not in node:
                raise KeyError(f"results have no {key!r} (missing {name!r})")
            node = node[name]
        else:
            if not isinstance(node, list | tuple) or int(index) >= len(node):
                raise KeyError(f"results have no {key!r} (no item {index})")
            node = node[int(index)]
    return node


def jsonable(obj: Any) -> Any:
    """Plain JSON types for ``obj``: numpy values, tuples and mappings converted; NaN/inf → None."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, complex):
        return {"re": jsonable(obj.real), "im": jsonable(obj.imag)}
    return obj


def params_of(model: PilotModel) -> PilotParams | None:
    """The time-constant form of a model (canonical, T1 ≥ T2), or None for complex poles."""
    if isinstance(model, PilotParams):
        return model.canonical()
    try:
        return model.to_params()
    except (RealizabilityError, ValueError):
        return None


def model_entry(model: PilotModel) -> dict[str, Any]:
    """``{"K", "T1", "T2", "T3", "tau"}`` of a model (coefficients when it has no such form)."""
    p = params_of(model)
    if p is not None:
        return {k: float(getattr(p, k)) for k in PARAM_NAMES}
    c = model.to_coeffs()
    return {k: float(getattr(c, k)) for k in ("A1", "A2", "A3", "A4", "tau")}


def model_forms(model: PilotModel) -> dict[str, Any]:
    """Coefficients, decomposition, poles, zero and DC gain of a model."""
    c: PilotCoeffs = model.to_coeffs()
    poles = c.poles()
    return {
        "coefficients": {k: float(v) for k, v in c.to_dict().items()},
        "decomposition": {k: float(v) for k, v in c.decomposition().to_dict().items()},
        "poles": [{"re": float(p.real), "im": float(p.imag)} for p in poles],
        "zero": float(c.zero()),
        "dc_gain": float(c.dc_gain),
    }


def recording_entry(recording: Recording) -> dict[str, Any]:
    """What a report says about one recording: file, grid, units, ranges."""
    prov = recording.provenance
    entry: dict[str, Any] = {
        "file": prov.file,
        "name": _short_name(prov.file) or prov.trial or "recording",
        "pilot": prov.pilot,
        "trial": prov.trial,
        "format": prov.fmt,
        "n_samples": recording.n_samples,
        "rate_hz": recording.rate_hz,
        "duration_s": recording.duration,
        "input_unit": recording.input_unit,
        "output_unit": recording.output_unit,
        "input_min": float(np.min(recording.u)),
        "input_max": float(np.max(recording.u)),
        "output_min": float(np.min(recording.y)),
        "output_max": float(np.max(recording.y)),
        "notes": list(prov.notes),
    }
    if "altitude_dev_ft" in recording.channels:
        dev = np.asarray(recording.channels["altitude_dev_ft"], dtype=float)
        dev = dev[np.isfinite(dev)]
        if dev.size:
            entry["altitude_dev_min_ft"] = float(np.min(dev))
    return entry


def _short_name(path: str) -> str:
    return path.replace("\\", "/").rsplit("/", 1)[-1] if path else ""


def goodness_of_fit(y: ArrayLike, y_model: ArrayLike, *, n_params: int = 5) -> dict[str, float]:
    """Fit percent, VAF, RMSE, AIC and BIC of a model output against a measured one.

    AIC and BIC are those of Gaussian output error with unknown variance:
    ``N ln(RSS/N) + 2k`` and ``N ln(RSS/N) + k ln N``.

    Examples
    --------
    >>> g = goodness_of_fit([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0])
    >>> g["fit_percent"], g["vaf"], g["rmse"]
    (100.0, 100.0, 0.0)
    """
    ym = np.asarray(y, dtype=float).ravel()
    yh = np.asarray(y_model, dtype=float).ravel()
    if ym.shape != yh.shape or ym.size < 2:
        raise DataError(f"goodness of fit needs two outputs of the same length >= 2, got {ym.size} and "
                        f"{yh.size}")
    e = ym - yh
    n = ym.size
    rss = float(e @ e)
    spread = float(np.linalg.norm(ym - ym.mean()))
    var_y = float(np.var(ym))
    fit = 100.0 * (1.0 - math.sqrt(rss) / spread) if spread > 0 else float("nan")
    vaf = 100.0 * (1.0 - float(np.var(e)) / var_y) if var_y > 0 else float("nan")
    ll = n * math.log(rss / n) if rss > 0 else -math.inf
    return {"fit_percent": fit, "vaf": vaf, "rmse": math.sqrt(rss / n),
            "aic": ll + 2 * n_params, "bic": ll + n_params * math.log(n), "n_samples": n}


def param_table(values: Mapping[str, float], std: Mapping[str, float] | None,
                ci95: Mapping[str, Sequence[float]] | None) -> dict[str, dict[str, Any]]:
    """``{name: {"value", "std", "ci95": [lo, hi], "unit"}}`` for the five parameters."""
    out: dict[str, dict[str, Any]] = {}
    for k in PARAM_NAMES:
        entry: dict[str, Any] = {"value": float(values[k])}
        if std is not None and k in std and std[k] is not None:
            entry["std"] = float(std[k])
        if ci95 is not None and k in ci95 and ci95[k] is not None:
            lo, hi = ci95[k]
            entry["ci95"] = [float(lo), float(hi)]
        entry["unit"] = PARAM_UNITS[k]
        out[k] = entry
    return out


def errors_against(truth: Mapping[str, float], est: Mapping[str, float]) -> dict[str, float]:
    """Errors of estimates: relative for K, T1, T2, T3; absolute (s) for tau."""
    out = {}
    for k in PARAM_NAMES:
        d = float(est[k]) - float(truth[k])
        out[k] = d if k == "tau" else d / float(truth[k])
    return out


def as_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """A float array (for series taken from another stage's result)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name} is not an array of numbers") from None
