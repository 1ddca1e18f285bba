"""MATLAB .mat recordings: v5 through scipy, v7.3 (HDF5) through h5py, structs and matrices."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io

from pilotmodel.errors import DataError, FileFormatError
from pilotmodel.io import ReadSpec, detect_format, read_mat, read_recording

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
    rec2 = read_mat(q, ReadSpec(time_col="yout.time", input_col="yout.signals.values[0]",
                                output_col="yout.signals.values[1]"))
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
    rec = read_mat(p, ReadSpec(time_col="t", input_col="alt", output_col="yoke"))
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


# -- lab layouts: time under t, samples x runs, structs, forcing signals, hostile files --------------

N, R = 400, 5
TL = np.arange(N) * 0.01


def _lab(path: Path) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    e = rng.standard_normal((N, R))
    u = 2.0 * e + 0.1 * rng.standard_normal((N, R))
    ft = np.sin(np.outer(TL, np.arange(1, R + 1)))
    scipy.io.savemat(path, {"identification": {"t": TL, "e": e, "u": u, "ft": ft, "fd": -ft},
                            "info": "pilot 3"})
    return {"e": e, "u": u, "ft": ft}


def test_lab_struct_with_runs_time_found_and_forcing_channels(tmp_path: Path) -> None:
    from pilotmodel.io.matlab import mat_runs, read_mat_runs
    p = tmp_path / "lab.mat"
    want = _lab(p)
    rec = read_mat(p, ReadSpec(input_col="identification.e", output_col="identification.u"), run=2)
    assert np.array_equal(rec.u, want["e"][:, 2]) and np.array_equal(rec.y, want["u"][:, 2])
    assert rec.dt == pytest.approx(0.01) and "run 2" in rec.provenance.notes
    assert np.array_equal(rec.channels["ft"], want["ft"][:, 2]) and "fd" in rec.channels
    runs = read_mat_runs(p, ReadSpec(input_col="identification.e", output_col="identification.u"))
    assert len(runs) == R == mat_runs(p, input_col="identification.e")
    assert all(np.array_equal(r.u, want["e"][:, k]) for k, r in enumerate(runs))
    with pytest.raises(FileFormatError, match=r"'identification\.e' has shape \(400, 5\): 5 runs .* --run K"):
        read_mat(p, ReadSpec(input_col="identification.e", output_col="identification.u"))
    with pytest.raises(FileFormatError, match=r"--run 7 out of range"):
        read_mat(p, ReadSpec(input_col="identification.e", output_col="identification.u"), run=7)
    with pytest.raises(FileFormatError, match=r"'identification' is a struct"):
        read_mat(p, ReadSpec(time_col="identification.t", input_col="identification",
                             output_col="identification.u"), run=0)


def test_time_under_t_at_the_top_without_time_col(tmp_path: Path) -> None:
    p = tmp_path / "t.mat"
    scipy.io.savemat(p, {"t": T, "e": U, "u": Y})
    rec = read_mat(p, ReadSpec(input_col="e", output_col="u"))
    assert rec.n_samples == 100 and rec.dt == pytest.approx(0.02)
    q = tmp_path / "none.mat"
    scipy.io.savemat(q, {"clock": T, "e": U, "u": Y})
    with pytest.raises(FileFormatError, match=r"no time vector .*--time-col"):
        read_mat(q, ReadSpec(input_col="e", output_col="u"))


def test_fit_cli_reads_every_run_jointly_or_one(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from pilotmodel.cli import main
    p = tmp_path / "lab.mat"
    _lab(p)
    args = ["fit", str(p), "--input-col", "identification.e", "--output-col", "identification.u",
            "--structure", "gain-nm", "--bound", "tau=0:0.2", "--json"]
    assert main(args) == 0
    assert len(json.loads(capsys.readouterr().out)["recordings"]) == R
    assert main([*args, "--run", "1"]) == 0
    assert len(json.loads(capsys.readouterr().out)["recordings"]) == 1


def test_complex_variable_is_one_line_without_warnings(tmp_path: Path,
                                                       recwarn: pytest.WarningsRecorder) -> None:
    p = tmp_path / "c.mat"
    scipy.io.savemat(p, {"time": T, "input": U + 1j * U, "output": Y, "z": Y * 1j})
    with pytest.raises(FileFormatError, match="'input' is complex"):
        read_mat(p)
    assert not [w for w in recwarn if "Complex" in type(w.message).__name__]
    scipy.io.savemat(p, {"time": T, "input": U, "output": Y, "z": Y * 1j})
    assert "z" not in read_mat(p).channels


def test_compressed_file_with_a_flipped_byte(tmp_path: Path) -> None:
    p = tmp_path / "z.mat"
    scipy.io.savemat(p, {"time": T, "input": U, "output": Y}, do_compression=True)
    raw = bytearray(p.read_bytes())
    raw[200] ^= 0xFF
    p.write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match=r"z\.mat: not a readable MATLAB \.mat file"):
        read_mat(p)


@pytest.mark.parametrize("kind", ["soft", "external"])
def test_v73_links_are_refused(tmp_path: Path, kind: str) -> None:
    p = tmp_path / "l.mat"
    _save_v73(p, {"time": T, "input": U, "output": Y})
    with h5py.File(p, "r+") as fh:
        g = fh.create_group("loop")
        if kind == "soft":
            g["again"] = h5py.SoftLink("/loop")
        else:
            fh["ext"] = h5py.ExternalLink("other.h5", "/x")
    with pytest.raises(FileFormatError, match=f"{'soft' if kind == 'soft' else 'external'} link"):
        read_mat(p)
