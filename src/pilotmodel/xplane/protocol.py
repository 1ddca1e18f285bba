"""X-Plane's UDP packets: encoders and strict decoders (standard library only).

Every packet is 4 ASCII characters, one byte that X-Plane does not keep constant
(``DATA@`` in X-Plane 9/10, ``DATA*`` in 11/12, ``\\0`` or ``'0'`` from other
clients: it is never checked), then a tightly packed little-endian payload.

=========  ==========================================================  ==============
packet     payload after the 5-byte header                             length
=========  ==========================================================  ==============
``DATA``   N records of int32 index + 8 float32 (unused slot: -999)    5 + 36 N
``DREF``   float32 value + dataref path, NUL-terminated, padded        509
``RREF``   request: int32 frequency (Hz, 0 stops) + int32 index +       413
           dataref path (400 bytes, NUL-padded)
``RREF``   reply: N x (int32 index, float32 value), N <= 183            5 + 8 N
``DSEL``   int32 data-set indices to send over UDP (``USEL`` unselects)  5 + 4 N
``BECN``   uint8 major, uint8 minor, int32 host, int32 version,         >= 21
           uint32 role, uint16 port, NUL-terminated computer name
=========  ==========================================================  ==============

Sources: Laminar Research, "Exchanging Data with X-Plane" (``Instructions/`` folder of
X-Plane 11/12; "Sending Data to X-Plane" in 9/10), read through public transcriptions;
the Wireshark dissector Avacee/XPlane-Wireshark-Dissector-C ``packet-xplane.c``
(``xplane_DATA_STRUCT_LENGTH 36``, ``xplane_DREF_PACKET_LENGTH 509``,
``xplane_RREF_IN_PACKET_LENGTH 413``, BECN offsets); NASA XPlaneConnect
(``sendDATA`` packs ``"<I8f"``: the DATA index is an integer, although its Python
``readDATA`` and the xppython3 pages read it as a float); charlylima/XPlaneUDP
(RREF reply header ``RREF,`` in X-Plane 11, ``RREFO`` in 10.45; request length 413);
sisl/XPlaneConnectX (DREF ``'<4sxf500s'``).  Byte order: X-Plane packs in the
machine's order, little-endian on every x86-64 and arm64 host it runs on.

Decoders are strict: a wrong header, a truncated or over-long payload, an index out
of range, a non-finite value (unless asked for), or a path without its NUL raise
:class:`PacketError`, so a receiver counts and drops the packet instead of writing it.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

from ..errors import DataError

__all__ = [
    "DATA_UNUSED",
    "DREF_PATH_BYTES",
    "RREF_MAX_PAIRS",
    "RREF_PATH_BYTES",
    "Beacon",
    "DataPacket",
    "DrefPacket",
    "PacketError",
    "RrefReply",
    "RrefRequest",
    "SelectPacket",
    "decode",
    "decode_becn",
    "decode_data",
    "decode_dref",
    "decode_rref_reply",
    "decode_rref_request",
    "decode_select",
    "encode_becn",
    "encode_data",
    "encode_dref",
    "encode_rref_reply",
    "encode_rref_request",
    "encode_select",
    "packet_kind",
]

#: The value X-Plane sends in an unused DATA slot (and reads as "leave unchanged").
DATA_UNUSED = -999.0
#: Bytes of the dataref path field in a DREF packet (509 = 5 + 4 + 500).
DREF_PATH_BYTES = 500
#: Bytes of the dataref path field in an RREF request (413 = 5 + 4 + 4 + 400).
RREF_PATH_BYTES = 400
#: Most (index, value) pairs X-Plane packs into one RREF reply (fits a 1500-byte MTU).
RREF_MAX_PAIRS = 183
#: Highest DATA index any X-Plane version lists (the dissector's table ends at 139; XP12 adds
#: a few); a larger index is a corrupt record.
DATA_MAX_INDEX = 255

_HDR = 5
_REC = struct.Struct("<i8f")
_DREF = struct.Struct(f"<f{DREF_PATH_BYTES}s")
_RREQ = struct.Struct(f"<ii{RREF_PATH_BYTES}s")
_PAIR = struct.Struct("<if")
_BECN = struct.Struct("<BBiiIH")


class PacketError(DataError):
    """A UDP packet that is not a valid X-Plane packet of the kind expected."""


@dataclass(frozen=True, kw_only=True, slots=True)
class DataPacket:
    """A ``DATA`` packet: data-set index -> its 8 slot values (float32 read as float).

    Attributes
    ----------
    groups : mapping of int to tuple of 8 float
        In the order of the packet; unused slots hold :data:`DATA_UNUSED`.
    marker : int
        The header's 5th byte, as received (informative only).
    """

    groups: Mapping[int, tuple[float, ...]]
    marker: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "groups", MappingProxyType(dict(self.groups)))


@dataclass(frozen=True, kw_only=True, slots=True)
class DrefPacket:
    """A ``DREF`` write: set ``path`` (``name`` or ``name[i]``) to ``value`` (float32)."""

    path: str
    value: float


@dataclass(frozen=True, kw_only=True, slots=True)
class RrefRequest:
    """An ``RREF`` subscription: send ``path`` ``frequency`` times a second, tagged ``index``."""

    frequency: int
    index: int
    path: str


@dataclass(frozen=True, kw_only=True, slots=True)
class RrefReply:
    """An ``RREF`` reply: subscription index -> value (float32), in packet order."""

    values: Mapping[int, float]
    marker: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))


@dataclass(frozen=True, kw_only=True, slots=True)
class SelectPacket:
    """``DSEL`` (select data sets for UDP output) or ``USEL`` (unselect)."""

    select: bool
    indices: tuple[int, ...] = field(default_factory=tuple)


@dataclass(frozen=True, kw_only=True, slots=True)
class Beacon:
    """X-Plane's ``BECN`` discovery beacon (multicast 239.255.1.1:49707 from 10.40 on)."""

    major: int
    minor: int
    host_id: int
    version: int
    role: int
    port: int
    name: str


