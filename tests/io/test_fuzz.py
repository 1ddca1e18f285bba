"""Property tests: random and mangled files either give a valid Recording or the project's error."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pilotmodel.errors import PilotModelError
from pilotmodel.io import ReadSpec, read_csv, read_mat, read_recording, read_xplane, write_csv, write_xplane
from pilotmodel.signals import Recording

#: ``make fuzz`` scales the examples up (PILOTMODEL_FUZZ_SCALE); the suite runs 150 of each.
SETTINGS = settings(max_examples=int(150 * float(os.environ.get("PILOTMODEL_FUZZ_SCALE", "1"))),
                    deadline=None, suppress_health_check=[HealthCheck.too_slow])
ALPHABET = st.sampled_from([*"0123456789.,;\t|-+eE naif\r\n_#\"x", "time", "input", "output", "nan"])


def _valid(rec: Recording) -> None:
    assert rec.n_samples >= 2
    assert rec.t.shape == rec.u.shape == rec.y.shape
    assert np.all(np.isfinite(rec.t)) and np.all(np.isfinite(rec.u)) and np.all(np.isfinite(rec.y))
    assert np.all(np.diff(rec.t) > 0)


def _try(reader: object, data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"f{suffix}"
        p.write_bytes(data)
        for policy in ("refuse", "interpolate"):
            try:
                rec = reader(p, ReadSpec(nan_policy=policy))  # type: ignore[operator, arg-type]
            except PilotModelError as exc:
                assert str(p) in str(exc) or "nan_policy" in str(exc)
            else:
                _valid(rec)


@SETTINGS
@given(st.lists(ALPHABET, max_size=300).map("".join))
def test_random_text(text: str) -> None:
    data = ("time,input,output\n" + text).encode()
    _try(read_csv, data, ".csv")
    _try(read_recording, text.encode(), ".txt")
    _try(read_xplane, text.encode(), ".txt")


def _clean_files() -> tuple[bytes, bytes]:
    t = np.arange(40) / 20
    rec = Recording(t=t, u=np.where(t > 0.5, -100.0, 0.0), y=np.sin(t), channels={"pitch_deg": t})
    with tempfile.TemporaryDirectory() as d:
        write_csv(Path(d) / "a.csv", rec)
        write_xplane(Path(d) / "a.txt", rec)
        return (Path(d) / "a.csv").read_bytes(), (Path(d) / "a.txt").read_bytes()


CSV_BYTES, XP_BYTES = _clean_files()


@SETTINGS
@given(st.data())
def test_mangled_files(data: st.DataObject) -> None:
    for raw, reader, suffix in ((CSV_BYTES, read_csv, ".csv"), (XP_BYTES, read_xplane, ".txt"),
                                (XP_BYTES, read_recording, ".txt")):
        buf = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 6))):
            i = data.draw(st.integers(0, len(buf) - 1))
            op = data.draw(st.sampled_from(["set", "del", "ins", "cut"]))
            b = data.draw(st.integers(0, 255))
            if op == "set":
                buf[i] = b
            elif op == "del":
                del buf[i]
            elif op == "ins":
                buf.insert(i, b)
            else:
                del buf[i:]
            if not buf:
                break
        _try(reader, bytes(buf), suffix)


@SETTINGS
@given(st.binary(max_size=600))
def test_random_binary_as_mat(blob: bytes) -> None:
    _try(read_mat, blob, ".mat")
    _try(read_recording, b"MATLAB 5.0 MAT-file" + blob, ".mat")


@pytest.mark.parametrize("text", ['.\r"\r0', 'time,input,output\n"0,0,0\n0.1,1,1\n', 'a,b\n"\n1,2\n'])
def test_stray_quotes_give_the_projects_error(tmp_path: Path, text: str) -> None:
    """Found by hypothesis: a stray quote made the reader pair rows and lines wrongly."""
    f = tmp_path / "q.csv"
    f.write_text(text)
    try:
        rec = read_csv(f)
    except PilotModelError:
        return
    assert rec.n_samples >= 2
