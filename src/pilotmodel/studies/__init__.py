"""Studies at scale: batch identification over many recordings, and population statistics.

* :func:`run_batch` fits every recording of a study into one tidy results table (resumable,
  appended atomically one row at a time; local process pool, inline, or a Dask cluster);
* :func:`discover` finds the recordings and whose trial each one is (manifest CSV or file-name
  pattern);
* :func:`read_results` reads the table back (CSV, or Parquet with its append journal); its
  columns are a :class:`TableLayout`, fixed by the structure the batch fitted
  (:func:`layout_for`: ``paper`` by default, any structure, or ``auto``);
* :func:`analyze` computes per-pilot summaries, variance components, trends with significance
  tests (learning, fatigue) and outliers; :func:`write_study` writes them as ``study.html`` +
  ``study.json``;
* :func:`make_study` writes a synthetic study with known parameters and planted trends.
"""

from .analysis import analyze
from .batch_driver import BatchResult, joint_path, run_batch
from .discovery import FilePattern, StudyItem, discover, find_files, read_manifest
from .fit_task import BatchSpec
from .local_pool import StopFlag
from .page import StudyOutput, write_study
from .stats import StudyStats
from .store import open_store, read_results
from .synthetic import SyntheticStudy, make_study
from .table import AUTO_PARAMS, COLUMNS, PARAMS, ResultsTable, TableLayout, layout_for

__all__ = [
    "AUTO_PARAMS",
    "COLUMNS",
    "PARAMS",
    "BatchResult",
    "BatchSpec",
    "FilePattern",
    "ResultsTable",
    "StopFlag",
    "StudyItem",
    "StudyOutput",
    "StudyStats",
    "SyntheticStudy",
    "TableLayout",
    "analyze",
    "discover",
    "find_files",
    "joint_path",
    "layout_for",
    "make_study",
    "open_store",
    "read_manifest",
    "read_results",
    "run_batch",
    "write_study",
]
