"""Options of the synthesis (:class:`SynthesisSpec`) and the topology names."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from .eseries import SERIES, TOLERANCE, series_values

__all__ = ["TOPOLOGIES", "SynthesisSpec"]

TOPOLOGIES = ("paper", "state-variable")


@dataclass(frozen=True, kw_only=True, slots=True)
class SynthesisSpec:
    """Options of the synthesis.

    Parameters
    ----------
    topology : {"paper", "state-variable"}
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
        Order of the delay approximation; ``None`` chooses it from ``delay_error``.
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
    """

    topology: str = "paper"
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
    delay_kind: str = "pade"
    r_tolerance: float | None = None
    c_tolerance: float | None = None
    dielectric: str = "PP film"
    series_pairs: bool = True

    def __post_init__(self) -> None:
        if self.topology not in TOPOLOGIES:
            raise ParameterError(f"topology must be one of {', '.join(TOPOLOGIES)}, got {self.topology!r}")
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
        if self.delay_order is not None and (isinstance(self.delay_order, bool) or self.delay_order < 0):
            raise ParameterError(f"delay_order must be an integer >= 0, got {self.delay_order!r}")
        for name in ("r_tolerance", "c_tolerance"):
            x = getattr(self, name)
            if x is not None and not (0 <= x < 0.5):
                raise ParameterError(f"{name} must be in [0, 0.5), got {x!r}")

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
