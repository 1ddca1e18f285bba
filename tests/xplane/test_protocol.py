"""X-Plane packets: byte layouts against independent struct packing, strict rejection, fuzzing."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel.errors import DataError, ParameterError
from pilotmodel.xplane import channels, protocol
from pilotmodel.xplane.protocol import PacketError


def _reference_data(groups: dict[int, list[float]], marker: bytes = b"\0") -> bytes:
    """DATA as the reference notes and NASA XPC's sendDATA pack it: '<i8f' records after 'DATA'+1 byte."""
    return b"DATA" + marker + b"".join(struct.pack("<i8f", i, *(v + [-999.0] * (8 - len(v))))
                                       for i, v in groups.items())


def test_data_layout_matches_reference_packing() -> None:
    groups = {1: [12.5, 12.5, 12.5, 12.5], 8: [0.125, 0.0, 0.0], 20: [49.2, 16.6, 2900.0, 2100.0]}
    ours = protocol.encode_data(groups)
    assert ours == _reference_data(groups)
    assert len(ours) == 5 + 36 * 3
    back = protocol.decode_data(_reference_data(groups, b"@"))      # XP9's 'DATA@' header
    assert back.marker == ord("@")
    assert list(back.groups) == [1, 8, 20]
    # float32 round trip: exactly the float32 values, unused slots -999
    assert back.groups[20][:4] == tuple(struct.unpack("<4f", struct.pack("<4f", 49.2, 16.6, 2900.0, 2100.0)))
    assert back.groups[8][3:] == (-999.0,) * 5


def test_dref_and_rref_layouts() -> None:
    path = "sim/flightmodel/position/local_y"
    dref = protocol.encode_dref(path, 883.92)
    assert len(dref) == 509                        # the dissector's xplane_DREF_PACKET_LENGTH
    assert dref == struct.pack("<4sxf500s", b"DREF", 883.92, path.encode())   # sisl/XPlaneConnectX
    assert protocol.decode_dref(dref).path == path
    req = protocol.encode_rref_request(path, frequency=20, index=7)
    assert len(req) == 413                         # xplane_RREF_IN_PACKET_LENGTH; charlylima asserts 413
    assert req == struct.pack("<4sxii400s", b"RREF", 20, 7, path.encode())
    assert protocol.decode_rref_request(req) == protocol.RrefRequest(frequency=20, index=7, path=path)
    reply = b"RREF," + struct.pack("<ifif", 7, 883.5, 2, -1.25)   # X-Plane 11's 'RREF,' reply
    assert protocol.decode_rref_reply(reply).values == {7: 883.5, 2: -1.25}
    assert protocol.decode(reply).values[2] == -1.25                    # type: ignore[union-attr]


def test_select_and_beacon() -> None:
    # ArduPilot sends a fixed 8-slot DSEL padded with zeros: the zeros are dropped
    pkt = b"DSEL0" + struct.pack("<8i", 1, 8, 20, 0, 0, 0, 0, 0)
    assert protocol.decode_select(pkt) == protocol.SelectPacket(select=True, indices=(1, 8, 20))
    assert protocol.decode_select(protocol.encode_select([3], select=False)).select is False
    # BECN: offsets 0/1/2/6/10/14/16 after the header (dissector), name NUL-terminated
    raw = b"BECN\0" + struct.pack("<BBiiIH", 1, 2, 1, 120100, 1, 49000) + b"sim-pc\0"
    b = protocol.decode_becn(raw)
    assert (b.version, b.port, b.name, b.minor) == (120100, 49000, "sim-pc", 2)


@pytest.mark.parametrize("buf, words", [
    (b"", "shorter"),
    (b"DAT", "shorter"),
    (b"DATA\x00\x01", "whole number"),                        # the acceptance check's junk
    (b"\xff" * 41, "header"),
    (b"DATX\0" + bytes(36), "header"),
    (_reference_data({20: [1.0]})[:-1], "whole number"),       # truncated by one byte
    (_reference_data({20: [1.0]}) + b"\0", "whole number"),    # one byte too many
    (b"DATA\0" + struct.pack("<i8f", 100_000, *[0.0] * 8), "outside"),
    (b"DATA\0" + struct.pack("<i8f", -1, *[0.0] * 8), "outside"),
    (_reference_data({8: [0.0], 20: [1.0]}) + struct.pack("<i8f", 8, *[0.0] * 8), "twice"),
    (_reference_data({20: [float("nan")]}), "not finite"),
    (_reference_data({20: [float("inf")]}), "not finite"),
])
def test_bad_data_packets_are_refused(buf: bytes, words: str) -> None:
    with pytest.raises(PacketError, match=words):
        protocol.decode_data(buf)


