"""Recording a live stream: faults survived with nothing written wrong, gaps marked, readers read it."""

from __future__ import annotations

import csv
import itertools
import math
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pilotmodel.errors import DataError, ParameterError
from pilotmodel.io import read_csv, read_xplane
from pilotmodel.xplane import (
    FakeXPlane,
    Faults,
    SessionSpec,
    faulty_stream,
    open_udp,
    parse_event,
    run_session,
)
from pilotmodel.xplane.writer import LiveWriter, check_out_dir

from .conftest import independent_rows, record, when_done

pytestmark = pytest.mark.jsbsim    # the fake X-Plane flies JSBSim


def _csv_rows(path: Path) -> list[dict[str, float]]:
    with path.open() as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def _check_against_sent(out: Path, sent: list[bytes]) -> int:
    """Every CSV row is a usable sent packet, in order, with its values bit for bit."""
    want = independent_rows(sent)
    rows = _csv_rows(out / "recording.csv")
    assert len(rows) == len(want)
    t0 = want[0][1][0]
    for r, g in zip(rows, want, strict=True):
        assert r["time"] == g[1][0] - t0
        assert r["altitude_ft"] == g[20][2]
        assert r["yoke"] == r["output"] == g[8][0]
        assert r["pitch_deg"] == g[17][0] and r["airspeed_kt"] == g[3][0]
        assert r["altitude_dev_ft"] == g[20][2] - want[0][20][2]
        assert r["input"] == (want[0][20][2] - g[20][2]) / 100.0
    return len(rows)


def test_clean_stream_is_written_whole(tmp_path: Path, fake_stream: list[bytes]) -> None:
    s = record(tmp_path / "rec", fake_stream)
    assert s.rows == 401 == _check_against_sent(tmp_path / "rec", fake_stream)
    assert s.counts["lost"] == 0 and s.counts["malformed"] == 0 and not s.marked
    assert s.nominal_dt_s == pytest.approx(0.02, rel=1e-4)
    assert s.stopped == "stopped"


@pytest.mark.parametrize("faults", [
    Faults(loss=0.1, seed=1),
    Faults(duplicate=0.2, seed=2),
    Faults(reorder=0.2, seed=3),
    Faults(truncate=0.15, seed=4),
    Faults(malformed=0.2, junk=0.2, seed=5),
    Faults(loss=0.05, duplicate=0.1, reorder=0.1, truncate=0.05, malformed=0.1, junk=0.1, seed=6),
], ids=["loss", "duplicate", "reorder", "truncate", "malformed", "all"])
def test_faults_are_survived(tmp_path: Path, fake_stream: list[bytes], faults: Faults) -> None:
    stream = faulty_stream(fake_stream[:250], faults)
    s = record(tmp_path / "rec", stream.packets)
    n = _check_against_sent(tmp_path / "rec", list(stream.packets))
    c = s.counts
    usable = len(independent_rows(stream.packets))
    assert n == s.rows == usable
    # every datagram is either a row, a dropped duplicate/late packet, or a refused one
    assert s.packets == len(stream.packets)
    dropped = c["duplicate"] + c["conflicting"] + c["reordered"]
    refused = c["malformed"] + c["other"] + c["incomplete"] + c["nonfinite"]
    assert s.rows + dropped + refused == s.packets
    if faults.duplicate:
        assert c["duplicate"] >= stream.kinds.count("duplicate") // 2 > 0
    if faults.reorder:
        late = stream.kinds.count("late")
        # a late packet swapped with junk or a refused one is not late relative to the rows
        assert (c["reordered"] == late if faults == Faults(reorder=faults.reorder, seed=faults.seed)
                else 0 < c["reordered"] <= late)
    if faults.malformed or faults.truncate:
        assert refused > 0


def test_lost_packets_are_counted(tmp_path: Path, fake_stream: list[bytes]) -> None:
    keep = [p for k, p in enumerate(fake_stream) if k < 20 or k % 7]
    s = record(tmp_path / "rec", keep)
    assert s.counts["lost"] == len(fake_stream) - len(keep)
    assert s.counts["gaps"] == len(fake_stream) - len(keep)
    assert not s.marked                       # 40 ms gaps are under the 0.5 s limit


