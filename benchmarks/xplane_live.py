"""Benchmark: the live X-Plane recorder and the model pilot's loop latency, against bare peers.

1. **Recorder cost per packet.**  The session's packet handling (strict decode, column
   check, order/loss bookkeeping, CSV + Data.txt rows, whole-row writes) on DATA packets
   of a JSBSim fake, fed directly (no network), against a bare peer: the reference
   parser of X-Plane's UDP DATA layout (``struct`` per 36-byte record) and ``csv.writer`` rows into one
   file.  Reported: microseconds per packet and the ratio; X-Plane sends at most one
   packet a frame (20 ms at 50 Hz), which is the budget.
2. **Loop latency over loopback UDP.**  Time from a DATA packet sent to the yoke DREF
   received back, for ``pilotmodel``'s fly session (pilot model stepped online, row
   written) and for a bare echo peer (receive, send a 509-byte DREF), same socket setup.

Usage: ``python benchmarks/xplane_live.py [--packets 20000] [--frames 1000]``
"""

from __future__ import annotations

import argparse
import csv
import platform
import socket
import statistics
import struct
import tempfile
import threading
import time
from pathlib import Path

from pilotmodel.model import PilotParams
from pilotmodel.xplane import FakeXPlane, PilotController, SessionSpec, encode_data, open_udp, run_session
from pilotmodel.xplane.protocol import decode_data, encode_dref
from pilotmodel.xplane.session import _Session

PAPER = PilotParams(K=0.7333, T1=0.7, T2=0.2, T3=1.3667, tau=0.66667)


def stream(n: int) -> list[bytes]:
    """n DATA packets: the fake's first frame's sets, with times k/50."""
    fake = FakeXPlane(send_to=("127.0.0.1", 9), duration_s=0.02, time_scale=None, keep_packets=True)
    groups = {i: list(v) for i, v in decode_data(fake.run().sent[0]).groups.items()}
    out = []
    for k in range(n):
        groups[1] = [k / 50.0] * 4
        groups[20][2] = 3000.0 - (k % 100)
        out.append(encode_data(groups))
    return out


def bench_recorder(packets: list[bytes]) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as d:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s = _Session(SessionSpec(out_dir=Path(d) / "a"), sock, None, None, time.monotonic)
        Path(d, "a").mkdir()
        t0 = time.perf_counter()
        for p in packets:
            s.on_datagram(p, 0.0)
        assert s.writer is not None
        s.writer.close()
        ours = (time.perf_counter() - t0) / len(packets)
        sock.close()
        t0 = time.perf_counter()
        with open(Path(d) / "peer.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            for buf in packets:
                assert buf[:4] == b"DATA" and (len(buf) - 5) % 36 == 0
                row: list[float] = []
                for k in range((len(buf) - 5) // 36):
                    row.extend(struct.unpack_from("<8f", buf, 9 + 36 * k))
                w.writerow(row)
        peer = (time.perf_counter() - t0) / len(packets)
    return ours, peer


def _latency(frames: int, port: int, rx: socket.socket) -> list[float]:
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pkts = stream(frames)
    lat = []
    rx.settimeout(2.0)
    for p in pkts:
        t0 = time.perf_counter()
        tx.sendto(p, ("127.0.0.1", port))
        while True:
            buf = rx.recv(2048)
            if len(buf) == 509 and b"yoke_pitch_ratio" in buf:
                break
        lat.append(time.perf_counter() - t0)
    tx.close()
    return lat


def bench_latency(frames: int) -> tuple[list[float], list[float]]:
    rx = open_udp(("127.0.0.1", 0))          # plays X-Plane's receive port
    xport = rx.getsockname()[1]
    # pilotmodel: a fly session
    sock = open_udp(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    with tempfile.TemporaryDirectory() as d:
        spec = SessionSpec(out_dir=Path(d) / "fly", xplane=("127.0.0.1", xport), wait_s=1.0)
        ctl = PilotController(PAPER, rate_hz=50.0, duration_s=frames / 50.0 + 5, yoke_gain=0.2)
        th = threading.Thread(target=run_session, args=(spec, sock), kwargs={"controller": ctl})
        th.start()
        ours = _latency(frames, port, rx)
        th.join(10)
    sock.close()
    # peer: receive, answer with one DREF
    echo = open_udp(("127.0.0.1", 0))
    eport = echo.getsockname()[1]
    stop = threading.Event()

    def serve() -> None:
        echo.settimeout(0.2)
        dref = encode_dref("sim/joystick/yoke_pitch_ratio", 0.1)
        while not stop.is_set():
            try:
                buf = echo.recv(65535)
            except TimeoutError:
                continue
            if buf[:4] == b"DATA":
                echo.sendto(dref, ("127.0.0.1", xport))

    th2 = threading.Thread(target=serve)
    th2.start()
    peer = _latency(frames, eport, rx)
    stop.set()
    th2.join(5)
    echo.close()
    rx.close()
    return ours, peer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packets", type=int, default=20000)
    ap.add_argument("--frames", type=int, default=1000)
    a = ap.parse_args()
    print(f"# xplane live benchmark ({platform.python_implementation()} {platform.python_version()}, "
          f"{platform.machine()})")
    ours, peer = bench_recorder(stream(a.packets))
    print(f"recorder: {ours * 1e6:.1f} us/packet; bare struct+csv peer {peer * 1e6:.1f} us/packet; "
          f"ratio {ours / peer:.2f}; budget at 50 Hz 20000 us ({20e-3 / ours:.0f}x headroom)")
    lo, lp = bench_latency(a.frames)
    q = statistics.quantiles
    mo, mp = statistics.median(lo), statistics.median(lp)
    print(f"loop latency DATA -> DREF: pilotmodel median {mo * 1e6:.0f} us, "
          f"p99 {q(lo, n=100)[98] * 1e6:.0f} us; "
          f"bare echo peer median {mp * 1e6:.0f} us, p99 {q(lp, n=100)[98] * 1e6:.0f} us; "
          f"ratio of medians {mo / mp:.2f}")


if __name__ == "__main__":
    main()