def test_nonfinite_allowed_on_request() -> None:
    pkt = protocol.decode_data(_reference_data({20: [float("nan"), 1.0]}), allow_nonfinite=True)
    assert math.isnan(pkt.groups[20][0]) and pkt.groups[20][1] == 1.0


@pytest.mark.parametrize("buf, words", [
    (b"DREF\0" + bytes(503), "expected 509"),
    (b"DREF\0" + struct.pack("<f", float("nan")) + b"a/b\0".ljust(500, b"\0"), "not finite"),
    (b"DREF\0" + struct.pack("<f", 1.0) + b"x" * 500, "NUL"),
    (b"DREF\0" + struct.pack("<f", 1.0) + b"\0" * 500, "empty"),
    (b"DREF\0" + struct.pack("<f", 1.0) + b"a\x01b\0".ljust(500, b"\0"), "control"),
])
def test_bad_dref_packets_are_refused(buf: bytes, words: str) -> None:
    with pytest.raises(PacketError, match=words):
        protocol.decode_dref(buf)


def test_bad_rref_replies_are_refused() -> None:
    for buf in (b"RREF,", b"RREF," + bytes(7), b"RREF," + struct.pack("<ifif", 1, 0.0, 1, 0.0),
                b"RREF," + struct.pack("<if", -3, 0.0), b"RREF," + struct.pack("<if", 1, float("nan")),
                b"RREF," + bytes(8 * 184)):
        with pytest.raises(PacketError):
            protocol.decode_rref_reply(buf)


def test_encoders_refuse_what_they_cannot_send() -> None:
    with pytest.raises(PacketError):
        protocol.encode_dref("a b", 1.0)
    with pytest.raises(PacketError):
        protocol.encode_dref("x" * 500, 1.0)
    with pytest.raises(PacketError):
        protocol.encode_dref("sim/x", float("nan"))
    with pytest.raises(PacketError):
        protocol.encode_data({300: [1.0]})
    with pytest.raises(PacketError):
        protocol.encode_rref_reply({})
    assert issubclass(PacketError, DataError) and issubclass(PacketError, ValueError)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_decode_never_fails_otherwise(buf: bytes) -> None:
    """Any datagram decodes or raises PacketError: never another exception."""
    try:
        protocol.decode(buf)
    except PacketError:
        pass


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.integers(0, 255), st.lists(st.floats(width=32, allow_nan=False,
                                                               allow_infinity=False), max_size=8),
                       min_size=1, max_size=6))
def test_data_round_trip(groups: dict[int, list[float]]) -> None:
    back = protocol.decode_data(protocol.encode_data(groups))
    assert {k: list(v[:len(groups[k])]) for k, v in back.groups.items()} == groups


def test_version_tables() -> None:
    # X-Plane 9 keeps angular accelerations at 16, so attitude is 18 there and 17 from X-Plane 10 on
    assert [channels.data_index("attitude", v) for v in (9, 10, 11, 12)] == [18, 17, 17, 17]
    assert [channels.data_index("aoa", v) for v in (9, 10, 11, 12)] == [19, 18, 18, 18]
    assert all(channels.data_index("position", v) == 20 for v in channels.VERSIONS)
    assert channels.slot_names(18, 9)[0] == "pitch,__deg"
    assert channels.slot_names(17, 11)[0] == "pitch,__deg"
    assert channels.slot_names(16, 12)[:3] == ("____P,deg/s", "____Q,deg/s", "____R,deg/s")
    assert channels.slot_names(16, 11)[0] == "____Q,rad/s"
    assert channels.slot_names(20, 10)[2] == "__alt,ftmsl" and channels.slot_names(8, 12)[0] == "_elev,yoke1"
    with pytest.raises(ParameterError):
        channels.data_index("attitude", 8)
