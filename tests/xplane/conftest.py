"""Shared pieces of the X-Plane tests: a recorded packet stream and a session runner (loopback only)."""

from __future__ import annotations

import struct
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from pilotmodel.xplane import FakeXPlane, SessionSpec, open_udp, run_session
from pilotmodel.xplane.channels import slot_names
from pilotmodel.xplane.replay import replay


@pytest.fixture(scope="session")
def fake_stream() -> list[bytes]:
    """The DATA packets a free-running fake X-Plane (JSBSim, c172p) sends in 8 s at 50 Hz."""
    fake = FakeXPlane(send_to=("127.0.0.1", 9), duration_s=8.0, time_scale=None, keep_packets=True)
    run = fake.run()
    assert run.frames == 401
    return run.sent


def independent_rows(sent: Sequence[bytes]) -> list[dict[int, tuple[float, ...]]]:
    """What a correct recorder writes, decided without pilotmodel's decoder.

    A datagram is usable when it is ``DATA`` + 1 byte + whole 36-byte records of distinct
    indices 0..255, holds every (set, slot) the first usable packet had (slots not -999, finite
    there, and not one X-Plane leaves empty, e.g. set 4 slot 2), all finite; it is written when
    its time (set 1 slot 1) is later than every row before it.
    """
    schema: list[tuple[int, int]] | None = None
    rows: list[dict[int, tuple[float, ...]]] = []
    last = -float("inf")
    for buf in sent:
        if buf[:4] != b"DATA" or len(buf) < 41 or (len(buf) - 5) % 36:
            continue
        recs = [struct.unpack_from("<i8f", buf, 5 + 36 * k) for k in range((len(buf) - 5) // 36)]
        idx = [r[0] for r in recs]
        if len(set(idx)) != len(idx) or any(not 0 <= i <= 255 for i in idx):
            continue
        groups = {r[0]: tuple(r[1:]) for r in recs}
        if schema is None:
            if 20 not in groups or 8 not in groups or 1 not in groups:
                continue    # the first usable packet holds times, the altitude (20/3) and the yoke (8/1)
            cells = [(i, j) for i in sorted(groups) for j in range(8)
                     if groups[i][j] != -999.0 and abs(groups[i][j]) < float("inf")    # NaN fails too
                     and slot_names(i, 11)[j] is not None]       # a slot X-Plane leaves empty is ignored
            if (20, 2) not in cells or (8, 0) not in cells:
                continue
            schema = cells
        if any(i not in groups or groups[i][j] == -999.0 or groups[i][j] != groups[i][j]
               or abs(groups[i][j]) == float("inf") for i, j in schema):
            continue
        t = groups[1][0]
        if t <= last:
            continue
        last = t
        rows.append(groups)
    return rows


def record(out: Path, packets: Sequence[bytes], *, rate_hz: float = 500.0, **spec: Any) -> Any:
    """Replay ``packets`` at ``rate_hz`` into a session on 127.0.0.1 and return its summary."""
    sock = open_udp(("127.0.0.1", 0))
    to = sock.getsockname()[:2]
    done = threading.Event()

    def send() -> None:
        try:
            replay(packets, to, rate_hz=rate_hz, start_delay_s=0.05)
        finally:
            done.set()       # the session ends once the socket holds nothing more

    sender = threading.Thread(target=send)
    sender.start()
    try:
        return run_session(SessionSpec(out_dir=out, wait_s=spec.pop("wait_s", 10.0), **spec), sock,
                           stop=done)
    finally:
        sender.join(30)
        sock.close()


def when_done(fake: FakeXPlane) -> threading.Event:
    """An event set when a started fake has stopped (so a session can end without an idle wait)."""
    done = threading.Event()

    def wait() -> None:
        try:
            fake.join(120)
        finally:
            done.set()

    threading.Thread(target=wait, daemon=True).start()
    return done
