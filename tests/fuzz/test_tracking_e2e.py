"""End to end on a real-like compensatory-tracking recording: report, then realize the fit.

The step trials of the other tests are easy data; a tracking run (a multisine target, a
pilot with a neuromuscular resonance the paper's model does not have, coloured remnant of
a third of the stick's motion) is what a lab records.  On such a run the fit once ended on
its delay bound (tau = 4.9e-40 s) and the report's delay table crashed; here the chain
must run to the end, write only finite numbers, and find a delay that is a delay.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.io import ReadSpec, read_csv

from ._harness import assert_clean, run
from .tracking import DURATION_S, RATE_HZ, TRUTH, make_tracking, write_tracking


def test_tracking_recording_is_what_it_says() -> None:
    cols = make_tracking(seed=1)
    t = cols["time"]
    assert t.size == round(DURATION_S * RATE_HZ) == 8192
    assert t[1] - t[0] == pytest.approx(1.0 / RATE_HZ)
    # a stable, tracking loop: the error is well below the target, the stick is busy
    assert np.std(cols["e"]) < 0.8 * np.std(cols["ft"])
    assert 0.5 < np.std(cols["u"]) < 5.0 and np.all(np.isfinite(cols["u"]))
    # the controlled element integrates the stick: K_c/s (finite differences, 1 % tolerance)
    dyc = np.gradient(cols["yc"], t)
    ok = slice(100, -100)
    assert np.corrcoef(dyc[ok], TRUTH["K_c"] * cols["u"][ok])[0, 1] > 0.95


def test_report_and_realize_on_tracking_data(tmp_path: Path) -> None:
    rec = write_tracking(tmp_path / "tracking.csv")
    assert read_csv(rec, ReadSpec(input_col="e", output_col="u")).n_samples == 8192
    out = tmp_path / "report"
    v = run(["report", str(rec), "--input-col", "e", "--output-col", "u", "--quiet", "--out", str(out)],
            bound_s=300, outputs=[out])
    assert_clean(v)
    assert v.rc == 0, v.describe()
    results = json.loads((out / "results.json").read_text())
    model = results["model"]
    # the delay is a delay, not the bound 0 in all but name; every parameter finite
    assert all(math.isfinite(float(model[k])) for k in ("K", "T1", "T2", "T3", "tau")), model
    assert 0.02 < float(model["tau"]) < 0.5, model
    assert float(model["K"]) > 0.0
    mpath = tmp_path / "fitted.json"
    mpath.write_text(json.dumps(model))
    real = tmp_path / "circuit"
    argv = ["realize", str(mpath), "--quiet", "--out", str(real)]
    if shutil.which("ngspice"):
        argv.append("--spice")  # CI installs ngspice (make setup): the circuit is simulated too
    v = run(argv, bound_s=300, outputs=[real])
    assert_clean(v)
    assert v.rc == 0, v.describe()
    assert (real / "circuit.cir").is_file() and (real / "summary.json").is_file()
