"""CSV reader and writer: round trips, separators, NaN policies, and every bad-input case."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pilotmodel.errors import DataError, FileFormatError, PilotModelError
from pilotmodel.io import ReadSpec, read_csv, read_recording, write_csv
from pilotmodel.signals import Recording


def test_round_trip_is_bit_exact(tmp_path: Path, step_recording: Recording) -> None:
    p = tmp_path / "trial.csv"
    write_csv(p, step_recording)
    head = p.read_text().splitlines()[0]
    assert head == ("time,input,output,altitude_ft,altitude_dev_ft,yoke,elevator_deg,pitch_deg,"
                    "airspeed_kt,vertical_speed_fpm")
    back = read_csv(p)
    for a, b in ((back.t, step_recording.t), (back.u, step_recording.u), (back.y, step_recording.y)):
        assert np.array_equal(a, b)
    assert list(back.channels) == list(step_recording.channels)
    for k, v in step_recording.channels.items():
        assert np.array_equal(back.channels[k], v)
    assert back.provenance.fmt == "csv" and back.provenance.file == str(p)
    assert not list(tmp_path.glob(".*tmp"))


@pytest.mark.parametrize("sep", [",", ";", "\t"])
def test_separators_and_named_columns(tmp_path: Path, sep: str) -> None:
    p = tmp_path / "r.csv"
    rows = [sep.join(["t_s", "alt dev", "Yoke", "label"])]
    rows += [sep.join([f"{0.1 * k:.1f}", str(-k), str(k * 0.5), "x"]) for k in range(6)]
    p.write_text("# a comment line\n" + "\n".join(rows) + "\n\n")
    rec = read_csv(p, ReadSpec(time_col="t_s", input_col="alt_dev", output_col="yoke"))
    assert rec.n_samples == 6
    assert rec.dt == pytest.approx(0.1)
    assert rec.u[-1] == -5 and rec.y[-1] == 2.5
    assert "label" not in rec.channels
    assert any("text" in n for n in rec.provenance.notes)


def test_decimal_comma_with_semicolons(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_text("time;input;output\n0;0;0\n0,5;1,25;0,5\n1,0;1,5;0,75\n")
    rec = read_csv(p, decimal=",")
    assert list(rec.u) == [0.0, 1.25, 1.5]
    with pytest.raises(FileFormatError, match=r"line 3: column 'time' is not a number \('0,5'\)"):
        read_csv(p)


def test_crlf_bom_and_quotes(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_bytes(b'\xef\xbb\xbf"time","input","output"\r\n0,0,0\r\n1,1,2\r\n2,1,3\r\n')
    rec = read_csv(p)
    assert list(rec.y) == [0.0, 2.0, 3.0]


def _write(tmp_path: Path, text: str, name: str = "bad.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "exc", "pattern"),
    [
        ("", FileFormatError, r"bad\.csv: empty file"),
        ("   \n\n", FileFormatError, r"bad\.csv: empty file"),
        ("time,input\n0,0\n1,1\n", FileFormatError, r"bad\.csv: no output column 'output'.*'time', 'input'"),
        ("tim,input,output\n0,0,0\n1,1,1\n", FileFormatError, r"no time column 'time'"),
        ("time,input,output\n0,0,0\n1,abc,1\n", FileFormatError,
         r"bad\.csv line 3: column 'input' is not a number \('abc'\)"),
        ("time,input,output\n0,0,0\n1,1\n", FileFormatError, r"line 3: 2 cell\(s\), expected 3"),
        ("time,input,output\n0,0,0\n1,,1\n2,1,1\n", DataError,
         r"bad\.csv line 3: column 'input' holds no number.*refuse"),
        ("time,input,output\n0,0,0\n1,1,1\n1,1,1\n", DataError, r"line 4: duplicate time stamp"),
        ("time,input,output\n0,0,0\n2,1,1\n1,1,1\n", DataError, r"line 4: time goes backwards"),
        ("time,input,output\n0,0,0\n1,1,1\n2,1,1\n3.5,1,1\n4.5,1,1\n", DataError,
         r"line 5: non-uniform sampling.*step 1\.5 s where the median step is 1 s"),
        ("time,input,output\n0,0,0\n", DataError, r"bad\.csv: 1 usable sample"),
        ("time,input,output\n", FileFormatError, r"header but no data rows"),
        ("0,0,0\n1,1,1\n", FileFormatError, r"line 1: the first row holds numbers"),
    ],
)
def test_bad_input_names_file_line_and_rule(tmp_path: Path, text: str, exc: type, pattern: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(exc, match=pattern):
        read_recording(p)


def test_binary_file_and_missing_file(tmp_path: Path) -> None:
    p = tmp_path / "rec.csv"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(FileFormatError, match=r"rec\.csv: binary file"):
        read_csv(p)
    with pytest.raises(FileFormatError, match=r"nope\.csv: no such file"):
        read_csv(tmp_path / "nope.csv")
    with pytest.raises(FileFormatError, match="is a folder"):
        read_csv(tmp_path)


def test_nan_policies_are_reported(tmp_path: Path) -> None:
    lines = ["time,input,output"] + [f"{k * 0.1:.1f},{k},{2 * k}" for k in range(10)]
    lines[4] = "0.3,nan,6"
    lines[6] = "0.5,5,"
    p = _write(tmp_path, "\n".join(lines) + "\n")
    rec = read_csv(p, ReadSpec(nan_policy="interpolate"))
    assert rec.n_samples == 10
    assert rec.u[3] == pytest.approx(3.0) and rec.y[5] == pytest.approx(10.0)
    assert any("interpolate" in n and "line 5" in n for n in rec.provenance.notes)
    # dropping rows inside the record leaves a time gap: refused unless resampled
    with pytest.raises(DataError, match="non-uniform"):
        read_csv(p, ReadSpec(nan_policy="drop"))
    rec2 = read_csv(p, ReadSpec(nan_policy="drop", resample=True))
    assert rec2.n_samples == 10
    assert any("dropped 2 row" in n for n in rec2.provenance.notes)
    assert any("resampled" in n for n in rec2.provenance.notes)
    # leading/trailing NaN rows can be dropped without a gap
    p2 = _write(tmp_path, "time,input,output\n0,nan,0\n1,1,1\n2,2,2\n3,3,3\n4,4,nan\n", "edge.csv")
    rec3 = read_csv(p2, ReadSpec(nan_policy="drop"))
    assert list(rec3.t) == [1.0, 2.0, 3.0]


def test_jitter_snapped_and_resampling_reports_deviation(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(50) * 0.02 + rng.uniform(-1e-4, 1e-4, 50)
    t[0] = 0.0
    rows = "\n".join(f"{a!r},{float(np.sin(a))!r},{float(np.cos(a))!r}" for a in t.tolist())
    p = _write(tmp_path, "time,input,output\n" + rows + "\n")
    rec = read_csv(p)
    assert rec.dt == pytest.approx(0.02, rel=1e-3)
    assert any("snapped" in n for n in rec.provenance.notes)
    t2 = np.cumsum(rng.uniform(0.006, 0.014, 200))
    rows2 = "\n".join(f"{a!r},{a!r},{2 * a!r}" for a in t2.tolist())
    p2 = _write(tmp_path, "time,input,output\n" + rows2 + "\n", "nu.csv")
    with pytest.raises(DataError, match=r"nu\.csv line \d+: non-uniform sampling"):
        read_csv(p2)
    rec2 = read_csv(p2, ReadSpec(resample=True))
    assert np.allclose(rec2.y, 2 * rec2.u)  # linear data stays exact under linear resampling
    note = next(n for n in rec2.provenance.notes if "resampled" in n)
    assert "largest deviation" in note


def test_input_only_file(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,input\n0,0\n0.1,1\n0.2,1\n")
    rec = read_csv(p, require_output=False)
    assert list(rec.y) == [0.0, 0.0, 0.0]
    assert any("input-only" in n for n in rec.provenance.notes)


def test_errors_are_project_errors(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,input,output\n0,0,0\n1,x,1\n")
    with pytest.raises(PilotModelError):
        read_csv(p)
    with pytest.raises(ValueError):
        read_csv(p)
