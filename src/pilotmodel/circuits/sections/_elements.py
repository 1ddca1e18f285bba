"""Elements of a stage from a designer's choice of values, and resistors built as series pairs."""

from __future__ import annotations

from collections.abc import Sequence

from ..designers import _Choice
from ..stages import Element, ElementKind

__all__ = ["element", "feedback", "opamp", "with_pairs"]


def opamp(role: str, nodes: tuple[str, str, str]) -> Element:
    """An op-amp element ``(inp, inn, out)``."""
    return Element(role=role, kind="OPAMP", nodes=nodes)


def element(
    role: str, nodes: tuple[str, str], ch: _Choice | None = None, *, value: float | None = None
) -> Element:
    """A resistor (role ``R…``) or capacitor (``C…``): its value from ``ch`` or the given ``value``."""
    kind: ElementKind = "C" if role.startswith("C") else "R"
    if value is not None:
        return Element(role=role, kind=kind, nodes=nodes, value=value, ideal=value)
    if ch is None:
        raise ValueError(f"element {role}: no value and no designer choice")
    return Element(role=role, kind=kind, nodes=nodes, value=ch.values[role], ideal=ch.ideal[role])


def with_pairs(els: Sequence[Element], ch: _Choice) -> tuple[Element, ...]:
    """Split each resistor the design built as a series pair into ``R`` and ``R_2`` (mid node ``Rm``)."""
    out: list[Element] = []
    for e in els:
        second = f"{e.role}_2"
        if e.kind == "R" and second in ch.values:
            mid = f"{e.role}m"
            out.append(Element(role=e.role, kind="R", nodes=(e.nodes[0], mid), value=e.value, ideal=e.ideal))
            out.append(
                Element(
                    role=second,
                    kind="R",
                    nodes=(mid, e.nodes[1]),
                    value=ch.values[second],
                    ideal=ch.ideal[second],
                )
            )
        else:
            out.append(e)
    return tuple(out)


def feedback(role: str, nodes: tuple[str, str], parts: tuple[float, ...], ideal: float) -> list[Element]:
    """A resistor of one standard value, or two in series (``role`` and ``role_2``)."""
    if len(parts) == 1:
        return [Element(role=role, kind="R", nodes=nodes, value=parts[0], ideal=ideal)]
    mid = f"{role}m"
    share = ideal * parts[0] / (parts[0] + parts[1])
    return [
        Element(role=role, kind="R", nodes=(nodes[0], mid), value=parts[0], ideal=share),
        Element(role=f"{role}_2", kind="R", nodes=(mid, nodes[1]), value=parts[1], ideal=ideal - share),
    ]
