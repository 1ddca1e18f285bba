"""A stage-level schematic of the design as SVG (optional extra: schemdraw).

Each stage is drawn as one op-amp symbol (labelled with its kind and how many
op-amps it holds) with its parts and values listed under it, placed in
signal-flow columns: stages fed by the same node sit in one column (the paper
topology's LP2 and BP2 in parallel), and every wire is labelled with its
circuit node.  The deck ``circuit.cir`` is the full connection list.  Needs
``pip install 'pilotmodel[schematic]'``.
"""

from __future__ import annotations

from ..errors import missing_dependency
from .design import Design
from .eseries import format_value

__all__ = ["draw_schematic"]

_PLUS_FIRST = {"buffer", "sk_lp", "diff_amp", "allpass1"}


def _columns(design: Design) -> dict[str, tuple[int, int]]:
    """Stage label -> (column, row) in signal-flow order."""
    col_of_node = {design.input_node: -1}
    pos: dict[str, tuple[int, int]] = {}
    rows: dict[int, int] = {}
    for st in design.stages:
        col = 1 + max(col_of_node.get(n, -1) for n in st.inputs)
        row = rows.get(col, 0)
        rows[col] = row + 1
        pos[st.label] = (col, row)
        for n in st.outputs.values():
            col_of_node[n] = col
    return pos


def draw_schematic(design: Design, *, opamp_name: str = "") -> str:
    """SVG text of the stage-level schematic.

    Raises
    ------
    MissingDependencyError
        When schemdraw is not installed.
    """
    try:
        # no matplotlib.use() here: the backend is the caller's choice; the SVG backend below draws
        # without a matplotlib figure
        import schemdraw
        import schemdraw.elements as elm
    except ImportError:
        raise missing_dependency("schemdraw", "schematic") from None
    schemdraw.use("svg")
    by_stage: dict[str, list[str]] = {}
    for p in design.parts:
        if p.kind != "OPAMP":
            by_stage.setdefault(p.stage, []).append(f"{p.ref} ({p.role}) {format_value(p.value)}")
    pos = _columns(design)
    d = schemdraw.Drawing(show=False)
    d.config(fontsize=10, unit=2.0)
    start = d.add(elm.Dot(open=True).at((-4.0, 0.0)).label(design.input_node, "left"))
    out_at = {design.input_node: start.center}
    for st in design.stages:
        col, row = pos[st.label]
        x, y = 9.0 * col, -9.0 * row
        op = d.add(
            elm.Opamp(leads=True)
            .at((x, y))
            .anchor("center")
            .label(
                f"{st.label}: {st.kind}" + (f" ({st.n_opamps}x {opamp_name})" if opamp_name else ""), "top"
            )
        )
        text = "\n".join(by_stage.get(st.label, [])) or "(no passives)"
        d.add(elm.Label().at((x, y - 1.6)).label(text, loc="bottom"))
        # where the input meets the op-amp: the + pin for followers, SK and the difference amplifier's
        # first input; the - (summing) pin otherwise
        pins = (op.in2, op.in1) if st.kind in _PLUS_FIRST else (op.in1, op.in1)
        for i, node in enumerate(st.inputs):
            src = out_at.get(node, start.center)
            dst = pins[min(i, 1)]
            xm = dst[0] - 0.8 - 0.6 * i
            d.add(elm.Line().at(src).to((xm, src[1])).label(node, "top", fontsize=8))
            d.add(elm.Line().at((xm, src[1])).to((xm, dst[1])))
            d.add(elm.Line().at((xm, dst[1])).to(dst))
        for node in st.outputs.values():
            out_at[node] = op.out
    end = out_at.get(design.output_node)
    if end is not None:
        last = max(x for x, _ in pos.values())
        d.add(elm.Line().at(end).to((9.0 * last + 5.0, end[1])))
        d.add(elm.Dot(open=True).label(design.output_node, "right"))
    data = d.get_imagedata("svg")
    return data.decode("utf-8") if isinstance(data, bytes) else str(data)