def test_long_gap_marks_the_trial(tmp_path: Path, fake_stream: list[bytes]) -> None:
    keep = fake_stream[:100] + fake_stream[140:]     # 0.8 s without packets after t = 1.98 s
    s = record(tmp_path / "rec", keep)
    assert len(s.marked) == 1 and "gap of 0.820 s after t = 1.980 s" in s.marked[0]
    assert s.counts["lost"] == 40
    rows = _csv_rows(tmp_path / "rec" / "recording.csv")
    gaps = [(r["time"], r["gap_s"]) for r in rows if r["gap_s"]]
    assert len(gaps) == 1 and gaps[0][0] == pytest.approx(2.8, abs=1e-5)
    assert gaps[0][1] == pytest.approx(0.82, abs=1e-5)
    summary = (tmp_path / "rec" / "summary.json").read_text()
    assert '"trial_ok": false' in summary


def test_project_readers_read_both_files(tmp_path: Path, fake_stream: list[bytes]) -> None:
    record(tmp_path / "rec", fake_stream)
    a = read_csv(tmp_path / "rec" / "recording.csv")
    b = read_xplane(tmp_path / "rec" / "Data.txt")
    assert a.n_samples == b.n_samples == 401
    # the CSV's channels carry the names read_xplane gives the Data.txt cells
    assert set(b.channels) <= set(a.channels) | {"event_ft", "gap_s"}
    for name in b.channels:
        np.testing.assert_allclose(b.channels[name], a.channels[name], rtol=0, atol=5e-6 + 1e-9 *
                                   np.max(np.abs(a.channels[name])) * 1e3)
    np.testing.assert_array_equal(a.y, a.channels["yoke"])
    # Data.txt holds X-Plane's own time; its first row is the CSV's time 0
    assert b.t[0] == pytest.approx(float(np.asarray(a.channels["real_time"])[0]), abs=1e-5)


def test_no_usable_packet_writes_nothing(tmp_path: Path) -> None:
    junk = [b"DATA\x00\x01", b"\xff" * 41, struct.pack("<4sx", b"DATA") + struct.pack("<i8f", 3, *[1.0] * 8)]
    want = r"no usable X-Plane packet .*\(3 received: 2 DATA, 0 RREF, 2 malformed, 1 incomplete"
    with pytest.raises(DataError, match=want):
        record(tmp_path / "rec", junk, wait_s=0.3)
    assert not any((tmp_path / "rec").iterdir())


def test_duration_stops_by_recording_time(tmp_path: Path, fake_stream: list[bytes]) -> None:
    s = record(tmp_path / "rec", fake_stream, duration_s=2.0)
    assert s.stopped == "duration" and s.rows == 101
    assert s.duration_s == pytest.approx(2.0, abs=1e-5)


def test_instructor_event_over_dref(tmp_path: Path) -> None:
    """drop=100ft@2s: the recorder writes local_y - 30.48 m; the fake's aircraft is 100 ft lower."""
    sock = open_udp(("127.0.0.1", 0))
    fake = FakeXPlane(send_to=sock.getsockname()[:2], duration_s=6.0, time_scale=5.0).start()
    spec = SessionSpec(out_dir=tmp_path / "rec", xplane=fake.address, wait_s=10.0,
                       events=(parse_event("drop=100ft@2s"),))
    try:
        s = run_session(spec, sock, stop=when_done(fake))
    finally:
        sock.close()
    run = fake.join(30)
    assert run.drefs == {"sim/flightmodel/position/local_y": 1}
    assert len(run.displacements) == 1
    t_ev, delta = run.displacements[0]
    assert delta == pytest.approx(-100.0, abs=0.01)      # float32 local_y near 914 m: 6e-5 m
    assert 2.0 <= t_ev <= 3.0          # the write lands after the recorder's latency (4 ms a frame)
    ev = s.events[0]
    assert ev["applied_at_s"] == pytest.approx(2.0, abs=1e-5) and ev["confirmed_at_s"] is not None
    rows = _csv_rows(tmp_path / "rec" / "recording.csv")
    marks = [r["event_ft"] for r in rows]
    k = next(i for i, r in enumerate(rows) if r["event_ft"] != 0.0)
    assert rows[k]["time"] == pytest.approx(2.0, abs=1e-5) and set(marks[k:]) == {-100.0}
    assert min(r["altitude_dev_ft"] for r in rows) == pytest.approx(-100.0, abs=2.0)


