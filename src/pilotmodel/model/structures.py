"""Model structures: named parameters with units and bounds, a rational transfer function times a delay.

Every pilot model is ``F(s) = N(s)/D(s) e^(-tau s)``.  A :class:`Structure` says how the
polynomials N and D follow from named parameters (each with its unit, description and default
search bounds); a :class:`StructureModel` is a structure with values.  Five structures are
built in (:data:`STRUCTURES`):

========== ==================================================================================
name       F(s)
========== ==================================================================================
paper      K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)  (real lags)
coeffs     (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)  (complex poles allowed; also omega0, zeta)
precision  K (TL s + 1)/(TI s + 1) omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + omega_nm^2) e^(-tau s)
gain-nm    K omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + omega_nm^2) e^(-tau s)
lead-nm    K (TL s + 1) omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + omega_nm^2) e^(-tau s)
========== ==================================================================================

:data:`PARAMETERS` is the one table of parameter names, units and descriptions; reports and
studies read units from it.  Anything with ``num``, ``den`` and ``tau`` is a
:class:`TransferModel` (PilotParams, PilotCoeffs and StructureModel all are).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from .forms import PilotCoeffs, PilotParams, model_from_dict
from .parameters import PARAMETERS, Parameter, parameter_unit

__all__ = ["PARAMETERS", "STRUCTURES", "STRUCTURE_NAMES", "Parameter", "Structure", "StructureModel",
           "TransferModel", "as_structure_model", "freqresp", "get_structure", "model_json",
           "parameter_unit", "structure_model", "transfer_model_from_dict"]

Poly = NDArray[np.float64]


@runtime_checkable
class TransferModel(Protocol):
    """Any model ``num(s)/den(s) e^(-tau s)``: polynomials in descending powers of s.

    ``den`` need not be monic; consumers must not assume it is.
    """

    @property
    def num(self) -> NDArray[np.float64]: ...

    @property
    def den(self) -> NDArray[np.float64]: ...

    @property
    def tau(self) -> float: ...


def _nm(w: float, z: float) -> Poly:
    return np.array([1.0, 2.0 * z * w, w * w])


def _paper(v: Mapping[str, float]) -> tuple[Poly, Poly]:
    K, T1, T2, T3 = v["K"], v["T1"], v["T2"], v["T3"]
    return np.array([K * T3, K]), np.array([T1 * T2, T1 + T2, 1.0])


def _coeffs(v: Mapping[str, float]) -> tuple[Poly, Poly]:
    return np.array([v["A3"], v["A4"]]), np.array([1.0, v["A1"], v["A2"]])


def _precision(v: Mapping[str, float]) -> tuple[Poly, Poly]:
    w = v["omega_nm"]
    g = v["K"] * w * w
    return np.array([g * v["TL"], g]), np.convolve([v["TI"], 1.0], _nm(w, v["zeta_nm"]))


def _gain_nm(v: Mapping[str, float]) -> tuple[Poly, Poly]:
    w = v["omega_nm"]
    return np.array([v["K"] * w * w]), _nm(w, v["zeta_nm"])


def _lead_nm(v: Mapping[str, float]) -> tuple[Poly, Poly]:
    w = v["omega_nm"]
    g = v["K"] * w * w
    return np.array([g * v["TL"], g]), _nm(w, v["zeta_nm"])


def _derived_coeffs(v: Mapping[str, float]) -> dict[str, float]:
    w0 = math.sqrt(v["A2"])
    return {"omega0": w0, "zeta": v["A1"] / (2.0 * w0)}


def _derived_none(v: Mapping[str, float]) -> dict[str, float]:
    return {}


@dataclass(frozen=True, kw_only=True, slots=True, repr=False)
class Structure:
    """A model structure: named parameters and ``F(s) = N(s)/D(s) e^(-tau s)`` in terms of them.

    Attributes
    ----------
    name : str
        Short name (``paper``, ``coeffs``, ``precision``, ``gain-nm``, ``lead-nm``).
    formula : str
        The transfer function as text.
    names : tuple of str
        Parameter names in order; ``tau`` is always the last.
    tf : callable
        ``values -> (num, den)`` (descending powers of s, delay excluded).
    derived : callable
        ``values -> dict`` of other views of the parameters (e.g. omega0, zeta of ``coeffs``).

    Examples
    --------
    >>> s = get_structure("gain-nm")
    >>> s.names
    ('K', 'omega_nm', 'zeta_nm', 'tau')
    >>> m = s.model(K=2.0, omega_nm=10.0, zeta_nm=0.3, tau=0.2)
    >>> m.num.tolist(), m.den.tolist()
    ([200.0], [1.0, 6.0, 100.0])
    >>> round(float(abs(m.freqresp(0.0))), 12)
    2.0
    """

    name: str
    formula: str
    names: tuple[str, ...]
    tf: Callable[[Mapping[str, float]], tuple[Poly, Poly]]
    derived: Callable[[Mapping[str, float]], dict[str, float]] = _derived_none
    description: str = ""

    def __repr__(self) -> str:
        return f"Structure({self.name!r})"

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        """The parameters with units, descriptions and default bounds (from :data:`PARAMETERS`)."""
        return tuple(PARAMETERS[n] for n in self.names)

    @property
    def default_bounds(self) -> dict[str, tuple[float, float]]:
        """Default search bounds of every parameter."""
        return {p.name: p.bounds for p in self.parameters}

    @property
    def units(self) -> dict[str, str]:
        """Unit of every parameter."""
        return {p.name: p.unit for p in self.parameters}

    def check(self, values: Mapping[str, object], *, where: str = "") -> dict[str, float]:
        """Validate a full set of values; return them as floats in :attr:`names` order."""
        missing = [n for n in self.names if n not in values and n != "tau"]
        if missing:
            raise ParameterError(f"{where}structure {self.name!r} needs the parameters "
                                 f"{', '.join(self.names)}; missing {', '.join(missing)}")
        extra = sorted(set(map(str, values)) - set(self.names))
        if extra:
            raise ParameterError(f"{where}structure {self.name!r} has no parameter(s) "
                                 f"{', '.join(extra)} (it has {', '.join(self.names)})")
        out = {n: PARAMETERS[n].check(values.get(n, 0.0), where=where) for n in self.names}
        num, den = self.tf(out)
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))) or den[0] == 0.0:
            raise ParameterError(f"{where}structure {self.name!r}: the values {out} overflow its "
                                 "transfer-function coefficients")
        return out

    def model(self, values: Mapping[str, object] | None = None, /, **kw: object) -> StructureModel:
        """A :class:`StructureModel` of this structure (values as a mapping or keywords)."""
        vals = dict(values or {})
        vals.update(kw)
        return StructureModel(structure=self, values=self.check(vals))

    def num_den(self, values: Mapping[str, float]) -> tuple[Poly, Poly]:
        """(num, den) for the values (descending powers; delay excluded)."""
        return self.tf(values)

    def freqresp(self, values: Mapping[str, float], omega: ArrayLike, *, delay: bool = True
                 ) -> NDArray[np.complex128]:
        """F(j omega) with the exact delay factor (unless ``delay=False``)."""
        num, den = self.tf(values)
        return freqresp(num, den, float(values.get("tau", 0.0)) if delay else 0.0, omega)


def freqresp(num: ArrayLike, den: ArrayLike, tau: float, omega: ArrayLike) -> NDArray[np.complex128]:
    """``num(j w)/den(j w) e^(-j w tau)`` at ``omega`` rad/s (exact delay).

    Examples
    --------
    >>> h = freqresp([1.0], [1.0, 1.0], 0.0, [1.0])
    >>> round(float(abs(h[0])) ** 2, 12)
    0.5
    """
    w = np.asarray(omega, dtype=np.float64)
    s = 1j * w
    h = np.polyval(np.asarray(num, float), s) / np.polyval(np.asarray(den, float), s)
    if tau:
        h = h * np.exp(-s * tau)
    return np.asarray(h, dtype=np.complex128)


def _structure(name: str, formula: str, names: tuple[str, ...],
               tf: Callable[[Mapping[str, float]], tuple[Poly, Poly]],
               derived: Callable[[Mapping[str, float]], dict[str, float]] = _derived_none,
               description: str = "") -> Structure:
    return Structure(name=name, formula=formula, names=names, tf=tf, derived=derived,
                     description=description)


#: The built-in structures by name.
STRUCTURES: Mapping[str, Structure] = MappingProxyType({s.name: s for s in (
    _structure("paper", "K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)",
               ("K", "T1", "T2", "T3", "tau"), _paper,
               description="the paper's model, two real lags and a lead"),
    _structure("coeffs", "(A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)",
               ("A1", "A2", "A3", "A4", "tau"), _coeffs, _derived_coeffs,
               description="the paper's coefficient form in full (complex poles allowed)"),
    _structure("precision", "K (TL s + 1)/(TI s + 1) omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + "
               "omega_nm^2) e^(-tau s)", ("K", "TL", "TI", "omega_nm", "zeta_nm", "tau"), _precision,
               description="McRuer's precision model with second-order neuromuscular dynamics"),
    _structure("gain-nm", "K omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + omega_nm^2) e^(-tau s)",
               ("K", "omega_nm", "zeta_nm", "tau"), _gain_nm,
               description="a gain with neuromuscular dynamics (K/s controlled elements)"),
    _structure("lead-nm", "K (TL s + 1) omega_nm^2/(s^2 + 2 zeta_nm omega_nm s + omega_nm^2) "
               "e^(-tau s)", ("K", "TL", "omega_nm", "zeta_nm", "tau"), _lead_nm,
               description="a lead with neuromuscular dynamics (K/s^2 controlled elements)"),
)})

#: Structure names in their canonical order.
STRUCTURE_NAMES: tuple[str, ...] = tuple(STRUCTURES)


def get_structure(name: str | Structure) -> Structure:
    """The structure called ``name`` (a Structure passes through).

    Raises
    ------
    ParameterError
        For an unknown name (the message lists the known ones).
    """
    if isinstance(name, Structure):
        return name
    s = STRUCTURES.get(str(name))
    if s is None:
        raise ParameterError(f"unknown model structure {name!r}: expected one of "
                             f"{', '.join(STRUCTURE_NAMES)}")
    return s


class _Values(Mapping[str, float]):
    """An immutable, picklable mapping of parameter values (ordered as the structure's names)."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, float]) -> None:
        self._items = tuple((str(k), float(v)) for k, v in items.items())

    def __getitem__(self, key: str) -> float:
        for k, v in self._items:
            if k == key:
                return v
        raise KeyError(key)

    def __iter__(self) -> Any:
        return (k for k, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return "{" + ", ".join(f"{k!r}: {v!r}" for k, v in self._items) + "}"

    def __reduce__(self) -> tuple[Any, ...]:
        return (_Values, (dict(self._items),))


@dataclass(frozen=True, kw_only=True, slots=True)
class StructureModel:
    """A model of some :class:`Structure`: the structure and its parameter values.

    Has ``num``, ``den`` and ``tau`` (a :class:`TransferModel`), so it simulates, serializes
    and plots like PilotParams.

    Examples
    --------
    >>> m = get_structure("precision").model(K=3.0, TL=0.5, TI=1.0, omega_nm=12.0, zeta_nm=0.3,
    ...                                      tau=0.2)
    >>> m.tau, m["TL"], m.structure.name
    (0.2, 0.5, 'precision')
    >>> m.num.tolist()
    [216.0, 432.0]
    >>> d = m.to_dict()
    >>> d["structure"], d["den"][:2]
    ('precision', [1.0, 8.2])
    """

    structure: Structure
    values: Mapping[str, float]

    def __post_init__(self) -> None:
        if not isinstance(self.values, _Values):
            object.__setattr__(self, "values", _Values(self.structure.check(self.values)))

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    @property
    def name(self) -> str:
        """The structure's name."""
        return self.structure.name

    @property
    def num(self) -> NDArray[np.float64]:
        """Numerator, descending powers of s (delay excluded)."""
        return np.asarray(self.structure.tf(self.values)[0], dtype=np.float64)

    @property
    def den(self) -> NDArray[np.float64]:
        """Denominator, descending powers of s (not necessarily monic)."""
        return np.asarray(self.structure.tf(self.values)[1], dtype=np.float64)

    @property
    def tau(self) -> float:
        """Transport delay, s."""
        return float(self.values["tau"])

    @property
    def dc_gain(self) -> float:
        """F(0)."""
        num, den = self.structure.tf(self.values)
        return float(num[-1] / den[-1])

    def poles(self) -> NDArray[np.complex128]:
        """The poles in rad/s."""
        return np.asarray(np.roots(self.den), dtype=np.complex128)

    def freqresp(self, omega: ArrayLike, *, delay: bool = True) -> NDArray[np.complex128]:
        """F(j omega), exact delay included unless ``delay=False``."""
        return self.structure.freqresp(self.values, omega, delay=delay)

    def derived(self) -> dict[str, float]:
        """Other views of the parameters (``omega0``, ``zeta`` for ``coeffs``)."""
        return self.structure.derived(self.values)

    def with_(self, **changes: float) -> StructureModel:
        """A copy with some parameter values changed."""
        vals = dict(self.values)
        vals.update(changes)
        return self.structure.model(vals)

    def to_pilot(self) -> Any:
        """PilotParams (``paper``) or PilotCoeffs (``coeffs``); self for the other structures."""
        if self.structure.name == "paper":
            return PilotParams(**self.values)
        if self.structure.name == "coeffs":
            return PilotCoeffs(**self.values)
        return self

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``structure``, the named parameters, ``num``, ``den``, ``tau`` (and derived views)."""
        return model_json(self.structure.name, dict(self.values), self.num, self.den, self.tau,
                          self.derived())


def model_json(structure: str, values: Mapping[str, float], num: ArrayLike, den: ArrayLike,
               tau: float, derived: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The common JSON form of any model (see :meth:`StructureModel.to_dict`)."""
    out: dict[str, Any] = {"structure": structure}
    out.update({k: float(v) for k, v in values.items()})
    out["params"] = {k: float(v) for k, v in values.items()}
    out["num"] = [float(x) for x in np.asarray(num, float)]
    out["den"] = [float(x) for x in np.asarray(den, float)]
    out["tau"] = float(tau)
    if derived:
        out["derived"] = {k: float(v) for k, v in derived.items()}
    return out


def structure_model(structure: str | Structure, values: Mapping[str, object]) -> Any:
    """A model of ``structure`` with ``values``: PilotParams for ``paper``, PilotCoeffs for
    ``coeffs`` (so existing code keeps its types), a :class:`StructureModel` otherwise."""
    return get_structure(structure).model(values).to_pilot()


def transfer_model_from_dict(data: Mapping[str, Any], *, where: str = "model") -> Any:
    """Build any model from its JSON form.

    With a ``structure`` key: that structure's named parameters (``paper`` gives PilotParams,
    ``coeffs`` PilotCoeffs, the others a :class:`StructureModel`).  Without one: the old forms
    (K, T1, T2, T3, tau or A1..A4, tau) as :func:`~pilotmodel.model.model_from_dict` reads them.

    Examples
    --------
    >>> m = transfer_model_from_dict({"structure": "gain-nm", "K": 2, "omega_nm": 10,
    ...                               "zeta_nm": 0.3, "tau": 0.2, "num": [200.0]})
    >>> type(m).__name__, m.den.tolist()
    ('StructureModel', [1.0, 6.0, 100.0])
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where}: expected a JSON object, got {type(data).__name__}")
    name = data.get("structure")
    if name is None:
        return model_from_dict(data, where=where)
    if not isinstance(name, str):
        raise ParameterError(f"{where}: 'structure' must be a name, got {name!r}")
    st = get_structure(name) if name in STRUCTURES else None
    if st is None:
        raise ParameterError(f"{where}: unknown model structure {name!r} (expected one of "
                             f"{', '.join(STRUCTURE_NAMES)})")
    src: Mapping[str, Any] = data
    if not all(n in data for n in st.names if n != "tau") and isinstance(data.get("params"), Mapping):
        src = data["params"]
    vals = {n: src[n] for n in st.names if n in src}
    if "tau" not in vals and "tau" in data:
        vals["tau"] = data["tau"]
    try:
        return st.model(vals).to_pilot()
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def as_structure_model(model: Any) -> StructureModel:
    """View PilotParams / PilotCoeffs / StructureModel as a :class:`StructureModel`."""
    if isinstance(model, StructureModel):
        return model
    if isinstance(model, PilotParams):
        return STRUCTURES["paper"].model(model.to_dict())
    if isinstance(model, PilotCoeffs):
        return STRUCTURES["coeffs"].model(model.to_dict())
    raise ParameterError(f"expected a pilot model, got {type(model).__name__}")
