"""MATLAB .mat recordings: v5 through scipy, v7.3 (HDF5) through h5py, structs and matrices."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io

from pilotmodel.errors import DataError, FileFormatError
from pilotmodel.io import detect_format, read_mat, read_recording

T = np.arange(100) * 0.02
U = np.where(T > 0.5, -1.0, 0.0)
Y = np.sin(T)


def test_v5_plain_and_struct(tmp_path: Path) -> None:
    p = tmp_path / "r.mat"
    scipy.io.savemat(p, {"time": T[:, None], "input": U, "output": Y, "pitch": 2 * Y, "fs": 50.0})
    assert detect_format(p) == "mat"
    rec = read_recording(p)
    assert rec.provenance.fmt == "mat" and rec.n_samples == 100
    assert np.array_equal(rec.y, Y) and np.array_equal(rec.channels["pitch"], 2 * Y)
    assert "fs" not in rec.channels
    q = tmp_path / "s.mat"
    scipy.io.savemat(q, {"yout": {"time": T, "signals": {"values": np.column_stack([U, Y])}}})
    rec2 = read_mat(q, time_col="yout.time", input_col="yout.signals.values[0]",
                    output_col="yout.signals.values[1]")
    assert np.array_equal(rec2.u, U) and np.array_equal(rec2.y, Y)


def _save_v73(path: Path, variables: dict[str, np.ndarray]) -> None:
    """A v7.3-style file: 512-byte MATLAB userblock + HDF5 datasets with MATLAB_class, transposed."""
    with h5py.File(path, "w", userblock_size=512) as fh:
        for k, v in variables.items():
            ds = fh.create_dataset(k, data=np.atleast_2d(v))  # MATLAB stores an N-vector as 1 x N here
            ds.attrs["MATLAB_class"] = np.bytes_("double")
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Dec 14 2026 HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(head.ljust(124) + b"\x00\x02IM")


def test_v73_through_h5py(tmp_path: Path) -> None:
    p = tmp_path / "r73.mat"
    _save_v73(p, {"t": T, "alt": U, "yoke": Y})
    rec = read_mat(p, time_col="t", input_col="alt", output_col="yoke")
    assert np.array_equal(rec.y, Y) and rec.dt == pytest.approx(0.02)
    assert "MAT v7.3" in rec.provenance.notes


@pytest.mark.parametrize(
    ("variables", "kwargs", "exc", "pattern"),
    [
        ({"time": T, "input": U}, {}, FileFormatError,
         r"r\.mat: no variable 'output' in the file \(variables: input, time\)"),
        ({"time": T, "input": U, "output": Y[:50]}, {}, FileFormatError, r"'output' has 50 samples"),
        ({"time": T, "input": U, "output": np.where(T > 1, np.nan, Y)}, {}, DataError,
         r"r\.mat sample 52: column 'output' holds no number"),
        ({"time": T[::-1], "input": U, "output": Y}, {}, DataError, r"time goes backwards"),
    ],
)
def test_bad_mat(tmp_path: Path, variables: dict, kwargs: dict, exc: type, pattern: str) -> None:
    p = tmp_path / "r.mat"
    scipy.io.savemat(p, variables)
    with pytest.raises(exc, match=pattern):
        read_mat(p, **kwargs)


def test_not_a_mat_file(tmp_path: Path) -> None:
    p = tmp_path / "x.mat"
    p.write_bytes(b"hello, this is not MATLAB\n" * 10)
    with pytest.raises(FileFormatError, match=r"x\.mat: not a MATLAB \.mat file"):
        read_mat(p)
    p.write_bytes(b"")
    with pytest.raises(FileFormatError, match="empty file"):
        read_mat(p)