def test_rref_source(tmp_path: Path) -> None:
    """--rref: rows from RREF replies (elevation in m recorded as ft), sent back to the requester."""
    sock = open_udp(("127.0.0.1", 0))
    fake = FakeXPlane(send_to=("127.0.0.1", 9), duration_s=3.0, time_scale=5.0).start()
    spec = SessionSpec(out_dir=tmp_path / "rec", xplane=fake.address, wait_s=10.0, source="rref")
    try:
        s = run_session(spec, sock, stop=when_done(fake))
    finally:
        sock.close()
    run = fake.join(30)
    assert s.rows > 75 and s.counts["data"] == 0    # subscribed within 1.5 s
    rec = read_csv(tmp_path / "rec" / "recording.csv")
    assert rec.channels["altitude_ft"][0] == pytest.approx(run.altitude_ft[0], abs=0.01)
    assert s.time_source == "x-plane _totl,_time"
    assert math.isclose(rec.dt, 0.02, rel_tol=1e-3)
    txt = read_xplane(tmp_path / "rec" / "Data.txt")            # time from _totl,_time there
    assert txt.n_samples == rec.n_samples
    np.testing.assert_allclose(txt.channels["altitude_ft"], rec.channels["altitude_ft"], atol=5e-6)


def test_writer_whole_rows_and_bad_folders(tmp_path: Path) -> None:
    w = LiveWriter(tmp_path, csv_columns=["time", "input", "output"], txt_cells=["_real,_time", "a,b", "c,d"],
                   flush_s=10.0)
    for k in range(5):
        w.add([k * 0.1, 0.0, 1.0 / 3.0], [k, 1.0, 2.0])
    assert (tmp_path / "recording.csv").read_text() == "time,input,output\n"   # still queued
    w.flush()
    lines = (tmp_path / "recording.csv").read_text().splitlines()
    assert len(lines) == 6 and lines[-1] == "0.4,0.0,0.3333333333333333"
    w.close()
    with pytest.raises(ParameterError, match=r"already holds recording\.csv"):
        check_out_dir(tmp_path)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ParameterError, match="not a folder"):
        check_out_dir(f)
    empty = LiveWriter(tmp_path / "e", csv_columns=["time"], txt_cells=["a,b"]) if check_out_dir(
        tmp_path / "e") else None
    assert empty is not None
    empty.close()
    assert list((tmp_path / "e").iterdir()) == []        # nothing half-made is left


def test_select_asks_xplane_for_the_sets(tmp_path: Path) -> None:
    """--select: DSEL brings the sets a fake that sends only times at first did not send."""
    sock = open_udp(("127.0.0.1", 0))
    fake = FakeXPlane(send_to=sock.getsockname()[:2], duration_s=3.0, time_scale=5.0,
                      sets=("times",)).start()
    spec = SessionSpec(out_dir=tmp_path / "rec", xplane=fake.address, wait_s=10.0, select=True)
    try:
        s = run_session(spec, sock, stop=when_done(fake))
    finally:
        sock.close()
    fake.join(30)
    assert s.rows > 75                         # selected within 1.5 s
    assert {"altitude_ft", "yoke", "pitch_deg", "airspeed_kt", "elevator_deg", "Y_m"} <= set(s.columns)


def test_capture_keeps_every_datagram(tmp_path: Path, fake_stream: list[bytes]) -> None:
    from pilotmodel.xplane.replay import read_stream

    junk = [b"\xff" * 41, b"DATA\x00\x01"]
    record(tmp_path / "rec", fake_stream[:50] + junk + fake_stream[50:], capture=tmp_path / "cap.bin")
    times, packets = read_stream(tmp_path / "cap.bin")
    assert packets == fake_stream[:50] + junk + fake_stream[50:]
    assert all(b >= a for a, b in itertools.pairwise(times))
    raw = (tmp_path / "cap.bin").read_bytes()
    (tmp_path / "cut.bin").write_bytes(raw[:-7])            # killed in the middle of a record
    assert read_stream(tmp_path / "cut.bin")[1] == packets[:-1]


def test_selection_change_marks_the_trial(tmp_path: Path, fake_stream: list[bytes]) -> None:
    from pilotmodel.xplane.protocol import decode_data, encode_data

    def without_attitude(buf: bytes) -> bytes:
        g = dict(decode_data(buf).groups)
        del g[17]
        return encode_data(g)

    s = record(tmp_path / "rec", fake_stream[:100] + [without_attitude(p) for p in fake_stream[100:]],
               wait_s=10.0)   # 0.6 s of unusable packets: a short wait would end the recording
    assert s.rows == 100 and s.counts["incomplete"] == 301
    assert any("Data Output selection changed" in m for m in s.marked)


def test_clock_going_back_marks_the_trial(tmp_path: Path, fake_stream: list[bytes]) -> None:
    s = record(tmp_path / "rec", fake_stream[:200] + fake_stream[:60])    # X-Plane restarted
    assert s.rows == 200 and s.counts["reordered"] == 60
    assert any("clock went back by 3.98 s" in m for m in s.marked)


