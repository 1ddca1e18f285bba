"""IEC 60063 preferred-number series E6 ... E192, snapping and value formatting.

The tables are written out as IEC 60063 lists them, not computed: the E3-E24
values differ from ``round(10**(i/n), 1)`` at several places (27, 30, 33, 36,
39, 43, 47, 82 in E24), and E192 has 920 where the formula gives 919.
E48 and E96 are every 4th and every 2nd entry of E192.

Examples
--------
>>> snap(1.3969e6, "E96")
1400000.0
>>> format_value(1020.0), format_value(4.7e-7), format_value(1.5e6)
('1.02k', '470n', '1.5M')
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = [
    "SERIES",
    "TOLERANCE",
    "Snapped",
    "format_spice",
    "format_value",
    "in_series",
    "series_values",
    "snap",
    "snap_array",
    "snap_info",
]

_E6 = (10, 15, 22, 33, 47, 68)
_E12 = (10, 12, 15, 18, 22, 27, 33, 39, 47, 56, 68, 82)
_E24 = (10, 11, 12, 13, 15, 16, 18, 20, 22, 24, 27, 30, 33, 36, 39, 43, 47, 51, 56, 62, 68, 75, 82, 91)
_E192 = (
    100,
    101,
    102,
    104,
    105,
    106,
    107,
    109,
    110,
    111,
    113,
    114,
    115,
    117,
    118,
    120,
    121,
    123,
    124,
    126,
    127,
    129,
    130,
    132,
    133,
    135,
    137,
    138,
    140,
    142,
    143,
    145,
    147,
    149,
    150,
    152,
    154,
    156,
    158,
    160,
    162,
    164,
    165,
    167,
    169,
    172,
    174,
    176,
    178,
    180,
    182,
    184,
    187,
    189,
    191,
    193,
    196,
    198,
    200,
    203,
    205,
    208,
    210,
    213,
    215,
    218,
    221,
    223,
    226,
    229,
    232,
    234,
    237,
    240,
    243,
    246,
    249,
    252,
    255,
    258,
    261,
    264,
    267,
    271,
    274,
    277,
    280,
    284,
    287,
    291,
    294,
    298,
    301,
    305,
    309,
    312,
    316,
    320,
    324,
    328,
    332,
    336,
    340,
    344,
    348,
    352,
    357,
    361,
    365,
    370,
    374,
    379,
    383,
    388,
    392,
    397,
    402,
    407,
    412,
    417,
    422,
    427,
    432,
    437,
    442,
    448,
    453,
    459,
    464,
    470,
    475,
    481,
    487,
    493,
    499,
    505,
    511,
    517,
    523,
    530,
    536,
    542,
    549,
    556,
    562,
    569,
    576,
    583,
    590,
    597,
    604,
    612,
    619,
    626,
    634,
    642,
    649,
    657,
    665,
    673,
    681,
    690,
    698,
    706,
    715,
    723,
    732,
    741,
    750,
    759,
    768,
    777,
    787,
    796,
    806,
    816,
    825,
    835,
    845,
    856,
    866,
    876,
    887,
    898,
    909,
    920,
    931,
    942,
    953,
    965,
    976,
    988,
)
_E96 = _E192[::2]
_E48 = _E192[::4]

#: Mantissas of each series (one decade), as printed in IEC 60063.
SERIES: dict[str, tuple[int, ...]] = {
    "E6": _E6,
    "E12": _E12,
    "E24": _E24,
    "E48": _E48,
    "E96": _E96,
    "E192": _E192,
}
#: The tolerance that goes with each series (fraction): E6 20 %, E12 10 %, E24 5 %,
#: E48 2 %, E96 1 %, E192 0.5 % (IEC 60063 pairing as commonly sold).
TOLERANCE: dict[str, float] = {
    "E6": 0.20,
    "E12": 0.10,
    "E24": 0.05,
    "E48": 0.02,
    "E96": 0.01,
    "E192": 0.005,
}


def _check_series(series: str) -> tuple[int, ...]:
    key = str(series).upper()
    if key not in SERIES:
        raise ParameterError(f"series must be one of {', '.join(SERIES)}, got {series!r}")
    return SERIES[key]


def series_values(series: str, lo: float, hi: float) -> list[float]:
    """All values of ``series`` in the closed range [lo, hi] (any decades), ascending.

    Examples
    --------
    >>> series_values("E6", 1e-7, 1e-6)
    [1e-07, 1.5e-07, 2.2e-07, 3.3e-07, 4.7e-07, 6.8e-07, 1e-06]
    """
    table = _check_series(series)
    if not (lo > 0 and hi >= lo):
        raise ParameterError(f"range must satisfy 0 < lo <= hi, got lo={lo!r}, hi={hi!r}")
    digits = len(str(table[0]))
    out: list[float] = []
    for dec in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1):
        scale = 10.0 ** (dec - digits + 1)
        for m in table:
            v = float(f"{m * scale:.6g}")
            if lo * (1 - 1e-12) <= v <= hi * (1 + 1e-12):
                out.append(v)
    return sorted(set(out))


@dataclass(frozen=True, kw_only=True, slots=True)
class Snapped:
    """A value snapped to a series: ``value`` (Ω or F), the ``ideal`` one, the series.

    Examples
    --------
    >>> s = snap_info(4990.0, "E12")
    >>> isinstance(s, Snapped), s.value, s.ideal, s.series
    (True, 4700.0, 4990.0, 'E12')
    """

    ideal: float
    value: float
    series: str

    @property
    def rel_error(self) -> float:
        """(value - ideal)/ideal."""
        return (self.value - self.ideal) / self.ideal


def snap(value: float, series: str) -> float:
    """The member of ``series`` nearest to ``value`` on a log scale.

    Parameters
    ----------
    value : float
        Positive ideal value (Ω or F).
    series : str
        "E6", "E12", "E24", "E48", "E96" or "E192".

    Returns
    -------
    float
        The standard value.

    Examples
    --------
    >>> snap(1.3969e6, "E96"), snap(5000.0, "E12"), snap(3.3e-7, "E6")
    (1400000.0, 4700.0, 3.3e-07)
    """
    table = _check_series(series)
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ParameterError(f"value to snap must be a finite number > 0, got {value!r}")
    digits = len(str(table[0]))
    dec = math.floor(math.log10(value))
    best, best_d = value, math.inf
    for d in (dec - 1, dec, dec + 1):
        scale = 10.0 ** (d - digits + 1)
        for m in table:
            v = m * scale
            dist = abs(math.log(v / value))
            if dist < best_d:
                best, best_d = v, dist
    return float(f"{best:.6g}")


def snap_array(values: np.ndarray, series: str) -> np.ndarray:
    """Vectorized :func:`snap` for an array of positive values (NaN where not positive).

    The result is the correctly rounded double of the decimal value (integer mantissa
    times an exact power of ten), the same number :func:`snap` returns.

    Examples
    --------
    >>> import numpy as np
    >>> snap_array(np.array([1.3969e6, 5000.0, -1.0]), "E12").tolist()
    [1500000.0, 4700.0, nan]
    """
    table = _check_series(series)
    v = np.asarray(values, dtype=np.float64)
    digits = len(str(table[0]))
    ok = np.isfinite(v) & (v > 0)
    safe = np.where(ok, v, 1.0)
    dec = np.floor(np.log10(safe))
    mant = np.asarray(table, dtype=np.float64)
    n = mant.size
    # log10 positions of the candidates around one decade: last of the decade below, the decade,
    # first of the decade above; a value's nearest member (on a log scale) is one of two neighbours
    lm = np.log10(mant) - (digits - 1)
    grid = np.concatenate([[lm[-1] - 1.0], lm, [lm[0] + 1.0]])
    m_all = np.concatenate([[mant[-1]], mant, [mant[0]]])
    off_all = np.concatenate([[-1], np.zeros(n, dtype=int), [1]])
    frac = np.log10(safe) - dec
    j = np.clip(np.searchsorted(grid, frac), 1, n + 1)
    pick = np.where(frac - grid[j - 1] <= grid[j] - frac, j - 1, j)
    e = dec - digits + 1 + off_all[pick]
    m = m_all[pick]
    pos = np.maximum(e, 0.0)
    neg = np.maximum(-e, 0.0)
    out = m * 10.0**pos / 10.0**neg
    return np.where(ok, out, np.nan)


def snap_info(value: float, series: str) -> Snapped:
    """Like :func:`snap` but return the ideal value beside the snapped one.

    Examples
    --------
    >>> s = snap_info(1.3969e6, "e96")
    >>> s.value, s.series, round(s.value / s.ideal - 1, 4)
    (1400000.0, 'E96', 0.0022)
    """
    return Snapped(ideal=float(value), value=snap(value, series), series=str(series).upper())


def in_series(value: float, series: str, *, rel: float = 1e-9) -> bool:
    """True when ``value`` is a member of ``series`` (within ``rel``).

    Examples
    --------
    >>> in_series(4.7e3, "E12"), in_series(4.8e3, "E12"), in_series(1.02e3, "E96")
    (True, False, True)
    """
    return abs(snap(value, series) - value) <= rel * abs(value)


_BOM_PREFIX = (
    (1e9, "G"),
    (1e6, "M"),
    (1e3, "k"),
    (1.0, ""),
    (1e-3, "m"),
    (1e-6, "u"),
    (1e-9, "n"),
    (1e-12, "p"),
    (1e-15, "f"),
)


def _engineering(value: float, mega: str) -> str:
    if value == 0 or not math.isfinite(value):
        raise ParameterError(f"cannot format component value {value!r}")
    value = float(f"{value:.4g}")
    a = abs(value)
    for scale, prefix in _BOM_PREFIX:
        if a >= scale * (1 - 1e-9):
            num = f"{value / scale:.4g}"
            if "e" in num:  # e.g. 1000 after rounding: move up one prefix
                continue
            return num + (mega if prefix == "M" else prefix)
    return f"{value:.4g}"


def format_value(value: float) -> str:
    """Engineering notation for a bill of materials: ``1.02k``, ``470n``, ``1.5M``.

    Examples
    --------
    >>> format_value(1020.0), format_value(4.7e-7), format_value(1.5e6), format_value(100e3)
    ('1.02k', '470n', '1.5M', '100k')
    """
    return _engineering(value, "M")


def format_spice(value: float) -> str:
    """SPICE notation (``Meg`` for 1e6, since SPICE reads ``M`` as milli); full precision.

    Examples
    --------
    >>> format_spice(1.5e6), format_spice(4.7e-7), format_spice(1020.0)
    ('1500000', '4.7e-07', '1020')
    """
    if value == 0 or not math.isfinite(value):
        raise ParameterError(f"cannot format component value {value!r}")
    return f"{value:.9g}"
