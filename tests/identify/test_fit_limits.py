"""Refusals at the edges of what a fit can do: a time step far below any pilot time constant, an
unbounded bootstrap, and the model summary of a model without a finite zero."""

from __future__ import annotations

from pathlib import Path

import pytest

from pilotmodel.cli import main
from pilotmodel.errors import ParameterError
from pilotmodel.identify import FitSpec
from pilotmodel.identify.spec import MAX_BOOTSTRAP


def _step_file(path: Path, dt: float) -> Path:
    rows = [f"{k * dt!r},{1.0 if k > 100 else 0.0},{0.5 if k > 100 else 0.0}" for k in range(600)]
    path.write_text("time,input,output\n" + "\n".join(rows) + "\n")
    return path


def test_a_time_step_far_below_any_time_constant_is_refused(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    rec = _step_file(tmp_path / "r.csv", 5e-302)
    assert main(["fit", str(rec), "--quiet", "--out", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "time step 5e-302 s is below 1e-06 s" in err and "r.csv" in err
    assert not (tmp_path / "m.json").exists()


def test_the_bootstrap_count_is_bounded() -> None:
    assert FitSpec(bootstrap=MAX_BOOTSTRAP).bootstrap == MAX_BOOTSTRAP
    with pytest.raises(ParameterError, match="between 0 and 10000"):
        FitSpec(bootstrap=2_147_483_648)


def test_a_model_without_a_finite_zero_prints_none(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--params", "0", "0.7", "0.2", "1.3667", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "zero: none (no finite zero)" in out and "inf" not in out
