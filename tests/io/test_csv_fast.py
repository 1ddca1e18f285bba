"""The CSV reader's vectorized path against its careful cell-by-cell parser.

The fast path (numpy's text reader) must give exactly what the careful parser gives wherever it
applies, and hand every other file to the careful parser, whose located messages stay as they are.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel.errors import FileFormatError
from pilotmodel.io import csv as csv_mod
from pilotmodel.io import read_csv


def _both(text: str, monkeypatch: pytest.MonkeyPatch, **kw: object) -> tuple[object, object, bool]:
    """Parse ``text`` with the reader as it is and with the fast path switched off."""
    calls: list[bool] = []
    real = csv_mod._parse_fast

    def spy(*a: object, **k: object) -> object:
        out = real(*a, **k)  # type: ignore[arg-type]
        calls.append(out is not None)
        return out

    monkeypatch.setattr(csv_mod, "_parse_fast", spy)
    fast = csv_mod.parse_csv_text("f.csv", text, **kw)  # type: ignore[arg-type]
    monkeypatch.setattr(csv_mod, "_parse_fast", lambda *a, **k: None)
    careful = csv_mod.parse_csv_text("f.csv", text, **kw)  # type: ignore[arg-type]
    monkeypatch.setattr(csv_mod, "_parse_fast", real)
    return fast, careful, bool(calls and calls[0])


def _same(a: object, b: object) -> None:
    assert list(a.data) == list(b.data)  # type: ignore[attr-defined]
    for k in a.data:  # type: ignore[attr-defined]
        x, y = a.data[k], b.data[k]  # type: ignore[attr-defined]
        assert x.dtype == y.dtype == np.float64
        assert np.array_equal(x.view(np.int64), y.view(np.int64)), k  # bit for bit
    assert np.array_equal(a.rows, b.rows)  # type: ignore[attr-defined]
    assert a.notes == b.notes and dict(a.text) == dict(b.text)  # type: ignore[attr-defined]


FAST_CASES = {
    "plain": "time,input,output\n0,0,0\n0.1,1,0.5\n0.2,1,0.7\n",
    "exponents and signs": "t,u,y\n0,-1e-3,+2.5E+2\n1,.5,-.25\n2,3.,1e308\n",
    "spaces around cells": "t ; u ; y\n 0 ; 1 ; 2 \n1;\t2;3\n",
    "tab": "t\tu\ty\n0\t1\t2\n1\t2\t3\n",
    "infinities": "t,u,y\n0,inf,-Infinity\n1,2,3\n",
    "comments and blank lines": "# made by a rig\nt,u,y\n\n0,1,2\n# pause\n1,2,3\n   \n2,3,4\n",
    "crlf": "t,u,y\r\n0,1,2\r\n1,2,3\r\n",
    "header repeats a name": "t,u,y,u\n0,1,2,1\n1,2,3,2\n",
}


@pytest.mark.parametrize("name", list(FAST_CASES))
def test_fast_path_equals_careful_parser(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    text = FAST_CASES[name]
    delim = ";" if ";" in text.splitlines()[0] else None
    fast, careful, used = _both(text, monkeypatch, delimiter=delim)
    assert used, "the fast path should have read this file"
    _same(fast, careful)


def test_decimal_comma_fast(monkeypatch: pytest.MonkeyPatch) -> None:
    fast, careful, used = _both("t;u;y\n0;1,5;-2,25\n0,1;1e-3;3\n", monkeypatch, decimal=",")
    assert used
    _same(fast, careful)
    assert fast.data["u"].tolist() == [1.5, 1e-3]  # type: ignore[attr-defined]


FALLBACK_CASES = {
    "empty cell": "t,u,y\n0,1,2\n1,,3\n",
    "nan cell": "t,u,y\n0,1,2\n1,nan,3\n",
    "negative nan": "t,u,y\n0,-nan,2\n1,2,3\n",
    "NA cell": "t,u,y\n0,NA,2\n1,2,3\n",
    "text column": "t,u,y,label\n0,1,2,a\n1,2,3,b\n",
    "quoted cells": 't,u,y\n"0","1",2\n1,2,3\n',
    "trailing separator": "t,u,y\n0,1,2,\n1,2,3,\n",
    "unicode digits": "t,u,y\n0,\uff11,2\n1,2,3\n",
}


@pytest.mark.parametrize("name", list(FALLBACK_CASES))
def test_unusual_files_go_to_the_careful_parser(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    fast, careful, used = _both(FALLBACK_CASES[name], monkeypatch)
    assert not used
    _same(fast, careful)


@pytest.mark.parametrize(("cell", "shown"), [("1_0", "'1_0'"), ("abc", "'abc'"), ("0x10", "'0x10'"),
                                             ("1.5d3", "'1.5d3'")])
def test_bad_cell_deep_in_a_long_file_is_located(tmp_path: Path, cell: str, shown: str) -> None:
    rows = [f"{k * 0.01:.2f},{np.sin(k):.6f},{np.cos(k):.6f}" for k in range(6000)]
    rows[4321] = f"{4321 * 0.01:.2f},{cell},0.5"
    p = tmp_path / "long.csv"
    p.write_text("time,input,output\n" + "\n".join(rows) + "\n")
    with pytest.raises(FileFormatError) as err:
        read_csv(p)
    msg = str(err.value)
    assert msg == f"{p} line 4323: column 'input' is not a number ({shown})"
    assert "\n" not in msg


def test_short_row_deep_in_a_long_file_is_located(tmp_path: Path) -> None:
    rows = [f"{k * 0.01:.2f},{k},{k}" for k in range(3000)]
    rows[2000] = "20.00,1"
    p = tmp_path / "short.csv"
    p.write_text("time,input,output\n" + "\n".join(rows) + "\n")
    with pytest.raises(FileFormatError, match=r"line 2002: 2 cell\(s\), expected 3 as in the header"):
        read_csv(p)


finite = st.floats(allow_nan=False, width=64)
formats = st.sampled_from(["{!r}", "{:.6g}", "{:.17e}", "{:+.3f}", " {} ", "{:E}"])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, formats), min_size=1, max_size=40),
       st.sampled_from([",", ";", "\t"]))
def test_random_numbers_read_bit_for_bit(cells: list[tuple[float, float, str]], sep: str) -> None:
    lines = ["a" + sep + "b"] + [f.format(x) + sep + f.format(y) for x, y, f in cells]
    text = "\n".join(lines) + "\n"
    with pytest.MonkeyPatch.context() as mp:
        fast, careful, used = _both(text, mp, delimiter=sep)
    assert used
    _same(fast, careful)
    expect = [float(f.format(x)) for x, _, f in cells]
    assert fast.data["a"].tolist() == expect  # type: ignore[attr-defined]
