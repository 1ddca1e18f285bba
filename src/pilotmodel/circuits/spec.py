"""Options of a realization: the synthesis (:class:`SynthesisSpec`), the SPICE verification
(:class:`VerificationSpec`) and the Monte Carlo (:class:`MonteCarloSpec`); the topology names
and the delay kinds."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from ..allpass import KINDS, MAX_ORDER, DelayKind, check_order
from ..errors import ParameterError
from .eseries import SERIES, TOLERANCE, series_values
from .opamps import MODEL_KINDS, ModelKind

__all__ = [
    "DELAY_KINDS",
    "MAX_DELAY_ORDER",
    "MAX_MONTE_CARLO_RUNS",
    "SECOND_ORDER_TOPOLOGIES",
    "TOPOLOGIES",
    "DelayKind",
    "MonteCarloSpec",
    "SynthesisSpec",
    "TopologyName",
    "VerificationSpec",
]

#: Highest order of the delay approximation a circuit is built with (that of
#: :mod:`pilotmodel.allpass`: beyond it the Padé denominator's roots lose their accuracy).
MAX_DELAY_ORDER = MAX_ORDER

#: Names of the circuit topologies (one module each in :mod:`pilotmodel.circuits.topologies`).
TopologyName = Literal["paper", "state-variable", "cascade"]

TOPOLOGIES: tuple[TopologyName, ...] = get_args(TopologyName)
#: The topologies of the second-order form (A3 s + A4)/(s^2 + A1 s + A2), compared side by side.
SECOND_ORDER_TOPOLOGIES: tuple[TopologyName, ...] = ("paper", "state-variable")
#: Kinds of rational delay built as all-pass sections (:data:`pilotmodel.allpass.KINDS`).
DELAY_KINDS: tuple[DelayKind, ...] = tuple(KINDS)


@dataclass(frozen=True, kw_only=True, slots=True)
class SynthesisSpec:
    """Options of the synthesis.

    Parameters
    ----------
    topology : {"paper", "state-variable", "cascade"}
        ``"cascade"`` builds any stable num/den as first- and second-order sections.
    series, cap_series : str
        E-series of the resistors (default E96) and capacitors (default E24).
    r_min, r_max : float
        Allowed resistor range, Ω (default 10 kΩ .. 1 MΩ).
    c_min, c_max : float
        Capacitor range searched, F (default 10 nF .. 10 µF, film capacitors).
    capacitor : float, optional
        Impedance level as a capacitor value, F: the capacitors are taken from
        [capacitor, 10 capacitor] instead of [c_min, c_max].
    unit_resistor : float
        Resistor of the summers, inverters and all-pass summers, Ω (100 kΩ).
    delay_order : int, optional
        Order of the delay approximation, 0 .. :data:`MAX_DELAY_ORDER`; ``None`` chooses it
        from ``delay_error``.
    delay_error : float
        Target RMS step error as a fraction of its peak (default 0.05).
    delay_kind : {"pade", "cascade"}
    r_tolerance, c_tolerance : float, optional
        Part tolerances (fractions); default the series' (E96 1 %, E24 5 %).
    dielectric : str
        Capacitor dielectric for the bill of materials (default polypropylene film).
    series_pairs : bool
        Allow a resistor to be built as two series parts (``R2`` + ``R2_2``) where one
        standard value per resistor misses the stage coefficients by more than 0.2 %.

    Examples
    --------
    >>> spec = SynthesisSpec(series="e24", delay_order=2)
    >>> spec.series, spec.resistor_tolerance, spec.capacitor_tolerance
    ('E24', 0.05, 0.05)
    >>> spec.with_options(topology="state-variable").topology
    'state-variable'
    """

    topology: TopologyName = "paper"
    series: str = "E96"
    cap_series: str = "E24"
    r_min: float = 10e3
    r_max: float = 1e6
    c_min: float = 10e-9
    c_max: float = 10e-6
    capacitor: float | None = None
    unit_resistor: float = 100e3
    delay_order: int | None = None
    delay_error: float = 0.05
    delay_kind: DelayKind = "pade"
    r_tolerance: float | None = None
    c_tolerance: float | None = None
    dielectric: str = "PP film"
    series_pairs: bool = True

    def __post_init__(self) -> None:
        if self.topology not in TOPOLOGIES:
            raise ParameterError(f"topology must be one of {', '.join(TOPOLOGIES)}, got {self.topology!r}")
        if self.delay_kind not in DELAY_KINDS:
            raise ParameterError(
                f"delay_kind must be one of {', '.join(DELAY_KINDS)}, got {self.delay_kind!r}"
            )
        for name in ("series", "cap_series"):
            v = str(getattr(self, name)).upper()
            if v not in SERIES:
                raise ParameterError(
                    f"{name} must be one of {', '.join(SERIES)}, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, v)
        for name in ("r_min", "r_max", "c_min", "c_max", "unit_resistor", "delay_error"):
            x = getattr(self, name)
            if not (isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {x!r}")
        if self.r_min >= self.r_max:
            raise ParameterError(f"r_min must be < r_max, got {self.r_min!r} >= {self.r_max!r}")
        if self.c_min > self.c_max:
            raise ParameterError(f"c_min must be <= c_max, got {self.c_min!r} > {self.c_max!r}")
        if self.capacitor is not None and not (math.isfinite(self.capacitor) and self.capacitor > 0):
            raise ParameterError(f"capacitor must be a finite number > 0, got {self.capacitor!r}")
        if self.delay_order is not None:
            object.__setattr__(self, "delay_order", check_order(self.delay_order, "delay_order"))
        for name in ("r_tolerance", "c_tolerance"):
            x = getattr(self, name)
            if x is not None and not (0 <= x < 0.5):
                raise ParameterError(f"{name} must be in [0, 0.5), got {x!r}")

    def with_options(
        self,
        *,
        topology: TopologyName | None = None,
        delay_order: int | None = None,
        delay_kind: DelayKind | None = None,
    ) -> SynthesisSpec:
        """A copy with the given options changed (the others as they are).

        Parameters
        ----------
        topology : {"paper", "state-variable"}, optional
        delay_order : int, optional
        delay_kind : {"pade", "cascade"}, optional

        Returns
        -------
        SynthesisSpec
            Checked again as a new spec.

        Examples
        --------
        >>> SynthesisSpec().with_options(delay_order=4).delay_order
        4
        """
        return replace(
            self,
            topology=self.topology if topology is None else topology,
            delay_order=self.delay_order if delay_order is None else delay_order,
            delay_kind=self.delay_kind if delay_kind is None else delay_kind,
        )

    @property
    def resistor_tolerance(self) -> float:
        """Resistor tolerance used (fraction)."""
        return TOLERANCE[self.series] if self.r_tolerance is None else float(self.r_tolerance)

    @property
    def capacitor_tolerance(self) -> float:
        """Capacitor tolerance used (fraction)."""
        return TOLERANCE[self.cap_series] if self.c_tolerance is None else float(self.c_tolerance)

    def capacitor_candidates(self) -> NDArray[np.float64]:
        """Capacitor values searched, F."""
        lo, hi = (
            (self.capacitor, 10 * self.capacitor) if self.capacitor is not None else (self.c_min, self.c_max)
        )
        vals = series_values(self.cap_series, lo, hi)
        if not vals:
            raise ParameterError(f"no {self.cap_series} capacitor between {lo:g} F and {hi:g} F")
        return np.array(vals)


def _positive(name: str, x: object) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float) or not (math.isfinite(x) and x > 0):
        raise ParameterError(f"{name} must be a finite number > 0, got {x!r}")
    return float(x)


@dataclass(frozen=True, kw_only=True, slots=True)
class VerificationSpec:
    """What :func:`~pilotmodel.circuits.realize` checks and builds besides the circuit deck.

    Parameters
    ----------
    spice : bool
        Run the circuit's transient (and AC) in SPICE and compare with the models.
    ac : bool
        Also the AC sweep (0.001 .. 100 Hz).
    laplace : bool
        Also build (and with ``spice`` run) the Laplace-source deck (s_xfer + exact delay).
    ltspice : bool
        Also build an LTspice-compatible netlist.
    bias_threshold : float
        DC error, V, above which the input-bias check warns (PilotModelWarning).

    Examples
    --------
    >>> VerificationSpec(spice=False).ac
    True
    >>> VerificationSpec(bias_threshold=0)
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: bias_threshold must be a finite number > 0, got 0
    """

    spice: bool = True
    ac: bool = True
    laplace: bool = True
    ltspice: bool = False
    bias_threshold: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "bias_threshold", _positive("bias_threshold", self.bias_threshold))


#: The most Monte Carlo draws a run takes: at 10,000 the standard error of a yield figure is at
#: most 0.5 percentage points; a million draws of SPICE runs would take hours, not a figure more.
MAX_MONTE_CARLO_RUNS = 10_000


@dataclass(frozen=True, kw_only=True, slots=True)
class MonteCarloSpec:
    """Options of the Monte Carlo over the part tolerances.

    Parameters
    ----------
    runs : int
        Number of draws, 1 to :data:`MAX_MONTE_CARLO_RUNS` (200 or more for a yield figure).
    limit : float
        Yield limit on the NRMSE against the rational-delay model (fraction of range).
    seed : int or None
        Seed of the draws (an integer >= 0; None: fresh entropy, not reproducible).
    opamp_kind : {"single-pole", "ideal", "boyle"}
        Op-amp model of the SPICE runs; default single-pole (A0, GBW, Ro), since at sub-hertz
        frequencies the spread comes from the passives and the macromodel is ten times slower.
    max_step : float
        Output/integration step of the SPICE runs, s.
    chunk, workers : int
        Runs per ngspice process, and processes at a time.

    Examples
    --------
    >>> MonteCarloSpec(runs=50, seed=3).limit
    0.02
    >>> MonteCarloSpec(runs=10, seed=-1)
    Traceback (most recent call last):
    ...
    pilotmodel.errors.ParameterError: Monte Carlo seed must be an integer >= 0 or None, got -1
    """

    runs: int = 200
    limit: float = 0.02
    seed: int | None = 0
    opamp_kind: ModelKind = "single-pole"
    max_step: float = 5e-3
    chunk: int = 25
    workers: int = 2

    def __post_init__(self) -> None:
        for name in ("runs", "chunk", "workers"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                what = "number of Monte Carlo runs" if name == "runs" else f"Monte Carlo {name}"
                raise ParameterError(f"{what} must be an integer >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.runs > MAX_MONTE_CARLO_RUNS:
            raise ParameterError(f"number of Monte Carlo runs must be <= {MAX_MONTE_CARLO_RUNS} (a yield "
                                 f"figure's standard error is below 0.5 points there), got {self.runs}")
        seed = self.seed
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
                raise ParameterError(f"Monte Carlo seed must be an integer >= 0 or None, got {seed!r}")
            object.__setattr__(self, "seed", int(seed))
        if self.opamp_kind not in MODEL_KINDS:
            raise ParameterError(
                f"Monte Carlo op-amp model must be one of {', '.join(MODEL_KINDS)}, got {self.opamp_kind!r}"
            )
        object.__setattr__(self, "limit", _positive("Monte Carlo yield limit", self.limit))
        object.__setattr__(self, "max_step", _positive("Monte Carlo max_step", self.max_step))
