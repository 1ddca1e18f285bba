"""Batch identification: every recording of a study fitted, resumably, into one tidy table.

:func:`run_batch` finds the recordings, skips those already in the results table, fits the rest
on a local process pool (or inline, or on a Dask cluster) and appends one row per recording as
soon as its fit is done.  With ``joint=True`` it then fits each pilot's recordings together
(shared parameters) into a second table beside the first (``results_joint.csv``).

The structure fitted is ``spec.fit_spec.structure`` (``paper`` by default; any structure, or
``auto``: each recording its lowest-BIC structure).  It fixes the table's columns
(:class:`~pilotmodel.studies.table.TableLayout`); a table written with another structure is
refused before anything is fitted or written, so a resumed batch never mixes structures.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._display import html_block, html_table
from ..errors import ParameterError
from ..progress import Progress, as_progress
from .dask_backend import check_scheduler_address, run_dask
from .discovery import StudyItem, discover
from .fit_task import BatchSpec, BatchTask, error_row, joint_key, run_task
from .local_pool import RunOutcome, StopFlag, default_workers, run_inline, run_local, stop_on_signals
from .parquet import journal_path
from .shipping import run_shipped_task, ship_task
from .store import ResultsStore, check_layout, existing_layout, open_store, output_format
from .table import fit_layout

__all__ = ["BatchResult", "joint_path", "lock_path", "run_batch"]


@dataclass(frozen=True, kw_only=True, slots=True)
class BatchResult:
    """What a batch did.

    Attributes
    ----------
    path : str
        The results table.
    joint_path : str
        The joint-fit table ("" without ``joint``).
    n_files : int
        Recordings found.
    n_skipped : int
        Recordings already in the table (not fitted again).
    n_fitted : int
        Rows written by this run (ok and error).
    n_ok, n_error : int
        Rows of the found recordings in the table, after this run, by status.
    error_files : tuple of str
        Files of the error rows.
    n_joint : int
        Joint rows written by this run.
    interrupted : bool
        Whether the run stopped early (Ctrl-C, SIGTERM); rerun the same command to finish.
    reason : str
        Why it stopped early.
    wall_s : float
        Wall time of the fits in seconds (discovery and table opening excluded).
    backend : str
        "inline", "process-pool" or "dask".
    workers : int
        Worker processes (Dask: worker threads).
    structure : str
        The ``--structure`` fitted (a structure name, or ``auto``), as the table's layout says.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies import make_study
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> st = make_study(d / "rec", n_pilots=1, n_trials=2, duration_s=10.0, rate_hz=20.0)
    >>> res = run_batch(st.folder, out=d / "results.csv", workers=1, handle_signals=False)
    >>> res.n_files, res.n_ok, res.n_error, res.backend
    (2, 2, 0, 'inline')
    >>> run_batch(st.folder, out=d / "results.csv", workers=1, handle_signals=False).n_skipped
    2

    Another structure goes in a table of its own columns; the first table refuses it:

    >>> from pilotmodel.identify import FitSpec
    >>> from pilotmodel.studies import BatchSpec, read_results
    >>> nm = BatchSpec(fit_spec=FitSpec(structure="gain-nm"))
    >>> res = run_batch(st.folder, out=d / "nm.csv", spec=nm, workers=1, handle_signals=False)
    >>> res.structure, res.n_ok, read_results(res.path).params
    ('gain-nm', 2, ('K', 'omega_nm', 'zeta_nm', 'tau'))
    >>> try:
    ...     run_batch(st.folder, out=d / "results.csv", spec=nm, workers=1, handle_signals=False)
    ... except ParameterError as exc:
    ...     print(str(exc).split(": ", 1)[1].split(";")[0])
    the table was written with --structure paper, this batch asks for --structure gain-nm
    """

    path: str
    joint_path: str
    n_files: int
    n_skipped: int
    n_fitted: int
    n_ok: int
    n_error: int
    error_files: tuple[str, ...]
    n_joint: int
    interrupted: bool
    reason: str
    wall_s: float
    backend: str
    workers: int
    structure: str = "paper"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((n, getattr(self, n)) for n in self.__slots__)}  # type: ignore[attr-defined]

    def _repr_html_(self) -> str:
        """The counts and where the table is, as an HTML table (Jupyter's display)."""
        rows = [(k, v) for k, v in self.to_dict().items() if k != "error_files"]
        return html_block("BatchResult", html_table(rows, header=("", "value")),
                          notes=tuple(f"error: {f}" for f in self.error_files))


def joint_path(path: str | os.PathLike[str]) -> Path:
    """Where the joint-fit table of the results table at ``path`` goes (``<stem>_joint<ext>``).

    Examples
    --------
    >>> joint_path("out/results.csv").as_posix()
    'out/results_joint.csv'
    """
    p = Path(path)
    return p.with_name(f"{p.stem}_joint{p.suffix}")


def _crash_rows(task: BatchTask, reason: str) -> list[dict[str, Any]]:
    return [error_row(task, reason)]


def _run(tasks: Sequence[BatchTask], *, workers: int, scheduler: str | None, stop: StopFlag,
         on_rows: Callable[[list[dict[str, Any]]], None], ship_data: bool = False) -> RunOutcome:
    if not tasks:
        return RunOutcome(completed=0, interrupted=False, workers=workers,
                          backend="dask" if scheduler else ("inline" if workers == 1 else "process-pool"))
    if scheduler is not None:
        if ship_data:
            return run_dask(tasks, run_shipped_task, scheduler=scheduler, on_rows=on_rows, stop=stop,
                            crash_rows=_crash_rows, prepare=ship_task)
        return run_dask(tasks, run_task, scheduler=scheduler, on_rows=on_rows, stop=stop,
                        crash_rows=_crash_rows)
    if workers == 1:
        return run_inline(tasks, run_task, on_rows=on_rows, stop=stop)
    return run_local(tasks, run_task, workers=min(workers, len(tasks)), on_rows=on_rows, stop=stop,
                     crash_rows=_crash_rows)


def run_batch(source: str | os.PathLike[str] | None, *, out: str | os.PathLike[str],
              pattern: str | None = None, manifest: str | os.PathLike[str] | None = None,
              spec: BatchSpec | None = None, workers: int | None = None, scheduler: str | None = None,
              joint: bool = False, fmt: str | None = None, retry_errors: bool = False,
              progress: Progress | None = None, stop: StopFlag | None = None,
              handle_signals: bool = True, ship_data: bool = False) -> BatchResult:
    """Fit every recording of a study into the results table ``out``, resuming where it stopped.

    Parameters
    ----------
    source : str, path or None
        Folder (searched recursively), file or glob of recordings; None with ``manifest``.
    out : path
        Results table, ``.csv`` or ``.parquet`` (or as ``fmt`` says).  Rows already there are kept
        and their files are not fitted again.
    pattern, manifest
        Where pilot, session and trial come from (see :func:`pilotmodel.studies.discover`).
    spec : BatchSpec, optional
        How to read and fit each recording; ``spec.fit_spec.structure`` is the structure fitted
        (default ``paper``; a structure name, or ``auto``) and fixes the table's columns.  A table
        ``out`` written with another structure is refused (:class:`~pilotmodel.errors.ParameterError`).
    workers : int, optional
        Local worker processes (default: the usable CPU cores).  1 runs the fits in this process.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://HOST:PORT``); the fits then run on that
        cluster and ``workers`` is ignored.  The workers must see the recordings at the same
        paths (a shared file system), unless ``ship_data``.
    joint : bool
        Also fit each pilot's successfully fitted recordings jointly, into :func:`joint_path`.
    fmt : {"csv", "parquet"}, optional
        Table format; by default from the extension of ``out``.
    retry_errors : bool
        Drop the table's error rows first, so those files are tried again.
    progress : callable, optional
        A :class:`~pilotmodel.progress.Progress`: ``progress(0, None, text)`` on start (what is to
        fit, what was already done) and at the joint stage, ``progress(done, total, file)`` after
        each row (the file's name, with the row's status unless "ok").
    stop : StopFlag, optional
        Set it (from another thread) to stop the batch early.
    handle_signals : bool
        While running, let SIGINT/SIGTERM stop the batch cleanly (main thread only).
    ship_data : bool
        With ``scheduler``: send each recording's bytes with its task (a cluster without a shared
        file system; see :mod:`pilotmodel.studies.shipping`).

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "p01_trial01.csv").write_text("time,input,output\\n")   # empty: an error row
    >>> res = run_batch(d, out=d / "results.csv", workers=1)
    >>> res.n_files, res.n_error, res.error_files == (str(d / "p01_trial01.csv"),)
    (1, 1, True)
    """
    spec = spec or BatchSpec()
    kind = output_format(out, fmt)
    if scheduler is not None:
        scheduler = check_scheduler_address(scheduler)
    elif ship_data:
        raise ParameterError("--ship-data sends the recordings to Dask workers: it needs --scheduler")
    n_workers = default_workers() if workers is None else int(workers)
    if n_workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {workers}")
    out_p = Path(out)
    jpath = joint_path(out_p)
    exclude = [out_p, journal_path(out_p), jpath, journal_path(jpath), lock_path(out_p)]
    items = discover(source, pattern=pattern, manifest=manifest, exclude=exclude)
    stop = stop or StopFlag()
    emit = as_progress(progress)

    lock = _take_lock(out_p)
    try:
        if joint:  # the joint table too, before any fit: refused now rather than after the trials
            jlay = existing_layout(jpath, fmt=kind)
            if jlay is not None:
                check_layout(jpath, jlay, spec.layout)
        store = open_store(out_p, fmt=kind, layout=spec.layout)
    except BaseException:
        _drop_lock(lock)
        raise
    jstore: ResultsStore | None = None
    n_fitted = n_joint = n_skipped = 0
    outcome: RunOutcome | None = None
    wall = 0.0
    try:
        if retry_errors:
            store.rewrite([r for r in store.rows if r["status"] == "ok"])
        done_files = {str(r["file"]) for r in store.rows}
        todo = [i for i in items if i.file not in done_files]
        n_skipped = len(items) - len(todo)
        tasks = [BatchTask(items=(i,), spec=spec) for i in todo]
        if n_skipped:
            emit(0, None, f"{n_skipped} recording(s) already in the table, skipped")
        emit(0, None, f"{len(tasks)} to fit")
        count = 0

        def on_rows(rows: list[dict[str, Any]], stage: str = "trials") -> None:
            nonlocal count
            store_ = store if stage == "trials" else jstore
            assert store_ is not None
            rows = [fit_layout(r, store_.layout) for r in rows]  # an older auto table: never drop a value
            store_.append(rows)
            for r in rows:
                count += 1
                status = str(r["status"])
                note = "" if status == "ok" else f" ({status})"
                emit(count, len(tasks), os.path.basename(str(r["file"])) + note)

        t0 = time.perf_counter()
        with stop_on_signals(stop) if handle_signals else contextlib.nullcontext(stop):
            outcome = _run(tasks, workers=n_workers, scheduler=scheduler, stop=stop, on_rows=on_rows,
                           ship_data=ship_data)
            n_fitted = count
            if joint and not stop.requested:
                jstore = open_store(jpath, fmt=kind, layout=spec.layout)
                jtasks = _joint_tasks(items, store.rows, jstore, spec)
                emit(0, None, f"joint fits of {len(jtasks)} pilot(s)")
                count = 0
                tasks = jtasks
                jout = _run(jtasks, workers=n_workers, scheduler=scheduler, stop=stop,
                            on_rows=lambda rows: on_rows(rows, "joint"), ship_data=ship_data)
                n_joint = count
                if jout.interrupted:
                    outcome = jout
        wall = time.perf_counter() - t0
    finally:
        try:
            store.close()
            if jstore is not None:
                jstore.close()
        finally:
            _drop_lock(lock)
    found = {i.file for i in items}
    mine = [r for r in store.rows if str(r["file"]) in found]
    errs = tuple(str(r["file"]) for r in mine if r["status"] != "ok")
    assert outcome is not None
    return BatchResult(path=str(out_p), joint_path=str(jpath) if joint else "", n_files=len(items),
                       n_skipped=n_skipped, n_fitted=n_fitted, n_ok=len(mine) - len(errs),
                       n_error=len(errs), error_files=errs,
                       n_joint=n_joint, interrupted=stop.requested, reason=stop.reason, wall_s=wall,
                       backend=outcome.backend, workers=outcome.workers, structure=store.layout.structure)


def lock_path(path: str | os.PathLike[str]) -> Path:
    """The lock file that marks the results table at ``path`` as being written by a batch.

    It is keyed by the file the path resolves to, so two batches that name one table through
    different paths (a symbolic link, ``..``) share one lock.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> lock_path(d / "results.csv") == d.resolve() / ".results.csv.lock"
    True
    """
    p = Path(os.path.realpath(path))
    return p.with_name(f".{p.name}.lock")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process
        return True
    return True


def _take_lock(out: Path) -> Path:
    """Refuse to write a table another running batch is writing (two writers would duplicate rows).

    The lock is a file holding the writer's process id, created with O_EXCL; a lock left by a
    process that no longer runs (a crash, a kill -9) is taken over.
    """
    lock = lock_path(out)
    lock.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid > 0 and pid != os.getpid() and _alive(pid):
                raise ParameterError(f"--out {out}: another batch (process {pid}) is writing this table; "
                                     f"wait for it, or stop it (if it is gone, delete {lock.name})") from None
            with contextlib.suppress(FileNotFoundError):
                os.unlink(lock)  # stale: its writer is gone
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        return lock
    raise ParameterError(f"--out {out}: cannot take the lock {lock.name}")


def _drop_lock(lock: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(lock)


def _joint_tasks(items: Sequence[StudyItem], rows: Sequence[Mapping[str, Any]], jstore: ResultsStore,
                 spec: BatchSpec) -> list[BatchTask]:
    """One joint task per pilot with at least two good recordings, unless its joint row is current."""
    good = {str(r["file"]) for r in rows if r["status"] == "ok"}
    by_pilot: dict[str, list[StudyItem]] = {}
    for i in items:
        if i.file in good:
            by_pilot.setdefault(i.pilot, []).append(i)
    have = {str(r["file"]): r for r in jstore.rows}
    stale = [k for k, r in have.items() if k.startswith("joint:") and k[6:] in by_pilot
             and int(r["n_recordings"]) != len(by_pilot[k[6:]])]
    if stale:
        jstore.rewrite([r for k, r in have.items() if k not in stale])
        have = {k: r for k, r in have.items() if k not in stale}
    return [BatchTask(items=tuple(group), spec=spec, joint=True)
            for pilot, group in sorted(by_pilot.items())
            if len(group) >= 2 and joint_key(pilot) not in have]