def _header(buf: bytes, tag: bytes) -> None:
    if len(buf) < _HDR:
        raise PacketError(f"{len(buf)}-byte packet is shorter than the 5-byte header")
    if buf[:4] != tag:
        raise PacketError(f"header {bytes(buf[:4])!r} is not {tag!r}")


def _finite(x: float, what: str) -> float:
    if not math.isfinite(x):
        raise PacketError(f"{what} is not finite ({x!r})")
    return x


def _path(raw: bytes, what: str) -> str:
    end = raw.find(b"\0")
    if end < 0:
        raise PacketError(f"{what}: the dataref path has no terminating NUL")
    text = raw[:end].rstrip(b" ")
    try:
        path = text.decode("ascii")
    except UnicodeDecodeError:
        raise PacketError(f"{what}: the dataref path is not ASCII") from None
    if not path or not path.isprintable() or " " in path:
        raise PacketError(f"{what}: dataref path {path!r} is empty or holds spaces or control characters")
    return path


def _encode_path(path: str, size: int) -> bytes:
    raw = path.encode("ascii")
    if not raw or len(raw) >= size or b"\0" in raw or b" " in raw:
        raise PacketError(f"dataref path {path!r} must be 1 to {size - 1} ASCII characters without spaces")
    return raw


def packet_kind(buf: bytes) -> str:
    """The 4-character tag of a packet (``"DATA"``, ``"RREF"``...), or ``""`` when not ASCII letters.

    Examples
    --------
    >>> packet_kind(b"DATA*" + bytes(36)), packet_kind(b"\\xff" * 9)
    ('DATA', '')
    """
    tag = bytes(buf[:4])
    return tag.decode("ascii") if len(tag) == 4 and tag.isalpha() and tag.isupper() else ""


def encode_data(groups: Mapping[int, Sequence[float]], *, marker: int = 0) -> bytes:
    """Encode a ``DATA`` packet; each group has up to 8 values (the rest sent as -999).

    Examples
    --------
    >>> pkt = encode_data({20: [49.2, 16.6, 3000.0]})
    >>> len(pkt), decode_data(pkt).groups[20][:3]
    (41, (49.20000076293945, 16.600000381469727, 3000.0))
    """
    if not groups:
        raise PacketError("a DATA packet needs at least one data set")
    parts = [b"DATA", bytes([marker & 0xFF])]
    for index, values in groups.items():
        vals = [float(v) for v in values]
        if not 0 <= int(index) <= DATA_MAX_INDEX or len(vals) > 8:
            raise PacketError(f"DATA set {index!r}: index must be 0..{DATA_MAX_INDEX} with <= 8 values")
        parts.append(_REC.pack(int(index), *(vals + [DATA_UNUSED] * (8 - len(vals)))))
    return b"".join(parts)


