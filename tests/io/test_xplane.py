"""X-Plane Data.txt: files written by the writer and hand-made edge cases (the layout X-Plane 9-11 write)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pilotmodel.errors import DataError, FileFormatError
from pilotmodel.io import ReadSpec, detect_format, read_recording, read_xplane, split_name, write_xplane
from pilotmodel.signals import Recording

# A hand-made excerpt in the layout of a real X-Plane 9 file: leading empty line, CRLF, 15-char
# right-aligned cells, a '-nan' cell, a duplicate name, a three-field name, a repeated header, a rule row.
HEADER = ["_real,_time", "_totl,_time", "__L/D,ratio", "vacum,ratio", "vacum,ratio", "thrst,_1,lb",
          "__alt,ftmsl", "_elev,yoke1"]


def _row(cells: list[str]) -> str:
    return "".join(c.rjust(14) + " |" for c in cells) + "\r\n"


def _handmade(n: int = 60, rate: float = 20.0, nan_at: int | None = None) -> str:
    out = ["\r\n", _row(HEADER), _row(["-" * 10] * len(HEADER))]
    for k in range(n):
        t = 10.0 + k / rate
        alt = 3000.0 if t < 11.0 else 2900.0
        yoke = 0.0 if t < 11.5 else 0.25
        ld = "-nan" if k == 3 else f"{12.5:.5f}"
        vals = [f"{t:.5f}", f"{t + 100:.5f}", ld, "1.00000", "0.50000", "250.00000", f"{alt:.5f}",
                "nan" if nan_at == k else f"{yoke:.5f}"]
        out.append(_row(vals))
        if k == n // 2:
            out.append(_row(HEADER))
    return "".join(out)


def test_split_name_on_last_comma() -> None:
    assert split_name("thrst,_1,lb") == ("thrst 1", "lb")
    assert split_name("_elev,yoke1") == ("elev", "yoke1")
    assert split_name("____Q,rad/s") == ("Q", "rad/s")


def test_handmade_file(tmp_path: Path) -> None:
    p = tmp_path / "Data.txt"
    p.write_bytes(_handmade().encode())
    assert detect_format(p) == "xplane"
    rec = read_recording(p)
    assert rec.provenance.fmt == "xplane"
    assert rec.n_samples == 60 and rec.dt == pytest.approx(0.05)
    assert rec.input_unit == "ft"
    assert rec.u[0] == 0.0 and rec.u[-1] == -100.0  # deviation from the pre-step level
    assert rec.y[-1] == 0.25
    # duplicate names made unique, three-field name kept, -nan in a channel is fine
    assert "vacum_ratio" in rec.channels and "vacum_ratio_2" in rec.channels
    assert "thrst_1_lb" in rec.channels
    assert np.isnan(rec.channels["L_D_ratio"][3])
    assert rec.channels["altitude_ft"][0] == 3000.0
    assert any("header blocks" in n for n in rec.provenance.notes)
    assert any("pre-step level 3000" in n for n in rec.provenance.notes)


def test_writer_round_trip(tmp_path: Path, step_recording: Recording) -> None:
    p = tmp_path / "trial.txt"
    write_xplane(p, step_recording, repeat_header_every=200)
    raw = p.read_bytes()
    assert raw.startswith(b"\r\n") and b"\r\n" in raw[2:]
    first = raw.splitlines()[1].decode()
    assert first.split("|")[0] == "   _real,_time "
    assert all(len(c) == 15 for c in first.split("|")[:-1])
    rec = read_xplane(p)
    # the writer uses X-Plane's 5 decimals: values within rounding
    assert rec.n_samples == step_recording.n_samples
    assert np.max(np.abs(rec.t - step_recording.t)) < 1e-5
    assert np.max(np.abs(rec.y - step_recording.y)) <= 5e-6
    dev = step_recording.channels["altitude_dev_ft"]
    assert np.max(np.abs(rec.u - dev)) <= 1e-5
    for key in ("elevator_deg", "pitch_deg", "airspeed_kt", "vertical_speed_fpm", "altitude_ft"):
        assert np.max(np.abs(rec.channels[key] - step_recording.channels[key])) <= 5e-6
    # other time column and explicit columns
    rec2 = read_xplane(p, ReadSpec(time_col="_totl,_time", input_col="pitch,__deg", output_col="elev,_surf"))
    assert rec2.output_unit == "surf" and rec2.u[0] == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("mangle", "exc", "pattern"),
    [
        (lambda s: s.replace("_elev,yoke1", "_elev,yoke2"), FileFormatError,
         r"no output column '_elev,yoke1'"),
        (lambda s: s.replace("3000.00000", "3000.0000x", 1), FileFormatError,
         r"line 4: column '__alt,ftmsl' is not a number \('3000.0000x'\)"),
        (lambda s: s.replace("10.05000", "10.00000", 1), DataError, r"line 5: duplicate time stamp"),
        (lambda s: s.replace("10.50000", "10.52000", 1), DataError, r"line \d+: non-uniform sampling"),
        (lambda s: s.replace("|", ";"), FileFormatError, r"no '\|' separators"),
    ],
)
def test_bad_xplane_files(tmp_path: Path, mangle: object, exc: type, pattern: str) -> None:
    p = tmp_path / "Data.txt"
    p.write_bytes(mangle(_handmade()).encode())  # type: ignore[operator]
    with pytest.raises(exc, match=pattern):
        read_xplane(p)


def test_nan_in_yoke_refused_then_interpolated(tmp_path: Path) -> None:
    p = tmp_path / "Data.txt"
    p.write_bytes(_handmade(nan_at=40).encode())
    with pytest.raises(DataError, match=r"Data\.txt line \d+: column '_elev,yoke1' holds no number"):
        read_xplane(p)
    rec = read_xplane(p, ReadSpec(nan_policy="interpolate"))
    assert rec.y[40] == 0.25


def test_changed_header_is_refused(tmp_path: Path) -> None:
    text = _handmade()
    lines = text.split("\r\n")
    lines.insert(20, _row(HEADER[:-1]).rstrip("\r\n"))
    p = tmp_path / "Data.txt"
    p.write_bytes("\r\n".join(lines).encode())
    with pytest.raises(FileFormatError, match=r"line 21: the header changes"):
        read_xplane(p)
