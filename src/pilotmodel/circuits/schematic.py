"""The schematic of the design as SVG: every op-amp, resistor and capacitor with its value and wiring.

Each stage is drawn in its own block (titled with its label and purpose), stacked in signal
order.  Inside a block every circuit node the stage touches is a vertical bus labelled with
the node's name (the same name in two blocks is the same wire: a stage's input bus carries
the name of the stage output that drives it; ``0`` is ground, with its symbol); every
resistor and capacitor is drawn between the buses of its two nodes and labelled with its
reference and standard value (``R7 1.02kΩ``); every op-amp is drawn with its - and + inputs
and its output wired to their buses and labelled with its reference and part (``U3 TL072``).
A dot marks each connection; wires that cross without a dot are not connected.  The part
references are those of the bill of materials and the decks.  Needs
``pip install 'pilotmodel[schematic]'`` (schemdraw).
"""

from __future__ import annotations

from typing import Any

from ..errors import missing_dependency
from .design import Design, Part
from .eseries import format_value

__all__ = ["draw_schematic", "part_label"]

_BUS_X0 = 6.0  # x of the first bus (op-amps sit left of the buses)
_BUS_DX = 2.6  # spacing of the buses
_ROW = 1.5  # height of a resistor/capacitor row
_OPAMP_ROW = 4.2  # height of an op-amp row
_OUT_X = 4.6  # x of the op-amps' output pins


def part_label(p: Part, opamp_name: str = "") -> str:
    """The schematic's label of a part: its reference and standard value (or op-amp name).

    Examples
    --------
    >>> from pilotmodel.circuits.design import Part
    >>> part_label(Part(ref="R3", kind="R", stage="lp", role="R2", nodes=("a", "b"), value=1.02e3,
    ...                 ideal=1.02e3, series="E96", tolerance=0.01, dielectric=""))
    'R3 1.02kΩ'
    """
    if p.kind == "OPAMP":
        return f"{p.ref} {opamp_name}".strip()
    return f"{p.ref} {format_value(p.value)}{'Ω' if p.kind == 'R' else 'F'}"


def _bus_order(parts: list[Part]) -> list[str]:
    order: list[str] = []
    for p in parts:
        for n in (p.nodes[:2] if p.kind != "OPAMP" else (p.nodes[2], p.nodes[1], p.nodes[0])):
            if n not in order and n != "0":
                order.append(n)
    return order + (["0"] if any("0" in p.nodes for p in parts) else [])


def _stage_block(d: Any, elm: Any, design: Design, label: str, y0: float, opamp_name: str) -> float:
    """Draw stage ``label`` with its top at ``y0``; return the y below it."""
    st = design.stage(label)
    parts = [p for p in design.parts if p.stage == label]
    buses = _bus_order(parts)
    x_of = {n: _BUS_X0 + i * _BUS_DX for i, n in enumerate(buses)}
    d.add(elm.Label().at((0.0, y0)).label(f"{st.label}: {st.purpose}", loc="right", halign="left",
                                          fontsize=11))
    taps: dict[str, list[float]] = {n: [] for n in buses}
    y = y0 - 1.6
    for p in parts:
        if p.kind == "OPAMP":
            yc = y - _OPAMP_ROW / 2 + 0.4
            op = d.add(elm.Opamp(leads=True).at((_OUT_X, yc)).anchor("out").label(
                part_label(p, opamp_name), loc="center", ofst=(-0.3, 0.0), fontsize=8))
            inp, inn, out = p.nodes
            d.add(elm.Line().at(op.out).to((x_of[out], yc)))
            taps[out].append(yc)
            for pin, node, dy in ((op.in1, inn, 1.55), (op.in2, inp, -1.55)):
                xr, yr = pin[0] - 0.5, yc + dy
                d.add(elm.Line().at(pin).to((xr, pin[1])))
                d.add(elm.Line().at((xr, pin[1])).to((xr, yr)))
                d.add(elm.Line().at((xr, yr)).to((x_of[node], yr)))
                taps[node].append(yr)
            y -= _OPAMP_ROW
        else:
            a, b = sorted(p.nodes[:2], key=lambda n: x_of[n])
            cls = elm.Resistor if p.kind == "R" else elm.Capacitor
            d.add(cls().endpoints((x_of[a], y), (x_of[b], y)).label(part_label(p), fontsize=8))
            taps[a].append(y)
            taps[b].append(y)
            y -= _ROW
    top = y0 - 0.9
    for n in buses:
        ys = taps[n]
        lo = min(ys) if n != "0" else min(ys) - 0.6
        d.add(elm.Line().at((x_of[n], top)).to((x_of[n], lo)))
        for yy in ys:
            d.add(elm.Dot(radius=0.08).at((x_of[n], yy)))
        d.add(elm.Label().at((x_of[n], top)).label(n, loc="top", fontsize=8, color="blue"))
        if n == "0":
            d.add(elm.Ground().at((x_of[n], lo)))
    return y - 1.6


def draw_schematic(design: Design, *, opamp_name: str = "") -> str:
    """SVG text of the schematic: every part with its value and its wiring, one block per stage.

    Parameters
    ----------
    design : Design
    opamp_name : str
        The op-amp part, in each op-amp's label.

    Returns
    -------
    str
        The SVG document.

    Raises
    ------
    MissingDependencyError
        When schemdraw is not installed.

    Examples
    --------
    >>> from pilotmodel.circuits import SynthesisSpec, synthesize
    >>> from pilotmodel.model import PilotCoeffs
    >>> d = synthesize(PilotCoeffs(A1=6.4286, A2=7.1429, A3=7.1587, A4=5.2381, tau=0.66667),
    ...                SynthesisSpec(delay_order=2))
    >>> svg = draw_schematic(d, opamp_name="TL072")
    >>> svg.startswith("<svg"), "R1 " in svg, "U6 TL072" in svg
    (True, True, True)
    """
    try:
        # no matplotlib.use() here: the backend is the caller's choice; the SVG backend below draws
        # without a matplotlib figure
        import schemdraw
        import schemdraw.elements as elm
    except ImportError:
        raise missing_dependency("schemdraw", "schematic") from None
    schemdraw.use("svg")
    d = schemdraw.Drawing(show=False)
    d.config(fontsize=9, unit=1.5)
    y = 0.0
    for st in design.stages:
        y = _stage_block(d, elm, design, st.label, y, opamp_name)
    data = d.get_imagedata("svg")
    return data.decode("utf-8") if isinstance(data, bytes) else str(data)
