"""``pilotmodel realize``: synthesize the op-amp circuit, verify it in ngspice, write the folder."""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from typing import Any

from ..errors import ParameterError, PilotModelWarning
from ._common import check_files, print_json

__all__ = ["register"]

# The choices, spelled here so that `realize --help` does not import the circuits package
# (tests/test_cli_startup.py checks that they equal pilotmodel.circuits' SERIES, OPAMPS, TOPOLOGIES).
SERIES_CHOICES = ("E12", "E192", "E24", "E48", "E6", "E96")
OPAMP_CHOICES = ("LM358", "OPA2277", "TL072")
TOPOLOGY_CHOICES = ("paper", "state-variable", "cascade")


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0 (a seed of the draws), got {text!r}")
    return v


def _read_model(path: str) -> Any:
    """The model file: any structure the model reader knows, or a plain ``num``/``den``/``tau`` object."""
    from ..errors import FileFormatError
    from ..io import read_transfer_model

    try:
        return read_transfer_model(path)
    except FileFormatError as exc:
        try:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError, RecursionError):
            raise exc from None
        if not (isinstance(data, dict) and "structure" not in data and {"num", "den"} <= set(data)):
            raise
        num, den, tau = data["num"], data["den"], data.get("tau", 0.0)
        ok = all(isinstance(v, list) and v and all(isinstance(x, int | float) and not isinstance(x, bool)
                                                  for x in v) for v in (num, den))
        if not ok or not isinstance(tau, int | float) or isinstance(tau, bool):
            raise FileFormatError(f"{path}: num and den must be non-empty lists of numbers and tau a number, "
                                  f"got num={num!r:.60}, den={den!r:.60}, tau={tau!r:.20}") from None
        import numpy as np

        from ..circuits.target import RationalModel
        from ..errors import RealizabilityError

        try:
            model = RationalModel(num=np.array(num, dtype=np.float64), den=np.array(den, dtype=np.float64),
                                  tau=float(tau))
        except RealizabilityError as err:
            raise FileFormatError(f"{path}: {err}") from None
        if model.num.size > model.den.size:
            raise FileFormatError(f"{path}: the model must be proper (numerator degree <= denominator "
                                  f"degree), got {model.num.size - 1} > {model.den.size - 1}") from None
        return model


