"""Studies at scale: batch identification over many recordings, and population statistics.

* :mod:`~pilotmodel.studies.discovery` finds the recordings and whose trial each one is
  (manifest CSV or file-name pattern);
* :mod:`~pilotmodel.studies.table` and :mod:`~pilotmodel.studies.store` hold the tidy results
  table, appended atomically one row at a time (CSV, or Parquet through a journal);
* :mod:`~pilotmodel.studies.runner` (local process pool) and
  :mod:`~pilotmodel.studies.dask_backend` (Dask distributed) run the fits;
* :mod:`~pilotmodel.studies.stats` computes per-pilot summaries, variance components, trends
  with significance tests, and outliers.
"""

from .discovery import FilePattern, StudyItem, discover, find_files, read_manifest
from .stats import StudyStats, analyze
from .store import open_store, read_results
from .table import COLUMNS, PARAMS, ResultsTable

__all__ = [
    "COLUMNS",
    "PARAMS",
    "FilePattern",
    "ResultsTable",
    "StudyItem",
    "StudyStats",
    "analyze",
    "discover",
    "find_files",
    "open_store",
    "read_manifest",
    "read_results",
]
