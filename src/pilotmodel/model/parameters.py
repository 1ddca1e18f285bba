"""The one table of model parameters: names, units, meanings, default search bounds and sign rules.

Every structure (:mod:`pilotmodel.model.structures`), the model forms (:mod:`pilotmodel.model.forms`),
the fit and the report read names and units from :data:`PARAMETERS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from .._validate import as_float
from ..errors import ParameterError

__all__ = ["PARAMETERS", "Parameter", "parameter_symbol", "parameter_unit"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Parameter:
    """One named parameter: unit, meaning, default search bounds and sign rule.

    Attributes
    ----------
    name : str
    unit : str
        "" for gains (output unit per input unit), "s", "rad/s", "1/s", ...
    description : str
    bounds : (float, float)
        Default search bounds of a fit.
    rule : {"any", "positive", "nonnegative"}
        What a valid value is (besides finite).
    symbol : str
        How pages and figures write it (``τ`` for tau); "" when that is the name.
    """

    name: str
    unit: str
    description: str
    bounds: tuple[float, float]
    rule: str = "positive"
    symbol: str = ""

    def check(self, value: object, *, where: str = "") -> float:
        """Return ``value`` as a float obeying :attr:`rule` or raise a ParameterError."""
        label = f"{where}{self.name}"
        x = as_float(label, value)
        if self.rule == "positive" and not x > 0.0:
            raise ParameterError(f"{label} must be > 0 ({self.unit or 'no unit'}), got {x!r}")
        if self.rule == "nonnegative" and x < 0.0:
            raise ParameterError(f"{label} must be >= 0 ({self.unit or 'no unit'}), got {x!r}")
        return x


def _p(name: str, unit: str, description: str, bounds: tuple[float, float], rule: str = "positive",
       symbol: str = "") -> Parameter:
    return Parameter(name=name, unit=unit, description=description, bounds=bounds, rule=rule, symbol=symbol)


_INF = math.inf

#: The one table of parameter names, units, descriptions and default bounds.
PARAMETERS: Mapping[str, Parameter] = MappingProxyType({p.name: p for p in (
    _p("K", "", "pilot gain (output unit per input unit)", (-_INF, _INF), "any"),
    _p("T1", "s", "lag time constant of learned routines", (0.01, 10.0)),
    _p("T2", "s", "neuromuscular lag time constant", (0.01, 10.0)),
    _p("T3", "s", "prediction lead time constant", (0.01, 10.0)),
    _p("tau", "s", "transport (effective) delay", (0.0, 1.5), "nonnegative", "τ"),
    _p("A1", "1/s", "denominator coefficient of s (2 zeta omega0)", (1e-4, 1e4)),
    _p("A2", "1/s^2", "denominator constant coefficient (omega0^2)", (1e-6, 1e6)),
    _p("A3", "1/s", "numerator coefficient of s (gain x lead)", (-_INF, _INF), "any"),
    _p("A4", "1/s^2", "numerator constant coefficient (gain x omega0^2)", (-_INF, _INF), "any"),
    _p("omega0", "rad/s", "pole frequency sqrt(A2)", (0.1, 100.0), symbol="ω0"),
    _p("zeta", "", "pole damping ratio A1/(2 omega0)", (0.01, 10.0), symbol="ζ"),
    _p("TL", "s", "lead (equalization) time constant", (0.01, 10.0)),
    _p("TI", "s", "lag (equalization) time constant", (0.01, 10.0)),
    _p("omega_nm", "rad/s", "neuromuscular natural frequency", (1.0, 50.0), symbol="ω_nm"),
    _p("zeta_nm", "", "neuromuscular damping ratio", (0.02, 2.0), symbol="ζ_nm"),
)})


def parameter_unit(name: str) -> str:
    """The unit of a parameter from :data:`PARAMETERS` ("" when unknown or unitless).

    Examples
    --------
    >>> parameter_unit("omega_nm"), parameter_unit("K")
    ('rad/s', '')
    """
    p = PARAMETERS.get(name)
    return p.unit if p is not None else ""


def parameter_symbol(name: str) -> str:
    """How pages and figures write a parameter (:attr:`Parameter.symbol`; the name otherwise).

    Examples
    --------
    >>> parameter_symbol("tau"), parameter_symbol("omega_nm"), parameter_symbol("T1")
    ('τ', 'ω_nm', 'T1')
    """
    p = PARAMETERS.get(name)
    return p.symbol if p is not None and p.symbol else name
