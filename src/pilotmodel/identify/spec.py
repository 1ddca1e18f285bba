"""Fit options: :class:`FitSpec` (bounds, fixed parameters, offsets, initial state, ...)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

from .._validate import as_float
from ..errors import ParameterError

__all__ = ["DEFAULT_BOUNDS", "PARAM_NAMES", "FitSpec"]

PARAM_NAMES = ("K", "T1", "T2", "T3", "tau")

#: Default search bounds: wide enough for tracking tasks and for the paper's pilot:
#: tau from 0 to 1.5 s, time constants from 0.01 s to 10 s, K of either sign.
DEFAULT_BOUNDS: Mapping[str, tuple[float, float]] = MappingProxyType({
    "K": (-math.inf, math.inf),
    "T1": (0.01, 10.0),
    "T2": (0.01, 10.0),
    "T3": (0.01, 10.0),
    "tau": (0.0, 1.5),
})


@dataclass(frozen=True, kw_only=True, slots=True)
class FitSpec:
    """How to fit the pilot model to recordings.

    Parameters
    ----------
    bounds : mapping of str to (float, float), optional
        Lower and upper bounds for any of ``K, T1, T2, T3, tau`` (s for times); missing keys
        take :data:`DEFAULT_BOUNDS`.  Time constants need a lower bound > 0.
    fixed : mapping of str to float, optional
        Parameters held at a value (e.g. ``{"tau": 0.2}``); they get a standard error of 0.
    offsets : bool
        Estimate a constant output offset (and, with ``initial="rest"``, an input offset).
    initial : {"estimate", "rest"}
        "estimate" (default): the recording need not start at rest; the two free-response
        modes of the state at ``t[0]`` are estimated (cheap linear parameters), and the input
        is taken as held at ``u[0]`` before the record.  "rest": the system is at rest at
        ``t[0]`` with zero input (minus its offset) before it.
    bootstrap : int
        Number of bootstrap refits (moving-block residual bootstrap, so coloured residuals
        are respected) for bootstrap standard errors and percentile intervals; 0: none.  The
        refits start at the estimate (local).  Under strongly coloured remnant they covered
        less often than the default Jacobian intervals (BENCHMARKS.md, Identification); the Jacobian
        figures stay in ``FitResult.bootstrap``.
    seed : int
        Seed of the bootstrap's random generator.
    noise : {"ar", "sandwich", "white"}
        Noise model.  "ar" (default): an autoregressive model of the output-error residuals
        (order by BIC); when they are coloured the fit is refined on its prediction errors
        (the Gaussian likelihood with that noise model, as a prediction-error method does), so
        it stays efficient under coloured remnant, and the intervals use the sandwich
        covariance of what is left.  "sandwich": plain output error, intervals from the
        sandwich covariance under an AR model of the residuals.  "white": plain output error,
        intervals for independent residuals.
    grid_per_decade : int
        Density of the global search grid of the lags (points per decade, default 12).
    tau_step : float, optional
        Step of the delay grid, s (default: one sample, at least 0.01 s).
    max_starts : int
        Most local refinements started from the best grid points of distinct delay basins.

    Examples
    --------
    >>> spec = FitSpec(fixed={"tau": 0.2}, bounds={"T1": (0.05, 5.0)})
    >>> spec.bounds["T1"], spec.bounds["tau"], dict(spec.fixed)
    ((0.05, 5.0), (0.0, 1.5), {'tau': 0.2})
    """

    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fixed: Mapping[str, float] = field(default_factory=dict)
    offsets: bool = True
    initial: str = "estimate"
    bootstrap: int = 0
    seed: int = 0
    noise: str = "ar"
    grid_per_decade: int = 12
    tau_step: float | None = None
    max_starts: int = 3

    def __post_init__(self) -> None:
        merged: dict[str, tuple[float, float]] = dict(DEFAULT_BOUNDS)
        for k, v in dict(self.bounds).items():
            if k not in PARAM_NAMES:
                raise ParameterError(f"bounds: unknown parameter {k!r} (expected one of {PARAM_NAMES})")
            try:
                lo, hi = (float(x) for x in v)
            except (TypeError, ValueError):
                raise ParameterError(f"bounds[{k!r}] must be a (low, high) pair, got {v!r}") from None
            if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                raise ParameterError(f"bounds[{k!r}] must have low < high, got ({lo!r}, {hi!r})")
            if k != "K" and lo < 0:
                raise ParameterError(f"bounds[{k!r}]: the lower bound must be >= 0, got {lo!r}")
            if k in ("T1", "T2", "T3") and (lo <= 0 or math.isinf(hi)):
                raise ParameterError(f"bounds[{k!r}] must be finite and > 0 (s), got ({lo!r}, {hi!r})")
            if k == "tau" and math.isinf(hi):
                raise ParameterError(f"bounds['tau'] must be finite (s), got ({lo!r}, {hi!r})")
            merged[k] = (lo, hi)
        fixed: dict[str, float] = {}
        for k, val in dict(self.fixed).items():
            if k not in PARAM_NAMES:
                raise ParameterError(f"fixed: unknown parameter {k!r} (expected one of {PARAM_NAMES})")
            x = as_float(f"fixed {k}", val)
            if k in ("T1", "T2", "T3") and x <= 0:
                raise ParameterError(f"fixed {k} must be > 0 s, got {x!r}")
            if k == "tau" and x < 0:
                raise ParameterError(f"fixed tau must be >= 0 s, got {x!r}")
            if k == "K" and x == 0:
                raise ParameterError("fixed K must not be 0 (the model would be zero)")
            fixed[k] = x
        if self.initial not in ("estimate", "rest"):
            raise ParameterError(f"initial must be 'estimate' or 'rest', got {self.initial!r}")
        if self.noise not in ("ar", "sandwich", "white"):
            raise ParameterError(f"noise must be 'ar', 'sandwich' or 'white', got {self.noise!r}")
        for name in ("bootstrap", "seed", "grid_per_decade", "max_starts"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int):
                raise ParameterError(f"{name} must be an integer, got {val!r}")
        if self.bootstrap < 0:
            raise ParameterError(f"bootstrap must be >= 0, got {self.bootstrap}")
        if not 3 <= self.grid_per_decade <= 60:
            raise ParameterError(f"grid_per_decade must be in 3..60, got {self.grid_per_decade}")
        if self.max_starts < 1:
            raise ParameterError(f"max_starts must be >= 1, got {self.max_starts}")
        if self.tau_step is not None and not as_float("tau_step", self.tau_step) > 0:
            raise ParameterError(f"tau_step must be > 0 s, got {self.tau_step!r}")
        object.__setattr__(self, "bounds", MappingProxyType(merged))
        object.__setattr__(self, "fixed", MappingProxyType(fixed))

    @property
    def free(self) -> tuple[str, ...]:
        """The parameters estimated (not fixed), in the order K, T1, T2, T3, tau."""
        return tuple(k for k in PARAM_NAMES if k not in self.fixed)

    def replace(self, **changes: Any) -> FitSpec:
        """Return a copy with some options changed."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The options as plain JSON-ready values (infinite bounds as None)."""
        def num(x: float) -> float | None:
            return None if math.isinf(x) else x
        return {
            "bounds": {k: [num(lo), num(hi)] for k, (lo, hi) in self.bounds.items()},
            "fixed": dict(self.fixed), "offsets": self.offsets, "initial": self.initial,
            "bootstrap": self.bootstrap, "seed": self.seed, "noise": self.noise,
            "grid_per_decade": self.grid_per_decade, "tau_step": self.tau_step,
            "max_starts": self.max_starts,
        }