def test_idle_ends_the_recording(tmp_path: Path, fake_stream: list[bytes]) -> None:
    sock = open_udp(("127.0.0.1", 0))
    try:
        from pilotmodel.xplane.replay import replay
        replay(fake_stream[:30], sock.getsockname()[:2], rate_hz=1000.0)   # all waiting in the socket
        s = run_session(SessionSpec(out_dir=tmp_path / "rec", wait_s=0.3), sock)
    finally:
        sock.close()
    assert s.stopped == "idle" and s.rows == 30


def test_xplane_9_numbering(tmp_path: Path) -> None:
    """X-Plane 9 sends pitch in set 18 and AoA in 19 (10-12: 17 and 18): the version picks the names."""
    sock = open_udp(("127.0.0.1", 0))
    fake = FakeXPlane(send_to=sock.getsockname()[:2], duration_s=1.0, time_scale=20.0, version=9).start()
    try:
        s = run_session(SessionSpec(out_dir=tmp_path / "rec", wait_s=10.0, version=9), sock,
                        stop=when_done(fake))
    finally:
        sock.close()
    run = fake.join(30)
    rec = read_csv(tmp_path / "rec" / "recording.csv")
    assert s.rows == run.frames and "pitch_deg" in rec.channels
    assert abs(float(rec.channels["pitch_deg"][0])) < 10.0     # a trimmed pitch, not a heading


def test_fake_is_loopback_only() -> None:
    with pytest.raises(ParameterError, match="loopback addresses only"):
        FakeXPlane(send_to=("10.0.0.1", 49001))


_OP = st.tuples(st.sampled_from(["ok", "ok", "cut", "flip", "random", "dup"]), st.integers(0, 10**6),
                st.integers(1, 255), st.binary(max_size=200))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=st.lists(_OP, min_size=40, max_size=40))
def test_any_datagram_mix_writes_only_usable_rows(tmp_path_factory: pytest.TempPathFactory,
                                                  fake_stream: list[bytes],
                                                  ops: list[tuple[str, int, int, bytes]]) -> None:
    """Random bytes, cut and bit-flipped packets mixed into a stream, fed straight to the session."""
    import socket as _socket

    from pilotmodel.xplane.session import _Session

    mix: list[bytes] = []
    for pkt, (kind, pos, bits, junk) in zip(fake_stream[:40], ops, strict=True):
        i = pos % len(pkt)
        if kind == "cut":
            mix.append(pkt[:i])
        elif kind == "flip":
            # a value byte (UDP's checksum stops flips on the wire; a well-formed packet with other
            # indices than the stream's is what the selection-change test covers)
            rec, off = divmod(pos % (len(pkt) - 5), 36)
            i = 5 + 36 * rec + 4 + off % 32
            mix.append(pkt[:i] + bytes([pkt[i] ^ bits]) + pkt[i + 1:])
        elif kind == "random":
            mix.append(junk)
        elif kind == "dup":
            mix += [pkt, pkt]
        else:
            mix.append(pkt)
    out = tmp_path_factory.mktemp("mix")
    sock = _socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM)
    try:
        s = _Session(SessionSpec(out_dir=out), sock, None, None, time.monotonic)
        for buf in mix:
            s.on_datagram(buf, 0.0)
        if s.writer is not None:
            s.writer.close()
    finally:
        sock.close()
    want = independent_rows(mix)
    rows = _csv_rows(out / "recording.csv") if want else []
    assert s.writer is None or s.writer.rows == len(want)
    # a bit flip may make a packet another valid packet: the oracle decides with the same rule
    assert [r["altitude_ft"] for r in rows] == [g[20][2] for g in want]
    assert [r["yoke"] for r in rows] == [g[8][0] for g in want]


def test_datagrams_from_other_hosts_are_not_recorded(tmp_path: Path, fake_stream: list[bytes]) -> None:
    """With --xplane 127.0.0.2 the stream from 127.0.0.1 (another simulator) is counted, not written."""
    with pytest.raises(DataError, match=r"401 from hosts other than --xplane 127\.0\.0\.2"):
        record(tmp_path / "rec", fake_stream, xplane=("127.0.0.2", 49000))
    s = record(tmp_path / "ok", fake_stream, xplane=("127.0.0.1", 49000))
    assert s.rows == 401 and s.settings["xplane"] == "127.0.0.1:49000"
