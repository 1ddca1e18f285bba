"""Replay packet streams at rate, with the faults a network adds: a test double for receivers.

:func:`faulty_stream` takes a clean packet sequence (e.g. the DATA packets a
:class:`~pilotmodel.xplane.fake.FakeXPlane` sent, or a capture read by
:func:`read_stream`) and loses, duplicates, reorders, truncates and corrupts packets
with given probabilities (seeded, reproducible); :func:`replay` sends a sequence to a
loopback address at a rate.  Corruptions are the ones a receiver must survive: a
wrong header, a payload cut short or padded, a record index out of range, a NaN slot,
random bytes.

A capture file (:func:`write_stream`/:func:`read_stream`) is ``PMXPSTREAM1\\n`` then,
per packet, a little-endian float64 receive time (s), a uint32 length and the bytes.
"""

from __future__ import annotations

import math
import os
import random
import socket
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .._files import atomic_write_bytes
from ..errors import FileFormatError, ParameterError
from .net import Address, is_loopback

__all__ = ["CaptureWriter", "Faults", "FaultyStream", "faulty_stream", "read_stream", "replay",
           "write_stream"]

_MAGIC = b"PMXPSTREAM1\n"
_REC = struct.Struct("<dI")
_KINDS = ("header", "truncated", "padded", "index", "nan", "random")


@dataclass(frozen=True, kw_only=True, slots=True)
class Faults:
    """Probabilities (0..1) of each fault per packet, and the seed.

    ``reorder`` swaps a packet with the next one; ``malformed`` replaces the packet by a
    corrupted copy (one of: wrong header, truncated, padded, index out of range, a NaN
    slot, random bytes) and ``junk`` inserts an extra random datagram.
    """

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    truncate: float = 0.0
    malformed: float = 0.0
    junk: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder", "truncate", "malformed", "junk"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ParameterError(f"fault probability {name} must be in 0..1, got {v!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class FaultyStream:
    """The packets to send and, for each, what it is (``"ok"``, ``"duplicate"``, ``"late"``,
    ``"truncated"``, ``"malformed"``, ``"junk"``); ``lost`` counts the packets left out."""

    packets: tuple[bytes, ...]
    kinds: tuple[str, ...]
    lost: int


def _corrupt(pkt: bytes, rng: random.Random) -> bytes:
    kind = rng.choice(_KINDS)
    if kind == "header":
        return b"DATX" + pkt[4:]
    if kind == "truncated":
        return pkt[:rng.randrange(0, len(pkt))]
    if kind == "padded":
        return pkt + bytes(rng.randrange(1, 36))
    if kind == "index" and len(pkt) >= 9:
        return pkt[:5] + struct.pack("<i", rng.choice((-1, 100_000))) + pkt[9:]
    if kind == "nan" and len(pkt) >= 41:
        slot = rng.randrange(0, (len(pkt) - 5) // 36)
        j = rng.randrange(0, 8)
        off = 5 + 36 * slot + 4 + 4 * j
        return pkt[:off] + struct.pack("<f", float("nan")) + pkt[off + 4:]
    return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 120)))


def faulty_stream(packets: Sequence[bytes], faults: Faults) -> FaultyStream:
    """Apply ``faults`` to ``packets`` (see :class:`Faults`).

    Examples
    --------
    >>> s = faulty_stream([bytes([k]) * 41 for k in range(100)], Faults(loss=0.1, seed=1))
    >>> s.lost + len(s.packets), set(s.kinds)
    (100, {'ok'})
    """
    rng = random.Random(faults.seed)
    out: list[tuple[bytes, str]] = []
    lost = 0
    for pkt in packets:
        if rng.random() < faults.loss:
            lost += 1
            continue
        if rng.random() < faults.malformed:
            out.append((_corrupt(pkt, rng), "malformed"))
        elif rng.random() < faults.truncate:
            out.append((pkt[:rng.randrange(0, len(pkt))], "truncated"))
        else:
            out.append((pkt, "ok"))
            if rng.random() < faults.duplicate:
                out.append((pkt, "duplicate"))
        if rng.random() < faults.junk:
            out.append((bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80))), "junk"))
    k = 0
    while k < len(out) - 1:
        if rng.random() < faults.reorder:
            a, b = out[k], out[k + 1]
            out[k], out[k + 1] = (b[0], b[1]), (a[0], "late" if a[1] == "ok" else a[1])
            k += 2
        else:
            k += 1
    return FaultyStream(packets=tuple(p for p, _ in out), kinds=tuple(kd for _, kd in out), lost=lost)


