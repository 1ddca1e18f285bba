"""``pilotmodel xplane``: one-line errors with status 2, a killed recorder's files, fly end to end."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pilotmodel.cli import main
from pilotmodel.io import read_csv, read_xplane, write_model
from pilotmodel.model import PilotParams
from pilotmodel.xplane import FakeXPlane
from pilotmodel.xplane.replay import replay

from .conftest import independent_rows

pytestmark = pytest.mark.jsbsim    # the fake X-Plane flies JSBSim

PM = [sys.executable, "-m", "pilotmodel"]


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


@pytest.mark.parametrize("args, words", [
    (["--listen", "127.0.0.1:99999"], "port must be 0..65535"),
    (["--listen", "127.0.0.1:abc"], "numeric port"),
    (["--listen", "10.255.255.1:5000"], "is not one of this machine's"),
    (["--listen", "0", "--event", "drop=100@10", "--xplane", "127.0.0.1:49000"], "expected drop=AMOUNT"),
    (["--listen", "0", "--event", "drop=0ft@10s", "--xplane", "127.0.0.1:49000"], "non-zero"),
    (["--listen", "0", "--event", "drop=100ft@10s"], "--event needs --xplane"),
    (["--listen", "0", "--rref"], "--rref needs --xplane"),
    (["--listen", "0", "--xplane", "127.0.0.1:0"], "port must be 1..65535"),
    (["--listen", "0", "--duration", "-1"], "--duration must be"),
])
def test_bad_input_is_one_line_status_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
                                        words: str) -> None:
    rc = main(["xplane", "record", "--out", str(tmp_path / "rec"), "--quiet", *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and words in err and "Traceback" not in err
    assert not (tmp_path / "rec" / "recording.csv").exists()


def test_port_in_use_and_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    try:
        assert main(["xplane", "record", "--listen", f"127.0.0.1:{port}", "--out", str(tmp_path / "r")]) == 2
        assert f"port {port} is in use" in capsys.readouterr().err
    finally:
        busy.close()
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["xplane", "record", "--listen", "127.0.0.1:0", "--out", str(f)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    (tmp_path / "held").mkdir()
    (tmp_path / "held" / "Data.txt").write_text("x")
    assert main(["xplane", "record", "--listen", "127.0.0.1:0", "--out", str(tmp_path / "held")]) == 2
    assert "already holds Data.txt" in capsys.readouterr().err
    model = tmp_path / "m.json"
    model.write_text("{}")
    assert main(["xplane", "fly", "--pilot", str(model), "--listen", "127.0.0.1:0", "--xplane",
                 "127.0.0.1:49000", "--out", str(tmp_path / "fly")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "m.json" in err


def _wait_for_listening(proc: subprocess.Popen[str]) -> int:
    assert proc.stderr is not None
    line = proc.stderr.readline()
    assert "listening on 127.0.0.1:" in line, line
    return int(line.split("listening on 127.0.0.1:")[1].split()[0].rstrip(","))


def test_killed_recorder_leaves_whole_rows(tmp_path: Path, fake_stream: list[bytes]) -> None:
    """SIGKILL in the middle of a recording: both files read back, every row as sent."""
    out = tmp_path / "rec"
    proc = subprocess.Popen([*PM, "xplane", "record", "--listen", "127.0.0.1:0", "--out", str(out)],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        port = _wait_for_listening(proc)
        packets = fake_stream * 1
        sender = threading.Thread(target=replay, args=(packets, ("127.0.0.1", port)),
                                  kwargs={"rate_hz": 200.0})
        sender.start()
        csv_path = out / "recording.csv"
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and (not csv_path.exists() or csv_path.stat().st_size < 20_000):
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        sender.join(30)
    finally:
        if proc.poll() is None:
            proc.kill()
        assert proc.stderr is not None
        proc.stderr.close()
    a = read_csv(csv_path)
    b = read_xplane(out / "Data.txt")
    want = independent_rows(fake_stream)
    assert 10 < a.n_samples < len(want) and abs(b.n_samples - a.n_samples) <= len(want)
    np.testing.assert_array_equal(a.channels["altitude_ft"], [g[20][2] for g in want[:a.n_samples]])
    np.testing.assert_allclose(b.channels["altitude_ft"], [g[20][2] for g in want[:b.n_samples]], atol=5e-6)
    assert not (out / "summary.json").exists()


def test_fly_end_to_end(tmp_path: Path) -> None:
    """`pilotmodel xplane fly` against the fake: the drop is scripted and the pilot answers it."""
    pilot = tmp_path / "pilot.json"
    write_model(pilot, PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667))
    proc = subprocess.Popen([*PM, "xplane", "fly", "--pilot", str(pilot), "--listen", "127.0.0.1:0",
                             "--xplane", f"127.0.0.1:{_free_port()}", "--out", str(tmp_path / "fly"),
                             "--duration", "5", "--event", "drop=100ft@1s", "--yoke-gain", "0.2", "--json",
                             "--wait", "5"], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    fake = None
    try:
        port = _wait_for_listening(proc)
        # the fake listens where --xplane points: find that port from the command line
        xport = int(proc.args[proc.args.index("--xplane") + 1].split(":")[1])  # type: ignore[union-attr]
        fake = FakeXPlane(send_to=("127.0.0.1", port), listen=("127.0.0.1", xport), duration_s=6.0,
                          time_scale=None, lockstep=True, lockstep_timeout_s=5.0, timeout_s=90.0).start()
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    summary = json.loads(out)
    assert summary["rows"] >= 250 and summary["trial_ok"] and summary["yoke_clipped_rows"] == 0
    assert summary["events"][0]["confirmed_at_s"] is not None
    run = fake.join(30) if fake is not None else None
    assert run is not None and len(run.displacements) == 1
    rec = read_csv(tmp_path / "fly" / "recording.csv")
    dev = rec.channels["altitude_dev_ft"]
    t = rec.t
    assert dev.min() == pytest.approx(-100.0, abs=15.0)
    assert t[np.argmin(dev)] == pytest.approx(1.02, abs=0.021)     # the write lands in the next frame
    assert np.max(rec.y) > 0.05                                    # the pilot pulls (its return: test_fly)


def test_sigterm_ends_the_recording_cleanly(tmp_path: Path, fake_stream: list[bytes]) -> None:
    """SIGTERM (or Ctrl-C) is the normal end of an open-ended recording: summary written, status 0."""
    out = tmp_path / "rec"
    proc = subprocess.Popen([*PM, "xplane", "record", "--listen", "127.0.0.1:0", "--out", str(out), "--json"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        port = _wait_for_listening(proc)
        replay(fake_stream[:100], ("127.0.0.1", port), rate_hz=500.0)
        deadline = time.monotonic() + 10
        csv_path = out / "recording.csv"
        while time.monotonic() < deadline and (not csv_path.exists() or csv_path.stat().st_size < 10_000):
            time.sleep(0.01)
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    summary = json.loads(stdout)
    assert summary["stopped"] == "interrupted" and summary["rows"] == 100
    assert json.loads((out / "summary.json").read_text())["rows"] == 100
    assert read_csv(out / "recording.csv").n_samples == 100


def test_live_display_is_throttled() -> None:
    import io

    from pilotmodel.xplane.session import _Display

    buf = io.StringIO()
    d = _Display(buf)                          # not a terminal: one line every 2 s
    for k in range(500):
        d.show(k * 0.02, f"t {k * 0.02:.2f}")
    assert buf.getvalue().splitlines() == ["t 0.00", "t 2.00", "t 4.00", "t 6.00", "t 8.00"]


def test_replay_command_with_faults(tmp_path: Path, fake_stream: list[bytes]) -> None:
    """`pilotmodel xplane replay CAPTURE --loss ...` into a recorder: what is written is what survived."""
    from pilotmodel.xplane import Faults, SessionSpec, faulty_stream, open_udp, run_session
    from pilotmodel.xplane.replay import write_stream

    cap = tmp_path / "cap.bin"
    write_stream(cap, fake_stream, [k / 50 for k in range(len(fake_stream))])
    sock = open_udp(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    result: dict[str, object] = {}
    th = threading.Thread(target=lambda: result.update(s=run_session(
        SessionSpec(out_dir=tmp_path / "rec", wait_s=1.0), sock)))
    th.start()
    rc = main(["xplane", "replay", str(cap), "--to", f"127.0.0.1:{port}", "--rate", "500", "--loss", "0.1",
               "--duplicate", "0.1", "--reorder", "0.1", "--seed", "7"])
    th.join(30)
    sock.close()
    assert rc == 0
    expect = independent_rows(faulty_stream(fake_stream, Faults(loss=0.1, duplicate=0.1, reorder=0.1,
                                                                seed=7)).packets)
    with (tmp_path / "rec" / "recording.csv").open() as fh:
        alt = [float(r["altitude_ft"]) for r in csv.DictReader(fh)]
    assert alt == [g[20][2] for g in expect] and len(alt) < len(fake_stream)
    assert main(["xplane", "replay", str(cap), "--to", "10.0.0.1:5000"]) == 2


def test_fake_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from pilotmodel.xplane import SessionSpec, open_udp, run_session

    sock = open_udp(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    done = threading.Event()
    result: dict[str, object] = {}
    th = threading.Thread(target=lambda: result.update(s=run_session(
        SessionSpec(out_dir=tmp_path / "rec", wait_s=10.0), sock, stop=done)))
    th.start()
    try:
        rc = main(["xplane", "fake", "--send", f"127.0.0.1:{port}", "--listen", "127.0.0.1:0",
                   "--duration", "1", "--time-scale", "10", "--json"])
    finally:
        done.set()
        th.join(30)
        sock.close()
    assert rc == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 51 and info["stopped"] == "duration"
    assert result["s"].rows == 51                                   # type: ignore[attr-defined]
