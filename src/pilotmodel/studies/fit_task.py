"""The work of one batch task: read the recording(s), fit, and make the result row.

:func:`run_task` is a picklable top-level function, the same for the local pool, the inline run
and the Dask workers.  It never raises: a file that cannot be read or fitted gives an error row
(``status`` "error" and the reason in ``error``), so one bad file never stops a batch.

The structure fitted is the fit spec's (``BatchSpec.fit_spec.structure``: ``paper`` by default, any
structure name, or ``auto``), and the row has the columns of that table layout
(:func:`pilotmodel.studies.table.layout_for`); the spec travels whole to worker processes and Dask
workers, structure included.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import PilotModelError
from ..identify import FitSpec, fit
from ..io import NanPolicy, ReadSpec, prepare_step_trial, read_recording
from ..signals import Recording
from .discovery import StudyItem
from .table import StudyRow, TableLayout, layout_for

__all__ = ["BatchSpec", "BatchTask", "error_row", "joint_key", "run_task"]


@dataclass(frozen=True, kw_only=True, slots=True)
class BatchSpec:
    """How every recording of a batch is read and fitted.

    Attributes
    ----------
    input_format : {"csv", "xplane", "mat"} or None
        Reader; None picks it from each file's extension and content.
    time_col, input_col, output_col : str or None
        Column (variable) names; None takes each reader's defaults.
    nan_policy : {"refuse", "drop", "interpolate"}
        What to do with missing values (see :func:`pilotmodel.io.read_recording`).
    resample : bool
        Resample slightly non-uniform time stamps instead of refusing them.
    step_trial : bool
        Cut each recording around its altitude step first (:func:`pilotmodel.io.prepare_step_trial`);
        a recording without a step becomes an error row.
    pre_s : float
        With ``step_trial``: seconds kept before the step's onset.
    fit_spec : FitSpec or None
        Options of the fit (structure, bounds, fixed parameters, offsets); None for the defaults
        (the ``paper`` structure).

    Examples
    --------
    >>> from pilotmodel.identify import FitSpec
    >>> spec = BatchSpec(nan_policy="drop", fit_spec=FitSpec(structure="gain-nm", fixed={"tau": 0.3}))
    >>> spec.nan_policy, spec.structure, dict(spec.fit_spec.fixed)
    ('drop', 'gain-nm', {'tau': 0.3})
    >>> import pickle
    >>> back = pickle.loads(pickle.dumps(spec))    # travels to worker processes
    >>> back.structure, back.fit_spec.fixed["tau"], back.layout.params
    ('gain-nm', 0.3, ('K', 'omega_nm', 'zeta_nm', 'tau'))
    """

    input_format: str | None = None
    time_col: str | None = None
    input_col: str | None = None
    output_col: str | None = None
    nan_policy: NanPolicy = "refuse"
    resample: bool = False
    step_trial: bool = False
    pre_s: float = 1.0
    fit_spec: FitSpec | None = None

    @property
    def structure(self) -> str:
        """The structure fitted: a structure name, or ``auto`` (each recording's lowest BIC)."""
        return self.fit_spec.structure if self.fit_spec is not None else "paper"

    @property
    def layout(self) -> TableLayout:
        """The columns of the results table these fits go in."""
        return layout_for(self.structure)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # FitSpec holds read-only mappings, which pickle cannot copy: it travels as its dict
        fit = self.fit_spec.to_dict() if self.fit_spec is not None else None
        return (_rebuild_spec, (self.input_format, self.time_col, self.input_col, self.output_col,
                                self.nan_policy, self.resample, self.step_trial, self.pre_s, fit))


def _fit_spec_from_dict(d: Mapping[str, Any]) -> FitSpec:
    def num(x: float | None, default: float) -> float:
        return default if x is None else float(x)

    bounds = {k: (num(lo, -math.inf), num(hi, math.inf)) for k, (lo, hi) in d["bounds"].items()}
    return FitSpec(bounds=bounds, fixed=dict(d["fixed"]), structure=d.get("structure", "paper"),
                   offsets=d["offsets"], initial=d["initial"],
                   bootstrap=d["bootstrap"], seed=d["seed"], noise=d["noise"],
                   grid_per_decade=d["grid_per_decade"], tau_step=d["tau_step"], max_starts=d["max_starts"])


def _rebuild_spec(input_format: str | None, time_col: str | None, input_col: str | None,
                  output_col: str | None, nan_policy: NanPolicy, resample: bool, step_trial: bool,
                  pre_s: float, fit: Mapping[str, Any] | None) -> BatchSpec:
    return BatchSpec(input_format=input_format, time_col=time_col, input_col=input_col,
                     output_col=output_col, nan_policy=nan_policy, resample=resample,
                     step_trial=step_trial, pre_s=pre_s,
                     fit_spec=None if fit is None else _fit_spec_from_dict(fit))


@dataclass(frozen=True, kw_only=True, slots=True)
class BatchTask:
    """One unit of work: one recording (a per-trial fit) or a pilot's recordings (a joint fit).

    Examples
    --------
    >>> from pilotmodel.studies import StudyItem
    >>> task = BatchTask(items=(StudyItem(file="/data/p01_1.csv", pilot="p01", trial="1"),), spec=BatchSpec())
    >>> task.joint, task.items[0].pilot
    (False, 'p01')
    """

    items: tuple[StudyItem, ...]
    spec: BatchSpec
    joint: bool = False


def joint_key(pilot: str) -> str:
    """The ``file`` value of a pilot's joint-fit row.

    Examples
    --------
    >>> joint_key("p01")
    'joint:p01'
    """
    return f"joint:{pilot}"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _who(task: BatchTask) -> dict[str, str]:
    first = task.items[0]
    return {"file": joint_key(first.pilot) if task.joint else first.file, "pilot": first.pilot,
            "session": "" if task.joint else first.session, "trial": "" if task.joint else first.trial}


def error_row(task: BatchTask, reason: str, *, wall_s: float = math.nan) -> dict[str, Any]:
    """The error row of a task that could not be read or fitted.

    Examples
    --------
    >>> from pilotmodel.studies import StudyItem
    >>> task = BatchTask(items=(StudyItem(file="/data/p01_1.csv", pilot="p01", trial="1"),), spec=BatchSpec())
    >>> row = error_row(task, "line 3: column 'output' is not a number")
    >>> row["status"], row["pilot"], row["error"]
    ('error', 'p01', "line 3: column 'output' is not a number")
    """
    who = _who(task)
    structure = task.spec.structure
    return StudyRow(layout=task.spec.layout, cells=who | {
        "structure": "" if structure == "auto" else structure, "n_recordings": len(task.items),
        "wall_time_s": wall_s, "status": "error", "error": _one_line(reason) or "unknown error"}).to_dict()


def _read(item: StudyItem, spec: BatchSpec) -> Recording:
    read = ReadSpec(time_col=spec.time_col, input_col=spec.input_col, output_col=spec.output_col,
                    nan_policy=spec.nan_policy, resample=spec.resample, pilot=item.pilot,
                    session=item.session, trial=item.trial)
    rec = read_recording(item.file, read, fmt=spec.input_format)
    return prepare_step_trial(rec, pre=spec.pre_s) if spec.step_trial else rec


def _fit_row(task: BatchTask, recs: Sequence[Recording]) -> dict[str, Any]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = fit(list(recs), task.spec.fit_spec)
    values = {p: float(v) for p, v in res.values.items()}
    bad = [p for p, v in values.items() if not math.isfinite(v)]
    if bad:
        raise ValueError(f"the fit returned non-finite {', '.join(bad)}")
    notes: list[str] = [_one_line(w) for w in res.warnings]
    notes += [_one_line(str(w.message)) for w in caught]
    for r in recs:
        notes += [f"note: {_one_line(n)}" for n in r.provenance.notes]
    for i in task.items:
        if i.note:
            notes.append(f"note: {i.note}")
    who = _who(task)
    row = StudyRow.of_fit(layout=task.spec.layout, structure=res.structure, file=who["file"],
                          pilot=who["pilot"], session=who["session"], trial=who["trial"],
                          estimates=values, std=res.std, ci95=res.ci95, fit_percent=float(res.fit_percent),
                          vaf=float(res.vaf), rmse=float(res.rmse), aic=float(res.aic), bic=float(res.bic),
                          n_samples=int(res.n_samples), n_recordings=len(recs),
                          rate_hz=float(recs[0].rate_hz), duration_s=float(sum(r.duration for r in recs)),
                          warnings=" | ".join(dict.fromkeys(n for n in notes if n)))
    return row.to_dict()


def run_task(task: BatchTask) -> list[dict[str, Any]]:
    """Read and fit one task; return its row (an error row on any failure).  Never raises.

    For a per-trial task, the one recording is fitted alone; for a joint task, all the pilot's
    recordings are fitted together with shared parameters.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pilotmodel.studies import StudyItem, make_study
    >>> st = make_study(tempfile.mkdtemp(), n_pilots=1, n_trials=1, duration_s=10.0, rate_hz=20.0)
    >>> item = StudyItem(file=st.trials[0].file, pilot="p01", trial="1")
    >>> (row,) = run_task(BatchTask(items=(item,), spec=BatchSpec()))
    >>> row["status"], row["pilot"], row["n_samples"]
    ('ok', 'p01', 201)
    >>> (bad,) = run_task(BatchTask(items=(StudyItem(file="/no/such.csv"),), spec=BatchSpec()))
    >>> bad["status"]
    'error'
    """
    t0 = time.perf_counter()
    problems = [i.problem for i in task.items if i.problem]
    if problems:
        return [error_row(task, "; ".join(problems), wall_s=0.0)]
    try:
        recs = [_read(i, task.spec) for i in task.items]
        row = _fit_row(task, recs)
    except PilotModelError as exc:
        return [error_row(task, f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0)]
    except (OSError, ValueError, ArithmeticError) as exc:
        where = getattr(exc, "filename", None) or os.path.basename(task.items[0].file)
        return [error_row(task, f"{type(exc).__name__}: {where}: {exc}", wall_s=time.perf_counter() - t0)]
    except Exception as exc:  # an unexpected failure inside the reader or fit: record, never stop
        return [error_row(task, f"internal error ({type(exc).__name__}): {exc}",
                          wall_s=time.perf_counter() - t0)]
    row["wall_time_s"] = time.perf_counter() - t0
    return [row]

