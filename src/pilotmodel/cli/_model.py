"""``pilotmodel model``: print every form of a model."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError
from ._common import check_files, print_json

if TYPE_CHECKING:
    from ..model import PilotModel

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add the ``model`` subcommand."""
    p = sub.add_parser(
        "model", help="print every form of a pilot model",
        description="Print a pilot model in every form: time constants (K, T1, T2, T3, tau), "
                    "coefficients (A1..A4), the BP2 + LP2 decomposition, poles, zero and DC gain.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--coeffs", nargs=4, type=float, metavar=("A1", "A2", "A3", "A4"),
                     help="coefficient form, paper eq. (2)")
    src.add_argument("--params", nargs=5, type=float, metavar=("K", "T1", "T2", "T3", "TAU"),
                     help="time-constant form, paper eq. (1)")
    src.add_argument("--model", metavar="FILE.json", help="a model JSON file (any structure)")
    src.add_argument("--structure", metavar="NAME",
                     help="a model of another structure (precision, gain-nm, lead-nm, paper, coeffs) "
                          "with its parameters given by --set")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="with --structure: a parameter value, e.g. --set omega_nm=12 (repeatable, or "
                        "comma-separated)")
    p.add_argument("--tau", type=float, default=None, help="transport delay in s (with --coeffs)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def model_from_args(args: argparse.Namespace) -> PilotModel:
    """Build the model named by --coeffs/--tau, --params or --model."""
    from ..io import read_model
    from ..model import PilotCoeffs, PilotParams

    if args.coeffs is not None:
        a1, a2, a3, a4 = args.coeffs
        return PilotCoeffs(A1=a1, A2=a2, A3=a3, A4=a4, tau=0.0 if args.tau is None else args.tau)
    if args.tau is not None:
        raise ParameterError("--tau goes with --coeffs; --params takes TAU as its 5th value")
    if args.params is not None:
        k, t1, t2, t3, tau = args.params
        return PilotParams(K=k, T1=t1, T2=t2, T3=t3, tau=tau)
    return read_model(args.model)


def describe(model: PilotModel) -> dict[str, Any]:
    """Every form of ``model`` as a JSON-ready dict."""
    from ..model import PilotParams

    coeffs = model.to_coeffs()
    out: dict[str, Any] = {"coefficients": coeffs.to_dict()}
    if isinstance(model, PilotParams):
        out["params"] = model.canonical().to_dict()
    else:
        try:
            out["params"] = coeffs.to_params().to_dict()
        except ValueError as exc:
            out["params"] = None
            out["params_note"] = str(exc)
    dec = coeffs.decomposition()
    out["decomposition"] = dec.to_dict()
    out["poles"] = [{"re": float(p.real), "im": float(p.imag)} for p in coeffs.poles()]
    out["zero"] = coeffs.zero()
    out["dc_gain"] = coeffs.dc_gain
    out["tau"] = coeffs.tau
    return out


def _structure_model(args: argparse.Namespace) -> Any:
    from ..model import get_structure

    st = get_structure(args.structure)
    vals: dict[str, float] = {}
    for item in args.set:
        for part in item.split(","):
            name, sep, val = part.partition("=")
            try:
                vals[name.strip()] = float(val)
            except ValueError:
                raise ParameterError(f"--set {part!r}: expected NAME=VALUE with a number") from None
            if not sep:
                raise ParameterError(f"--set {part!r}: expected NAME=VALUE")
    return st.model(vals)


def _describe_any(model: Any) -> dict[str, Any]:
    from ..io import model_to_dict
    from ..model import as_structure_model

    sm = as_structure_model(model)
    out = model_to_dict(model)
    out["poles"] = [{"re": float(p.real), "im": float(p.imag)} for p in sm.poles()]
    out["dc_gain"] = sm.dc_gain
    return out


def run(args: argparse.Namespace) -> int:
    """Print the model's forms."""
    check_files(args.model)
    if args.set and args.structure is None:
        raise ParameterError("--set goes with --structure")
    model: Any
    if args.structure is not None:
        model = _structure_model(args)
    elif args.model is not None:
        from ..io import read_transfer_model
        model = read_transfer_model(args.model)
    else:
        model = model_from_args(args)
    from ..model import StructureModel
    if isinstance(model, StructureModel):
        info = _describe_any(model)
        if args.json:
            print_json(info)
            return 0
        st = model.structure
        print(f"Pilot model ({st.name})  F(s) = {st.formula}")
        for p in st.parameters:
            print(f"  {p.name:8s} = {model[p.name]:.6g} {p.unit:6s} ({p.description})")
        print(f"  num = {info['num']}   den = {info['den']}   (descending powers of s)")
        poles = ", ".join(f"{p['re']:.6g}{p['im']:+.6g}j" if p["im"] else f"{p['re']:.6g}"
                          for p in info["poles"])
        print(f"Poles: {poles} rad/s   DC gain: {info['dc_gain']:.6g}")
        return 0
    info = describe(model)
    if args.json:
        print_json(info)
        return 0
    c = info["coefficients"]
    print("Pilot model  F(s) = K (T3 s + 1) / ((T1 s + 1)(T2 s + 1)) e^(-tau s)")
    if info["params"]:
        p = info["params"]
        print(f"  K  = {p['K']:.6g}\n  T1 = {p['T1']:.6g} s   (learned-routine lag)\n"
              f"  T2 = {p['T2']:.6g} s   (neuromuscular lag)\n  T3 = {p['T3']:.6g} s   (prediction lead)")
    else:
        print(f"  no time-constant form: {info['params_note']}")
    print(f"  tau = {c['tau']:.6g} s  (transport delay)")
    print("Coefficients  F(s) = (A3 s + A4) / (s^2 + A1 s + A2) e^(-tau s)")
    print(f"  A1 = {c['A1']:.6g}  A2 = {c['A2']:.6g}  A3 = {c['A3']:.6g}  A4 = {c['A4']:.6g}")
    d = info["decomposition"]
    print("Decomposition  F = BP2 + LP2  (paper eq. 7-8)")
    print(f"  omega0 = {d['omega0']:.6g} rad/s ({d['f0_hz']:.6g} Hz), Q = {d['Q']:.6g}")
    print(f"  band-pass centre gain A3/A1 = {d['bandpass_center_gain']:.6g}")
    print(f"  low-pass DC gain      A4/A2 = {d['lowpass_dc_gain']:.6g}")
    poles = ", ".join(f"{p['re']:.6g}{p['im']:+.6g}j" if p["im"] else f"{p['re']:.6g}"
                      for p in info["poles"])
    zero = f"{info['zero']:.6g} rad/s" if math.isfinite(info["zero"]) else "none (no finite zero)"
    print(f"Poles: {poles} rad/s   zero: {zero}   DC gain: {info['dc_gain']:.6g}")
    return 0
