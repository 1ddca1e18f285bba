"""Live X-Plane over UDP: record the pilot test, script the instructor's event, fly the model pilot.

* :mod:`~pilotmodel.xplane.protocol`: X-Plane's UDP packets (DATA, DREF, RREF, DSEL/USEL,
  BECN), encoders and strict decoders, with their sources;
* :mod:`~pilotmodel.xplane.channels`: DATA set indices and Data.txt names per version
  (9-12), the datarefs used;
* :func:`run_session` with :class:`SessionSpec`: receive, check and write a recording as
  it arrives (crash-safe CSV and Data.txt), with the instructor's events;
* :class:`PilotController`: the model pilot closing the loop (``pilotmodel xplane fly``);
* :class:`FakeXPlane`: a JSBSim aircraft behind the same UDP interface, on loopback,
  and :func:`replay` with :class:`Faults`: recorded packet streams sent at rate with
  lost, duplicated, reordered, truncated and malformed packets — test doubles that
  need no X-Plane.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .channels import DATAREF_CHANNELS, VERSIONS, data_index, slot_names
    from .events import InstructorEvent, parse_event
    from .fake import FakeRun, FakeXPlane
    from .fly import PilotController
    from .net import open_udp, parse_address
    from .protocol import PacketError, decode, encode_data, encode_dref, encode_rref_request
    from .replay import Faults, FaultyStream, faulty_stream, replay
    from .session import run_session
    from .spec import SessionSpec, Summary

# Loaded on first use (PEP 562): the command line binds its socket through .net before the
# numpy/JSBSim-heavy modules load, so no early packet is lost.
_LAZY = {
    "DATAREF_CHANNELS": "channels", "VERSIONS": "channels", "data_index": "channels",
    "slot_names": "channels",
    "InstructorEvent": "events", "parse_event": "events", "FakeRun": "fake", "FakeXPlane": "fake",
    "PilotController": "fly", "open_udp": "net", "parse_address": "net", "PacketError": "protocol",
    "decode": "protocol", "encode_data": "protocol", "encode_dref": "protocol",
    "encode_rref_request": "protocol", "Faults": "replay", "FaultyStream": "replay",
    "faulty_stream": "replay", "replay": "replay", "SessionSpec": "spec", "Summary": "spec",
    "run_session": "session",
}

__all__ = [
    "DATAREF_CHANNELS",
    "VERSIONS",
    "FakeRun",
    "FakeXPlane",
    "Faults",
    "FaultyStream",
    "InstructorEvent",
    "PacketError",
    "PilotController",
    "SessionSpec",
    "Summary",
    "data_index",
    "decode",
    "encode_data",
    "encode_dref",
    "encode_rref_request",
    "faulty_stream",
    "open_udp",
    "parse_address",
    "parse_event",
    "replay",
    "run_session",
    "slot_names",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
