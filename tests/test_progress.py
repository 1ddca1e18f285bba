"""The one progress display (pilotmodel.progress.TerminalProgress) and the commands that use it.

It draws on stderr only on a terminal or when forced, shows done/total, is silenced by --quiet,
and never writes into the JSON a command prints on stdout.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pilotmodel import simulate
from pilotmodel.cli import main
from pilotmodel.io import write_csv
from pilotmodel.progress import NullProgress, Progress, TerminalProgress
from pilotmodel.signals import Recording
from pilotmodel.studies.batch_driver import run_batch
from tests.conftest import PAPER_PARAMS


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_silent_off_a_terminal_unless_forced() -> None:
    out = io.StringIO()
    show = TerminalProgress("job", stream=out)
    show(0, None, "starting")
    show(1, 2, "one")
    show(2, 2, "two")
    assert out.getvalue() == ""
    assert not show.enabled


def test_terminal_redraws_one_line_in_place_with_done_and_total() -> None:
    out = _Tty()
    show = TerminalProgress("fit", stream=out)
    for k in range(1, 5):
        show(k, 4, f"file{k}.csv")
    text = out.getvalue()
    draws = text.split("\r")
    assert len(draws) == 4  # three redraws in place, then the finished line
    assert draws[0].startswith("fit [######------------------] 1/4 ")
    assert draws[-1].startswith("fit [########################] 4/4 ")
    assert draws[-1].endswith("  file4.csv\n") and text.count("\n") == 1


def test_forced_off_a_terminal_prints_lines_at_the_interval_and_at_the_end() -> None:
    out = io.StringIO()
    show = TerminalProgress("batch", force=True, stream=out, interval=3600.0)
    show(0, None, "3 to fit")
    show(0, None, "3 to fit")  # the same message is not repeated
    for k in range(1, 4):
        show(k, 3)
    lines = out.getvalue().splitlines()
    assert lines[0] == "batch: 3 to fit"
    assert len(lines) == 3  # the message, the first bar line (interval starts), the last one
    assert " 1/3 " in lines[1] and " 3/3 " in lines[2]
    assert all("\r" not in ln for ln in lines)


def test_quiet_wins_even_on_a_terminal() -> None:
    out = _Tty()
    show = TerminalProgress("x", force=True, quiet=True, stream=out)
    show(1, 1, "done")
    assert out.getvalue() == ""


def test_default_stream_is_stderr_at_call_time(capsys: pytest.CaptureFixture[str]) -> None:
    TerminalProgress("study", force=True)(0, None, "reading")
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == "study: reading\n"


def test_a_closed_stream_turns_it_off() -> None:
    out = io.StringIO()
    show = TerminalProgress("x", force=True, stream=out)
    out.close()
    show(1, 2)
    assert not show.enabled


def test_both_implement_the_protocol() -> None:
    assert isinstance(TerminalProgress("x"), Progress)
    assert isinstance(NullProgress(), Progress)


def test_a_batch_reports_through_the_protocol(tmp_path: Path) -> None:
    (tmp_path / "p01_trial01.csv").write_text("time,input,output\n")  # empty: an error row
    (tmp_path / "p01_trial02.csv").write_text("time,input,output\n")
    seen: list[tuple[int, int | None, str]] = []
    run_batch(tmp_path, out=tmp_path / "results.csv", workers=1, handle_signals=False,
              progress=lambda done, total, message="": seen.append((done, total, message)))
    assert seen == [(0, None, "2 to fit"), (1, 2, "p01_trial01.csv (error)"),
                    (2, 2, "p01_trial02.csv (error)")]
    seen.clear()
    (tmp_path / "p02_trial01.csv").write_text("time,input,output\n")
    run_batch(tmp_path, out=tmp_path / "results.csv", workers=1, handle_signals=False,
              progress=lambda done, total, message="": seen.append((done, total, message)))
    assert seen[:2] == [(0, None, "2 recording(s) already in the table, skipped"), (0, None, "1 to fit")]


def test_the_batch_command_shows_the_reports_on_stderr_only(tmp_path: Path) -> None:
    (tmp_path / "p01_trial01.csv").write_text("time,input,output\n")
    r = subprocess.run([sys.executable, "-m", "pilotmodel", "batch", str(tmp_path), "--out",
                        str(tmp_path / "r.csv"), "--workers", "1", "--json"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1, r.stderr  # one error row
    assert "batch: 1 to fit" in r.stderr and "p01_trial01.csv (error)" in r.stderr
    assert json.loads(r.stdout)["n_error"] == 1  # stdout holds the JSON alone


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    t = np.arange(1500) * 0.02
    u = np.where(t >= 2.0, -1.0, 0.0) + np.where(t >= 15.0, 0.6, 0.0)
    y = np.asarray(simulate(PAPER_PARAMS, t, u).y)
    y = y + np.random.default_rng(3).normal(0.0, 1e-3, t.size)
    p = tmp_path_factory.mktemp("progress") / "rec.csv"
    write_csv(p, Recording(t=t, u=u, y=y))
    return p


def test_fit_bootstrap_progress_goes_to_stderr_never_into_json(
        recording: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fit", str(recording), "--json", "--bootstrap", "3"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)  # stdout is the JSON document and nothing else
    assert doc["params"]["tau"] == pytest.approx(PAPER_PARAMS.tau, abs=0.02)
    bars = [ln for ln in cap.err.splitlines() if ln.startswith("bootstrap [")]
    assert bars and " 3/3 " in bars[-1]
    assert main(["fit", str(recording), "--json", "--bootstrap", "3", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and json.loads(cap.out)["params"]


def test_fit_per_trial_counts_the_recordings(recording: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fit", str(recording), str(recording), "--per-trial", "--json"]) == 0
    cap = capsys.readouterr()
    assert len(json.loads(cap.out)["trials"]) == 2
    bars = [ln for ln in cap.err.splitlines() if ln.startswith("fit [")]
    assert bars[-1].startswith("fit [########################] 2/2 ") and bars[-1].endswith("rec.csv")
