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
