"""Batch identification end to end, with the real reader and the real fit.

Good + bad folder -> the right rows; a rerun skips what is done; a batch stopped midway (stop flag,
SIGINT, SIGKILL) and rerun gives the same table as one clean run; the Dask path gives the same
results as the local one; Parquet output; joint fits; manifests.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

from pilotmodel.cli import main
from pilotmodel.errors import ParameterError
from pilotmodel.io import read_recording, write_xplane
from pilotmodel.signals import Recording
from pilotmodel.studies.batch_driver import lock_path, run_batch
from pilotmodel.studies.local_pool import StopFlag
from pilotmodel.studies.store import read_results
from pilotmodel.studies.synthetic import SyntheticStudy
from pilotmodel.studies.table import COLUMNS, PARAMS, ResultsTable

from .conftest import BAD_FILES, N_GOOD, _canon, _same


def test_good_and_bad_files_give_the_right_rows(clean_run: ResultsTable,
                                                study_dir: tuple[Path, SyntheticStudy]) -> None:
    tab = clean_run
    assert tab.n_rows == N_GOOD + 3 and len(set(tab.files())) == tab.n_rows
    errs = {os.path.basename(str(r["file"])): str(r["error"]) for r in tab.errors().rows}
    assert set(errs) == set(BAD_FILES)
    assert "output" in errs["p90_trial01.csv"]
    assert "empty" in errs["p91_trial01.csv"].lower()
    assert "nan" in errs["p92_trial01.csv"].lower() or "number" in errs["p92_trial01.csv"]
    st = study_dir[1]
    for r in tab.ok().rows:
        assert r["status"] == "ok" and r["error"] == ""
        assert all(math.isfinite(r[p]) and math.isfinite(r[f"{p}_std"]) for p in PARAMS)
        assert all(r[f"{p}_lo"] <= r[p] <= r[f"{p}_hi"] for p in PARAMS)
        truth = st.truth(str(r["file"]))
        # the row belongs to its file: τ within 0.05 s of that file's truth (5 % noise, 30 s at 30 Hz)
        assert abs(r["tau"] - truth.tau) < 0.05, (r["file"], r["tau"], truth.tau)
        assert r["n_samples"] == 901 and r["rate_hz"] == pytest.approx(30.0)
        assert r["wall_time_s"] > 0 and r["pilot"] == Path(str(r["file"])).stem[:3]


def test_rerun_skips_what_is_done(study_copy: Path, clean_run: ResultsTable) -> None:
    out = study_copy.parent / "results.csv"
    run_batch(study_copy, out=out, workers=2, handle_signals=False)
    before = out.read_bytes()
    res = run_batch(study_copy, out=out, workers=2, handle_signals=False)
    assert (res.n_skipped, res.n_fitted, res.n_error) == (N_GOOD + 3, 0, 3)
    assert out.read_bytes() == before
    _same(_canon(read_results(out)), _canon(clean_run))


def test_stopped_midway_and_rerun_equals_one_clean_run(study_copy: Path, clean_run: ResultsTable) -> None:
    out = study_copy.parent / "results.csv"
    stop = StopFlag()

    def progress(done: int, total: int | None, message: str = "") -> None:
        if total is not None and done >= 5:  # the fifth row
            stop.set("test stop")

    first = run_batch(study_copy, out=out, workers=2, progress=progress, stop=stop, handle_signals=False)
    assert first.interrupted and 5 <= first.n_fitted < N_GOOD + 3
    partial = read_results(out)
    assert partial.n_rows == first.n_fitted
    second = run_batch(study_copy, out=out, workers=2, handle_signals=False)
    assert not second.interrupted and second.n_skipped == first.n_fitted
    _same(_canon(read_results(out)), _canon(clean_run))


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "pilotmodel.cli", *args]


def _wait_rows(path: Path, n: int, proc: subprocess.Popen[bytes], limit_s: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit_s and proc.poll() is None:
        if path.exists() and path.read_bytes().count(b"\n") >= n + 1:
            return
        time.sleep(0.05)


def test_sigint_stops_cleanly_and_the_rerun_completes(study_copy: Path, clean_run: ResultsTable) -> None:
    out = study_copy.parent / "results.csv"
    with subprocess.Popen(_cli("batch", str(study_copy), "--workers", "2", "--out", str(out)),
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True) as proc:
        _wait_rows(out, 1, proc)
        assert proc.poll() is None, "the batch finished before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        _, err_bytes = proc.communicate(timeout=30)
        assert time.monotonic() - t0 < 30 and proc.returncode == 130
    err = err_bytes.decode()
    assert "run the same command again to resume" in err and "Traceback" not in err
    text = out.read_text()
    assert text.endswith("\n") and all(line.count(",") >= len(COLUMNS) - 1 for line in text.splitlines())
    n_partial = read_results(out).n_rows
    assert 1 <= n_partial < N_GOOD + 3
    done = subprocess.run(_cli("batch", str(study_copy), "--workers", "2", "--out", str(out)),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr  # 1: some files are error rows
    assert f"{N_GOOD} fitted, 3 error row(s), {n_partial} already done" in done.stdout
    _same(_canon(read_results(out)), _canon(clean_run))


def test_hard_kill_and_rerun_equals_one_clean_run(study_copy: Path, clean_run: ResultsTable) -> None:
    out = study_copy.parent / "results.csv"
    cmd = _cli("batch", str(study_copy), "--workers", "2", "--out", str(out), "--quiet")
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                          start_new_session=True) as proc:
        _wait_rows(out, 2, proc)
        os.killpg(proc.pid, signal.SIGKILL)  # the whole process group, workers included: a crash
        proc.wait(30)
    with out.open("ab") as fh:  # and as if the kill had cut a row in half
        fh.write(b"/somewhere/p01_trial09.csv,p01,,09,0.9")
    run_batch(study_copy, out=out, workers=2, handle_signals=False)
    _same(_canon(read_results(out)), _canon(clean_run))


def test_parquet_output_matches_csv(study_copy: Path, clean_run: ResultsTable) -> None:
    out = study_copy.parent / "results.parquet"
    res = run_batch(study_copy, out=out, workers=2, handle_signals=False)
    assert res.n_error == 3 and out.exists()
    assert not (study_copy.parent / ".results.parquet.journal.csv").exists()
    _same(_canon(read_results(out)), _canon(clean_run))


def test_joint_fits_per_pilot(study_copy: Path) -> None:
    out = study_copy.parent / "results.csv"
    res = run_batch(study_copy, out=out, workers=2, joint=True, handle_signals=False)
    joint = read_results(res.joint_path)
    assert res.joint_path.endswith("results_joint.csv") and res.n_joint == 4
    assert sorted(str(r["pilot"]) for r in joint.rows) == ["p01", "p02", "p03", "p04"]
    for r in joint.rows:
        assert r["status"] == "ok" and r["n_recordings"] == 4 and r["n_samples"] == 4 * 901
        assert str(r["file"]) == f"joint:{r['pilot']}"
    again = run_batch(study_copy, out=out, workers=2, joint=True, handle_signals=False)
    assert again.n_joint == 0 and read_results(res.joint_path).n_rows == 4  # nothing redone


def test_manifest_gives_the_identifiers(study_copy: Path) -> None:
    m = study_copy / "manifest.csv"
    m.write_text("file,pilot,session,trial\np01_trial01.csv,anna,1,1\np01_trial02.csv,anna,2,1\n"
                 "p91_trial01.csv,bob,1,1\n")
    out = study_copy.parent / "results.csv"
    res = run_batch(None, out=out, manifest=m, workers=1, handle_signals=False)
    rows = {os.path.basename(str(r["file"])): r for r in read_results(out).rows}
    assert res.n_files == 3 and rows["p01_trial02.csv"]["session"] == "2"
    assert rows["p01_trial01.csv"]["pilot"] == "anna" and rows["p91_trial01.csv"]["status"] == "error"


def test_cli_bad_arguments_are_one_line_and_exit_2(study_copy: Path, capsys: pytest.CaptureFixture[str],
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(study_copy.parent)
    cases = [
        (["batch", str(study_copy), "--out", "r.xlsx"], "cannot tell the format"),
        (["batch", str(study_copy.parent / "nowhere"), "--out", "r.csv"], "no such"),
        (["batch", str(study_copy), "--scheduler", "localhost:8786", "--out", "r.csv"], "tcp://HOST:PORT"),
        (["batch", str(study_copy), "--workers", "0", "--out", "r.csv"], ">= 1"),
        (["batch", str(study_copy), "--pattern", "{trail}", "--out", "r.csv"], "unknown field"),
        (["batch", str(study_copy), "--fix", "tau=abc", "--out", "r.csv"], "not a number"),
        (["batch", str(study_copy), "--out", str(study_copy / "p01_trial01.csv")], "not a pilotmodel"),
    ]
    for args, why in cases:
        rc = main(args)
        err = capsys.readouterr().err
        assert rc == 2, (args, err)
        assert why in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (study_copy.parent / "r.csv").exists()
    # the real entry point, once: same one line, exit 2
    r = subprocess.run(_cli("batch", str(study_copy), "--out", "r.xlsx"), capture_output=True, text=True,
                       timeout=60, cwd=study_copy.parent)
    assert r.returncode == 2 and "cannot tell the format" in r.stderr and len(r.stderr.splitlines()) == 1


def test_retry_errors_fits_a_repaired_file_again(study_copy: Path) -> None:
    out = study_copy.parent / "results.csv"
    run_batch(study_copy, out=out, workers=2, handle_signals=False)
    (study_copy / "p90_trial01.csv").write_bytes((study_copy / "p01_trial01.csv").read_bytes())  # repaired
    kept = run_batch(study_copy, out=out, workers=2, handle_signals=False)
    assert kept.n_fitted == 0 and kept.n_error == 3  # without the option, error rows count as done
    again = run_batch(study_copy, out=out, workers=2, retry_errors=True, handle_signals=False)
    assert again.n_fitted == 3 and again.n_error == 2
    tab = read_results(out)
    assert tab.n_rows == N_GOOD + 3 and len(set(tab.files())) == tab.n_rows
    assert {os.path.basename(f) for f in tab.errors().files()} == {"p91_trial01.csv", "p92_trial01.csv"}


def test_every_reader_format_in_one_batch(tmp_path: Path, study_dir: tuple[Path, SyntheticStudy]) -> None:
    src = study_dir[1].trials[0].file
    rec = read_recording(src)
    data = tmp_path / "mixed"
    data.mkdir()
    (data / "anna_trial1.csv").write_bytes(Path(src).read_bytes())
    savemat(data / "anna_trial2.mat", {"time": rec.t, "input": rec.u, "output": rec.y})
    # X-Plane Data.txt: altitude in ft (input -1 = 100 ft below), yoke as output
    write_xplane(data / "anna_trial3.txt", Recording(t=rec.t, u=100.0 * rec.u, y=rec.y))
    out = tmp_path / "r.csv"
    res = run_batch(data, out=out, workers=2, handle_signals=False)
    assert res.n_error == 0, read_results(out).errors().rows
    rows = {Path(str(r["file"])).suffix: r for r in read_results(out).rows}
    assert set(rows) == {".csv", ".mat", ".txt"} and all(r["trial"] in "123" for r in rows.values())
    for p in ("K", "T1", "T2", "T3", "tau"):  # the same numbers through the MAT reader
        assert rows[".mat"][p] == pytest.approx(rows[".csv"][p], rel=1e-9)
    # through X-Plane's 5-decimal cells and the ft input: K per ft, the dynamics unchanged
    assert 100 * rows[".txt"]["K"] == pytest.approx(rows[".csv"]["K"], rel=0.02)
    assert np.isclose(rows[".txt"]["tau"], rows[".csv"]["tau"], atol=0.01)


def test_a_second_batch_on_the_same_table_is_refused(study_copy: Path) -> None:
    out = study_copy.parent / "results.csv"
    with subprocess.Popen(["sleep", "30"]) as other:  # a live process stands for the other batch
        try:
            lock_path(out).write_text(f"{other.pid}\n")
            with pytest.raises(ParameterError, match=f"another batch \\(process {other.pid}\\)"):
                run_batch(study_copy, out=out, workers=1, handle_signals=False)
            assert lock_path(out).read_text() == f"{other.pid}\n" and not out.exists()
        finally:
            other.kill()
    other.wait()
    # its writer is gone: the stale lock is taken over, and dropped at the end
    res = run_batch(study_copy / "p01_trial01.csv", out=out, workers=1, handle_signals=False)
    assert res.n_ok == 1 and not lock_path(out).exists()
