"""Results stores: whole-row appends, torn-tail recovery, refusing foreign files, Parquet journal."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel.errors import FileFormatError, ParameterError
from pilotmodel.studies.parquet import journal_path
from pilotmodel.studies.store import CsvStore, ParquetStore, open_store, output_format, read_results
from pilotmodel.studies.table import COLUMNS, PARAMS, ResultsTable, empty_row


def _row(i: int, status: str = "ok") -> dict[str, object]:
    r = empty_row()
    r.update(file=f"/data/p{i % 3}_trial{i}.csv", pilot=f"p{i % 3}", trial=str(i), status=status,
             n_samples=900 + i, warnings="T1 close to T2 | note: dropped 2 NaN rows" if i % 2 else "")
    if status == "ok":
        for k, p in enumerate(PARAMS):
            r[p] = 0.1 * (k + 1) + i / 7.0
            r[f"{p}_std"] = 0.01 * (k + 1)
    else:
        r["error"] = f"FileFormatError: p{i}.csv line 3: column 'output' is not a number ('x')"
    return r


def test_no_column_but_error_has_error_in_its_name() -> None:
    assert [c for c in COLUMNS if "error" in c] == ["error"]
    assert [c for c in COLUMNS if "file" in c] == ["file"]
    assert COLUMNS[:9] == ("file", "pilot", "session", "trial", *PARAMS)


def test_append_and_reopen(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with open_store(path) as s:
        s.append([_row(0), _row(1, "error")])
        s.append([_row(2)])
    text = path.read_text()
    assert text.endswith("\n") and text.count("\n") == 4
    rows = list(csv.DictReader(text.splitlines()))
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert rows[1]["error"].startswith("FileFormatError") and rows[1]["K"] == ""
    tab = read_results(path)
    assert tab.n_rows == 3 and tab.column("K")[0] == _row(0)["K"]  # full precision
    assert math.isnan(tab.column("K")[1])
    with open_store(path) as s:
        assert [r["file"] for r in s.rows] == [r["file"] for r in tab.rows]


def test_torn_last_line_is_cut_off_on_reopen(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with open_store(path) as s:
        s.append([_row(0), _row(1)])
    whole = path.read_bytes()
    with path.open("ab") as fh:  # a hard kill in the middle of a write
        fh.write(b"/data/p2_trial2.csv,p2,,2,0.123")
    assert read_results(path).n_rows == 2  # readers ignore the torn tail
    with open_store(path) as s:
        assert len(s.rows) == 2
        assert path.read_bytes() == whole  # cut back to the last complete row
        s.append([_row(2)])
    assert read_results(path).files()[-1] == "/data/p2_trial2.csv"


def test_refuses_a_file_that_is_not_a_results_table(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("time,input,output\n0,0,0\n")
    with pytest.raises(FileFormatError, match="not a pilotmodel results table"):
        open_store(path)
    assert path.read_text() == "time,input,output\n0,0,0\n"  # untouched


def test_wrong_cell_count_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with open_store(path) as s:
        s.append([_row(0)])
    with path.open("a") as fh:
        fh.write("a,b,c\n")
    with pytest.raises(FileFormatError, match="line 3: 3 cells"):
        read_results(path)


def test_output_format() -> None:
    assert output_format("x.CSV") == "csv" and output_format("x.parquet") == "parquet"
    assert output_format("x.dat", "csv") == "csv"
    with pytest.raises(ParameterError, match="cannot tell the format"):
        output_format("x.dat")
    with pytest.raises(ParameterError, match="csv or parquet"):
        output_format("x.csv", "xlsx")


def test_rewrite_is_atomic_and_appends_continue(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    with CsvStore(path) as s:
        s.append([_row(0), _row(1, "error"), _row(2)])
        s.rewrite([r for r in s.rows if r["status"] == "ok"])
        s.append([_row(3)])
    assert [r["trial"] for r in read_results(path).rows] == ["0", "2", "3"]


def test_parquet_journal_survives_a_crash_and_is_merged(tmp_path: Path) -> None:
    path = tmp_path / "r.parquet"
    s = ParquetStore(path)
    s.append([_row(0), _row(1, "error")])
    # crash: never closed -> no parquet yet, the journal holds the rows
    assert not path.exists() and journal_path(path).exists()
    assert read_results(path).n_rows == 2
    s._journal.close()
    with ParquetStore(path) as s2:
        assert len(s2.rows) == 2
        s2.append([_row(2)])
    assert path.exists() and not journal_path(path).exists()
    tab = read_results(path)
    assert tab.files() == tuple(f"/data/p{i % 3}_trial{i}.csv" for i in range(3))
    assert tab.column("K")[2] == _row(2)["K"] and tab.column("n_samples")[1] == 901
    assert tab.rows[1]["error"].startswith("FileFormatError")


def test_parquet_journal_row_replaces_the_parquet_row_of_the_same_file(tmp_path: Path) -> None:
    path = tmp_path / "r.parquet"
    with ParquetStore(path) as s:
        s.append([_row(0, "error")])
    s = ParquetStore(path)
    s.rewrite([])
    s.append([_row(0)])
    s.close()
    assert [r["status"] for r in read_results(path).rows] == ["ok"]


_text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=30)


@settings(max_examples=60, deadline=None)
@given(vals=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=5, max_size=5),
       warning=_text, error=_text, n=st.integers(0, 10**9))
def test_csv_round_trip_of_any_row(tmp_path_factory: pytest.TempPathFactory, vals: list[float],
                                   warning: str, error: str, n: int) -> None:
    path = tmp_path_factory.mktemp("rt") / "r.csv"
    row = empty_row() | {"file": "f,1.csv", "warnings": warning, "error": error, "n_samples": n,
                         "status": "ok"}
    row.update(dict(zip(PARAMS, vals, strict=True)))
    with open_store(path) as s:
        s.append([row])
    (back,) = read_results(path).rows
    for p, v in zip(PARAMS, vals, strict=True):
        assert (back[p] == v) if math.isfinite(v) else math.isnan(back[p])
    assert back["warnings"] == " ".join(warning.split()) and back["error"] == " ".join(error.split())
    assert back["file"] == "f,1.csv" and back["n_samples"] == n


def test_results_table_access() -> None:
    tab = ResultsTable(rows=(_row(0), _row(1, "error"), {"file": "x", "status": "ok", "K": 2.0}))
    assert tab.ok().n_rows == 2 and tab.errors().files() == ("/data/p1_trial1.csv",)
    assert tab.column("K")[2] == 2.0 and math.isnan(tab.column("T1")[2])
    with pytest.raises(KeyError, match="no column"):
        tab.column("K_stderr")
