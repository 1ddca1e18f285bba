"""A fake X-Plane on loopback, flown by JSBSim: a test double for the UDP interface.

It speaks the packets of :mod:`pilotmodel.xplane.protocol` the way X-Plane does, so
``pilotmodel xplane record`` and ``fly`` can be tried and tested without X-Plane:

* it sends ``DATA`` packets (sets 1 times, 3 speeds, 4 VVI, 8 joystick, 11 surfaces,
  the attitude set of the chosen version, 20 position, 21 local position; ``DSEL`` and
  ``USEL`` change the selection) to one address at ``rate_hz`` of simulated time;
* it answers ``RREF`` subscriptions (to the requester's address and port, like X-Plane)
  for the datarefs it models, and applies ``DREF`` writes: ``local_y`` moves the aircraft
  (the instructor's event), ``yoke_pitch_ratio`` sets the pitch axis while
  ``override_joystick_pitch`` (or ``override_joystick``) is 1, as in X-Plane.

The aircraft is :class:`pilotmodel.flightsim.Aircraft` (JSBSim, c172p trimmed at 3000 ft
and 100 KCAS by default).  The yoke ratio drives the elevator command directly
(``fcs/elevator-cmd-norm = -yoke``: full aft yoke is full up elevator; JSBSim's
command is push-positive) plus ``pitch_gain_per_deg (theta - theta_trim)``, a stand-in
for X-Plane's artificial stability that keeps the phugoid damped.

It is a test double, not a simulator: only loopback addresses are accepted, and it
stops by itself after ``duration_s`` of simulated time or ``timeout_s`` of wall time.
With ``lockstep`` it waits (at most ``lockstep_timeout_s``) after each frame for the
yoke write that answers it, from the first frame until the pitch override is released,
so a closed loop runs as fast as both sides can, every frame answered by its own yoke
write, and gives
the same flight on a loaded machine as on an idle one.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from socket import socket
from typing import Any

from ..errors import ParameterError
from ..flightsim import Aircraft
from .channels import FT_PER_M, LOCAL_Y, OVERRIDE_JOYSTICK, OVERRIDE_PITCH, VERSIONS, YOKE_PITCH, data_index
from .net import Address, is_loopback, open_udp
from .protocol import (
    DrefPacket,
    PacketError,
    RrefRequest,
    SelectPacket,
    decode,
    encode_data,
    encode_rref_reply,
)

__all__ = ["FakeRun", "FakeXPlane"]

_M_PER_FT = 0.3048


@dataclass(kw_only=True, slots=True)
class FakeRun:
    """What a fake X-Plane did (filled in as it runs).

    Attributes
    ----------
    frames : int
        DATA frames sent.
    t, altitude_ft, yoke : list of float
        Simulated time, altitude and applied yoke ratio at each frame (the truth).
    sent : list of bytes
        Every DATA packet sent, in order (when ``keep_packets``).
    drefs : dict of str to int
        DREF writes received, per dataref.
    displacements : list of (float, float)
        (time, ft) of each ``local_y`` write applied.
    bad_packets : int
        Packets received that did not decode.
    stopped : str
        "duration", "timeout" or "stopped".
    """

    frames: int = 0
    t: list[float] = field(default_factory=list)
    altitude_ft: list[float] = field(default_factory=list)
    yoke: list[float] = field(default_factory=list)
    sent: list[bytes] = field(default_factory=list)
    drefs: dict[str, int] = field(default_factory=dict)
    displacements: list[tuple[float, float]] = field(default_factory=list)
    bad_packets: int = 0
    stopped: str = ""


class FakeXPlane:
    """A JSBSim aircraft behind X-Plane's UDP interface, on loopback only.

    Parameters
    ----------
    send_to : (host, port)
        Where DATA goes (X-Plane's "send network data output" target); loopback.
    listen : (host, port)
        The fake's receive address (X-Plane's 49000); port 0 picks a free one.
    rate_hz : float
        DATA frames per simulated second.
    version : int
        X-Plane version whose DATA indices are used (9-12).
    duration_s : float
        Simulated seconds before it stops.
    time_scale : float or None
        Simulated seconds per wall second (1: real time); None: no pacing.
    lockstep : bool
        Until the pitch override is released, wait after each frame for the yoke write
        answering it (a closed-loop test double: without a controller it crawls).
    lockstep_timeout_s : float
        Longest wait for that write.
    timeout_s : float
        Wall-clock bound on the whole run.
    aircraft, altitude_ft, speed_kcas : str, float, float
        JSBSim aircraft and trim condition.
    pitch_gain_per_deg : float
        Artificial-stability stand-in on the elevator command.
    sets : tuple of str
        DATA contents sent (names of :func:`pilotmodel.xplane.channels.data_index`).
    keep_packets : bool
        Keep every DATA packet sent in :attr:`FakeRun.sent`.

    Examples
    --------
    >>> fake = FakeXPlane(send_to=("127.0.0.1", 9), duration_s=0.1, rate_hz=50, time_scale=None)
    >>> run = fake.run()
    >>> run.frames, run.stopped, round(run.altitude_ft[0])
    (6, 'duration', 3000)
    """

    def __init__(self, *, send_to: Address, listen: Address = ("127.0.0.1", 0), rate_hz: float = 50.0,
                 version: int = 11, duration_s: float = 60.0, time_scale: float | None = 1.0,
                 lockstep: bool = False, lockstep_timeout_s: float = 0.5, timeout_s: float | None = None,
                 aircraft: str = "c172p", altitude_ft: float = 3000.0, speed_kcas: float = 100.0,
                 pitch_gain_per_deg: float = 0.01,
                 sets: tuple[str, ...] = ("times", "speeds", "mach_vvi_g", "joystick", "surfaces", "attitude",
                                          "position", "local"),
                 keep_packets: bool = False) -> None:
        for what, addr in (("send_to", send_to), ("listen", listen)):
            if not is_loopback(addr[0]):
                raise ParameterError(f"the fake X-Plane uses loopback addresses only; {what} is {addr[0]!r}")
        if version not in VERSIONS:
            raise ParameterError(f"version must be one of {VERSIONS}, got {version!r}")
        for name, v in (("rate_hz", rate_hz), ("duration_s", duration_s), ("lockstep_timeout_s",
                                                                          lockstep_timeout_s)):
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")
        if time_scale is not None and not (math.isfinite(time_scale) and time_scale > 0):
            raise ParameterError(f"time_scale must be > 0 or None, got {time_scale!r}")
        self.send_to = send_to
        self.rate_hz = float(rate_hz)
        self.version = int(version)
        self.duration_s = float(duration_s)
        self.time_scale = time_scale
        self.lockstep = lockstep
        self.lockstep_timeout_s = float(lockstep_timeout_s)
        self.timeout_s = float(timeout_s) if timeout_s is not None else (
            (self.duration_s / time_scale if time_scale else self.duration_s) * 3.0 + 30.0)
        self.aircraft, self.altitude_ft, self.speed_kcas = aircraft, float(altitude_ft), float(speed_kcas)
        self.pitch_gain_per_deg = float(pitch_gain_per_deg)
        self.selected = {data_index(s, self.version) for s in sets}
        self.keep_packets = keep_packets
        self.sock: socket = open_udp(listen, option="fake listen")
        self.address: Address = self.sock.getsockname()[:2]
        self.result = FakeRun()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self.override = False
        self.yoke_cmd = 0.0
        self._subs: dict[tuple[Address, int], tuple[int, str]] = {}
        self._answered = False
        self._released = False
        self.yoke_applied = 0.0

    # -- threads ------------------------------------------------------------------------
    def start(self) -> FakeXPlane:
        """Run in a background thread (see :meth:`join`)."""
        def target() -> None:
            try:
                self.run()
            except BaseException as exc:  # handed to join()
                self._error = exc
        self._thread = threading.Thread(target=target, name="fake-xplane", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Ask a running fake to stop after its current frame."""
        self._stop.set()

    def join(self, timeout: float | None = None) -> FakeRun:
        """Wait for the background run; re-raise its error."""
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                self.stop()
                self._thread.join(5.0)
        if self._error is not None:
            raise self._error
        return self.result

    # -- packets in ---------------------------------------------------------------------
    def _handle(self, buf: bytes, addr: Address, ac: Aircraft, t: float,
                local_y: Callable[[], float]) -> None:
        try:
            pkt = decode(buf)
        except PacketError:
            self.result.bad_packets += 1
            return
        if isinstance(pkt, DrefPacket):
            r = self.result
            r.drefs[pkt.path] = r.drefs.get(pkt.path, 0) + 1
            if pkt.path == LOCAL_Y:
                delta_ft = (pkt.value - local_y()) * FT_PER_M
                ac.shift_altitude(delta_ft)
                r.displacements.append((t, delta_ft))
            elif pkt.path == YOKE_PITCH:
                self.yoke_cmd = max(-1.0, min(1.0, pkt.value))
                self._answered = True
            elif pkt.path in (OVERRIDE_PITCH, OVERRIDE_JOYSTICK):
                if self.override and pkt.value == 0.0:
                    self._released = True
                self.override = pkt.value != 0.0
        elif isinstance(pkt, RrefRequest):
            key = (addr, pkt.index)
            if pkt.frequency == 0:
                self._subs.pop(key, None)
            else:
                self._subs[key] = (pkt.frequency, pkt.path)
        elif isinstance(pkt, SelectPacket):
            if pkt.select:
                self.selected |= set(pkt.indices)
            else:
                self.selected -= set(pkt.indices)

    def _drain(self, ac: Aircraft, t: float, local_y: Callable[[], float], until: float) -> None:
        """Handle incoming packets until ``until`` (wall clock), or one poll when it has passed."""
        while True:
            left = until - time.monotonic()
            self.sock.settimeout(max(left, 0.0) if left > 0 else 0.0)
            try:
                buf, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, TimeoutError):
                return
            except OSError:
                return
            self._handle(buf, addr[:2], ac, t, local_y)
            if self.lockstep and (self._answered or self._released):
                return

    # -- the run ------------------------------------------------------------------------
    def run(self) -> FakeRun:
        """Fly until the duration, the wall-clock timeout or :meth:`stop`; return what happened."""
        r = self.result
        dt = 1.0 / self.rate_hz
        n_frames = math.floor(self.duration_s * self.rate_hz + 1e-9) + 1
        sub = max(1, math.ceil(120.0 / self.rate_hz))
        start = time.monotonic()
        try:
            with Aircraft(self.aircraft, altitude_ft=self.altitude_ft, speed_kcas=self.speed_kcas,
                          dt=dt / sub) as ac, ac.captured():
                fdm = ac.fdm
                theta0 = ac.trim.theta_deg
                lat0, lon0 = fdm["position/lat-geod-deg"], fdm["position/long-gc-deg"]

                def local_y() -> float:
                    return ac.read("h") * _M_PER_FT

                values: dict[str, Callable[[], float]] = {
                    "sim/time/total_running_time_sec": lambda: t,
                    "sim/flightmodel/position/elevation": lambda: ac.read("h") * _M_PER_FT,
                    YOKE_PITCH: lambda: self.yoke_applied,
                    "sim/flightmodel2/wing/elevator1_deg[0]": lambda: ac.read("elev"),
                    "sim/flightmodel/position/true_theta": lambda: ac.read("theta"),
                    "sim/flightmodel/position/indicated_airspeed": lambda: ac.read("vc"),
                    "sim/flightmodel/position/vh_ind_fpm": lambda: 60.0 * ac.read("hdot"),
                    LOCAL_Y: local_y,
                }
                self.yoke_applied = 0.0
                for k in range(n_frames):
                    t = k * dt
                    if self._stop.is_set():
                        r.stopped = "stopped"
                        break
                    if time.monotonic() - start > self.timeout_s:
                        r.stopped = "timeout"
                        break
                    self.yoke_applied = self.yoke_cmd if self.override else 0.0
                    h = ac.read("h")
                    r.t.append(t)
                    r.altitude_ft.append(h)
                    r.yoke.append(self.yoke_applied)
                    groups = self._groups(ac, t, lat0, lon0, local_y())
                    if groups:
                        pkt = encode_data(groups, marker=ord("*"))
                        self._send(pkt, self.send_to)
                        if self.keep_packets:
                            r.sent.append(pkt)
                    self._reply_rref(k, values)
                    r.frames += 1
                    if k == n_frames - 1:
                        r.stopped = "duration"
                        break
                    self._answered = False
                    if self.lockstep and (self.override or not self._released):
                        self._drain(ac, t, local_y, time.monotonic() + self.lockstep_timeout_s)
                    if self.time_scale is not None:
                        self._drain(ac, t, local_y, start + (k + 1) * dt / self.time_scale)
                    else:
                        self._drain(ac, t, local_y, 0.0)
                    self.yoke_applied = self.yoke_cmd if self.override else 0.0
                    for _ in range(sub):
                        ac.elevator_cmd.set_double_value(
                            -self.yoke_applied + self.pitch_gain_per_deg * (ac.read("theta") - theta0))
                        fdm.run()
        finally:
            self.sock.close()
        return r

    def _send(self, pkt: bytes, to: Address) -> None:
        try:
            self.sock.sendto(pkt, to)
        except OSError:
            pass   # nobody listening (ICMP refused): X-Plane does not care either

    def _groups(self, ac: Aircraft, t: float, lat: float, lon: float, y_m: float) -> dict[int, list[float]]:
        v = self.version
        h = ac.read("h")
        fdm = ac.fdm
        content: dict[str, list[float]] = {
            "times": [t, t, t, t],
            "speeds": [ac.read("vc"), -999.0, float(fdm["velocities/vtrue-kts"])],
            "mach_vvi_g": [float(fdm["velocities/mach"]), -999.0, 60.0 * ac.read("hdot")],
            "joystick": [self.yoke_applied, 0.0, 0.0],
            "surfaces": [ac.read("elev"), 0.0, 0.0],
            "attitude": [ac.read("theta"), float(fdm["attitude/phi-deg"]), float(fdm["attitude/psi-deg"]),
                         float(fdm["attitude/psi-deg"])],
            "position": [lat, lon, h, ac.read("agl"), 0.0, h],
            "local": [0.0, y_m, 0.0],
        }
        out: dict[int, list[float]] = {}
        for name, vals in content.items():
            i = data_index(name, v)
            if i in self.selected:
                out[i] = vals
        return dict(sorted(out.items()))

    def _reply_rref(self, k: int, values: dict[str, Callable[[], float]]) -> None:
        by_addr: dict[Address, dict[int, float]] = {}
        for (addr, index), (freq, path) in self._subs.items():
            every = max(1, round(self.rate_hz / freq))
            if k % every or path not in values:
                continue
            by_addr.setdefault(addr, {})[index] = float(values[path]())
        for addr, vals in by_addr.items():
            items = list(vals.items())
            for j in range(0, len(items), 183):
                self._send(encode_rref_reply(dict(items[j:j + 183])), addr)

    def info(self) -> dict[str, Any]:
        """Where it listens and sends (for the CLI)."""
        return {"listen": f"{self.address[0]}:{self.address[1]}",
                "send_to": f"{self.send_to[0]}:{self.send_to[1]}",
                "rate_hz": self.rate_hz, "version": self.version, "aircraft": self.aircraft}
