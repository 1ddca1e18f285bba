"""Recordings sent to cluster workers as bytes, for a cluster without a shared file system.

By default a batch task carries the paths of its recordings, and every worker must see them at the
same paths (a shared disk).  With ``ship_data`` (``pilotmodel batch --ship-data``) the submitting
process reads each task's files just before the task is sent (:func:`ship_task`), and the worker
writes them into a private temporary folder, fits them there and deletes them
(:func:`run_shipped_task`).  The row that comes back names the original paths, in every field,
so the table is the one a shared-disk run writes.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass
from typing import Any

from .fit_task import BatchTask, error_row, run_task

__all__ = ["MAX_SHIPPED_BYTES", "ShippedTask", "run_shipped_task", "ship_task"]

#: The largest recording sent as bytes (a larger one becomes an error row naming this limit).
MAX_SHIPPED_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True, kw_only=True, slots=True)
class ShippedTask:
    """A batch task with the contents of its recordings.

    Attributes
    ----------
    task : BatchTask
        The task, with the original paths.
    blobs : tuple of bytes
        The files' contents, in the order of ``task.items``.
    problem : str
        Why the files could not be read where the batch was started ("" when they were).
    """

    task: BatchTask
    blobs: tuple[bytes, ...]
    problem: str = ""


def ship_task(task: BatchTask) -> ShippedTask:
    """Read the task's recordings into a :class:`ShippedTask` (never raises).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies.discovery import StudyItem
    >>> from pilotmodel.studies.fit_task import BatchSpec, BatchTask
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "p01_trial01.csv"
    >>> _ = f.write_text("time,input,output\\n0,0,0\\n")
    >>> shipped = ship_task(BatchTask(items=(StudyItem(file=str(f), pilot="p01"),), spec=BatchSpec()))
    >>> shipped.blobs == (f.read_bytes(),), shipped.problem
    (True, '')
    """
    blobs: list[bytes] = []
    for item in task.items:
        if item.problem:
            return ShippedTask(task=task, blobs=(), problem="")  # the worker makes its error row
        try:
            size = os.path.getsize(item.file)
            if size > MAX_SHIPPED_BYTES:
                return ShippedTask(task=task, blobs=(), problem=(
                    f"{item.file}: {size} bytes is more than --ship-data sends "
                    f"({MAX_SHIPPED_BYTES} bytes); put the recordings on a disk the workers share"))
            with open(item.file, "rb") as fh:
                blobs.append(fh.read())
        except OSError as exc:
            return ShippedTask(task=task, blobs=(),
                               problem=f"{item.file}: cannot be read to send it ({exc.strerror or exc})")
    return ShippedTask(task=task, blobs=tuple(blobs))


def _restore_paths(value: Any, swaps: list[tuple[str, str]]) -> Any:
    if isinstance(value, str):
        for tmp, original in swaps:
            value = value.replace(tmp, original)
    return value


def run_shipped_task(shipped: ShippedTask) -> list[dict[str, Any]]:
    """Fit a :class:`ShippedTask` on a worker, from a private copy of its files (never raises).

    The rows name the original paths, as :func:`pilotmodel.studies.fit_task.run_task` would for them.
    """
    task = shipped.task
    if shipped.problem:
        return [error_row(task, shipped.problem, wall_s=0.0)]
    if not shipped.blobs:  # items with problems: run_task turns them into the error row
        return run_task(task)
    with tempfile.TemporaryDirectory(prefix="pilotmodel-shipped-") as tmp:
        items = []
        swaps: list[tuple[str, str]] = []
        for k, (item, blob) in enumerate(zip(task.items, shipped.blobs, strict=True)):
            folder = os.path.join(tmp, str(k))
            os.mkdir(folder)
            local = os.path.join(folder, os.path.basename(item.file))
            with open(local, "wb") as fh:
                fh.write(blob)
            items.append(dataclasses.replace(item, file=local))
            swaps.append((local, item.file))
        swaps.append((tmp, os.path.dirname(task.items[0].file)))
        rows = run_task(dataclasses.replace(task, items=tuple(items)))
    return [{k: _restore_paths(v, swaps) for k, v in row.items()} for row in rows]
