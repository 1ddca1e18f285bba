"""``pilotmodel stability``: margins, critical gain and critical delay of the pilot-aircraft loop."""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import ParameterError
from ._common import print_json

__all__ = ["MAX_BOUNDARY", "register"]

#: The most delays --boundary may ask for (each is a full loop analysis, about 0.1 s).
MAX_BOUNDARY = 200


def register(sub: Any) -> None:
    """Add the ``stability`` subcommand."""
    p = sub.add_parser(
        "stability", help="stability margins of a pilot flying the aircraft (JSBSim linearization)",
        description="Linearize the trimmed aircraft with JSBSim, close the test's loop with the pilot "
                    "model (its delay exact in the frequency domain) and print the closed loop's "
                    "stability, gain/phase/delay margins, and the critical gain K and critical delay "
                    "tau at which the loop becomes unstable.",
    )
    p.add_argument("model", metavar="MODEL.json",
                   help="pilot model JSON of any structure (paper, coeffs, precision, gain-nm, lead-nm)")
    p.add_argument("--aircraft", default="c172p", help="JSBSim aircraft (default: c172p)")
    p.add_argument("--altitude", type=float, default=3000.0, metavar="FT", help="trim altitude, ft (3000)")
    p.add_argument("--speed", type=float, default=100.0, metavar="KCAS", help="trim airspeed, KCAS (100)")
    p.add_argument("--yoke-gain", type=float, default=0.2,
                   help="elevator command (-1..1) per yoke unit (default: 0.2)")
    p.add_argument("--pitch-gain", type=float, default=0.01, metavar="PER_DEG",
                   help="inner pitch-attitude loop, elevator command per deg (default: 0.01; 0 = off)")
    p.add_argument("--input-scale", type=float, default=100.0, metavar="FT",
                   help="altitude error per unit of pilot input, ft (default: 100)")
    p.add_argument("--boundary", type=int, default=0, metavar="N",
                   help="also give the critical gain K at N delays from 0 to twice the critical delay")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the loop's stability."""
    import numpy as np

    from ..flightsim import linearize, stability, stability_boundary
    from ..flightsim.loop_margins import MAX_DELAY_S
    from ..io import read_transfer_model

    model = read_transfer_model(args.model)
    if args.boundary < 0 or args.boundary == 1 or args.boundary > MAX_BOUNDARY:
        raise ParameterError(f"--boundary takes a number of delays from 2 to {MAX_BOUNDARY} (or 0 for "
                             f"none), got {args.boundary}")
    settings = {"yoke_gain": args.yoke_gain, "pitch_gain_per_deg": args.pitch_gain,
                "input_scale_ft": args.input_scale}
    lin = linearize(aircraft=args.aircraft, altitude_ft=args.altitude, speed_kcas=args.speed)
    res = stability(model, linearization=lin, **settings)
    out = res.to_dict()
    curve = None
    if args.boundary:
        tau = float(model.tau)
        top = 2.0 * (res.tau_critical if res.tau_critical is not None else max(tau, 0.5))
        top = min(top, MAX_DELAY_S)  # the analysis's own bound on the delay
        curve = stability_boundary(model, np.linspace(0.0, top, args.boundary), linearization=lin, **settings)
        out["boundary"] = curve.to_dict()
    if args.json:
        print_json(out)
        return 0
    print(res.summary())
    if curve is not None:
        print("  critical gain versus delay:")
        for t, k in zip(curve.tau.tolist(), curve.K_critical.tolist(), strict=True):
            print(f"    tau = {t:6.3f} s   K_critical = {k:.4g}")
    return 0
