"""A deterministic, test-only stand-in worker for the runner's machinery tests (no fit involved).

``standin_worker((i, seconds, mode))`` sleeps ``seconds`` and returns one row naming task ``i``;
mode "crash" kills its process (like a segmentation fault), mode "raise" raises.
"""

from __future__ import annotations

import os
import time
from typing import Any


def standin_worker(task: tuple[int, float, str]) -> list[dict[str, Any]]:
    """Test-only stand-in for :func:`pilotmodel.studies.fit_task.run_task`."""
    i, seconds, mode = task
    time.sleep(seconds)
    if mode == "crash":
        os._exit(3)
    if mode == "raise":
        raise RuntimeError(f"stand-in task {i} raised")
    return [{"file": f"task{i}", "status": "ok", "pid": os.getpid()}]


def standin_crash_rows(task: tuple[int, float, str], reason: str) -> list[dict[str, Any]]:
    """Test-only stand-in for the batch's error-row maker."""
    return [{"file": f"task{task[0]}", "status": "error", "error": reason}]
