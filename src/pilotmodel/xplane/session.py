"""A live recording session: X-Plane's UDP output in, rows written as they arrive.

One socket, bound where X-Plane's Data Output is sent, receives ``DATA`` packets
(one row per packet) or ``RREF`` replies (one row per reply, with ``--rref``), and
sends the ``RREF`` subscriptions and ``DREF`` writes to X-Plane's own port.  With X-Plane's
address given, datagrams from other hosts are counted (``foreign``) and not recorded.

**Rows.**  The first packet that holds the altitude (set 20 slot 3, ``__alt,ftmsl``) and
the yoke (set 8 slot 1, ``_elev,yoke1``) fixes the columns: every slot of it that is not
-999 (X-Plane's "unused").  A later packet becomes a row only if it holds every one of
those slots with a finite value; otherwise it is counted (``incomplete``, ``nonfinite``)
and dropped, never written with a hole.

**Order.**  The row time is X-Plane's clock (set 1 slot 1 ``_real,_time`` by default; the
receive clock when the stream holds no times).  A packet older than the last row is
``reordered`` and dropped (the file stays in time order); one with the same time is a
``duplicate``.  A step longer than 1.9 nominal intervals (median of the recent ones)
counts its missing packets as ``lost``; a step longer than ``max_gap_s`` also
**marks the trial** (``summary["marked"]``, and the row after it carries the gap length in
its ``gap_s`` column).

**Columns.**  CSV: ``time`` (s from the first row), ``input`` = (reference - altitude) /
``input_scale_ft`` (positive below the reference, 100 ft = 1, as ``pilotmodel
experiment``), ``output`` (the yoke; in ``fly`` the model's yoke at the row time, which the
DREF written one step earlier set), then ``altitude_ft,
altitude_dev_ft, yoke, elevator_deg, pitch_deg, airspeed_kt, vertical_speed_fpm`` (those
received) and every other slot under the name ``pilotmodel.io.read_xplane`` gives its
Data.txt cell, then ``event_ft`` (the instructor's displacement so far) and ``gap_s``.
Data.txt: the received cells as X-Plane names them, then ``event,___ft`` and ``__gap,____s``.
"""

from __future__ import annotations

import math
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from socket import socket
from typing import Any, Protocol, TextIO

from .._files import atomic_write_text
from .._json import dumps
from ..errors import DataError
from ..io.xplane import XPLANE_NAMES, split_name
from .channels import DATAREF_CHANNELS, LOCAL_Y, data_index, slot_names
from .protocol import (
    DATA_UNUSED,
    PacketError,
    decode_data,
    decode_rref_reply,
    encode_dref,
    encode_rref_request,
    encode_select,
    packet_kind,
)
from .replay import CaptureWriter
from .spec import SessionSpec, Summary
from .writer import LiveWriter, check_out_dir

__all__ = ["Controller", "SessionSpec", "Summary", "channel_name", "run_session"]

_ALT, _YOKE, _LOCAL_Y = "__alt,ftmsl", "_elev,yoke1", "____Y,____m"
_FROM_CELL = {v: k for k, v in XPLANE_NAMES.items()}
_FIRST = ("altitude_ft", "altitude_dev_ft", "yoke", "elevator_deg", "pitch_deg", "airspeed_kt",
          "vertical_speed_fpm")
#: Subscriptions are sent again this often, so they survive an X-Plane restart.
RESUBSCRIBE_S = 5.0
#: Nominal-interval multiple above which a step counts missing packets.
LOSS_FACTOR = 1.9
#: Data sets asked for with ``select`` (names of :func:`~pilotmodel.xplane.channels.data_index`).
SELECT_SETS = ("times", "speeds", "mach_vvi_g", "joystick", "surfaces", "attitude", "position", "local")
#: A packet this much older than the last row is a clock reset, not a late packet, s.
CLOCK_BACK_S = 1.0
#: How long after its time an event waits for the aircraft's local_y before it is given up.
EVENT_GRACE_S = 1.0


def channel_name(cell: str) -> str:
    """The channel name ``pilotmodel.io.read_xplane`` gives a Data.txt cell.

    Examples
    --------
    >>> channel_name("__alt,ftmsl"), channel_name("_real,_time"), channel_name("____Y,____m")
    ('altitude_ft', 'real_time', 'Y_m')
    """
    if cell in _FROM_CELL:
        return _FROM_CELL[cell]
    name, unit = split_name(cell)
    return "_".join((name + " " + unit).split()).replace("/", "_")


