"""``pilotmodel stability``: margins, critical gain and critical delay of the pilot-aircraft loop."""

from __future__ import annotations

import argparse
from typing import Any

from ..flightsim import stability
from ..io import read_model
from ._common import print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``stability`` subcommand."""
    p = sub.add_parser(
        "stability", help="stability margins of a pilot flying the aircraft (JSBSim linearization)",
        description="Linearize the trimmed aircraft with JSBSim, close the test's loop with the pilot "
                    "model (its delay exact in the frequency domain) and print the closed loop's "
                    "stability, gain/phase/delay margins, and the critical gain K and critical delay "
                    "tau at which the loop becomes unstable.",
    )
    p.add_argument("model", metavar="MODEL.json", help="pilot model JSON (either form)")
    p.add_argument("--aircraft", default="c172p", help="JSBSim aircraft (default: c172p)")
    p.add_argument("--altitude", type=float, default=3000.0, metavar="FT", help="trim altitude, ft (3000)")
    p.add_argument("--speed", type=float, default=100.0, metavar="KCAS", help="trim airspeed, KCAS (100)")
    p.add_argument("--yoke-gain", type=float, default=0.2,
                   help="elevator command (-1..1) per yoke unit (default: 0.2)")
    p.add_argument("--pitch-gain", type=float, default=0.01, metavar="PER_DEG",
                   help="inner pitch-attitude loop, elevator command per deg (default: 0.01; 0 = off)")
    p.add_argument("--input-scale", type=float, default=100.0, metavar="FT",
                   help="altitude error per unit of pilot input, ft (default: 100)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the loop's stability."""
    model = read_model(args.model)
    res = stability(model, aircraft=args.aircraft, altitude_ft=args.altitude, speed_kcas=args.speed,
                    yoke_gain=args.yoke_gain, pitch_gain_per_deg=args.pitch_gain,
                    input_scale_ft=args.input_scale)
    if args.json:
        print_json(res.to_dict())
    else:
        print(res.summary())
    return 0
