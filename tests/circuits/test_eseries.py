"""E-series tables (IEC 60063) and snapping.

References: IEC 60063 values as printed (E24 differs from round(10**(i/24), 1) at 27, 30, 33, 36,
39, 43, 47 and 82; E192 has 920 where the formula gives 919); the E96 list
equals E192[::2] (IEC 60063 derives E96 from E192 that way).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pilotmodel.circuits.eseries import (
    SERIES,
    TOLERANCE,
    format_spice,
    format_value,
    in_series,
    series_values,
    snap,
    snap_array,
)
from pilotmodel.errors import ParameterError

E24_IEC = (10, 11, 12, 13, 15, 16, 18, 20, 22, 24, 27, 30, 33, 36, 39, 43, 47, 51, 56, 62, 68, 75, 82, 91)


def test_table_sizes_and_nesting() -> None:
    assert [len(SERIES[k]) for k in ("E6", "E12", "E24", "E48", "E96", "E192")] == [6, 12, 24, 48, 96, 192]
    assert SERIES["E96"] == SERIES["E192"][::2]
    assert SERIES["E48"] == SERIES["E96"][::2]
    assert SERIES["E12"] == SERIES["E24"][::2]
    assert SERIES["E6"] == SERIES["E12"][::2]
    for k, table in SERIES.items():
        assert list(table) == sorted(table), k
    assert TOLERANCE["E96"] == 0.01 and TOLERANCE["E24"] == 0.05


def test_e24_is_the_iec_table_not_the_formula() -> None:
    assert SERIES["E24"] == E24_IEC
    formula = [round(10 ** (i / 24), 1) * 10 for i in range(24)]
    differs = [v for v, f in zip(E24_IEC, formula, strict=True) if abs(v - f) > 1e-9]
    assert differs == [27, 30, 33, 36, 39, 43, 47, 82]
    assert 920 in SERIES["E192"] and 919 not in SERIES["E192"]


@given(st.floats(1e-12, 1e9), st.sampled_from(sorted(SERIES)))
def test_snap_is_a_member_within_half_the_widest_gap(x: float, series: str) -> None:
    v = snap(x, series)
    assert in_series(v, series)
    table = SERIES[series]
    ratios = [table[i + 1] / table[i] for i in range(len(table) - 1)] + [10 * table[0] / table[-1]]
    assert abs(math.log(v / x)) <= 0.5 * math.log(max(ratios)) + 1e-9


def test_snap_examples_and_vector_form() -> None:
    assert snap(1.3969e6, "E96") == 1.4e6
    assert snap(311e-9, "E24") == 300e-9
    assert snap(9.9, "E12") == 10.0
    x = np.array([1.3969e6, 311e-9, 4.7e3])
    np.testing.assert_array_equal(snap_array(x, "E24"), [snap(v, "E24") for v in x])


def test_series_values_and_formats() -> None:
    assert series_values("E6", 1e-7, 1e-6) == [1e-07, 1.5e-07, 2.2e-07, 3.3e-07, 4.7e-07, 6.8e-07, 1e-06]
    assert format_value(1020.0) == "1.02k"
    assert format_value(4.7e-7) == "470n"
    assert format_value(1.5e6) == "1.5M"
    assert format_value(999.99) == "1k"
    assert format_value(1e-6) == "1u"
    assert float(format_spice(1.5e6)) == 1.5e6  # no 'M' (milli in SPICE)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_snap_refuses_bad_values(bad: float) -> None:
    with pytest.raises(ParameterError, match="value to snap"):
        snap(bad, "E24")


def test_unknown_series_is_named() -> None:
    with pytest.raises(ParameterError, match="E7"):
        snap(1.0, "E7")
