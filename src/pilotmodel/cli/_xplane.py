"""``pilotmodel xplane``: record the test from a live X-Plane, fly the model pilot, run a fake X-Plane."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ._common import print_json

__all__ = ["register"]

_X_HELP = ("X-Plane's own receive address HOST:PORT (49000 by default in X-Plane), for RREF subscriptions "
           "and DREF writes")


def _common(p: argparse.ArgumentParser, *, fly: bool) -> None:
    p.add_argument("--listen", required=True, metavar="[ADDR:]PORT",
                   help="where X-Plane's Data Output is sent (its network data output target, e.g. 49001)")
    p.add_argument("--xplane", metavar="HOST:PORT", help=_X_HELP)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: recording.csv, Data.txt (written as they arrive) and summary.json")
    p.add_argument("--duration", type=float, metavar="S",
                   help="stop after S seconds of X-Plane time from the first row "
                        "(default: until idle or Ctrl-C)")
    p.add_argument("--wait", type=float, default=10.0, metavar="S",
                   help="stop when no usable packet came for S seconds (default: 10)")
    p.add_argument("--event", action="append", default=[], metavar="drop=100ft@10s",
                   help="the instructor's event: lower (drop=) or raise (climb=) the aircraft by "
                        "AMOUNT ft or m "
                        "at TIME s of the recording, by a DREF write of sim/flightmodel/position/local_y; "
                        "repeat it or separate events by commas for a list (needs --xplane)")
    p.add_argument("--xplane-version", type=int, default=11, choices=(9, 10, 11, 12),
                   help="X-Plane version, for its DATA set numbers (default: 11)")
    p.add_argument("--rref", action="store_true",
                   help="record RREF subscriptions to named datarefs instead of DATA packets "
                        "(needs --xplane)")
    p.add_argument("--rref-rate", type=int, default=50, metavar="HZ", help="RREF rate (default: 50)")
    p.add_argument("--max-gap", type=float, default=0.5, metavar="S",
                   help="a gap between rows longer than S seconds marks the trial (default: 0.5)")
    p.add_argument("--reference", type=float, metavar="FT",
                   help="reference altitude of the input, ft (default: the first row's altitude)")
    p.add_argument("--input-scale", type=float, default=100.0, metavar="FT",
                   help="feet of altitude error per unit of input (default: 100)")
    p.add_argument("--select", action="store_true",
                   help="ask X-Plane (DSEL) for the data sets of the test, so none needs ticking in its Data "
                        "Output screen (needs --xplane)")
    p.add_argument("--capture", metavar="FILE",
                   help="also keep every packet received in a capture file, for `pilotmodel xplane replay`")
    p.add_argument("--overwrite", action="store_true", help="replace a recording already in --out")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no live display on stderr")
    if fly:
        p.add_argument("--pilot", required=True, metavar="MODEL.json", help="the pilot model to fly")
        p.add_argument("--rate", type=float, default=50.0, metavar="HZ",
                       help="grid rate of the online pilot model (default: 50)")
        p.add_argument("--yoke-gain", type=float, default=1.0,
                       help="yoke ratio per unit of model output (default: 1; clipped to -1..+1)")
        p.add_argument("--no-lead", action="store_true",
                       help="write the model's output at each row's time instead of one grid step ahead "
                            "(X-Plane applies a write at its next frame)")


def register(sub: Any) -> None:
    """Add the ``xplane`` command and its ``record``, ``fly`` and ``fake`` subcommands."""
    p = sub.add_parser("xplane",
                       help="talk to a running X-Plane over UDP: record, script the drop, fly the model",
                       description="Record the altitude-step test from X-Plane's UDP output, script the "
                                   "instructor's drop by DREF writes, or let a pilot model fly X-Plane.")
    xs = p.add_subparsers(dest="xplane_command", metavar="SUBCOMMAND")
    xs.required = True
    r = xs.add_parser("record", help="record X-Plane's DATA (or RREF) output as CSV and Data.txt, live",
                      description="Receive X-Plane's UDP output and write it as it arrives (crash-safe: a "
                                  "recording killed at any moment is readable up to its last whole row). "
                                  "Malformed, duplicated and late packets are counted and dropped; lost "
                                  "packets and gaps are counted, and a gap longer than --max-gap marks the "
                                  "trial. The rows carry X-Plane's own time stamps, which follow its frames: "
                                  "fit a live recording with `pilotmodel fit --resample`.")
    _common(r, fly=False)
    r.set_defaults(func=run_record)
    f = xs.add_parser("fly", help="let a pilot model fly X-Plane: altitude in, yoke out over UDP",
                      description="Close the loop through X-Plane's UDP interface: read the altitude, step "
                                  "the model with its exact delay, write the yoke override and yoke ratio "
                                  "by DREF; "
                                  "recorded like `record`.")
    _common(f, fly=True)
    f.set_defaults(func=run_fly)
    k = xs.add_parser("fake", help="a fake X-Plane on loopback flown by JSBSim (a test double)",
                      description="Send DATA like X-Plane to --send, answer RREF and apply DREF writes "
                                  "received "
                                  "on --listen; loopback addresses only; stops by itself after --duration.")
    k.add_argument("--send", required=True, metavar="HOST:PORT", help="where to send DATA (loopback)")
    k.add_argument("--listen", default="127.0.0.1:49000", metavar="HOST:PORT",
                   help="the fake's receive address (default: 127.0.0.1:49000)")
    k.add_argument("--duration", type=float, default=60.0, metavar="S",
                   help="simulated seconds (default: 60)")
    k.add_argument("--rate", type=float, default=50.0, metavar="HZ",
                   help="DATA frames per second (default: 50)")
    k.add_argument("--time-scale", type=float, default=1.0,
                   help="simulated seconds per wall second (default: 1, real time)")
    k.add_argument("--lockstep", action="store_true", help="wait after each frame for the yoke write")
    k.add_argument("--xplane-version", type=int, default=11, choices=(9, 10, 11, 12))
    k.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    k.set_defaults(func=run_fake)
    y = xs.add_parser("replay", help="send a packet capture (record --capture) to a loopback port at rate",
                      description="Replay a capture made with `record --capture`, at its recorded pace or at "
                                  "--rate, with optional network faults (lost, duplicated, reordered, "
                                  "truncated, "
                                  "malformed packets): a test double for receivers. Loopback addresses only.")
    y.add_argument("capture", metavar="FILE", help="the capture file")
    y.add_argument("--to", required=True, metavar="HOST:PORT", help="where to send (loopback)")
    y.add_argument("--rate", type=float, metavar="HZ", help="packets per second (default: as recorded)")
    for name in ("loss", "duplicate", "reorder", "truncate", "malformed"):
        y.add_argument(f"--{name}", type=float, default=0.0, metavar="P",
                       help=f"probability of a {name} fault")
    y.add_argument("--seed", type=int, default=0, help="seed of the faults (default: 0)")
    y.add_argument("--json", action="store_true", help="print what was sent as JSON")
    y.set_defaults(func=run_replay)


def _terminate_as_interrupt() -> None:
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


def _bind(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    """Parse the addresses and bind the socket first: X-Plane's packets start arriving at once."""
    from ..xplane.net import open_udp, parse_address

    listen = parse_address(args.listen, option="--listen")
    xplane = parse_address(args.xplane, option="--xplane", default_host="127.0.0.1",
                           allow_port_zero=False) if args.xplane else None
    return open_udp(listen, option="--listen"), listen, xplane


