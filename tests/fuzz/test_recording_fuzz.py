"""Fuzz recording contents and numeric extremes through the API and the command line.

Recordings are drawn with uniform time stamps (any step from 1e-300 s to 1e50 s, any
offset), inputs and outputs at any scale (1e-300 .. 1e300), constant or step or noise
signals, and a few NaN or inf cells; then read back (a Recording or the project's error),
simulated (``pilotmodel simulate``) and fitted (``pilotmodel fit``): exit 0 with finite
output or exit 2 with one line, within a bound.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from pilotmodel.errors import PilotModelError
from pilotmodel.io import ReadSpec, read_csv

from ._harness import assert_clean, run
from ._pool import PAPER

SCALE = float(os.environ.get("PILOTMODEL_FUZZ_SCALE", "1"))
SCALES = st.sampled_from([1.0, -1.0, 1e-300, 1e-150, 1e-9, 1e9, 1e150, 1e300, 1.7e308, 0.0])
STEPS = st.sampled_from([0.02, 0.05, 1e-300, 1e-9, 1e-3, 10.0, 1e6, 1e50, 3.0])
OFFSETS = st.sampled_from([0.0, -5.0, 1e9, 1e17, -1e300])


@st.composite
def recordings(draw: st.DrawFn) -> tuple[str, int]:
    n = draw(st.sampled_from([2, 3, 10, 200, 600]))
    dt, t0 = draw(STEPS), draw(OFFSETS)
    k = np.arange(n)
    with np.errstate(all="ignore"):
        t = t0 + k * dt
    shape = draw(st.sampled_from(["step", "noise", "const", "zeros", "ramp"]))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    base = {"step": (k >= n // 5).astype(float), "noise": rng.standard_normal(n), "const": np.ones(n),
            "zeros": np.zeros(n), "ramp": k / max(n - 1, 1)}[shape]
    with np.errstate(all="ignore"):  # a scale of 1.7e308 may overflow: an inf cell is a case too
        u = base * draw(SCALES)
        y = np.convolve(base, np.full(5, 0.2))[:n] * draw(SCALES)
        rows = [[float(a), float(b), float(c)] for a, b, c in zip(t, u, y, strict=True)]
    for _ in range(draw(st.integers(0, 2))):
        rows[draw(st.integers(0, n - 1))][draw(st.integers(0, 2))] = draw(
            st.sampled_from([float("nan"), float("inf"), -float("inf")]))
    text = "time,input,output\n" + "".join(",".join(repr(x) for x in r) + "\n" for r in rows)
    return text, n


@settings(max_examples=max(1, int(25 * SCALE)), deadline=None, suppress_health_check=list(HealthCheck),
          phases=(Phase.explicit, Phase.reuse, Phase.generate))  # no shrinking: the command line is printed
@given(rec=recordings(), policy=st.sampled_from(["refuse", "drop", "interpolate"]))
def test_recording_extremes_read_simulate_fit(rec: tuple[str, int], policy: str) -> None:
    text, _ = rec
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "r.csv"
        p.write_text(text)
        try:
            r = read_csv(p, ReadSpec(nan_policy=policy))  # type: ignore[arg-type]
        except PilotModelError as exc:
            assert "\n" not in str(exc).strip()
        else:
            assert np.all(np.isfinite(r.t)) and np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.y))
            assert np.all(np.diff(r.t) > 0)
        m = Path(d) / "m.json"
        m.write_text(json.dumps(PAPER))
        out = Path(d) / "sim.csv"
        assert_clean(run(["simulate", "--model", str(m), "--input", str(p), "--out", str(out)],
                         bound_s=30, outputs=[out]))
        res = Path(d) / "fit.json"
        assert_clean(run(["fit", str(p), f"--nan-policy={policy}", "--quiet", "--out", str(res)],
                         bound_s=90, outputs=[res]))
