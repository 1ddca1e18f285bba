"""Fit options: :class:`FitSpec` (bounds, fixed parameters, offsets, initial state, ...)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any, Literal

from .._validate import as_float
from ..errors import ParameterError
from ..model import PARAMETERS, STRUCTURE_NAMES, get_structure

__all__ = ["DEFAULT_BOUNDS", "INITIAL_CHOICES", "NOISE_MODELS", "PARAM_NAMES", "STRUCTURE_CHOICES", "FitSpec",
           "FrozenMap"]

#: What ``structure`` may be: a structure name or "auto" (every structure, lowest BIC chosen).
STRUCTURE_CHOICES = (*STRUCTURE_NAMES, "auto")
#: The noise models of the fit.
NOISE_MODELS = ("ar", "sandwich", "white")
NoiseModel = Literal["ar", "sandwich", "white"]
FitInitial = Literal["estimate", "rest", "window"]
#: What ``initial`` may be.
INITIAL_CHOICES = ("estimate", "rest", "window")


class _Keep(Enum):
    """The "leave this option as it is" default of :meth:`FitSpec.replace`."""

    KEEP = 0


_KEEP = _Keep.KEEP


class FrozenMap(Mapping[str, Any]):
    """A read-only mapping that pickles and deep-copies (a MappingProxyType does neither)."""

    __slots__ = ("_d",)

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        self._d = dict(data or {})

    def __getitem__(self, key: str) -> Any:
        return self._d[key]

    def __iter__(self) -> Any:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __repr__(self) -> str:
        return f"FrozenMap({self._d!r})"

    def __eq__(self, other: object) -> bool:
        return dict(self._d) == (dict(other) if isinstance(other, Mapping) else other)

    def __hash__(self) -> int:
        return hash(tuple(sorted((k, repr(v)) for k, v in self._d.items())))

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenMap, (self._d,))

PARAM_NAMES = ("K", "T1", "T2", "T3", "tau")

#: Default search bounds: wide enough for tracking tasks and for the paper's pilot:
#: tau from 0 to 1.5 s, time constants from 0.01 s to 10 s, K of either sign.
DEFAULT_BOUNDS: Mapping[str, tuple[float, float]] = FrozenMap({
    "K": (-math.inf, math.inf),
    "T1": (0.01, 10.0),
    "T2": (0.01, 10.0),
    "T3": (0.01, 10.0),
    "tau": (0.0, 1.5),
})


#: The most bootstrap refits a fit takes (each is a whole fit: 10,000 take minutes to hours).
MAX_BOOTSTRAP = 10_000


@dataclass(frozen=True, kw_only=True, slots=True)
class FitSpec:
    """How to fit the pilot model to recordings.

    Parameters
    ----------
    structure : str
        The model structure (``paper``, default; ``coeffs``, ``precision``, ``gain-nm``,
        ``lead-nm``; see :data:`pilotmodel.model.STRUCTURES`), or ``auto``: every structure is
        fitted and the one with the lowest BIC is chosen.
    bounds : mapping of str to (float, float), optional
        Lower and upper bounds for any of the structure's parameters (``K, T1, T2, T3, tau``
        for ``paper``; units from :data:`pilotmodel.model.PARAMETERS`); missing keys take the
        structure's default bounds.  Time constants, frequencies and dampings need a finite
        lower bound > 0 and a finite upper bound.
    fixed : mapping of str to float, optional
        Parameters held at a value (e.g. ``{"tau": 0.2}``); they get a standard error of 0.
    offsets : bool
        Estimate a constant output offset (and, with ``initial="rest"``, an input offset).
    initial : {"estimate", "rest", "window"}
        "estimate" (default): the recording need not start at rest; the free-response modes of
        the state at ``t[0]`` are estimated (cheap linear parameters), and the input is taken
        as held at ``u[0]`` before the record.  "rest": the system is at rest at ``t[0]`` with
        zero input (minus its offset) before it.  "window": the recording is a window cut from
        a running experiment (a tracking run after its run-in): the state at ``t[0]`` is
        estimated and nothing is assumed about the input before ``t[0]``; the output over the
        first ``ceil(tau_max / dt)`` samples, which that unknown input drives, is left out of
        the criterion (``tau_max`` the delay's upper bound, or the fixed delay).  Fit %, VAF,
        RMSE, the likelihood, AIC/BIC and the residual statistics are over the samples used
        (``FitResult.n_samples``).  Narrow the delay's bound (``bounds={"tau": (0, 0.5)}``) to
        keep more of a short window.  On a 10.24 s window of a running multisine the default
        assumption left a misfit over the first delay that made ``auto`` choose a larger
        structure (BENCHMARKS.md, "Windows cut from a running multisine").
    bootstrap : int
        Number of bootstrap refits (moving-block residual bootstrap, so coloured residuals
        are respected) for bootstrap standard errors and percentile intervals; 0: none.  The
        refits start at the estimate (local).  Under strongly coloured remnant they covered
        less often than the default Jacobian intervals (BENCHMARKS.md, Identification); the Jacobian
        figures stay in ``FitResult.bootstrap``.  The paper structure's only (not with ``auto``, other
        structures or ``initial="window"``: refused, where it was ignored before).
    seed : int
        Seed of the bootstrap's random generator.
    noise : {"sandwich", "ar", "white"}
        Noise model.  "sandwich" (default): output error (the estimate minimizes the simulated
        output's squared error, so its output-error VAF is that of a plain least-squares fit of
        the structure), intervals from the sandwich (HAC) covariance under an AR model of the
        residuals, honest under coloured remnant.  "ar": an autoregressive model of the
        output-error residuals (order by BIC); when they are coloured the fit is refined on its
        prediction errors (the Gaussian likelihood with that noise model, as a prediction-error
        method does): more efficient under coloured remnant when the structure is right, but it
        weights the fit differently, and with a structural mismatch its output-error VAF can be
        lower.  "white": output error, intervals for independent residuals.
    grid_per_decade : int
        Density of the global search grid of the lags (points per decade, default 12).
    tau_step : float, optional
        Step of the delay grid, s (default: one sample, at least 0.01 s).
    max_starts : int
        Most local refinements started from the best grid points of distinct delay basins (the
        general fit adds the best few local minima of the whole grid on top of these).

    Examples
    --------
    >>> spec = FitSpec(fixed={"tau": 0.2}, bounds={"T1": (0.05, 5.0)})
    >>> spec.bounds["T1"], spec.bounds["tau"], dict(spec.fixed)
    ((0.05, 5.0), (0.0, 1.5), {'tau': 0.2})
    """

    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fixed: Mapping[str, float] = field(default_factory=dict)
    structure: str = "paper"
    offsets: bool = True
    initial: FitInitial = "estimate"
    bootstrap: int = 0
    seed: int = 0
    noise: NoiseModel = "sandwich"
    grid_per_decade: int = 12
    tau_step: float | None = None
    max_starts: int = 3

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURE_CHOICES:
            raise ParameterError(f"structure must be one of {', '.join(STRUCTURE_CHOICES)}, "
                                 f"got {self.structure!r}")
        names = self.names
        merged: dict[str, tuple[float, float]] = {n: PARAMETERS[n].bounds for n in names}
        if self.structure == "paper":
            merged = dict(DEFAULT_BOUNDS)
        for k, v in dict(self.bounds).items():
            if k not in names:
                raise ParameterError(f"bounds: unknown parameter {k!r} for structure "
                                     f"{self.structure!r} (expected one of {names})")
            try:
                lo, hi = (float(x) for x in v)
            except (TypeError, ValueError):
                raise ParameterError(f"bounds[{k!r}] must be a (low, high) pair, got {v!r}") from None
            if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                raise ParameterError(f"bounds[{k!r}] must have low < high, got ({lo!r}, {hi!r})")
            rule = PARAMETERS[k].rule
            unit = PARAMETERS[k].unit
            if rule != "any" and lo < 0:
                raise ParameterError(f"bounds[{k!r}]: the lower bound must be >= 0, got {lo!r}")
            if rule == "positive" and (lo <= 0 or math.isinf(hi)):
                raise ParameterError(f"bounds[{k!r}] must be finite and > 0 ({unit or 'no unit'}), "
                                     f"got ({lo!r}, {hi!r})")
            if rule == "nonnegative" and math.isinf(hi):
                raise ParameterError(f"bounds[{k!r}] must be finite ({unit}), got ({lo!r}, {hi!r})")
            if rule == "positive" and hi / lo > 1e12:
                raise ParameterError(f"bounds[{k!r}] = ({lo!r}, {hi!r}) spans more than 12 decades: "
                                     "a search over it cannot be resolved; give a range of at most "
                                     "12 decades")
            merged[k] = (lo, hi)
        fixed: dict[str, float] = {}
        for k, val in dict(self.fixed).items():
            if k not in names:
                raise ParameterError(f"fixed: unknown parameter {k!r} for structure "
                                     f"{self.structure!r} (expected one of {names})")
            x = as_float(f"fixed {k}", val)
            rule = PARAMETERS[k].rule
            if rule == "positive" and x <= 0:
                raise ParameterError(f"fixed {k} must be > 0 {PARAMETERS[k].unit}, got {x!r}".rstrip())
            if rule == "nonnegative" and x < 0:
                raise ParameterError(f"fixed {k} must be >= 0 {PARAMETERS[k].unit}, got {x!r}".rstrip())
            if k == "K" and x == 0:
                raise ParameterError("fixed K must not be 0 (the model would be zero)")
            fixed[k] = x
        if self.initial not in INITIAL_CHOICES:
            raise ParameterError(f"initial must be 'estimate', 'rest' or 'window', got {self.initial!r}")
        if self.noise not in NOISE_MODELS:
            raise ParameterError(f"noise must be 'ar', 'sandwich' or 'white', got {self.noise!r}")
        for name in ("bootstrap", "seed", "grid_per_decade", "max_starts"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int):
                raise ParameterError(f"{name} must be an integer, got {val!r}")
        if self.seed < 0:
            raise ParameterError(f"seed must be >= 0 (a bootstrap seed), got {self.seed}")
        if not 0 <= self.bootstrap <= MAX_BOOTSTRAP:
            raise ParameterError(f"bootstrap must be between 0 and {MAX_BOOTSTRAP} refits (each is a whole "
                                 f"fit), got {self.bootstrap}")
        if self.bootstrap and (self.structure != "paper" or self.initial == "window"):
            raise ParameterError(
                f"bootstrap={self.bootstrap}: the moving-block bootstrap refits the paper structure with "
                f"initial 'estimate' or 'rest', not structure {self.structure!r} with initial "
                f"{self.initial!r} (its intervals are the sandwich and line-profile ones): drop it")
        if not 3 <= self.grid_per_decade <= 60:
            raise ParameterError(f"grid_per_decade must be in 3..60, got {self.grid_per_decade}")
        if self.max_starts < 1:
            raise ParameterError(f"max_starts must be >= 1, got {self.max_starts}")
        if self.tau_step is not None and not as_float("tau_step", self.tau_step) > 0:
            raise ParameterError(f"tau_step must be > 0 s, got {self.tau_step!r}")
        object.__setattr__(self, "bounds", FrozenMap(merged))
        object.__setattr__(self, "fixed", FrozenMap(fixed))

    @property
    def names(self) -> tuple[str, ...]:
        """The structure's parameter names (for ``auto``: those of every structure)."""
        if self.structure == "auto":
            seen: dict[str, None] = {}
            for n in STRUCTURE_NAMES:
                seen.update(dict.fromkeys(get_structure(n).names))
            return tuple(seen)
        return get_structure(self.structure).names

    @property
    def free(self) -> tuple[str, ...]:
        """The parameters estimated (not fixed), in the structure's order (K, T1, T2, T3, tau)."""
        return tuple(k for k in self.names if k not in self.fixed)

    def for_structure(self, name: str) -> FitSpec:
        """The options restricted to one structure (bounds and fixed values it has; the bootstrap
        where the structure has one: the paper's, not of a window)."""
        names = get_structure(name).names
        bounds = {k: v for k, v in self._explicit_bounds().items() if k in names}
        fixed = {k: v for k, v in self.fixed.items() if k in names}
        boot = self.bootstrap if name == "paper" and self.initial != "window" else 0
        return replace(self, structure=name, bounds=bounds, fixed=fixed, bootstrap=boot)

    def _explicit_bounds(self) -> dict[str, tuple[float, float]]:
        """The bounds that differ from the structure's defaults (those the user gave)."""
        own = DEFAULT_BOUNDS if self.structure == "paper" else {n: PARAMETERS[n].bounds for n in self.names}
        return {k: v for k, v in self.bounds.items() if v != own.get(k)}

    def replace(self, *, bounds: Mapping[str, tuple[float, float]] | _Keep = _KEEP,
                fixed: Mapping[str, float] | _Keep = _KEEP, structure: str | _Keep = _KEEP,
                offsets: bool | _Keep = _KEEP, initial: FitInitial | _Keep = _KEEP,
                bootstrap: int | _Keep = _KEEP, seed: int | _Keep = _KEEP, noise: NoiseModel | _Keep = _KEEP,
                grid_per_decade: int | _Keep = _KEEP, tau_step: float | _Keep | None = _KEEP,
                max_starts: int | _Keep = _KEEP) -> FitSpec:
        """Return a copy with some options changed, validated again (a new ``structure`` keeps only
        the bounds that were given explicitly).

        Examples
        --------
        >>> spec = FitSpec(noise="white").replace(structure="precision", max_starts=5)
        >>> spec.structure, spec.max_starts, spec.noise
        ('precision', 5, 'white')
        """
        given: dict[str, Any] = {
            "bounds": bounds, "fixed": fixed, "structure": structure, "offsets": offsets,
            "initial": initial, "bootstrap": bootstrap, "seed": seed, "noise": noise,
            "grid_per_decade": grid_per_decade, "tau_step": tau_step, "max_starts": max_starts}
        changes = {k: v for k, v in given.items() if v is not _KEEP}
        if "structure" in changes and "bounds" not in changes and changes["structure"] != self.structure:
            changes["bounds"] = self._explicit_bounds()
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The options as plain JSON-ready values (infinite bounds as None)."""
        def num(x: float) -> float | None:
            return None if math.isinf(x) else x
        return {
            "bounds": {k: [num(lo), num(hi)] for k, (lo, hi) in self.bounds.items()},
            "fixed": dict(self.fixed), "structure": self.structure, "offsets": self.offsets,
            "initial": self.initial,
            "bootstrap": self.bootstrap, "seed": self.seed, "noise": self.noise,
            "grid_per_decade": self.grid_per_decade, "tau_step": self.tau_step,
            "max_starts": self.max_starts,
        }