def _session(args: argparse.Namespace, controller_factory: Any = None) -> int:
    from ..xplane.events import parse_event

    events = tuple(parse_event(e) for arg in args.event for e in arg.split(",") if e.strip())
    if args.select and not args.xplane:
        raise ParameterError("--select needs --xplane HOST:PORT to send the data-set selection to")
    if args.rref and not args.xplane:
        raise ParameterError("--rref needs --xplane HOST:PORT to send the subscriptions to")
    if events and not args.xplane:
        raise ParameterError("--event needs --xplane HOST:PORT (X-Plane's receive port) to write the "
                             "position to")
    from ..xplane.writer import check_out_dir
    check_out_dir(args.out, overwrite=args.overwrite)
    sock, _, xplane = _bind(args)
    try:
        _terminate_as_interrupt()
        from ..xplane.session import run_session
        from ..xplane.spec import SessionSpec

        spec = SessionSpec(out_dir=Path(args.out), xplane=xplane, duration_s=args.duration, wait_s=args.wait,
                           events=events, version=args.xplane_version, source="rref" if args.rref else "data",
                           rref_rate_hz=args.rref_rate, max_gap_s=args.max_gap, reference_ft=args.reference,
                           input_scale_ft=args.input_scale, overwrite=args.overwrite, select=args.select,
                           capture=Path(args.capture) if args.capture else None)
        controller = controller_factory(args) if controller_factory is not None else None
        if not args.quiet:
            host, port = sock.getsockname()[:2]
            print(f"pilotmodel xplane: listening on {host}:{port}"
                  + (f", writing to X-Plane at {xplane[0]}:{xplane[1]}" if xplane else ""), file=sys.stderr)
        summary = run_session(spec, sock, controller=controller, display=None if args.quiet else sys.stderr)
    finally:
        sock.close()
    out = summary.to_dict()
    if controller is not None:
        out["yoke_clipped_rows"] = controller.clipped
    if args.json:
        print_json(out)
    else:
        c = summary.counts
        print(f"wrote {summary.rows} rows ({summary.duration_s:.2f} s) to {args.out}: "
              f"{c['malformed']} malformed, {c['incomplete'] + c['nonfinite']} incomplete, "
              f"{c['duplicate']} duplicate, {c['reordered']} late, "
              f"~{c['lost']} lost; longest gap {summary.longest_gap_s:.3f} s"
              + ("; TRIAL MARKED: " + "; ".join(summary.marked) if summary.marked else ""))
    return 0