def replay(packets: Sequence[bytes], to: Address, *, rate_hz: float, sock: socket.socket | None = None,
           start_delay_s: float = 0.0) -> int:
    """Send ``packets`` to a loopback address at ``rate_hz`` (paced on the wall clock); return the count."""
    if not is_loopback(to[0]):
        raise ParameterError(f"replay sends to loopback addresses only, got {to[0]!r}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"rate_hz must be > 0, got {rate_hz!r}")
    own = sock is None
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if sock is None else sock
    try:
        t0 = time.monotonic() + start_delay_s
        for k, pkt in enumerate(packets):
            wait = t0 + k / rate_hz - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            s.sendto(pkt, to)
    finally:
        if own:
            s.close()
    return len(packets)


def write_stream(path: str | os.PathLike[str], packets: Sequence[bytes], times: Sequence[float] | None = None
                 ) -> None:
    """Write a capture file (atomically)."""
    ts = list(times) if times is not None else [float(k) for k in range(len(packets))]
    if len(ts) != len(packets):
        raise ParameterError(f"{len(ts)} times for {len(packets)} packets")
    body = b"".join(_REC.pack(float(t), len(p)) + p for t, p in zip(ts, packets, strict=True))
    atomic_write_bytes(path, _MAGIC + body)


class CaptureWriter:
    """Append datagrams to a capture file as they arrive: one ``write()`` of whole records at a time.

    Records wait at most ``flush_s`` in memory; a writer killed at any moment leaves a file
    that :func:`read_stream` reads up to its last whole record.
    """

    def __init__(self, path: str | os.PathLike[str], *, overwrite: bool = False,
                 flush_s: float = 0.1) -> None:
        self.path = Path(path)
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_TRUNC if overwrite else os.O_EXCL)
        try:
            self._fd = os.open(self.path, flags, 0o666)
        except OSError as exc:
            raise ParameterError(f"--capture {self.path}: cannot create it ({exc.strerror or exc})") from None
        self._queue: list[bytes] = [_MAGIC]
        self._flush_s = float(flush_s)
        self._last = time.monotonic()
        self.count = 0
        self.flush()

    def add(self, t: float, packet: bytes) -> None:
        """Queue one datagram received at ``t`` s."""
        self._queue.append(_REC.pack(float(t), len(packet)) + bytes(packet))
        self.count += 1
        if time.monotonic() - self._last >= self._flush_s:
            self.flush()

    def flush(self) -> None:
        """Write the queued records."""
        if self._queue:
            data = memoryview(b"".join(self._queue))
            while data:
                data = data[os.write(self._fd, data):]
            self._queue.clear()
        self._last = time.monotonic()

    def close(self) -> None:
        """Flush, sync and close."""
        try:
            self.flush()
            os.fsync(self._fd)
        finally:
            os.close(self._fd)


def read_stream(path: str | os.PathLike[str]) -> tuple[list[float], list[bytes]]:
    """Read a capture file: (times, packets).  A cut-off last record is dropped (crash-safe).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "cap.bin"
    >>> write_stream(p, [b"DATA*" + bytes(36), b"junk"], [0.0, 0.02])
    >>> read_stream(p)[0], len(read_stream(p)[1][0])
    ([0.0, 0.02], 41)
    >>> _ = p.write_bytes(p.read_bytes()[:-2])       # killed while writing the last record
    >>> len(read_stream(p)[1])
    1
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if not raw.startswith(_MAGIC):
        raise FileFormatError(f"{p}: not a pilotmodel packet capture (no {_MAGIC!r} header)")
    times: list[float] = []
    packets: list[bytes] = []
    off = len(_MAGIC)
    while off + _REC.size <= len(raw):
        t, n = _REC.unpack_from(raw, off)
        if off + _REC.size + n > len(raw):
            break
        times.append(t)
        packets.append(raw[off + _REC.size: off + _REC.size + n])
        off += _REC.size + n
    return times, packets
