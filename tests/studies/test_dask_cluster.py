"""A Dask cluster as a real one runs: ``dask scheduler`` and ``dask worker`` processes started from the
command line on loopback, ``pilotmodel batch --scheduler``, a worker killed mid-batch, workers without
the submitting machine's file system (``--ship-data``), and the batch's worker settings."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import pytest

from pilotmodel.studies.store import read_results
from pilotmodel.studies.synthetic import make_study

from .conftest import BAD_FILES, _canon, _same

distributed = pytest.importorskip("distributed")  # the 'dask' extra; installed by `make test`

LOOPBACK = "127.0.0.1"


def _dask(*args: str) -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script), *args] if script.exists() else [sys.executable, "-m", "dask", *args]


def _pilotmodel(*args: str) -> list[str]:
    return [sys.executable, "-m", "pilotmodel", *args]


class Cluster:
    """A scheduler and workers, each its own process group, all on 127.0.0.1."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.file = root / "scheduler.json"
        self.procs: list[subprocess.Popen[bytes]] = []
        self.workers: list[subprocess.Popen[bytes]] = []
        self.logs: list[BinaryIO] = []
        self.procs.append(self._start(_dask("scheduler", "--host", LOOPBACK, "--port", "0", "--no-dashboard",
                                            "--scheduler-file", str(self.file)), "scheduler"))
        deadline = time.monotonic() + 60
        while not self.file.exists() or not self.file.read_text().strip():
            if time.monotonic() > deadline or self.procs[0].poll() is not None:
                raise RuntimeError(f"the scheduler did not start: {(root / 'scheduler.log').read_text()}")
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]

    def _start(self, cmd: list[str], name: str, prefix: list[str] | None = None) -> subprocess.Popen[bytes]:
        log = open(self.root / f"{name}.log", "wb")  # closed in close(), after the process
        self.logs.append(log)
        return subprocess.Popen([*(prefix or []), *cmd], stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, cwd=self.root)

    def add_worker(self, name: str, *, nanny: bool = True, prefix: list[str] | None = None) -> None:
        cmd = _dask("worker", "--scheduler-file", str(self.file), "--nthreads", "1", "--name", name,
                    "--host", LOOPBACK, "--no-dashboard", "--local-directory", str(self.root / name))
        if not nanny:
            cmd.append("--no-nanny")
        p = self._start(cmd, name, prefix)
        self.procs.append(p)
        self.workers.append(p)

    def wait_for_workers(self, n: int) -> None:
        with distributed.Client(self.address, timeout=30, set_as_default=False) as c:
            c.wait_for_workers(n, timeout=60)

    def n_workers(self) -> int:
        with distributed.Client(self.address, timeout=30, set_as_default=False) as c:
            return len(c.scheduler_info()["workers"])

    def close(self) -> None:
        for p in reversed(self.procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)
        for log in self.logs:
            log.close()


@contextlib.contextmanager
def cluster_of(root: Path, n: int, *, nanny: bool = True, prefix: list[str] | None = None
               ) -> Iterator[Cluster]:
    root.mkdir(parents=True, exist_ok=True)
    c = Cluster(root)
    try:
        for k in range(n):
            c.add_worker(f"w{k + 1}", nanny=nanny, prefix=prefix)
        c.wait_for_workers(n)
        yield c
    finally:
        c.close()


def _batch(data: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(_pilotmodel("batch", str(data), "--out", str(out), "--quiet", "--json", *extra),
                          capture_output=True, text=True, timeout=300)


def _can_hide_folders() -> bool:
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs tmpfs /mnt"], capture_output=True)
    return probe.returncode == 0


HIDING = _can_hide_folders()


@pytest.fixture(scope="module")
def nanny_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Cluster, Path]]:
    """Two nanny-started workers (as `dask worker` starts them) and a folder they cannot see.

    Where a private mount namespace can be had (root), each worker runs in one where the folder is
    an empty tmpfs: the workers share the rest of the file system, but not that folder.
    """
    root = tmp_path_factory.mktemp("dask-cli")
    hidden = root / "hidden"
    hidden.mkdir()
    hide = f'mount -t tmpfs tmpfs "{hidden}" && exec "$0" "$@"'
    prefix = ["unshare", "-m", "sh", "-c", hide] if HIDING else None
    with cluster_of(root / "cluster", 2, prefix=prefix) as c:
        yield c, hidden


def test_cli_scheduler_and_workers_give_the_local_table(nanny_cluster: tuple[Cluster, Path],
                                                        study_copy: Path, clean_run: object) -> None:
    c, _ = nanny_cluster
    out = study_copy.parent / "results.csv"
    r = _batch(study_copy, out, "--scheduler", c.address)
    assert r.returncode == 1, r.stderr  # 1: the study holds three bad files
    summary = json.loads(r.stdout)
    assert summary["backend"] == "dask" and summary["workers"] == 2 and summary["n_error"] == 3
    tab = read_results(out)
    assert tab.n_rows == 19 and len(set(tab.files())) == 19
    _same(_canon(tab), _canon(clean_run))  # type: ignore[arg-type]