def decode_data(buf: bytes, *, allow_nonfinite: bool = False) -> DataPacket:
    """Decode a ``DATA`` packet (strict; see the module notes).

    Parameters
    ----------
    buf : bytes
    allow_nonfinite : bool
        Accept NaN/inf slots (X-Plane writes ``-nan`` for some quantities); the caller
        then checks the slots it uses.

    Raises
    ------
    PacketError
        Wrong header, a length that is not 5 + 36 N (N >= 1), an index out of
        0..255, a repeated index, or a non-finite value.

    Examples
    --------
    >>> decode_data(b"DATA\\x00\\x01")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pilotmodel.xplane.protocol.PacketError: DATA packet of 6 bytes: the payload (1 bytes) is not ...
    """
    _header(buf, b"DATA")
    body = len(buf) - _HDR
    if body <= 0 or body % _REC.size:
        raise PacketError(f"DATA packet of {len(buf)} bytes: the payload ({body} bytes) is not a whole "
                          f"number of {_REC.size}-byte records")
    groups: dict[int, tuple[float, ...]] = {}
    for off in range(_HDR, len(buf), _REC.size):
        index, *vals = _REC.unpack_from(buf, off)
        if not 0 <= index <= DATA_MAX_INDEX:
            raise PacketError(f"DATA record at byte {off}: index {index} is outside 0..{DATA_MAX_INDEX}")
        if index in groups:
            raise PacketError(f"DATA record at byte {off}: data set {index} appears twice")
        if not allow_nonfinite:
            for j, v in enumerate(vals):
                _finite(v, f"DATA set {index} slot {j + 1}")
        groups[index] = tuple(vals)
    return DataPacket(groups=groups, marker=buf[4])


def encode_dref(path: str, value: float) -> bytes:
    """Encode a ``DREF`` write (509 bytes).

    Examples
    --------
    >>> pkt = encode_dref("sim/joystick/yoke_pitch_ratio", 0.25)
    >>> len(pkt), decode_dref(pkt)
    (509, DrefPacket(path='sim/joystick/yoke_pitch_ratio', value=0.25))
    """
    v = _finite(float(value), f"DREF value for {path!r}")
    return b"DREF\0" + _DREF.pack(v, _encode_path(path, DREF_PATH_BYTES))


def decode_dref(buf: bytes) -> DrefPacket:
    """Decode a ``DREF`` packet (exactly 509 bytes, finite value, NUL-terminated path)."""
    _header(buf, b"DREF")
    if len(buf) != _HDR + _DREF.size:
        raise PacketError(f"DREF packet of {len(buf)} bytes, expected {_HDR + _DREF.size}")
    value, raw = _DREF.unpack_from(buf, _HDR)
    return DrefPacket(path=_path(raw, "DREF"), value=_finite(value, "DREF value"))


def encode_rref_request(path: str, *, frequency: int, index: int) -> bytes:
    """Encode an ``RREF`` subscription request (413 bytes); ``frequency`` 0 cancels it.

    Examples
    --------
    >>> pkt = encode_rref_request("sim/flightmodel/position/local_y", frequency=50, index=3)
    >>> len(pkt), decode_rref_request(pkt).index
    (413, 3)
    """
    if not 0 <= int(frequency) <= 10_000 or int(index) < 0:
        raise PacketError(f"RREF frequency must be 0..10000 Hz and index >= 0, got {frequency!r}, {index!r}")
    return b"RREF\0" + _RREQ.pack(int(frequency), int(index), _encode_path(path, RREF_PATH_BYTES))


def decode_rref_request(buf: bytes) -> RrefRequest:
    """Decode an ``RREF`` request (exactly 413 bytes)."""
    _header(buf, b"RREF")
    if len(buf) != _HDR + _RREQ.size:
        raise PacketError(f"RREF request of {len(buf)} bytes, expected {_HDR + _RREQ.size}")
    freq, index, raw = _RREQ.unpack_from(buf, _HDR)
    if freq < 0 or index < 0:
        raise PacketError(f"RREF request: frequency {freq} and index {index} must be >= 0")
    return RrefRequest(frequency=freq, index=index, path=_path(raw, "RREF request"))


def encode_rref_reply(values: Mapping[int, float], *, marker: int = ord(",")) -> bytes:
    """Encode an ``RREF`` reply (what X-Plane sends back; used by the fake X-Plane).

    Examples
    --------
    >>> decode_rref_reply(encode_rref_reply({0: 1.5, 7: -2.0})).values[7]
    -2.0
    """
    if not values or len(values) > RREF_MAX_PAIRS:
        raise PacketError(f"an RREF reply carries 1 to {RREF_MAX_PAIRS} values, got {len(values)}")
    pairs = b"".join(_PAIR.pack(int(k), float(v)) for k, v in values.items())
    return b"RREF" + bytes([marker & 0xFF]) + pairs


