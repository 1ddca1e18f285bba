"""Shared study fixtures: a small synthetic study with good and bad files (real reader, real fit)."""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from pilotmodel.studies.batch_driver import run_batch
from pilotmodel.studies.store import read_results
from pilotmodel.studies.synthetic import SyntheticStudy, make_study
from pilotmodel.studies.table import ResultsTable

N_GOOD = 16

BAD_FILES = {
    "p90_trial01.csv": "time,input\n0,0\n0.0333,0.5\n0.0667,1\n",          # missing column 'output'
    "p91_trial01.csv": "",                                                  # empty file
    "p92_trial01.csv": "time,input,output\n0,0,nan\n0.0333,x,0.2\n0.0667,1,0.3\n",  # NaN and 'x'
}


@pytest.fixture(scope="session")
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SyntheticStudy]:
    """4 pilots x 4 trials (30 Hz, 30 s) plus the three bad files; copy it before writing into it."""
    root = tmp_path_factory.mktemp("study") / "data"
    st = make_study(root, n_pilots=4, n_trials=4, seed=7, trends={"p01": {"tau": -0.04}})
    for name, text in BAD_FILES.items():
        (root / name).write_text(text)
    return root, st


@pytest.fixture
def study_copy(study_dir: tuple[Path, SyntheticStudy], tmp_path: Path) -> Path:
    """A fresh copy of the study folder (tests write results beside it)."""
    dst = tmp_path / "data"
    shutil.copytree(study_dir[0], dst)
    return dst


def _canon(table: ResultsTable) -> dict[str, dict[str, Any]]:
    """Rows by file name, without the wall time (the only column that may differ between runs) and
    with the folder (each test has its own copy of the study) taken out of the error messages."""
    out = {}
    for r in table.rows:
        row = {k: v for k, v in r.items() if k not in ("wall_time_s", "file")}
        row["error"] = str(row["error"]).replace(os.path.dirname(str(r["file"])) + os.sep, "")
        out[os.path.basename(str(r["file"]))] = row
    return out


def _same(a: Mapping[str, Mapping[str, Any]], b: Mapping[str, Mapping[str, Any]]) -> None:
    assert set(a) == set(b)
    for f in a:
        for k in a[f]:
            x, y = a[f][k], b[f][k]
            if isinstance(x, float) and math.isnan(x):
                assert isinstance(y, float) and math.isnan(y), (f, k, x, y)
            elif isinstance(x, float):
                # the same code on the same data; the optimizer's stopping point can move in the last
                # digits with numpy's alignment-dependent SIMD sums (seen: 5e-7 s in tau, 1e-3 SE)
                assert y == pytest.approx(x, rel=1e-6, abs=1e-9), (f, k, x, y)
            else:
                assert x == y, (f, k, x, y)


@pytest.fixture(scope="session")
def clean_run(study_dir: tuple[Path, SyntheticStudy], tmp_path_factory: pytest.TempPathFactory
              ) -> ResultsTable:
    """One clean, uninterrupted batch (inline, one worker) over the study."""
    out = tmp_path_factory.mktemp("clean") / "results.csv"
    res = run_batch(study_dir[0], out=out, workers=1, handle_signals=False)
    assert res.n_files == N_GOOD + 3 and not res.interrupted
    return read_results(out)
