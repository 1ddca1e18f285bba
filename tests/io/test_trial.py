"""Trial preparation: step onset, window, offsets, refusal without a step."""

from __future__ import annotations

import numpy as np
import pytest

from pilotmodel.errors import DataError
from pilotmodel.io import find_step_onset, prepare_step_trial
from pilotmodel.signals import Provenance, Recording


def _trial(onset: float = 7.0, noise: float = 0.5, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.arange(0, 40, 0.02)
    alt = 3000.0 + np.where(t >= onset, -100.0 * np.exp(-np.maximum(t - onset, 0) / 6), 0.0)
    alt = alt + noise * rng.standard_normal(t.size)
    yoke = 0.05 + np.where(t >= onset + 0.6, 0.3, 0.0) + 0.002 * rng.standard_normal(t.size)
    return Recording(t=t, u=alt, y=yoke, input_unit="ft", provenance=Provenance(file="trial.csv"))


@pytest.mark.parametrize("seed", range(5))
def test_onset_window_offsets(seed: int) -> None:
    rec = _trial(onset=5.0 + seed, seed=seed)
    s = find_step_onset(rec.t, rec.u)
    assert s is not None
    assert abs(s.time - (5.0 + seed)) <= 0.02 + 1e-9
    assert s.size == pytest.approx(-100.0, abs=3)
    out = prepare_step_trial(rec, pre=2.0, duration=20.0)
    assert out.t[0] == pytest.approx(s.time - 2.0, abs=1e-9)
    assert out.t[-1] == pytest.approx(s.time + 20.0, abs=1e-9)
    pre = out.t < s.time
    assert abs(np.median(out.u[pre])) < 0.5 and abs(np.median(out.y[pre])) < 0.005
    assert any("step onset" in n for n in out.provenance.notes)
    assert any("offsets removed" in n for n in out.provenance.notes)


def test_no_step_is_refused() -> None:
    rec = _trial()
    flat = rec.replace(u=3000.0 + 0.5 * np.random.default_rng(3).standard_normal(rec.n_samples))
    with pytest.raises(DataError, match=r"trial\.csv: no step found in the input"):
        prepare_step_trial(flat)
    with pytest.raises(DataError, match="no step found"):
        prepare_step_trial(rec, min_step=150.0)


def test_step_at_start_is_refused() -> None:
    t = np.arange(0, 10, 0.1)
    u = -100 * np.exp(-t)
    assert find_step_onset(t, u) is None
