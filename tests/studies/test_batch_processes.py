"""The batch's promises about processes and files: no orphaned worker, one lock per table file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pilotmodel.errors import ParameterError
from pilotmodel.studies.batch_driver import lock_path, run_batch
from pilotmodel.studies.synthetic import make_study


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(entry))
    return kids


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the process table from /proc (Linux)")
def test_workers_exit_when_the_batch_is_killed(tmp_path: Path) -> None:
    data = tmp_path / "data"
    make_study(data, n_pilots=2, n_trials=10, duration_s=60.0, rate_hz=30.0, seed=5)
    out = tmp_path / "results.csv"
    batch = subprocess.Popen([sys.executable, "-m", "pilotmodel", "batch", str(data), "--out", str(out),
                              "--workers", "2", "--quiet"], start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while time.monotonic() < deadline and batch.poll() is None:
        workers = [k for k in _children(batch.pid) if _alive(k)]
        if len(workers) >= 2 and out.exists() and out.read_text().count("\n") >= 2:
            break
        time.sleep(0.02)
    assert batch.poll() is None and len(workers) >= 2, "the batch ended before it could be killed"
    batch.send_signal(signal.SIGKILL)
    batch.wait(10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    left = [w for w in workers if _alive(w)]
    for w in left:  # do not leave them behind if the assertion fails
        os.kill(w, signal.SIGKILL)
    assert not left, f"worker processes {left} outlived their batch"


def test_a_second_batch_through_a_symlink_alias_is_refused(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    (data / "p01_trial01.csv").write_text("time,input,output\n")
    table = tmp_path / "results.csv"
    table.write_text("")
    alias = tmp_path / "alias.csv"
    alias.symlink_to(table)
    assert lock_path(alias) == lock_path(table)
    # a live batch (this test's parent process) holds the table's lock
    lock_path(table).write_text(f"{os.getppid()}\n")
    try:
        with pytest.raises(ParameterError, match="another batch"):
            run_batch(data, out=alias, workers=1, handle_signals=False)
    finally:
        lock_path(table).unlink()