def decode_rref_reply(buf: bytes, *, allow_nonfinite: bool = False) -> RrefReply:
    """Decode an ``RREF`` reply: 5 + 8 N bytes, 1 <= N <= 183, distinct indices >= 0."""
    _header(buf, b"RREF")
    body = len(buf) - _HDR
    if body <= 0 or body % _PAIR.size or body // _PAIR.size > RREF_MAX_PAIRS:
        raise PacketError(f"RREF reply of {len(buf)} bytes is not 5 + 8 N bytes with 1 <= N <= "
                          f"{RREF_MAX_PAIRS}")
    values: dict[int, float] = {}
    for off in range(_HDR, len(buf), _PAIR.size):
        index, value = _PAIR.unpack_from(buf, off)
        if index < 0 or index in values:
            raise PacketError(f"RREF reply at byte {off}: index {index} is negative or repeated")
        values[index] = value if allow_nonfinite else _finite(value, f"RREF value {index}")
    return RrefReply(values=values, marker=buf[4])


def encode_select(indices: Sequence[int], *, select: bool = True) -> bytes:
    """Encode ``DSEL`` (``select=True``) or ``USEL``: data sets to (un)select for UDP output.

    Examples
    --------
    >>> decode_select(encode_select([1, 8, 20]))
    SelectPacket(select=True, indices=(1, 8, 20))
    """
    if not indices or any(not 0 <= int(i) <= DATA_MAX_INDEX for i in indices):
        raise PacketError(f"DSEL/USEL needs data-set indices in 0..{DATA_MAX_INDEX}, got {list(indices)!r}")
    return (b"DSEL\0" if select else b"USEL\0") + struct.pack(f"<{len(indices)}i", *map(int, indices))


def decode_select(buf: bytes) -> SelectPacket:
    """Decode ``DSEL``/``USEL`` (5 + 4 N bytes); zero indices (padding, as ArduPilot sends) dropped."""
    if len(buf) < _HDR or buf[:4] not in (b"DSEL", b"USEL"):
        raise PacketError(f"header {bytes(buf[:4])!r} is not DSEL or USEL")
    body = len(buf) - _HDR
    if body <= 0 or body % 4:
        raise PacketError(f"{bytes(buf[:4]).decode()} packet of {len(buf)} bytes is not 5 + 4 N bytes")
    idx = struct.unpack_from(f"<{body // 4}i", buf, _HDR)
    if any(not 0 <= i <= DATA_MAX_INDEX for i in idx):
        raise PacketError(f"{bytes(buf[:4]).decode()}: index outside 0..{DATA_MAX_INDEX} in {idx}")
    return SelectPacket(select=buf[:4] == b"DSEL", indices=tuple(i for i in idx if i))


def encode_becn(beacon: Beacon) -> bytes:
    """Encode a ``BECN`` beacon (minor version 1 layout, without the RakNet port)."""
    return (b"BECN\0" + _BECN.pack(beacon.major, beacon.minor, beacon.host_id, beacon.version,
                                    beacon.role, beacon.port) + beacon.name.encode("utf-8") + b"\0")


def decode_becn(buf: bytes) -> Beacon:
    """Decode a ``BECN`` beacon (offsets 0/1/2/6/10/14/16 after the header, as the dissector).

    Examples
    --------
    >>> b = Beacon(major=1, minor=2, host_id=1, version=120100, role=1, port=49000, name="sim")
    >>> decode_becn(encode_becn(b)) == b
    True
    """
    _header(buf, b"BECN")
    if len(buf) < _HDR + _BECN.size + 1:
        raise PacketError(f"BECN packet of {len(buf)} bytes is shorter than {_HDR + _BECN.size + 1}")
    major, minor, host, version, role, port = _BECN.unpack_from(buf, _HDR)
    if major != 1:
        raise PacketError(f"BECN major version {major} is not 1 (the layout may have changed)")
    rest = bytes(buf[_HDR + _BECN.size:])
    end = rest.find(b"\0")
    if end < 0:
        raise PacketError("BECN: the computer name has no terminating NUL")
    return Beacon(major=major, minor=minor, host_id=host, version=version, role=role, port=port,
                  name=rest[:end].decode("utf-8", errors="replace"))


def decode(buf: bytes, *, allow_nonfinite: bool = False) -> DataPacket | RrefReply | DrefPacket | \
        RrefRequest | SelectPacket | Beacon:
    """Decode any supported packet by its tag (an RREF of 413 bytes is a request, else a reply).

    Raises
    ------
    PacketError
        Unknown tag or a malformed packet of a known kind.
    """
    kind = packet_kind(buf)
    if kind == "DATA":
        return decode_data(buf, allow_nonfinite=allow_nonfinite)
    if kind == "RREF":
        if len(buf) == _HDR + _RREQ.size:
            return decode_rref_request(buf)
        return decode_rref_reply(buf, allow_nonfinite=allow_nonfinite)
    if kind == "DREF":
        return decode_dref(buf)
    if kind in ("DSEL", "USEL"):
        return decode_select(buf)
    if kind == "BECN":
        return decode_becn(buf)
    raise PacketError(f"unknown packet header {bytes(buf[:5])!r} ({len(buf)} bytes)")