def register(sub: Any) -> None:
    """Add the ``realize`` subcommand."""
    p = sub.add_parser(
        "realize",
        help="synthesize the analog op-amp circuit and verify it in ngspice",
        description="Synthesize the pilot model as an active-RC op-amp circuit with standard (E-series) "
        "parts, the delay as all-pass sections; write circuit.cir (runs with ngspice -b), "
        "bom.csv, schematic.svg and summary.json into --out; with --spice run it in ngspice "
        "on the input and compare with the exact and the rational-delay model.",
    )
    p.add_argument(
        "model",
        metavar="MODEL.json",
        help="model JSON (K,T1,T2,T3,tau or A1..A4,tau; any other structure, or num/den/tau, with "
        "--topology cascade)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument(
        "--series",
        default="E96",
        type=str.upper,
        choices=SERIES_CHOICES,
        help="resistor E-series (default E96)",
    )
    p.add_argument(
        "--cap-series",
        default="E24",
        type=str.upper,
        choices=SERIES_CHOICES,
        help="capacitor E-series (default E24)",
    )
    p.add_argument(
        "--opamp", default="TL072", type=str.upper, choices=OPAMP_CHOICES, help="op-amp part (default TL072)"
    )
    p.add_argument(
        "--opamp-model",
        default="boyle",
        choices=("boyle", "single-pole", "ideal"),
        help="op-amp model in the decks (default boyle: macromodel from datasheet figures)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--delay-order", type=_count, default=None, metavar="N", help="order of the delay approximation"
    )
    g.add_argument(
        "--delay-error",
        type=_positive,
        default=0.05,
        metavar="E",
        help="choose the lowest order with RMS step error <= E of its peak (default 0.05)",
    )
    p.add_argument(
        "--delay-kind",
        default="pade",
        choices=("pade", "cascade"),
        help="Padé approximant or cascade of equal 2nd-order sections (default pade)",
    )
    p.add_argument(
        "--topology",
        default="paper",
        choices=TOPOLOGY_CHOICES,
        help="paper: SK LP + MFB BP + summer; state-variable: Tow-Thomas; cascade: any stable num/den as "
        "biquads and a lead-lag in series (default paper)",
    )
    p.add_argument("--r-min", type=_positive, default=10e3, metavar="OHM", help="smallest resistor (10k)")
    p.add_argument("--r-max", type=_positive, default=1e6, metavar="OHM", help="largest resistor (1M)")
    p.add_argument(
        "--capacitor",
        type=_positive,
        default=None,
        metavar="F",
        help="impedance level: capacitors from [F, 10 F] (default: search 10 nF .. 10 uF)",
    )
    p.add_argument(
        "--no-series-pairs",
        action="store_true",
        help="one standard part per resistor (default: a series pair where one value misses by > 0.2 %%)",
    )
    p.add_argument(
        "--input",
        metavar="REC.csv",
        default=None,
        help="drive the circuit with this recording's input (default: a unit step)",
    )
    p.add_argument("--input-col", default=None, metavar="C", help="input column of --input (default 'input')")
    p.add_argument("--time-col", default=None, metavar="C", help="time column of --input (default 'time')")
    p.add_argument("--spice", action="store_true", help="run ngspice and compare with the models")
    p.add_argument("--no-ac", action="store_true", help="skip the AC sweep")
    p.add_argument("--monte-carlo", type=_count, default=0, metavar="N", help="Monte Carlo runs (e.g. 200)")
    p.add_argument(
        "--mc-limit",
        type=_positive,
        default=0.02,
        metavar="E",
        help="Monte Carlo yield limit on the NRMSE vs the rational model (default 0.02)",
    )
    p.add_argument(
        "--r-tol", type=_positive, default=None, metavar="F", help="resistor tolerance (default series)"
    )
    p.add_argument(
        "--c-tol", type=_positive, default=None, metavar="F", help="capacitor tolerance (default series)"
    )
    p.add_argument("--seed", type=_seed, default=0, help="Monte Carlo seed, an integer >= 0 (default 0)")
    p.add_argument("--ltspice", action="store_true", help="also write an LTspice netlist")
    p.add_argument(
        "--timeout", type=_positive, default=300.0, metavar="S", help="ngspice timeout per run (s)"
    )
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Realize the model and write the folder."""
    check_files(args.model, args.input)
    from ..io import ReadSpec, read_csv, read_recording

    model = _read_model(args.model)  # before the circuits' imports: a bad file is refused at once
    import numpy as np

    from ..circuits import (
        MonteCarloSpec,
        NgspiceRunner,
        OpAmpModel,
        SynthesisSpec,
        VerificationSpec,
        realize,
        write_realization,
    )
    from ..progress import TerminalProgress

    spec = SynthesisSpec(
        topology=args.topology,
        series=args.series,
        cap_series=args.cap_series,
        r_min=args.r_min,
        r_max=args.r_max,
        capacitor=args.capacitor,
        delay_order=args.delay_order,
        delay_error=args.delay_error,
        delay_kind=args.delay_kind,
        series_pairs=not args.no_series_pairs,
        r_tolerance=args.r_tol,
        c_tolerance=args.c_tol,
    )
    check = VerificationSpec(spice=args.spice, ac=not args.no_ac, ltspice=args.ltspice)
    mc = None
    if args.monte_carlo:
        mc = MonteCarloSpec(runs=args.monte_carlo, limit=args.mc_limit, seed=args.seed)
    opamp = OpAmpModel.named(args.opamp, kind=args.opamp_model)
    rec = None
    label = ""
    if args.input is not None:
        if str(args.input).lower().endswith(".csv"):
            rec = read_csv(args.input, ReadSpec(time_col=args.time_col, input_col=args.input_col),
                           require_output=False)
        else:
            rec = read_recording(args.input, ReadSpec(time_col=args.time_col, input_col=args.input_col))
        label = f"{args.input} (column {args.input_col or 'input'})"
    elif args.input_col is not None:
        raise ParameterError("--input-col goes with --input")
    prog = TerminalProgress("realize", force=True, quiet=args.quiet or args.json)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PilotModelWarning)
        r = realize(
            model,
            spec,
            opamp=opamp,
            recording=rec,
            input_label=label,
            verification=check,
            monte_carlo=mc,
            runner=NgspiceRunner(timeout=args.timeout),
            progress=prog,
        )
    prog(0, None, "writing the output folder")
    write_realization(args.out, r)
    with open(os.path.join(args.out, "summary.json"), encoding="utf-8") as fh:
        summary = json.load(fh)
    if not args.json:
        for w in caught:
            print(f"pilotmodel realize: warning: {w.message}", file=sys.stderr)
    if args.json:
        print_json(summary)
        return 0
    d = r.design
    print(
        f"{d.topology} topology: {d.n_opamps} op-amps ({r.opamp.name}), "
        f"{sum(p.kind == 'R' for p in d.parts)} resistors ({d.spec.series}), "
        f"{sum(p.kind == 'C' for p in d.parts)} capacitors ({d.spec.cap_series})"
    )
    print(f"delay: {d.delay.kind} order {d.delay.order} ({r.analysis.delay.reason})")
    rz = r.analysis.realized
    coefficients = ", ".join(
        f"{k} = {v:.5g} ({rz.coefficient_errors[k]:+.2%})" for k, v in rz.coefficients.items()
    )
    print(
        (f"realized coefficients: {coefficients}; " if coefficients else "realized: ")
        + f"delay {rz.delay:.5g} s; response deviation {rz.response_deviation:.2%}"
    )
    sw = r.analysis.swing
    print(
        f"levels: largest op-amp output {sw.worst.peak:.3g} V ({sw.worst.ref}, {sw.worst.ratio:.0%} of its "
        f"{sw.worst.swing:g} V swing; input peak {sw.input_peak:.3g} V), largest noise gain "
        f"{sw.max_noise_gain:.3g}"
    )
    measured = dict(r.checks.spice.opamp_peaks) if r.checks.spice is not None else {}
    for row in sw.rows:
        ng = f", noise gain {row.noise_gain:.3g}" if row.noise_gain is not None else ""
        ms = f", ngspice {measured[row.node]:.4g} V" if row.node in measured else ""
        print(f"  {row.ref:4s} {row.stage:7s} {row.node:9s} peak {row.peak:8.4g} V / {row.swing:g} V "
              f"({row.ratio:6.1%}){ms}{ng}")
    if r.checks.spice is not None:
        s = r.checks.spice
        print(
            f"ngspice: NRMSE vs rational-delay model {s.nrmse_vs_rational:.3%}, vs exact delay "
            f"{s.nrmse_vs_exact:.3%} (of the output's range {float(np.ptp(s.y_exact)):.4g})"
        )
        if s.ac is not None:
            print(
                f"AC: max deviation {s.ac.max_rel_dev_vs_rational:.3%}, "
                f"gain {s.ac.max_gain_error_db:.3g} dB, "
                f"phase {s.ac.max_phase_error_deg:.3g} deg vs the rational model"
            )
    if r.checks.monte_carlo is not None:
        m = r.checks.monte_carlo
        print(f"Monte Carlo: {m.n_runs} runs, yield {m.yield_fraction:.1%} at NRMSE <= {m.limit:g}")
    print(f"wrote {args.out}/: {', '.join(summary['files'])}")
    return 0
