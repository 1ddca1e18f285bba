"""Hostile inputs to the readers, the atomic writer, the argument checks and Recording."""

from __future__ import annotations

import copy
import os
import pickle
import stat
from pathlib import Path

import numpy as np
import pytest

from pilotmodel._files import atomic_write_text
from pilotmodel._validate import as_float, checked_array
from pilotmodel.errors import DataError, FileFormatError, ParameterError
from pilotmodel.io import (
    MAX_LINE_BYTES,
    ReadSpec,
    find_step_onset,
    prepare_step_trial,
    read_csv,
    read_recording,
    read_xplane,
)
from pilotmodel.io._table import read_file_bytes
from pilotmodel.signals import Provenance, Recording


def _csv(tmp_path: Path, text: str, name: str = "r.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# -- cells and columns -------------------------------------------------------------------------

def test_underscore_cell_is_not_ten(tmp_path: Path) -> None:
    p = _csv(tmp_path, "time,input,output\n0,1_0,0\n0.1,1,0.5\n0.2,1,0.7\n")
    with pytest.raises(FileFormatError, match=r"r\.csv line 2: column 'input' is not a number \('1_0'\)"):
        read_csv(p)


def test_underscore_cell_in_xplane_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "Data.txt"
    p.write_text("_real,_time|__alt,ftmsl|_elev,yoke1|\n0.0|3000|0|\n0.1|3_000|0|\n0.2|3000|0|\n")
    with pytest.raises(FileFormatError, match=r"line 3: column '__alt,ftmsl' is not a number \('3_000'\)"):
        read_xplane(p)


def test_duplicate_output_with_different_values_is_refused(tmp_path: Path) -> None:
    p = _csv(tmp_path, "time,input,output,output\n0,1,0,5\n0.1,1,0.5,5\n0.2,1,0.7,5\n")
    with pytest.raises(FileFormatError, match=r"names the output column 'output' 2 times .* ambiguous"):
        read_csv(p)
    # naming the repeat by its reader name is unambiguous
    assert read_csv(p, ReadSpec(output_col="output#2")).y.tolist() == [5.0, 5.0, 5.0]


def test_duplicate_output_with_same_values_is_noted(tmp_path: Path) -> None:
    p = _csv(tmp_path, "time,input,output,output\n0,1,0,0\n0.1,1,0.5,0.5\n0.2,1,0.7,0.7\n")
    rec = read_csv(p)
    assert rec.y.tolist() == [0.0, 0.5, 0.7]
    assert any("repeats the output column 'output'" in n for n in rec.provenance.notes)


def test_column_matching_two_names_loosely_is_ambiguous(tmp_path: Path) -> None:
    p = _csv(tmp_path, "time,Out put,OUT_PUT,input\n0,1,2,0\n0.1,1,2,0\n")
    with pytest.raises(FileFormatError, match="ambiguous"):
        read_csv(p)


# -- memory: absurd lines are refused while reading ------------------------------------------------

def test_one_line_file_is_refused_while_reading(tmp_path: Path) -> None:
    p = tmp_path / "long.csv"
    with open(p, "wb") as fh:
        fh.write(b"time,input,output\n")
        fh.write(b"1," * (MAX_LINE_BYTES // 2 + 10))  # one 1 MiB line, then 3 MiB more never read
        fh.write(b"1" * (3 << 20))
    for reader in (read_csv, read_xplane, read_recording):
        with pytest.raises(FileFormatError, match=r"long\.csv line 2: longer than 1,048,576 bytes"):
            reader(p)


def test_line_limit_counts_lines_across_chunks(tmp_path: Path) -> None:
    p = tmp_path / "x.txt"
    p.write_bytes(b"a\n" * 700_000 + b"b" * 200 + b"\r\n")  # 1.4 MB: lines cross the 1 MiB chunks
    assert read_file_bytes(p, max_line=200)[1].endswith(b"\r\n")
    with pytest.raises(FileFormatError, match="line 700001: longer than 100 bytes"):
        read_file_bytes(p, max_line=100)


# -- the read spec ------------------------------------------------------------------------------

def test_read_spec_is_the_one_way_to_give_options(tmp_path: Path) -> None:
    p = _csv(tmp_path, "t,e,u\n0,1,0\n0.1,,0.5\n0.2,1,0.7\n")
    spec = ReadSpec(time_col="t", input_col="e", output_col="u", nan_policy="drop", pilot="p1")
    for rec in (read_csv(p, spec), read_recording(p, spec)):
        assert rec.n_samples == 2 and rec.provenance.pilot == "p1"
    with pytest.raises(ParameterError, match="spec must be a ReadSpec"):
        read_csv(p, {"nan_policy": "drop"})  # type: ignore[arg-type]
    for reader in (read_csv, read_recording):  # the options travel in the spec only
        with pytest.raises(TypeError, match="nan_policy"):
            reader(p, nan_policy="drop")  # type: ignore[operator]
    with pytest.raises(ParameterError, match="time_tol must be in"):
        ReadSpec(time_tol=0.7)


# -- step trials --------------------------------------------------------------------------------

def test_tracking_signal_is_not_a_step() -> None:
    """`fit --step-trial` on a tracking run (a multisine, no step) must refuse, as its help says."""
    t = np.arange(0, 81.92, 0.01)
    rng = np.random.default_rng(1)
    u = sum(np.sin(2 * np.pi * k / 81.92 * t + rng.uniform(0, 6)) for k in (5, 11, 23, 37, 53, 79))
    assert find_step_onset(t, u) is None
    assert find_step_onset(t, np.sin(t)) is None
    rec = Recording(t=t, u=u, y=0.5 * u, provenance=Provenance(file="track.csv"))
    with pytest.raises(DataError, match=r"track\.csv: no step found in the input"):
        prepare_step_trial(rec)
    step = np.where(t >= 3.0, -100.0, 0.0) + 0.3 * rng.standard_normal(t.size)
    onset = find_step_onset(t, step)
    assert onset is not None and onset.time == pytest.approx(3.0, abs=0.011)


# -- atomic writes onto odd targets -----------------------------------------------------------------

def test_write_through_symlink_keeps_the_link(tmp_path: Path) -> None:
    (tmp_path / "real.txt").write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to("real.txt")
    atomic_write_text(link, "new")
    assert link.is_symlink() and (tmp_path / "real.txt").read_text() == "new"
    dangling = tmp_path / "d.txt"
    dangling.symlink_to(tmp_path / "sub" / "made.txt")
    atomic_write_text(dangling, "x")
    assert dangling.is_symlink() and (tmp_path / "sub" / "made.txt").read_text() == "x"


def test_fifo_folder_and_device_are_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(ParameterError, match=r"pipe is a FIFO \(named pipe\), not a regular file"):
        atomic_write_text(fifo, "x")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    with pytest.raises(ParameterError, match="is a folder, not a regular file"):
        atomic_write_text(tmp_path, "x")
    with pytest.raises(ParameterError, match="/dev/null is a character device"):
        atomic_write_text("/dev/null", "x")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    link = tmp_path / "to_null"
    link.symlink_to("/dev/null")
    with pytest.raises(ParameterError, match=r"through the link .*to_null"):
        atomic_write_text(link, "x")
    assert not list(tmp_path.glob(".*.tmp"))


def test_write_error_names_the_users_path(tmp_path: Path) -> None:
    (tmp_path / "file.txt").write_text("x")
    target = tmp_path / "file.txt" / "res.json"  # its folder is a file
    with pytest.raises(OSError) as info:
        atomic_write_text(target, "x")
    assert info.value.filename == str(target)
    assert ".tmp" not in str(info.value)


# -- argument checks ------------------------------------------------------------------------------

@pytest.mark.parametrize(("value", "rule"), [
    (10 ** 400, "integer of about 401 digits"),
    pytest.param(10 ** 5000, "integer of about 5001 digits", id="int-5001-digits"),
    (np.bool_(True), "a boolean"), (True, "a boolean"), (1 + 0j, "complex"),
    (np.complex128(2), "complex"), (np.datetime64("2020-01-01"), "datetime64"),
    (np.timedelta64(5, "s"), "timedelta64"), (float("nan"), "number, got nan"), ("x", "number, got 'x'"),
])
def test_as_float_refuses(value: object, rule: str) -> None:
    with pytest.raises(ParameterError, match=rf"^K must be a finite .*{rule}"):
        as_float("K", value)


def test_arrays_refuse_what_float_would_misread() -> None:
    with pytest.raises(DataError, match="complex value"):
        checked_array("u", np.array([1.0, 1 + 1e-9j]))
    assert checked_array("u", np.array([1 + 0j, 2])).tolist() == [1.0, 2.0]
    with pytest.raises(DataError, match=r"datetime64\[s\] values; convert them to seconds"):
        checked_array("t", np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[s]"))
    with pytest.raises(DataError, match="booleans"):
        checked_array("u", [True, False])
    with pytest.raises(DataError, match=r"u has 2 masked sample\(s\) \(first at index 1\)"):
        checked_array("u", np.ma.masked_array([1.0, 2.0, 3.0], mask=[0, 1, 1]))
    assert checked_array("u", np.ma.masked_array([1.0, 2.0], mask=[0, 0])).tolist() == [1.0, 2.0]


def test_simulate_api_refuses_masked_and_complex_input() -> None:
    from pilotmodel.model import PilotParams
    from pilotmodel.simulation import simulate

    m = PilotParams(K=1.0, T1=1.0, T2=0.5, T3=0.2, tau=0.1)
    t = np.arange(50) * 0.1
    with pytest.raises(DataError, match="masked"):
        simulate(m, t, np.ma.masked_array(np.ones(50), mask=np.arange(50) == 7))
    with pytest.raises(DataError, match="complex"):
        simulate(m, t, np.ones(50) * (1 + 1j))
    with pytest.raises(DataError, match="datetime64"):
        simulate(m, np.datetime64("2020-01-01") + np.arange(50).astype("timedelta64[s]"), np.ones(50))
    with pytest.raises(ParameterError, match=r"K must be a finite real number, got np\.True_"):
        PilotParams(K=np.bool_(True), T1=1.0, T2=0.5, T3=0.2)


# -- Recording pickles and deep-copies ------------------------------------------------------------------

def test_recording_pickles_and_deepcopies() -> None:
    rec = Recording(t=np.arange(5) * 0.1, u=np.zeros(5), y=np.arange(5.0), channels={"a": np.ones(5)},
                    provenance=Provenance(file="x.csv", notes=("n",)))
    for back in (pickle.loads(pickle.dumps(rec)), copy.deepcopy(rec), copy.copy(rec)):
        assert back == rec and np.array_equal(back.y, rec.y) and back.provenance == rec.provenance
        assert dict(back.channels).keys() == {"a"} and np.array_equal(back.channels["a"], np.ones(5))
        assert not back.y.flags.writeable and not back.channels["a"].flags.writeable
        with pytest.raises(TypeError):
            back.channels["b"] = np.ones(5)  # type: ignore[index]


def test_recording_equality_compares_values() -> None:
    t = np.arange(4) * 0.5
    a = Recording(t=t, u=np.zeros(4), y=np.ones(4), channels={"c": [np.nan, 1, 2, 3]})
    assert a == Recording(t=t.copy(), u=np.zeros(4), y=np.ones(4), channels={"c": [np.nan, 1, 2, 3]})
    assert a != a.replace(y=np.full(4, 2.0))
    assert a != a.replace(channels={})
    assert a != "not a recording"