def run_record(args: argparse.Namespace) -> int:
    """Record X-Plane's output."""
    return _session(args)


def run_fly(args: argparse.Namespace) -> int:
    """Fly a pilot model."""
    def factory(a: argparse.Namespace) -> Any:
        from ..io import read_transfer_model
        from ..xplane.fly import PilotController

        model = read_transfer_model(a.pilot)
        return PilotController(model, rate_hz=a.rate, duration_s=(a.duration or 3600.0) + 5.0,
                               yoke_gain=a.yoke_gain, lead=not a.no_lead)
    return _session(args, factory)


def run_fake(args: argparse.Namespace) -> int:
    """Run a fake X-Plane until its duration."""
    from ..xplane.fake import FakeXPlane
    from ..xplane.net import parse_address

    send = parse_address(args.send, option="--send", default_host="127.0.0.1", allow_port_zero=False)
    listen = parse_address(args.listen, option="--listen", default_host="127.0.0.1")
    _terminate_as_interrupt()
    fake = FakeXPlane(send_to=send, listen=listen, rate_hz=args.rate, duration_s=args.duration,
                      time_scale=args.time_scale, lockstep=args.lockstep, version=args.xplane_version)
    print(f"pilotmodel xplane fake: listening on {fake.address[0]}:{fake.address[1]}, sending DATA to "
          f"{send[0]}:{send[1]}", file=sys.stderr)
    try:
        run = fake.run()
    except KeyboardInterrupt:
        run = fake.result
        run.stopped = "interrupted"
    if args.json:
        print_json({**fake.info(), "frames": run.frames, "drefs": run.drefs,
                    "displacements": run.displacements,
                    "bad_packets": run.bad_packets, "stopped": run.stopped})
    return 0


def run_replay(args: argparse.Namespace) -> int:
    """Send a capture, with faults."""
    from ..xplane.net import parse_address
    from ..xplane.replay import Faults, faulty_stream, read_stream, replay

    to = parse_address(args.to, option="--to", default_host="127.0.0.1", allow_port_zero=False)
    faults = Faults(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder, truncate=args.truncate,
                    malformed=args.malformed, seed=args.seed)
    times, packets = read_stream(args.capture)
    if not packets:
        raise ParameterError(f"{args.capture}: the capture holds no packet")
    rate = args.rate
    if rate is None:
        span = times[-1] - times[0]
        rate = (len(packets) - 1) / span if span > 0 and len(packets) > 1 else 50.0
    stream = faulty_stream(packets, faults)
    n = replay(stream.packets, to, rate_hz=rate)
    info = {"sent": n, "rate_hz": rate, "lost": stream.lost,
            "kinds": {k: stream.kinds.count(k) for k in sorted(set(stream.kinds))}}
    if args.json:
        print_json(info)
    else:
        print(f"sent {n} packets to {to[0]}:{to[1]} at {rate:.4g} Hz ({stream.lost} left out)")
    return 0