@pytest.mark.skipif(not HIDING, reason="needs a private mount namespace (root: unshare -m) to hide a folder "
                                       "from the workers")
def test_ship_data_works_for_workers_that_cannot_see_the_files(nanny_cluster: tuple[Cluster, Path],
                                                               study_dir: tuple[Path, object],
                                                               clean_run: object) -> None:
    c, hidden = nanny_cluster
    data = hidden / "data"
    shutil.copytree(study_dir[0], data)
    blind = hidden / "blind.csv"
    r = _batch(data, blind, "--scheduler", c.address)
    assert r.returncode == 1
    rows = read_results(blind).rows
    assert len(rows) == 19 and all(row["status"] == "error" for row in rows)  # the workers see no file
    out = hidden / "shipped.csv"
    r = _batch(data, out, "--scheduler", c.address, "--ship-data")
    assert r.returncode == 1, r.stderr
    tab = read_results(out)
    assert tab.n_rows == 19 and len(set(tab.files())) == 19
    errors = sorted(os.path.basename(str(row["file"])) for row in tab.rows if row["status"] == "error")
    assert errors == sorted(BAD_FILES)
    _same(_canon(tab), _canon(clean_run))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def long_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 recordings (60 s at 30 Hz): long enough to kill a worker while the batch runs."""
    root = tmp_path_factory.mktemp("long") / "data"
    make_study(root, n_pilots=3, n_trials=10, duration_s=60.0, rate_hz=30.0, seed=3)
    return root


def test_a_worker_killed_mid_batch_loses_no_row_and_its_tasks_are_redone(long_study: Path,
                                                                         tmp_path: Path) -> None:
    local = tmp_path / "local.csv"
    ref = subprocess.run(_pilotmodel("batch", str(long_study), "--out", str(local), "--workers", "2",
                                     "--quiet"), capture_output=True, text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "dask.csv"
    # workers without a nanny: a killed worker stays dead, so the other one must redo its tasks
    with cluster_of(tmp_path / "cluster", 2, nanny=False) as c:
        batch = subprocess.Popen(_pilotmodel("batch", str(long_study), "--out", str(out), "--quiet",
                                             "--scheduler", c.address),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while (not out.exists() or out.read_text().count("\n") < 3) and time.monotonic() < deadline:
            time.sleep(0.01)
        victim = c.workers[0]
        rows_at_kill = out.read_text().count("\n") - 1
        assert batch.poll() is None, "the batch ended before a worker could be killed"
        os.killpg(victim.pid, signal.SIGKILL)
        _, err = batch.communicate(timeout=300)
        bad = [(r["file"], r["error"]) for r in read_results(out).rows if r["status"] != "ok"]
        assert batch.returncode == 0 and not bad, (err, bad)
        assert c.n_workers() == 1
    assert rows_at_kill < 30
    tab = read_results(out)
    assert tab.n_rows == 30 and len(set(tab.files())) == 30
    _same(_canon(tab), _canon(read_results(local)))


def test_ship_data_needs_a_scheduler(study_copy: Path) -> None:
    r = _batch(study_copy, study_copy.parent / "x.csv", "--ship-data")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--ship-data" in r.stderr
    assert not (study_copy.parent / "x.csv").exists()


def test_the_worker_settings_apply_and_are_undone(monkeypatch: pytest.MonkeyPatch) -> None:
    from threadpoolctl import threadpool_info

    from pilotmodel.studies.dask_worker import BatchWorkerSettings

    class Callback:  # stands in for the worker's tornado PeriodicCallback
        def __init__(self, running: bool) -> None:
            self.running = running

        def is_running(self) -> bool:
            return self.running

        def start(self) -> None:
            self.running = True

        def stop(self) -> None:
            self.running = False

    class Worker:
        def __init__(self) -> None:
            self.periodic_callbacks = {"profile": Callback(True), "profile-cycle": Callback(True),
                                       "heartbeat": Callback(True)}

    worker = Worker()
    before = [i["num_threads"] for i in threadpool_info()]
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # what a Dask nanny gives its worker
    plugin = BatchWorkerSettings(1)
    asyncio.run(plugin.setup(worker))
    try:
        assert all(i["num_threads"] == 1 for i in threadpool_info())
        pcs = worker.periodic_callbacks
        assert not pcs["profile"].running and not pcs["profile-cycle"].running  # the profiler paused
        assert pcs["heartbeat"].running  # nothing else touched
        assert "pilotmodel.studies.fit_task" in sys.modules
    finally:
        plugin.teardown(worker)
    assert [i["num_threads"] for i in threadpool_info()] == before
    assert all(pc.running for pc in worker.periodic_callbacks.values())
