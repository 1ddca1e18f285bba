"""A stage-level schematic of the design as SVG (optional extra: schemdraw).

Each stage is drawn as its op-amp(s) with the stage's parts and values listed
beside it, connected in signal order; the deck ``circuit.cir`` is the full
connection list.  Needs ``pip install 'pilotmodel[schematic]'``.
"""

from __future__ import annotations

from ..errors import missing_dependency
from .eseries import format_value
from .synthesis import Design

__all__ = ["draw_schematic"]


def draw_schematic(design: Design, *, opamp_name: str = "") -> str:
    """SVG text of the stage-level schematic.

    Raises
    ------
    MissingDependencyError
        When schemdraw is not installed.
    """
    try:
        import matplotlib  # schemdraw may pick a GUI backend otherwise

        matplotlib.use("Agg")
        import schemdraw
        import schemdraw.elements as elm
    except ImportError:
        raise missing_dependency("schemdraw", "schematic") from None
    schemdraw.use("svg")
    by_stage: dict[str, list[str]] = {}
    for p in design.parts:
        if p.kind == "OPAMP":
            continue
        by_stage.setdefault(p.stage, []).append(f"{p.ref} ({p.role}) {format_value(p.value)}")
    d = schemdraw.Drawing(show=False)
    d.config(fontsize=10, unit=2.0)
    d.add(elm.Dot(open=True).label("in", "left"))
    for st in design.stages:
        op = d.add(
            elm.Opamp(leads=True)
            .anchor("in2")
            .label(
                f"{st.label}: {st.kind}" + (f" ({st.n_opamps}x {opamp_name})" if opamp_name else ""), "top"
            )
        )
        text = "\n".join(by_stage.get(st.label, [])) or "(no passives)"
        d.add(elm.Label().at(op.center).label(text, loc="bottom", ofst=(0, -1.6)))
        d.add(elm.Line().at(op.out).right().length(1.0))
    d.add(elm.Dot(open=True).label("out", "right"))
    data = d.get_imagedata("svg")
    return data.decode("utf-8") if isinstance(data, bytes) else str(data)
