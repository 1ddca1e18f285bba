"""The Dask path: a local cluster of two worker processes on loopback gives the local results."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pilotmodel.errors import ExternalToolError
from pilotmodel.studies.batch_driver import run_batch
from pilotmodel.studies.dask_backend import run_dask
from pilotmodel.studies.local_pool import StopFlag
from pilotmodel.studies.store import read_results

from .conftest import _canon, _same

distributed = pytest.importorskip("distributed")  # the 'dask' extra; installed by `make test`


@pytest.fixture(scope="module")
def cluster() -> object:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as c:
        yield c


def test_dask_gives_the_same_table_as_the_local_pool(cluster: object, study_copy: Path,
                                                     clean_run: object) -> None:
    out = study_copy.parent / "results.csv"
    res = run_batch(study_copy, out=out, scheduler=cluster.scheduler_address,  # type: ignore[attr-defined]
                    handle_signals=False)
    assert res.backend == "dask" and res.workers == 2 and res.n_error == 3
    tab = read_results(out)
    assert tab.n_rows == 19 and len(set(tab.files())) == 19
    _same(_canon(tab), _canon(clean_run))  # type: ignore[arg-type]
    # and the work really ran on the cluster's processes, not here
    assert all(os.path.isabs(f) for f in tab.files())


def test_unreachable_scheduler_is_a_clear_error() -> None:
    with pytest.raises(ExternalToolError, match="cannot connect to the Dask scheduler"):
        run_dask([1], str, scheduler="tcp://127.0.0.1:9", on_rows=print, stop=StopFlag(),
                 crash_rows=lambda t, r: [], connect_timeout_s=1.0)


def test_a_failing_task_in_a_chunk_gets_the_only_error_row(cluster: object) -> None:
    def _fails_on_three(task: int) -> list[dict[str, object]]:  # local: cloudpickle sends it by value
        if task == 3:
            raise RuntimeError("task three cannot be done")
        return [{"task": task, "status": "ok"}]

    # 20 tasks on 2 worker threads: the first chunks hold 2 tasks (guided sizes), so task 3 fails
    # a chunk with others in it; those are redone alone and only task 3 gets an error row
    from pilotmodel.studies.dask_backend import chunk_size

    assert chunk_size(18, 2) == 2  # task 3 goes in the second chunk, with task 2
    rows: list[dict[str, object]] = []
    out = run_dask(list(range(20)), _fails_on_three,
                   scheduler=cluster.scheduler_address,  # type: ignore[attr-defined]
                   on_rows=rows.extend, stop=StopFlag(),
                   crash_rows=lambda t, why: [{"task": t, "status": "error", "why": why}])
    assert out.completed == 20 and not out.interrupted
    assert sorted(int(r["task"]) for r in rows) == list(range(20))  # type: ignore[call-overload]
    bad = [r for r in rows if r["status"] != "ok"]
    assert [r["task"] for r in bad] == [3] and "task three cannot be done" in str(bad[0]["why"])


def test_chunks_are_guided_and_bounded() -> None:
    from pilotmodel.studies.dask_backend import MAX_CHUNK, chunk_size

    sizes = []
    left = 200
    while left:
        k = min(chunk_size(left, 2), left)
        sizes.append(k)
        left -= k
    assert sum(sizes) == 200 and max(sizes) == MAX_CHUNK and sizes[-8:] == [1] * 8
    assert sizes == sorted(sizes, reverse=True)  # never larger towards the end
    assert chunk_size(10_000, 2, largest=1) == 1