class Controller(Protocol):
    """What ``fly`` plugs into a session: the output for each row, and packets to send."""

    def start(self) -> list[bytes]:
        """Packets to send before the first row (e.g. the yoke override)."""

    def step(self, t: float, u: float, now: float) -> tuple[float, list[bytes]]:
        """The output at row time ``t`` (s from the first row) for input ``u``; packets to send."""

    def stop(self) -> list[bytes]:
        """Packets to send at the end (e.g. releasing the override)."""


class _Display:
    """Altitude deviation and yoke on stderr, at most every ``interval`` seconds."""

    def __init__(self, stream: TextIO | None, interval: float = 0.25) -> None:
        self.stream = stream
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.interval = interval if self.tty else 2.0
        self.last = -math.inf

    def show(self, now: float, text: str, *, force: bool = False) -> None:
        if self.stream is None or (not force and now - self.last < self.interval):
            return
        self.last = now
        self.stream.write(("\r" + text.ljust(78)) if self.tty else text + "\n")
        self.stream.flush()

    def end(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


class _Session:
    def __init__(self, spec: SessionSpec, sock: socket, controller: Controller | None,
                 display: TextIO | None, clock: Callable[[], float]) -> None:
        self.spec, self.sock, self.controller, self.clock = spec, sock, controller, clock
        self.stop: threading.Event | None = None
        self.display = _Display(display)
        self.counts: dict[str, int] = {k: 0 for k in (
            "data", "rref", "other", "malformed", "incomplete", "nonfinite", "duplicate", "conflicting",
            "reordered", "lost", "gaps", "ignored", "foreign", "sent")}
        self.packets = 0
        self.cells: list[str] | None = None     # the schema, in Data.txt order
        self.where: list[tuple[int, int]] = []  # DATA (set, slot) per cell
        self.writer: LiveWriter | None = None
        self.t_first: float | None = None
        self.last_t: float | None = None
        self.last_row: tuple[float, ...] | None = None
        self.intervals: deque[float] = deque(maxlen=32)
        self.longest_gap = 0.0
        self.marked: list[str] = []
        self.notes: list[str] = []
        self.h_ref = spec.reference_ft
        self.event_ft = 0.0
        self.pending = list(spec.events)
        self.applied: list[dict[str, Any]] = []
        self.watch: list[dict[str, Any]] = []
        self.rref_latest: dict[int, float] = {}
        self.subs: list[tuple[int, str]] = []
        self.t0_wall = clock()
        self.last_good_wall = self.t0_wall
        self.has_time = True
        self.time_cell = spec.time_cell
        self.incomplete_after_start = 0
        self.clock_back = False
        self.capture: CaptureWriter | None = None
        self.last_h = math.nan
        self.last_y = math.nan

    # -- sending ------------------------------------------------------------------------
    def send(self, packets: Sequence[bytes]) -> None:
        if self.spec.xplane is None:
            return
        for p in packets:
            try:
                self.sock.sendto(p, self.spec.xplane)
                self.counts["sent"] += 1
            except OSError as exc:   # e.g. ICMP port unreachable from an earlier send
                self.notes.append(f"send to {self.spec.xplane[0]}:{self.spec.xplane[1]} failed: {exc}")
                self.notes[:] = self.notes[-20:]

    def subscribe(self, frequency: int | None = None) -> None:
        f = self.spec.rref_rate_hz if frequency is None else frequency
        self.send([encode_rref_request(path, frequency=f, index=i) for i, path in self.subs])
        if self.spec.select and frequency is None:
            self.send([encode_select(sorted({data_index(c, self.spec.version) for c in SELECT_SETS}))])

    def plan_subscriptions(self) -> None:
        if self.spec.source == "rref":
            self.subs = [(i, ch.dataref) for i, ch in enumerate(DATAREF_CHANNELS)]
        elif self.spec.events:
            self.subs = [(0, LOCAL_Y)]   # unless DATA set 21 brings it; harmless either way

    # -- rows ---------------------------------------------------------------------------
    def schema_from_data(self, groups: Mapping[int, tuple[float, ...]]) -> bool:
        names = {(i, j): n for i in groups for j, n in enumerate(slot_names(i, self.spec.version)) if n}
        cells = [(i, j) for i in sorted(groups) for j in range(8)
                 if (i, j) in names and groups[i][j] != DATA_UNUSED and math.isfinite(groups[i][j])]
        found = {names[k] for k in cells}
        if _ALT not in found or _YOKE not in found:
            return False
        self.where = cells
        self.set_schema([names[k] for k in cells])
        return True

    def set_schema(self, cells: list[str]) -> None:
        self.cells = cells
        self.time_cell = "_totl,_time" if self.spec.source == "rref" else self.spec.time_cell
        self.has_time = self.time_cell in cells
        if not self.has_time:
            self.notes.append(f"no {self.time_cell!r} in the stream: row times from the receive clock")
        chans = [channel_name(c) for c in cells]
        first = [c for c in _FIRST if c in chans or c == "altitude_dev_ft"]
        rest = [c for c in chans if c not in first]
        self.chan_index = {c: chans.index(c) for c in chans}
        self.csv_columns = ["time", "input", "output", *first, *rest, "event_ft", "gap_s"]
        self.csv_order = [*first, *rest]
        self.writer = LiveWriter(self.spec.out_dir, csv_columns=self.csv_columns,
                                 txt_cells=[*cells, "event,___ft", "__gap,____s"],
                                 overwrite=self.spec.overwrite)

    def on_datagram(self, buf: bytes, now: float) -> None:
        self.packets += 1
        kind = packet_kind(buf)
        values: tuple[float, ...] | None = None
        if kind == "DATA":
            self.counts["data"] += 1
            if self.spec.source == "rref":
                self.counts["ignored"] += 1
                return
            try:
                pkt = decode_data(buf, allow_nonfinite=True)
            except PacketError:
                self.counts["malformed"] += 1
                return
            if self.cells is None and not self.schema_from_data(pkt.groups):
                self.counts["incomplete"] += 1
                return
            values = self.values_from_data(pkt.groups)
        elif kind == "RREF":
            self.counts["rref"] += 1
            try:
                rep = decode_rref_reply(buf, allow_nonfinite=True)
            except PacketError:
                self.counts["malformed"] += 1
                return
            known = {i for i, _ in self.subs}
            for k, v in rep.values.items():
                if k in known and math.isfinite(v):
                    self.rref_latest[k] = v
            if self.spec.source != "rref":
                return
            if self.cells is None:
                self.set_schema([ch.cell for ch in DATAREF_CHANNELS])
            values = self.values_from_rref(rep.values)
        else:
            self.counts["malformed" if not kind else "other"] += 1
            return
        if values is not None:
            self.on_values(values, now)

    def values_from_data(self, groups: Mapping[int, tuple[float, ...]]) -> tuple[float, ...] | None:
        out = []
        for i, j in self.where:
            g = groups.get(i)
            if g is None or g[j] == DATA_UNUSED:
                self.counts["incomplete"] += 1
                self.incomplete_after_start += 1
                return None
            if not math.isfinite(g[j]):
                self.counts["nonfinite"] += 1
                return None
            out.append(g[j])
        return tuple(out)

    def values_from_rref(self, values: Mapping[int, float]) -> tuple[float, ...] | None:
        out = []
        for i, ch in enumerate(DATAREF_CHANNELS):
            if i not in values:
                self.counts["incomplete"] += 1
                self.incomplete_after_start += 1
                return None
            v = values[i]
            if not math.isfinite(v):
                self.counts["nonfinite"] += 1
                return None
            out.append(v * ch.scale)
        return tuple(out)

    def on_values(self, values: tuple[float, ...], now: float) -> None:
        assert self.cells is not None and self.writer is not None
        t_raw = values[self.cells.index(self.time_cell)] if self.has_time else now - self.t0_wall
        gap = 0.0
        if self.last_t is not None:
            if t_raw < self.last_t:
                self.counts["reordered"] += 1
                if self.last_t - t_raw > CLOCK_BACK_S and not self.clock_back:
                    self.clock_back = True
                    self.marked.append(f"X-Plane's clock went back by {self.last_t - t_raw:.3g} s "
                                       "(a restart or a replay?): the later packets were not written")
                return
            if t_raw == self.last_t:
                self.counts["duplicate" if values == self.last_row else "conflicting"] += 1
                return
            step = t_raw - self.last_t
            if len(self.intervals) >= 5:
                nominal = statistics.median(self.intervals)
                if step > LOSS_FACTOR * nominal:
                    self.counts["lost"] += max(round(step / nominal) - 1, 1)
                    self.counts["gaps"] += 1
                else:
                    self.intervals.append(step)
            else:
                self.intervals.append(step)
            self.longest_gap = max(self.longest_gap, step)
            if step > self.spec.max_gap_s:
                gap = step
                t_rel = self.last_t - (self.t_first or 0.0)
                self.marked.append(f"gap of {step:.3f} s after t = {t_rel:.3f} s "
                                   f"(limit {self.spec.max_gap_s:g} s)")
        h = values[self.cells.index(_ALT)]
        if self.t_first is None:
            self.t_first = t_raw
            if self.h_ref is None:
                self.h_ref = h
            if self.controller is not None:
                self.send(self.controller.start())
        self.last_t, self.last_row = t_raw, values
        self.last_good_wall = now
        t = t_raw - self.t_first
        self.events(t, h, values, now)
        assert self.h_ref is not None
        u = (self.h_ref - h) / self.spec.input_scale_ft
        yoke = values[self.cells.index(_YOKE)]
        if self.controller is not None:
            y, packets = self.controller.step(t, u, now)
            self.send(packets)
        else:
            y = yoke
        chans = {"altitude_dev_ft": h - self.h_ref}
        row = [t, u, y]
        for c in self.csv_order:
            row.append(chans[c] if c in chans else values[self.chan_index[c]])
        row += [self.event_ft, gap]
        self.writer.add(row, [*values, self.event_ft, gap])
        self.last_h, self.last_y = h, y
        self.display.show(now, f"t {t:7.2f} s  dev {h - self.h_ref:+8.1f} ft  yoke {y:+6.3f}  rows "
                               f"{self.writer.rows}  lost {self.counts['lost']}  bad "
                               f"{self.counts['malformed'] + self.counts['nonfinite']}")

    # -- the instructor's events ----------------------------------------------------------
    def local_y(self, values: tuple[float, ...]) -> float | None:
        assert self.cells is not None
        if _LOCAL_Y in self.cells:
            return values[self.cells.index(_LOCAL_Y)]
        for i, path in self.subs:
            if path == LOCAL_Y and i in self.rref_latest:
                return self.rref_latest[i]
        return None

    def events(self, t: float, h: float, values: tuple[float, ...], now: float) -> None:
        for w in list(self.watch):
            if abs(h - w["altitude_before_ft"] - w["delta_ft"]) <= 0.25 * abs(w["delta_ft"]):
                w["record"]["confirmed_at_s"] = t
                self.watch.remove(w)
            elif t - w["record"]["applied_at_s"] > 2.0:
                w["record"]["confirmed_at_s"] = None
                self.marked.append(f"event {w['record']['event']}: the altitude did not change by "
                                   f"{w['delta_ft']:+g} ft within 2 s of the write")
                self.watch.remove(w)
        while self.pending and t >= self.pending[0].time_s:
            ev = self.pending[0]
            y = self.local_y(values)
            if y is None:
                if t - ev.time_s < EVENT_GRACE_S:
                    return
                self.pending.pop(0)
                self.marked.append(f"event {ev.text or ev.delta_ft}: not applied, the aircraft's local_y was "
                                   "not known (select DATA set 21 or let RREF replies through)")
                self.applied.append({"event": ev.text, "time_s": ev.time_s, "delta_ft": ev.delta_ft,
                                     "applied_at_s": None})
                continue
            self.pending.pop(0)
            self.send([encode_dref(LOCAL_Y, y + ev.delta_m)])
            self.event_ft += ev.delta_ft
            rec = {"event": ev.text, "time_s": ev.time_s, "delta_ft": ev.delta_ft, "applied_at_s": t,
                   "local_y_m": y, "written_local_y_m": y + ev.delta_m, "altitude_before_ft": h}
            self.applied.append(rec)
            self.watch.append({"record": rec, "altitude_before_ft": h, "delta_ft": ev.delta_ft})

    # -- the loop -----------------------------------------------------------------------
    def run(self) -> Summary:
        spec = self.spec
        if spec.capture is not None:
            self.capture = CaptureWriter(spec.capture, overwrite=spec.overwrite)
        self.plan_subscriptions()
        self.subscribe()
        last_sub = self.clock()
        stopped = "idle"
        self.sock.settimeout(0.05)
        try:
            while True:
                now = self.clock()
                if (self.subs or spec.select) and now - last_sub >= RESUBSCRIBE_S:
                    self.subscribe()
                    last_sub = now
                if now - self.last_good_wall > spec.wait_s:
                    stopped = "idle"
                    break
                if (spec.duration_s is not None and self.last_t is not None and self.t_first is not None
                        and self.last_t - self.t_first >= spec.duration_s):
                    stopped = "duration"
                    break
                try:
                    buf, addr = self.sock.recvfrom(65535)
                except TimeoutError:
                    if self.writer is not None:
                        self.writer.flush()
                    if self.capture is not None:
                        self.capture.flush()
                    if self.stop is not None and self.stop.is_set():
                        stopped = "stopped"
                        break
                    continue
                except ConnectionRefusedError:   # ICMP unreachable after a send to a closed port
                    continue
                t_rx = self.clock()
                if self.capture is not None:
                    self.capture.add(t_rx - self.t0_wall, buf)
                if spec.xplane is not None and addr[0] != spec.xplane[0]:
                    self.counts["foreign"] += 1      # another simulator or program on the network
                    self.packets += 1
                    continue
                self.on_datagram(buf, t_rx)
        except KeyboardInterrupt:
            stopped = "interrupted"
        finally:
            try:
                if self.controller is not None and self.t_first is not None:
                    self.send(self.controller.stop())
                if self.subs:
                    self.subscribe(0)
            finally:
                if self.writer is not None:
                    self.writer.close()
                if self.capture is not None:
                    self.capture.close()
                self.display.end()
        return self.summary(stopped)

    def summary(self, stopped: str) -> Summary:
        spec = self.spec
        for ev in self.pending:
            self.applied.append({"event": ev.text, "time_s": ev.time_s, "delta_ft": ev.delta_ft,
                                 "applied_at_s": None, "note": "the recording ended before its time"})
            self.marked.append(f"event {ev.text or ev.delta_ft}: the recording ended before its time")
        self.counts["lost"] = max(self.counts["lost"] - self.counts["reordered"], 0)
        if self.incomplete_after_start:
            self.marked.append(f"{self.incomplete_after_start} packets lacked a column of the recording "
                               "and were dropped (was the Data Output selection changed during the "
                               "recording?)")
        rows = self.writer.rows if self.writer is not None else 0
        files = (str(self.writer.csv_path), str(self.writer.txt_path)) if self.writer and rows else ()
        summ = Summary(
            rows=rows, packets=self.packets, counts=dict(self.counts),
            duration_s=(self.last_t - self.t_first) if self.last_t is not None and self.t_first is not None
            else 0.0,
            nominal_dt_s=statistics.median(self.intervals) if self.intervals else None,
            longest_gap_s=self.longest_gap, marked=tuple(self.marked), events=tuple(self.applied),
            reference_ft=self.h_ref, columns=tuple(self.csv_columns) if self.cells else (), files=files,
            time_source=("x-plane " + self.time_cell) if self.has_time else "receive clock",
            stopped=stopped, notes=tuple(self.notes),
            settings={"listen": "{}:{}".format(*self.sock.getsockname()[:2]),
                      "xplane": None if spec.xplane is None else "{}:{}".format(*spec.xplane),
                      "xplane_version": spec.version, "source": spec.source, "duration_s": spec.duration_s,
                      "wait_s": spec.wait_s, "max_gap_s": spec.max_gap_s,
                      "input_scale_ft": spec.input_scale_ft,
                      "select": spec.select, "capture": None if spec.capture is None else str(spec.capture),
                      "events": [e.text for e in spec.events]})
        if rows:
            atomic_write_text(spec.out_dir / "summary.json", dumps(summ.to_dict()) + "\n")
        return summ


def run_session(spec: SessionSpec, sock: socket, *, controller: Controller | None = None,
                display: TextIO | None = None, clock: Callable[[], float] = time.monotonic,
                stop: threading.Event | None = None) -> Summary:
    """Record from ``sock`` (bound by the caller) until the duration, idleness, ``stop`` or Ctrl-C.

    Parameters
    ----------
    spec : SessionSpec
    sock : socket.socket
        A bound UDP socket (:func:`pilotmodel.xplane.net.open_udp`).
    controller : Controller, optional
        Closes the loop (``fly``): its output is written to ``output`` and its packets sent.
    display : text stream, optional
        Where the live display goes (None: no display).
    clock : callable
        Wall clock, s.
    stop : threading.Event, optional
        Set from another thread to end the session once no packet is waiting.

    Returns
    -------
    Summary

    Raises
    ------
    DataError
        No usable packet arrived (nothing is written then).
    """
    check_out_dir(spec.out_dir, overwrite=spec.overwrite)
    session = _Session(spec, sock, controller, display, clock)
    session.stop = stop
    summary = session.run()
    if summary.rows == 0:
        c = summary.counts
        host, port = sock.getsockname()[:2]
        what = ("RREF replies" if spec.source == "rref"
                else "DATA packets with the altitude (set 20) and the yoke (set 8)")
        raise DataError(
            f"no usable X-Plane packet on {host}:{port} ({summary.packets} received: {c['data']} DATA, "
            f"{c['rref']} RREF, {c['malformed']} malformed, {c['incomplete']} incomplete"
            + (f", {c['foreign']} from hosts other than --xplane {spec.xplane[0]}"
               if c["foreign"] and spec.xplane else "")
            + f") before it was idle for {spec.wait_s:g} s; expected {what}; nothing was written")
    return summary

