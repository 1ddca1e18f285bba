"""The runner's machinery with a test-only stand-in worker: streaming, stopping, worker deaths."""

from __future__ import annotations

import os
import time
from typing import Any

import pytest

from pilotmodel.errors import ParameterError
from pilotmodel.studies.local_pool import StopFlag, run_inline, run_local

from .standin import standin_crash_rows, standin_worker


def _collect() -> tuple[list[dict[str, Any]], Any]:
    got: list[dict[str, Any]] = []
    return got, got.extend


def test_local_pool_runs_every_task_once_in_two_processes() -> None:
    got, on_rows = _collect()
    tasks = [(i, 0.02, "ok") for i in range(20)]
    out = run_local(tasks, standin_worker, workers=2, on_rows=on_rows, stop=StopFlag(),
                    crash_rows=standin_crash_rows)
    assert sorted(r["file"] for r in got) == sorted(f"task{i}" for i in range(20))
    assert out.completed == 20 and not out.interrupted and out.backend == "process-pool"
    pids = {r["pid"] for r in got}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2  # in worker processes, at most two


def test_inline_runs_in_this_process() -> None:
    got, on_rows = _collect()
    out = run_inline([(i, 0.0, "ok") for i in range(3)], standin_worker, on_rows=on_rows, stop=StopFlag())
    assert [r["file"] for r in got] == ["task0", "task1", "task2"] and out.completed == 3


def test_stop_flag_stops_quickly_and_keeps_what_finished() -> None:
    got: list[dict[str, Any]] = []
    stop = StopFlag()

    def on_rows(rows: list[dict[str, Any]]) -> None:
        got.extend(rows)
        if len(got) >= 3:
            stop.set("test stop")

    tasks = [(i, 0.2, "ok") for i in range(200)]
    t0 = time.monotonic()
    out = run_local(tasks, standin_worker, workers=2, on_rows=on_rows, stop=stop,
                    crash_rows=standin_crash_rows)
    assert time.monotonic() - t0 < 10.0  # 200 tasks take 20 s: it stopped (limit generous for CI)
    assert out.interrupted and out.reason == "test stop"
    assert 3 <= out.completed == len(got) <= 6  # what was in flight when the flag was seen is dropped
    assert len({r["file"] for r in got}) == len(got)


def test_a_task_that_kills_its_worker_gets_an_error_row_and_the_rest_carry_on() -> None:
    got, on_rows = _collect()
    tasks = [(i, 0.05, "crash" if i == 3 else "ok") for i in range(10)]
    out = run_local(tasks, standin_worker, workers=2, on_rows=on_rows, stop=StopFlag(),
                    crash_rows=standin_crash_rows)
    by = {r["file"]: r for r in got}
    assert len(got) == 10 and set(by) == {f"task{i}" for i in range(10)}
    assert by["task3"]["status"] == "error" and "died" in by["task3"]["error"]
    assert all(by[f"task{i}"]["status"] == "ok" for i in range(10) if i != 3)
    assert out.crashed == 1


def test_a_task_that_raises_gets_an_error_row() -> None:
    got, on_rows = _collect()
    run_local([(0, 0.0, "raise"), (1, 0.0, "ok")], standin_worker, workers=2, on_rows=on_rows,
              stop=StopFlag(), crash_rows=standin_crash_rows)
    by = {r["file"]: r for r in got}
    assert by["task0"]["error"] == "RuntimeError: stand-in task 0 raised" and by["task1"]["status"] == "ok"


def test_bad_worker_count() -> None:
    with pytest.raises(ParameterError, match="--workers must be >= 1"):
        run_local([], standin_worker, workers=0, on_rows=print, stop=StopFlag(),
                  crash_rows=standin_crash_rows)
